"""Step time of the CBF-QP (CBFQP, OSQP) against its cvxpy prototype (examples/cbf_cvxpy.py).

Both are timed in the same run, on N = 30:

- active: a 5 x 6 lattice at 3 km with a collision-close pair (250 m, head-on at 0.09 m/s)
  and a stretched link (8.7 km, pulled apart), in the double gyre, where every call solves
  (CBFQP's inactive-step shortcut finds a binding row): median [ms] of ``--repeat`` calls
  on that observation, after a first call (cvxpy compiles the problem at its first solve);
- closed loop: the demo mission (30 vessels, double gyre, straight to target) for
  ``--hours`` (72 h: it meets the separatrix after ~38 h, where the filters act), mean [ms]
  per step after the first (the study's ``filter_ms_per_step``), with the number of steps
  CBFQP's inactive-step shortcut answered without OSQP (the cvxpy version solves every
  step).

The cvxpy version is timed with CLARABEL (its default) and OSQP; the ratio to CBFQP is
printed beside each.

    python benchmarks/bench_prototype.py [--repeat 30] [--hours 72]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from safeswarm.config import SwarmParams
from safeswarm.experiment.mission_run import TimedFilter
from safeswarm.filters import CBFQP, Observation, SafetyFilter
from safeswarm.missions import demo_mission
from safeswarm.ocean import DoubleGyre
from safeswarm.policies import StraightToTarget
from safeswarm.sim import simulate

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
from cbf_cvxpy import CvxpyCBF


def active_fleet(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Positions (30, 2) and controls: a 5 x 6 lattice at 3 km, +-300 m jitter; vessel 1
    250 m east of vessel 0, the two head-on at 0.09 m/s; the last 8.7 km east of its
    neighbour, pulled east at 0.09 m/s; the others random at 0.6 - 1 U_max."""
    g = np.stack(np.meshgrid(np.arange(6), np.arange(5)), -1).reshape(-1, 2) * 3000.0
    q = g + rng.uniform(-300.0, 300.0, g.shape) + 50e3
    q[1], q[-1] = q[0] + [250.0, 0.0], q[-2] + [8700.0, 0.0]
    ang = rng.uniform(0.0, 2.0 * np.pi, 30)
    u = rng.uniform(0.06, 0.1, 30)[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    u[0], u[1], u[-1] = [0.09, 0.0], [-0.09, 0.0], [0.09, 0.0]
    return q, u


def static_ms(f: SafetyFilter, obs: Observation, u: np.ndarray, repeat: int) -> float:
    """Median wall time [ms] of ``repeat`` calls at ``obs``, after a first call."""
    f.reset(obs)
    f(obs, u)
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        f(obs, u)
        times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(times))


def loop_ms(f: SafetyFilter, hours: float) -> float:
    """Mean wall time [ms] per step of ``f`` on the demo mission (first step left out)."""
    params, field = SwarmParams(), DoubleGyre()
    timed = TimedFilter(f)
    simulate(demo_mission(hours=hours), field, StraightToTarget(params.u_max), timed, params,
             forecast=field)  # fmt: skip
    return timed.ms_per_step


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=30)
    parser.add_argument("--hours", type=float, default=72.0)
    args = parser.parse_args()
    params, field = SwarmParams(), DoubleGyre()
    q, u = active_fleet(np.random.default_rng(0))
    obs = Observation(0.0, q, field)
    filters = {
        "CBFQP (OSQP)": lambda: CBFQP(params),
        "CvxpyCBF (CLARABEL)": lambda: CvxpyCBF(params),
        "CvxpyCBF (OSQP)": lambda: CvxpyCBF(params, solver="OSQP"),
    }
    print(f"N = 30; active: median of {args.repeat} calls; closed loop: demo mission, "
          f"{args.hours:g} h, mean per step")  # fmt: skip
    print(f"{'filter':<22}{'active ms':>11}{'ratio':>8}{'loop ms':>10}{'ratio':>8}")
    base: tuple[float, float] | None = None
    for label, make in filters.items():
        active, loop = static_ms(make(), obs, u, args.repeat), loop_ms(make(), args.hours)
        base = base or (active, loop)
        print(f"{label:<22}{active:>11.2f}{active / base[0]:>8.1f}{loop:>10.2f}"
              f"{loop / base[1]:>8.1f}")  # fmt: skip
    reference = CBFQP(params)
    loop_ms(reference, args.hours)
    steps = reference.skipped_steps + reference.solved_steps
    print(f"closed loop: CBFQP's shortcut answered {reference.skipped_steps} of {steps} steps "
          "(no solve); the cvxpy version solves every step")  # fmt: skip


if __name__ == "__main__":
    main()
