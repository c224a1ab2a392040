"""Write paper/beyond/confirm/discussion.md from the verdicts in hypotheses.csv.

Every number in the text is read from that table, which `safeswarm analyse` computed from the
run's rows; every clause that reads a verdict is chosen by the table.

    python paper/beyond/confirm/write_discussion.py
    safeswarm analyse paper/beyond/confirm/run --out paper/beyond/confirm \
        --discussion paper/beyond/confirm/discussion.md
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

HERE = Path(__file__).resolve().parent
NAMES = {"lisic_rho3": "LISIC with rho = 3", "gated_rho3": "the gated layer (rho = 3)"}
SETTINGS = {"hc-hc": "HC-HC", "fc-hc": "FC-HC"}
CLAIM_LABELS = (
    ("disconnection", "Disconnection, non-inferiority"),
    ("collision", "Collision, non-inferiority"),
    ("dmin_target", "d_min(T), superiority"),
    ("reached_fraction", "Vessels reaching the target, superiority"),
)


def _rate(x: float) -> str:
    return f"{100 * x:.1f} %"


def _points(x: float) -> str:
    return f"{100 * x:+.1f}"


def _claim(r: pd.Series) -> str:
    """One sentence of a test: the numbers, the interval, the Holm p-value and the verdict."""
    s = SETTINGS[r["setting"]]
    if r["metric"] in ("disconnection", "collision"):
        return (
            f"{s}: {_rate(r['candidate_value'])} against {_rate(r['baseline_value'])}, "
            f"D = {_points(r['difference'])} points (90 % interval {_points(r['low'])} to "
            f"{_points(r['high'])}), margin {100 * r['margin']:.0f} points, Holm p = "
            f"{r['p_holm']:.3g}: {r['verdict']}"
        )
    if r["metric"] == "dmin_target":
        return (
            f"{s}: {r['candidate_value'] / 1000:.2f} km against {r['baseline_value'] / 1000:.2f} "
            f"km, D = {r['difference'] / 1000:+.2f} km ({r['low'] / 1000:+.2f} to "
            f"{r['high'] / 1000:+.2f}), Holm p = {r['p_holm']:.2g}: {r['verdict']}"
        )
    return (
        f"{s}: {_rate(r['candidate_value'])} against {_rate(r['baseline_value'])} of the "
        f"vessels, D = {_points(r['difference'])} points ({_points(r['low'])} to "
        f"{_points(r['high'])}), Holm p = {r['p_holm']:.2g}: {r['verdict']}"
    )


def _holds(table: pd.DataFrame, metric: str) -> bool:
    """Whether every test of ``metric`` is supported."""
    return bool((table.loc[table["metric"] == metric, "verdict"] == "supported").all())


def _meaning(table: pd.DataFrame) -> str:
    """The paragraph that reads the verdicts, each clause chosen by the table."""
    failed = table[table["verdict"] != "supported"]
    if failed.empty:
        return "Both candidates are confirmed on every declared claim."
    losers = list(dict.fromkeys(failed["candidate"]))
    who = (
        "Neither candidate"
        if len(losers) == table["candidate"].nunique()
        else (NAMES.get(losers[0], losers[0]).capitalize())
    )
    text = (
        f"{who} is confirmed on every claim. Not supported: "
        + "; ".join(
            f"{NAMES.get(r['candidate'], r['candidate'])}, {r['metric']} in "
            f"{SETTINGS[r['setting']]} (D = {_points(r['difference'])} points, 90 % interval up "
            f"to {_points(r['high'])})"
            for _, r in failed.iterrows()
        )
        + "."
    )
    kept = [label for metric, label in (("dmin_target", "d_min(T)"),
                                        ("reached_fraction", "the vessels that reach the target"),
                                        ("collision", "collision rates within the margin"))
            if _holds(table, metric)]  # fmt: skip
    if kept:
        text += " Confirmed for both: " + ", ".join(kept) + "."
    more = table[(table["metric"] == "disconnection") & (table["low"] > 0)]
    if not more.empty:
        text += (
            " Exploratory, outside the declared family: the 90 % interval of D lies above 0 "
            "(more disconnections than LISIC, one-sided at 5 %, uncorrected) for "
        ) + (
            "; ".join(
                f"{NAMES.get(r['candidate'], r['candidate'])} in {SETTINGS[r['setting']]}"
                for _, r in more.iterrows()
            )
            + "."
        )
    if not _holds(table, "disconnection"):
        text += (
            ' The earlier answer ("yes", `paper/beyond/README.md` and below) rested on not '
            "rejecting one-sided unpaired tests on samples grown until the criterion held; on "
            "fresh missions, with paired tests and margins fixed in advance, the data do not "
            "show these layers' disconnection rates within the margin of LISIC's."
        )
    return text


def render(table: pd.DataFrame) -> str:
    """The discussion's text from the verdict table (hypotheses.csv)."""
    n = int(table["n"].iloc[0])
    supported = table.groupby("candidate")["verdict"].apply(lambda v: (v == "supported").all())
    lines = [
        "**The confirmation.** The two candidates of `paper/beyond` were chosen on missions "
        "0-199 and grown on 0-599 with unpaired tests (below). Here they are judged once, on "
        f"{n} missions the search never saw (600-999 of the Table I study), against LISIC flown "
        "again on the same missions, with the hypotheses and margins declared in `study.toml` "
        f"before the first mission: {len(table)} one-sided paired tests, one family, Holm at "
        f"{table['alpha'].iloc[0]:g} (`hypotheses.md`).",
        "",
    ]
    for candidate, rows in table.groupby("candidate", sort=False):
        verdict = "every claim is supported" if supported[candidate] else "not every claim holds"
        name = NAMES.get(candidate, candidate)
        lines.append(f"*{name[0].upper() + name[1:]}: {verdict}.*")
        for metric, label in CLAIM_LABELS:
            part = rows[rows["metric"] == metric]
            if not part.empty:
                claims = "; ".join(_claim(r) for _, r in part.iterrows())
                lines.append(f"- {label}. {claims}.")
        lines.append("")
    lines.append("**What this means.** " + _meaning(table))
    return "\n".join(lines) + "\n"


def main() -> None:
    """Read hypotheses.csv beside this file and write discussion.md there."""
    (HERE / "discussion.md").write_text(render(pd.read_csv(HERE / "hypotheses.csv")))


if __name__ == "__main__":
    main()
