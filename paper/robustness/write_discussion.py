"""Write the discussions of the robustness study from the tables `safeswarm analyse` computed.

    python paper/robustness/write_discussion.py
    safeswarm analyse paper/robustness/run --out paper/robustness \
        --discussion paper/robustness/discussion.md
    safeswarm analyse paper/robustness/fc_hc/run --out paper/robustness/fc_hc \
        --discussion paper/robustness/fc_hc/discussion.md

(run `analyse` once before this script so that the tables exist, and once after it so that
the READMEs hold the new text.) Every number in the two texts is read from `robustness.csv`,
`level_comparisons.csv` and `hypotheses.csv` (paired tests, Holm), or from the between-layer
comparisons this script computes with `safeswarm.analysis.hypotheses.judge` on the HC-HC rows
(the claims FC-HC declares, judged where they were read: exploratory); every clause that reads
a result is chosen by the tables.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from safeswarm.analysis.hypotheses import judge
from safeswarm.analysis.robustness import NOT_SEEN
from safeswarm.experiment import Run

HERE = Path(__file__).resolve().parent
NAMES = {"passthrough": "B", "reactive": "RC", "lisic": "LISIC", "cbf": "the CBF-QP",
         "mpc": "the MPC"}  # fmt: skip
KINDS = {
    "links": "Dropped links",
    "stale": "Stale positions",
    "noise": "Position noise",
    "failure": "Thruster failures",
    "actuation": "Actuation lags",
}
VERBS = {"disconnection": "disconnects", "collision": "collides"}


def _pct(x: float) -> str:
    """A rate in percent: whole where it is (k of 50 missions), else to one decimal."""
    whole = abs(100 * x - round(100 * x)) < 1e-9
    return f"{100 * x:.0f} %" if whole else f"{100 * x:.1f} %"


def _pt(x: float) -> str:
    return f"{100 * x:+.0f}"


def _kind(level: str) -> str:
    return level.split("_")[0]


def _effect(r: pd.Series) -> str:
    """'LISIC collides in 28 % (2 % without faults; D = +26 pt, Holm p = 0.0084)'."""
    return (
        f"{NAMES[r['filter']]} {VERBS[r['metric']]} in {_pct(r['rate'])} under `{r['fault']}` "
        f"({_pct(r['base_rate'])} without faults; D = {_pt(r['difference'])} points "
        f"[{_pt(r['diff_lo'])}, {_pt(r['diff_hi'])}], Holm p = {r['p_holm']:.2g})"
    )


def _kind_paragraph(kind: str, comparisons: pd.DataFrame) -> str:
    """What one fault kind does: the rises significant after Holm, what is not tested."""
    rows = comparisons[comparisons["fault"].map(_kind) == kind]
    levels = ", ".join(f"`{lv}`" for lv in dict.fromkeys(rows["fault"]))
    rises = rows[rows["higher"].astype(bool)]
    unseen = list(dict.fromkeys(rows.loc[rows["note"] == NOT_SEEN, "filter"]))
    text = f"- **{KINDS[kind]}** ({levels}). "
    if rises.empty:
        tested = rows[rows["p_higher"].notna()]
        top = tested.loc[tested["difference"].idxmax()] if len(tested) else None
        text += "No rate rises significantly after Holm's correction."
        if top is not None and top["difference"] > 0:
            text += f" The largest rise: {_effect(top)}."
    else:
        text += (
            "Significant rises after Holm's correction: "
            + "; ".join(_effect(r) for _, r in rises.iterrows())
            + "."
        )
    if unseen:
        who = " and ".join(NAMES[k] for k in unseen)
        text += (
            f" Not tested for {who}: its rows equal those without faults on every "
            "mission (it does not see this fault)."
        )
    return text


def _between(table: pd.DataFrame, confirmatory: bool) -> list[str]:
    """One bullet per between-layer comparison (verdict or exploratory reading)."""
    lines = []
    for _, r in table.iterrows():
        reading = (
            r["verdict"]
            if confirmatory
            else (
                "lower at one-sided 5 %, unadjusted"
                if r["p"] < 0.05
                else "not lower at one-sided 5 %"
            )
        )
        holm = f", Holm p = {r['p_holm']:.2g}" if confirmatory else ""
        lines.append(
            f"- Under `{r['fault']}`, {NAMES[r['candidate']]} {VERBS[r['metric']]} in "
            f"{_pct(r['candidate_value'])} against {NAMES[r['baseline']]}'s "
            f"{_pct(r['baseline_value'])} (D = {_pt(r['difference'])} points, discordant "
            f"{r['discordant']}, p = {r['p']:.2g}{holm}): {reading}."
        )
    return lines


def _by_layer(comparisons: pd.DataFrame) -> str:
    """Per layer, the levels at which each rate rises significantly (or none)."""
    parts = []
    for key in dict.fromkeys(comparisons["filter"]):
        mine = comparisons[(comparisons["filter"] == key) & comparisons["higher"]]
        rates = []
        for metric, noun in (("collision", "collisions"), ("disconnection", "disconnections")):
            levels = mine.loc[mine["metric"] == metric, "fault"].tolist()
            if levels:
                rates.append(f"{noun} under " + ", ".join(f"`{lv}`" for lv in levels))
        name = NAMES[key][0].upper() + NAMES[key][1:]
        parts.append(f"{name}: " + ("; ".join(rates) if rates else "none"))
    return ". ".join(parts) + "."


def _summary(comparisons: pd.DataFrame, setting: str) -> str:
    tested = int(comparisons["p_higher"].notna().sum())
    rises = int(comparisons["higher"].astype(bool).sum())
    return (
        f"Each fault level against the fault-free level, per filter, paired by mission "
        f"({setting}): {tested} one-sided exact McNemar tests of a higher rate, one family, "
        f"Holm at 0.05 (`level_comparisons.csv`); {rises} of them are significant."
    )


def render(folder: Path, setting: str, between: pd.DataFrame, confirmatory: bool,
           head: str) -> str:  # fmt: skip
    """The text of ``folder/discussion.md`` from its tables and the between-layer table."""
    comparisons = pd.read_csv(folder / "level_comparisons.csv", keep_default_na=False,
                              na_values={"p_higher": [""], "p_holm": [""]})  # fmt: skip
    comparisons["higher"] = comparisons["higher"].astype(str) == "True"
    table = pd.read_csv(folder / "robustness.csv")
    none = table[table["fault"] == "none"].set_index("filter")
    free = "; ".join(
        f"{NAMES[k]} {_pct(r['disconnection_rate'])} and {_pct(r['collision_rate'])}"
        for k, r in none.iterrows()
    )
    lines = [
        head,
        "",
        f"**Without faults** the layers disconnect and collide in (disconnection and collision "
        f"rates of {int(none['n'].iloc[0])} missions): {free}.",
        "",
        "**What each fault does to each layer** (exploratory). " + _summary(comparisons, setting),
        "",
    ]
    kinds = list(dict.fromkeys(_kind(lv) for lv in comparisons["fault"]))
    lines += [_kind_paragraph(kind, comparisons) for kind in kinds]
    label = ("**Between layers, as declared before the run** (confirmatory: `hypotheses.md`, "
             "one family, Holm at 0.05)." if confirmatory else
             "**Between layers** (exploratory: the comparisons that `fc_hc/study.toml` declares, "
             "paired, on these rows, where the claims were read; unadjusted).")  # fmt: skip
    lines += ["", "**Significant rises, by layer** (Holm): " + _by_layer(comparisons)]
    lines += ["", label, "", *_between(between, confirmatory)]
    lines += ["", "**What it means.** " + _meaning(between, none, confirmatory)]
    return "\n".join(lines) + "\n"


def _meaning(between: pd.DataFrame, none: pd.DataFrame, confirmatory: bool) -> str:
    """The verdicts' count, what failed, and the fault-free gap each claim stands on."""
    if confirmatory:
        held = between[between["verdict"] == "supported"]
        failed = between[between["verdict"] != "supported"]
        text = f"{len(held)} of the {len(between)} declared claims are supported."
        if len(failed):
            text += (
                " Not supported: "
                + "; ".join(
                    f"{NAMES[r['candidate']]} against {NAMES[r['baseline']]} on {r['metric']} "
                    f"under `{r['fault']}` (Holm p = {r['p_holm']:.2g})"
                    for _, r in failed.iterrows()
                )
                + "."
            )
    else:
        lower = between[between["p"] < 0.05]
        text = (
            f"On these rows {len(lower)} of the {len(between)} between-layer comparisons "
            "favour the claimed layer at one-sided 5 %, unadjusted; they are where the claims "
            "were read, so the verdicts are the FC-HC run's (`fc_hc/README.md`)."
        )
    gaps = []
    for metric in ("disconnection", "collision"):
        mine = between[between["metric"] == metric]
        for cand, base in dict.fromkeys(zip(mine["candidate"], mine["baseline"], strict=True)):
            gap = none.loc[base, f"{metric}_rate"] - none.loc[cand, f"{metric}_rate"]
            if gap >= 0.1:
                gaps.append(
                    f"{NAMES[cand]} {VERBS[metric]} in {_pct(none.loc[cand, f'{metric}_rate'])} "
                    f"against {NAMES[base]}'s {_pct(none.loc[base, f'{metric}_rate'])}"
                )
    if gaps:
        text += (
            " Without faults " + "; ".join(gaps) + " already, so those claims under a fault "
            "say which layer does better under it, not which degrades less: that would be a "
            "test of the difference of differences, which was not declared."
        )
    return text


def texts() -> dict[Path, str]:
    """Each discussion file and its text: paper/robustness (HC-HC) and fc_hc (FC-HC)."""
    declared = Run.open(HERE / "fc_hc" / "run").spec.hypotheses
    exploratory = judge(Run.open(HERE / "run").results, declared, ("hc-hc",))
    hc_head = (
        "**What this run is.** The first 50 missions of the Table I set-up "
        "(`paper/study.toml`), HC-HC, so that the forecast is perfect and only the fault "
        "changes; each of the five layers at 11 fault levels (`study.toml`). Its rows were made "
        "by code before issue 27 (the run has no `provenance.json`; its MPC rows predate the "
        "MPC's present solver settings). Its FC-HC twin (`fc_hc/`) flies the same missions and "
        "levels on the forecast, made by today's code, with the between-layer claims read here "
        "declared before it ran. Every comparison below pairs rows of one run."
    )
    fc_head = (
        "**What this run is.** The robustness study of `paper/robustness` in FC-HC: the same "
        "50 missions, five layers and 11 fault levels, the performance controller planning on "
        "the forecast. The between-layer claims read in the HC-HC run were declared in "
        "`study.toml` before this run's first mission."
    )
    confirmed = pd.read_csv(HERE / "fc_hc" / "hypotheses.csv")
    return {
        HERE / "discussion.md": render(HERE, "HC-HC", exploratory, False, hc_head),
        HERE / "fc_hc" / "discussion.md": render(HERE / "fc_hc", "FC-HC", confirmed, True,
                                                 fc_head),
    }  # fmt: skip


def main() -> None:
    """Write paper/robustness/discussion.md (HC-HC) and fc_hc/discussion.md (FC-HC)."""
    for path, text in texts().items():
        path.write_text(text)


if __name__ == "__main__":
    main()
