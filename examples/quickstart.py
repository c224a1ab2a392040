"""Quick start: LISIC against no filter
====================================

Quick start: one fleet, one HJ planner, LISIC against no safety filter.

Sixteen vessels (0.1 m/s of thrust) start on a 4 km lattice astride the separatrix of the
analytic double gyre (currents up to 1.5 m/s) and head for a target disk in the other gyre.
Every vessel follows the time-optimal control of one multi-time HJ reachability solve
(``safeswarm.hjr.HJPlanner``); the safety layer is either none (``Passthrough``) or the
paper's LISIC. The script prints the paper's metrics for both and saves a plot of the
LISIC trajectories.

Run it::

    python examples/quickstart.py [--out DIR] [--hours H]

Outputs go to ``--out`` (default: a new temporary directory, printed at the end).
"""

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import safeswarm as ss
from safeswarm.viz import plot_trajectories, save_figure


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n", 1)[0])
    parser.add_argument("--out", help="output directory (default: a new temporary directory)")
    parser.add_argument("--hours", type=float, default=72.0, help="mission length (default 72)")
    args = parser.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="safeswarm-quickstart-"))

    # 1. parameters (paper Table II defaults) and a current field, in metres and seconds
    params = ss.SwarmParams()
    field = ss.ocean.DoubleGyre()

    # 2. a mission: 4 x 4 vessels 4 km apart (connected: R_com = 9 km), a 10 km target disk
    lattice = 4000.0 * np.array([(i % 4, i // 4) for i in range(16)], dtype=float)
    starts = np.array([95e3, 120e3]) + lattice - lattice.mean(axis=0)
    mission = ss.Mission(t0=0.0, starts=starts, target=(150e3, 60e3), target_radius=10e3,
                         duration=args.hours * 3600.0)  # fmt: skip

    # 3. the performance controller: time-optimal control from one HJ solve on a 4 km grid
    planner = ss.hjr.HJPlanner(field, u_max=params.u_max, settings=ss.hjr.HJSettings(dx=4000.0))

    # 4. the same mission behind each safety layer; metrics of each trajectory
    keys = ("collision", "disconnection", "ipm", "lambda2_min", "dmin_target", "mean_weight")
    print(f"{'filter':<12}" + "".join(f"{k:>14}" for k in keys) + f"{'seconds':>10}")
    trajectories = {}
    for safety in (ss.filters.Passthrough(), ss.filters.LISIC(params)):
        start = time.perf_counter()
        traj = ss.simulate(mission, truth=field, policy=planner, safety=safety, params=params)
        seconds = time.perf_counter() - start
        m = ss.metrics.evaluate(traj, params)
        print(f"{safety.name:<12}" + "".join(f"{float(m[k]):>14.4g}" for k in keys)
              + f"{seconds:>10.2f}")  # fmt: skip
        trajectories[safety.name] = traj
    print("collision / disconnection: 1 if it happened; ipm: isolated vessels (time mean);")
    print("dmin_target: closest approach of the fleet centroid to the target disk [m]")

    # 5. a figure: the LISIC fleet's paths over the current speed
    png = save_figure(plot_trajectories(trajectories["lisic"], field), out / "quickstart.png")
    print(f"wrote {png}")


if __name__ == "__main__":
    main()
