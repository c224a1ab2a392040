"""Write paper/decentralised/discussion.md from the tables `safeswarm analyse` wrote.

Every number is read from `hypotheses.csv` (the declared non-inferiority tests, paired by
mission, Holm), `robustness.csv` (rates per setting, fault level and layer, Wilson intervals)
and the run's rows (the filters' time per step); every clause that reads a verdict is chosen by
the tables.

    python paper/decentralised/write_discussion.py
    safeswarm analyse paper/decentralised/run --out paper/decentralised \
        --discussion paper/decentralised/discussion.md
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

HERE = Path(__file__).resolve().parent
NAMES = {"lisic": "LISIC", "cbf": "the centralised CBF-QP", "dcbf": "the decentralised CBF-QP"}
SETTINGS = {"hc-hc": "HC-HC", "fc-hc": "FC-HC"}
LEVELS = {
    "none": "without faults",
    "links_p0.3_burst3": "with 30 % of links dropped",
    "stale_k3": "with positions 3 steps (30 min) stale",
}


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _points(x: float) -> str:
    return f"{100 * x:+.1f}"


def _test(r: pd.Series) -> str:
    """One declared test: both rates, the paired difference with its interval, the verdict."""
    return (
        f"{SETTINGS[r['setting']]} {LEVELS[r['fault']]}: {_pct(r['candidate_value'])} against "
        f"{_pct(r['baseline_value'])}, D = {_points(r['difference'])} points (90 % interval "
        f"{_points(r['low'])} to {_points(r['high'])}, discordant {r['discordant']}), margin "
        f"{100 * r['margin']:.0f} points, Holm p = {r['p_holm']:.3g}: {r['verdict']}"
    )


def _rates(table: pd.DataFrame, setting: str, fault: str) -> str:
    """The three layers' disconnection and collision rates at one setting and level."""
    rows = table[(table["setting"] == setting) & (table["fault"] == fault)].set_index("filter")
    return "; ".join(
        f"{NAMES[k]} {_pct(r['disconnection_rate'])} [{100 * r['disconnection_lo']:.0f}, "
        f"{100 * r['disconnection_hi']:.0f}] and {_pct(r['collision_rate'])}"
        for k, r in rows.iterrows()
    )


def _where(rows: pd.DataFrame) -> str:
    """The claims of ``rows`` as "metric in setting at level", joined."""
    return "; ".join(
        f"{r['metric']} in {SETTINGS[r['setting']]} {LEVELS[r['fault']]}" for _, r in
        rows.iterrows()
    )  # fmt: skip


def _meaning(verdicts: pd.DataFrame) -> str:
    """The paragraph that reads the verdicts, each clause chosen by the table.

    A claim not supported is read as worse by more than the margin where its whole 90 %
    interval lies above the margin, else as neither shown nor excluded.
    """
    held = verdicts[verdicts["verdict"] == "supported"]
    failed = verdicts[verdicts["verdict"] != "supported"]
    worse = failed[failed["low"] > failed["margin"]]
    open_ = failed[failed["low"] <= failed["margin"]]
    parts = [f"{len(held)} of the {len(verdicts)} declared claims hold"
             + (f": {_where(held)}." if len(held) else ".")]  # fmt: skip
    if len(worse):
        parts.append(
            "The decentralised layer is worse than the centralised one by more than the margin "
            f"(its whole 90 % interval above the margin, unadjusted) in {_where(worse)}."
        )
    if len(open_):
        n = int(failed["n"].iloc[0])
        parts.append(f"Neither shown nor excluded at {n} missions under Holm: {_where(open_)}.")
    return " ".join(parts)


def _timing(results: pd.DataFrame) -> str:
    """Median time per step of each layer over its fault-free runs, from the rows."""
    free = results[(results["fault"] == "none") & (results["error"] == "")]
    median = free.groupby("filter")["filter_ms_per_step"].median()
    return ", ".join(f"{NAMES[k]} {median[k]:.2f} ms" for k in NAMES if k in median.index)


def render(verdicts: pd.DataFrame, table: pd.DataFrame, results: pd.DataFrame) -> str:
    """The text of discussion.md from the three tables."""
    n = int(table["n"].iloc[0])
    lines = [
        "**What this run is.** The decentralised CBF-QP (`dcbf`: each vessel solves its own "
        "QP from the neighbours it hears, the pair rows split evenly between the two vessels) "
        f"against the centralised CBF-QP and LISIC on the first {n} Table I missions "
        "(`paper/run/missions.json`), both settings, without faults, with 30 % of links "
        "dropped (bursts of 3 steps) and with positions 3 control steps stale. The hypotheses "
        "were declared in `study.toml` before the first mission ran.",
        "",
        "**The declared claims** (`hypotheses.md`: the decentralised layer non-inferior to the "
        "centralised one, paired by mission, one family, Holm at 0.05):",
        "",
    ]
    for metric, label in (("disconnection", "Disconnections"), ("collision", "Collisions")):
        lines.append(f"- *{label}.* " + "; ".join(
            _test(r) for _, r in verdicts[verdicts["metric"] == metric].iterrows()
        ) + ".")  # fmt: skip
    lines += ["", "**What this means.** " + _meaning(verdicts), ""]
    lines.append("**The rates beside LISIC** (exploratory; disconnection rate with its 95 % "
                 "Wilson interval, then the collision rate):")  # fmt: skip
    lines.append("")
    for setting in SETTINGS:
        for fault in LEVELS:
            lines.append(f"- {SETTINGS[setting]} {LEVELS[fault]}: {_rates(table, setting, fault)}.")
    lines += [
        "",
        "**Cost.** Median filter time per control step over the fault-free runs (the runs' "
        f"`filter_ms_per_step`, 2 shared cores): {_timing(results)}. "
        "`benchmarks/results/bench_dcbf.txt` measures how each scales with N.",
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    """Render discussion.md from the committed tables and the run's rows."""
    from safeswarm.experiment import Run

    verdicts = pd.read_csv(HERE / "hypotheses.csv")
    table = pd.read_csv(HERE / "robustness.csv")
    results = Run.open(HERE / "run").results
    (HERE / "discussion.md").write_text(render(verdicts, table, results))


if __name__ == "__main__":
    main()
