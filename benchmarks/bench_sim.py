"""Cost of one simulated control step (dt = 600 s, 10 RK4 sub-steps) at N = 30 and N = 300.

Two truths: the analytic double gyre, and the same flow sampled hourly on a 1 km grid
(GridField, the path real ocean data takes). Policy: straight-to-target; filter: Passthrough,
so the numbers are the simulator's own overhead (policy + filter + 40 current evaluations +
recording per step).

    python benchmarks/bench_sim.py [--hours 24] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from safeswarm.config import SimSettings, SwarmParams
from safeswarm.filters import Passthrough
from safeswarm.missions import Mission
from safeswarm.ocean import DoubleGyre, GridField, sample_on_grid
from safeswarm.policies import StraightToTarget
from safeswarm.sim import simulate


def _mission(n: int, hours: float) -> Mission:
    rng = np.random.default_rng(0)
    starts = np.array([100e3, 100e3]) + rng.uniform(-30e3, 30e3, (n, 2))
    return Mission(
        t0=0.0, starts=starts, target=(150e3, 60e3), target_radius=10e3, duration=hours * 3600.0
    )


def _time_per_step(field, n: int, hours: float, repeat: int) -> float:
    params = SwarmParams()
    mission = _mission(n, hours)
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        traj = simulate(
            mission, field, StraightToTarget(params.u_max), Passthrough(), params, SimSettings()
        )
        best = min(best, time.perf_counter() - start)
    return best / (traj.sizes["time"] - 1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=24.0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    gyre = DoubleGyre()
    axis = np.arange(0.0, gyre.width + 1.0, 1000.0)
    grid = GridField(
        sample_on_grid(gyre, axis, axis, np.arange(0.0, (args.hours + 1) * 3600, 3600))
    )
    print(
        f"simulated step cost (best of {args.repeat}, {args.hours:g} h missions, dt 600 s, "
        "RK4 sub-step 60 s)"
    )
    print(f"{'truth':<22}{'N':>6}{'ms/step':>10}{'us/vessel-step':>16}")
    for name, field in (("DoubleGyre (analytic)", gyre), ("GridField 1 km hourly", grid)):
        for n in (30, 300):
            per_step = _time_per_step(field, n, args.hours, args.repeat)
            print(f"{name:<22}{n:>6}{per_step * 1e3:>10.3f}{per_step / n * 1e6:>16.2f}")


if __name__ == "__main__":
    main()
