"""Write paper/optimising/paired.csv: the CBF-QP and the MPC against LISIC, paired by mission.

The exploratory comparisons that `paper/discussion.md` quotes for this run ("Beyond the
paper"): per setting and layer, the exact McNemar tests of the rates in both directions with
the discordant missions, and the paired t tests of d_min(T) and lambda2 min
(`safeswarm.analysis.paired`), on the missions where both runs succeeded. Unadjusted.

    python paper/optimising/paired.py
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from safeswarm.analysis.paired import paired_means, paired_rates
from safeswarm.experiment import Run
from safeswarm.experiment.results_summary import ok_runs

HERE = Path(__file__).resolve().parent
METRICS = ("disconnection", "collision", "dmin_target", "lambda2_min")


def table(results: pd.DataFrame, baseline: str = "lisic") -> pd.DataFrame:
    """One row per setting, layer and metric (module doc)."""
    ok = ok_runs(results)
    rows = []
    for setting in dict.fromkeys(ok["setting"]):
        wide = ok[ok["setting"] == setting].pivot_table(
            index="mission", columns="filter", values=list(METRICS), aggfunc="first"
        )
        for layer in ("cbf", "mpc"):
            mine = wide.xs(layer, axis=1, level=1).add_suffix("_layer")
            base = wide.xs(baseline, axis=1, level=1).add_suffix("_base")
            rates = [f"{m}_{side}" for m in ("disconnection", "collision")
                     for side in ("layer", "base")]  # fmt: skip
            pairs = mine.join(base).dropna(subset=rates)
            for metric in METRICS:
                a, b = pairs[f"{metric}_layer"], pairs[f"{metric}_base"]
                row = {"setting": setting, "layer": layer, "baseline": baseline,
                       "metric": metric, "n": len(pairs)}  # fmt: skip
                if metric in ("disconnection", "collision"):
                    lower = paired_rates(a.to_numpy(bool), b.to_numpy(bool))
                    higher = paired_rates(b.to_numpy(bool), a.to_numpy(bool))
                    row |= {"layer_value": lower.candidate, "baseline_value": lower.baseline,
                            "only_layer": lower.discordant[0], "only_baseline": lower.discordant[1],
                            "p_layer_lower": lower.p, "p_layer_higher": higher.p}  # fmt: skip
                else:
                    lower = paired_means(a.to_numpy(float), b.to_numpy(float))
                    higher = paired_means(-a.to_numpy(float), -b.to_numpy(float))
                    row |= {"layer_value": lower.candidate, "baseline_value": lower.baseline,
                            "mean_difference": lower.difference, "p_layer_lower": lower.p,
                            "p_layer_higher": higher.p}  # fmt: skip
                rows.append(row)
    return pd.DataFrame(rows)


def main() -> None:
    """Compute the table from paper/optimising/run and write paired.csv beside this file."""
    table(Run.open(HERE / "run").results).to_csv(HERE / "paired.csv", index=False)


if __name__ == "__main__":
    main()
