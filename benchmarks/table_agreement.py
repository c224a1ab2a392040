"""Do two runs of one study agree? Each Table I cell against the two runs' combined 95 % interval.

    python benchmarks/table_agreement.py OLD_SUMMARY.csv NEW_SUMMARY.csv [--z 1.96]

Reads two ``summary.csv`` (or ``summary_paper_code.csv``) files written by ``safeswarm analyse``
for the same spec and prints, per setting, filter and Table I column (collision and
disconnection rates, mean IPM, mean lambda_2 min, mean d_min(T)), the two values, their
difference and the half-width z * sqrt(sem_old^2 + sem_new^2) of the combined interval; a cell
whose difference exceeds it is marked ``OUTSIDE``. The exit status is 0 when every cell agrees,
1 otherwise. (The runs fly the same missions, so their paired differences are smaller than this
interval allows; the interval is the criterion of the performance issue.)
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
import pandas as pd

#: Table I's columns: (value, its standard error) in summary.csv.
COLUMNS = (
    ("collision_rate", "collision_rate_sem"),
    ("disconnection_rate", "disconnection_rate_sem"),
    ("ipm_mean", "ipm_sem"),
    ("lambda2_min_mean", "lambda2_min_sem"),
    ("dmin_target_km_mean", "dmin_target_km_sem"),
)


def agreement(old: pd.DataFrame, new: pd.DataFrame, z: float) -> pd.DataFrame:
    """One row per (setting, filter, column): old, new, difference, half-width, inside."""
    keys = ["setting", "filter"]
    both = old.merge(new, on=keys, suffixes=("_old", "_new"), validate="one_to_one")
    if len(both) != len(old) or len(both) != len(new):
        raise SystemExit("the two summaries do not hold the same settings and filters")
    rows = []
    for _, r in both.iterrows():
        for value, sem in COLUMNS:
            a, b = float(r[f"{value}_old"]), float(r[f"{value}_new"])
            half = z * float(np.hypot(r[f"{sem}_old"], r[f"{sem}_new"]))
            rows.append({"setting": r["setting"], "filter": r["filter"], "column": value,
                         "n_old": int(r["n_missions_old"]), "n_new": int(r["n_missions_new"]),
                         "old": a, "new": b, "difference": b - a, "half_width": half,
                         "inside": abs(b - a) <= half})  # fmt: skip
    return pd.DataFrame(rows)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", help="the committed summary (CSV)")
    parser.add_argument("new", help="the rerun's summary (CSV)")
    parser.add_argument("--z", type=float, default=1.96, help="interval's z (default 1.96)")
    args = parser.parse_args()
    table = agreement(pd.read_csv(args.old), pd.read_csv(args.new), args.z)
    with pd.option_context("display.width", 200, "display.max_rows", None):
        print(table.assign(inside=np.where(table["inside"], "", "OUTSIDE")).to_string(
            index=False, float_format=lambda x: f"{x:.4g}"))  # fmt: skip
    outside = int((~table["inside"]).sum())
    print(f"{len(table) - outside} of {len(table)} cells inside the combined {args.z:g}-sigma "
          f"interval; {outside} outside")  # fmt: skip
    return 0 if outside == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
