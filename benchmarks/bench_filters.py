"""Per-step cost of every safety filter.

Part 1, static fleets (N = 30, 100, 300, 1000): median time per call of Passthrough (B),
ReactiveConnectivity (RC) and LISIC; as a peer for LISIC the same maths in plain vectorised
numpy over all pairs (the obvious implementation) is timed in the same run and the ratio
printed. Fleets: random positions with about 4 km spacing, random headings at full thrust.
Target: LISIC <= 100 us at N = 30, N = 1000 under 10 ms.

Part 2, closed loop (N = 30, the demo mission in the double gyre, --hours long): per-step
median, p95 and mean of LISIC, CBFQP and MPCFilter (OSQP fast path), the mean over the
steps the solver solved, and the fraction of vessel-steps each reported relaxed / failed,
and of steps the inactive-step shortcut answered (``skip_inactive``, on by default).
Targets: CBFQP median <= 5 ms, MPC <= 5 ms per step.

Part 3, the shortcut on vs off over whole missions (N = 30, demo mission): mean filter time
per step [ms] with ``skip_inactive=False`` and ``True``, their ratio, the mean over the
steps solved with the shortcut on, the fraction of steps skipped and the largest
difference of the applied controls between the two runs. Times are wall-clock and, where
marked, CPU time (``time.process_time``), which the machine's other jobs disturb less.
Missions:
--hours long (the demo fleet is still comfortably connected for its first ~38 h: benign)
and --mixed-hours long (it then meets the separatrix, where the filters act: mixed).

    python benchmarks/bench_filters.py [--repeat 200] [--hours 24] [--mixed-hours 72]
        [--parts 1,2,3]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from scipy.special import expit

from safeswarm.config import SwarmParams
from safeswarm.filters import (
    CBFQP,
    LISIC,
    FilterStatus,
    MPCFilter,
    Observation,
    Passthrough,
    ReactiveConnectivity,
    SafetyFilter,
    SolverInfo,
)
from safeswarm.graph import adjacency
from safeswarm.missions import demo_mission
from safeswarm.ocean import DoubleGyre
from safeswarm.policies import StraightToTarget
from safeswarm.sim import simulate


def numpy_lisic(q: np.ndarray, u_perf: np.ndarray, p: SwarmParams, length: float = 1000.0):
    """LISIC with threshold-graph edges in plain numpy (all pairs, (N, N, 2) temporaries)."""
    sigma = adjacency(q, p.r_com)
    diff = (q[:, None, :] - q[None, :, :]) / length
    d = np.hypot(diff[..., 0], diff[..., 1])
    np.fill_diagonal(d, 1.0)
    r, e = p.r_com / length, p.epsilon / length
    with np.errstate(divide="ignore", invalid="ignore"):
        conn = p.kappa * r * (2 * d - r) / (d**2 * (r - d) ** 2)
        disc = 0.5 / np.sqrt(np.maximum(d - r + e, 1e-12))
    dpsi = np.where(sigma, conn, disc)
    np.fill_diagonal(dpsi, 0.0)
    g = np.einsum("ij,ijc->ic", dpsi / d, diff)
    norm = np.hypot(g[:, 0], g[:, 1])
    c1 = expit(norm - p.rho)
    u_safe = -g / np.where(norm > 0, norm, 1.0)[:, None] * p.u_max
    return c1[:, None] * u_safe + (1 - c1)[:, None] * u_perf


def _fleet(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    side = 4000.0 * np.sqrt(n)
    q = rng.uniform(0, side, (n, 2))
    a = rng.uniform(0, 2 * np.pi, n)
    return q, 0.1 * np.column_stack([np.cos(a), np.sin(a)])


def _median_call(fn, repeat: int) -> float:
    fn()  # warm-up (numba compile, caches)
    times = np.empty(repeat)
    for k in range(repeat):
        start = time.perf_counter()
        fn()
        times[k] = time.perf_counter() - start
    return float(np.median(times))


class _Timed(SafetyFilter):
    """Wraps a filter and records the wall and CPU time of each call and whether it was
    skipped."""

    def __init__(self, inner: SafetyFilter):
        self.inner, self.name, self.modes, self.times = inner, inner.name, inner.modes, []
        self.cpu: list[float] = []
        self.skipped: list[bool] = []

    def reset(self, obs):
        self.inner.reset(obs)

    def __call__(self, obs, u_perf):
        start, start_cpu = time.perf_counter(), time.process_time()
        out = self.inner(obs, u_perf)
        self.times.append(time.perf_counter() - start)
        self.cpu.append(time.process_time() - start_cpu)
        self.skipped.append(isinstance(out.info, SolverInfo) and out.info.skipped)
        return out

    def solved_mean(self, cpu: bool = False) -> float:
        """Mean time [ms] of the calls after the first that the solver answered (NaN if
        none)."""
        t = np.array(self.cpu if cpu else self.times)[1:]
        solved = ~np.array(self.skipped, dtype=bool)[1:]
        return 1e3 * float(t[solved].mean()) if solved.any() else float("nan")


def static_fleets(params: SwarmParams, repeat: int) -> None:
    rng = np.random.default_rng(0)
    print("part 1: median time per filter call [us] (whole fleet, one step)")
    print(f"{'N':>6}{'passthrough':>13}{'reactive':>11}{'lisic':>9}{'numpy lisic':>13}{'ratio':>8}")
    for n in (30, 100, 300, 1000):
        q, u_perf = _fleet(n, rng)
        obs = Observation(t=0.0, positions=q)
        row = []
        for f in (Passthrough(), ReactiveConnectivity(params), LISIC(params)):
            f.reset(obs)
            row.append(_median_call(lambda f=f, o=obs, u=u_perf: f(o, u), repeat))
        lisic = LISIC(params)
        lisic.reset(obs)
        ours = lisic(obs, u_perf).u
        np.testing.assert_allclose(ours, numpy_lisic(q, u_perf, params), rtol=1e-9, atol=1e-15)
        peer = _median_call(lambda q=q, u=u_perf: numpy_lisic(q, u, params), max(repeat // 4, 5))
        us = [x * 1e6 for x in row]
        print(
            f"{n:>6}{us[0]:>13.1f}{us[1]:>11.1f}{us[2]:>9.1f}{peer * 1e6:>13.1f}"
            f"{peer / row[2]:>7.1f}x"
        )


def closed_loop(params: SwarmParams, hours: float) -> None:
    field = DoubleGyre()
    mission = demo_mission(hours=hours)
    print(
        f"\npart 2: closed loop, N = 30, demo mission ({hours:g} h, double gyre, forecast = truth)"
    )
    print(
        f"{'filter':<8}{'median ms':>11}{'p95 ms':>9}{'mean ms':>9}{'solved ms':>11}"
        f"{'relaxed %':>11}{'failed %':>10}{'skipped %':>11}"
    )
    for inner in (LISIC(params), CBFQP(params), MPCFilter(params)):
        timed = _Timed(inner)
        traj = simulate(
            mission, field, StraightToTarget(params.u_max), timed, params, forecast=field
        )
        t = np.array(timed.times[1:]) * 1e3  # the first call includes one-off set-up
        status = traj["status"].values
        print(
            f"{inner.name:<8}{np.median(t):>11.2f}{np.percentile(t, 95):>9.2f}{t.mean():>9.2f}"
            f"{timed.solved_mean():>11.2f}{100 * np.mean(status == FilterStatus.RELAXED):>11.2f}"
            f"{100 * np.mean(status == FilterStatus.FAILED):>10.2f}"
            f"{100 * np.mean(timed.skipped):>11.1f}"
        )


def shortcut(params: SwarmParams, hours: float, mixed_hours: float) -> None:
    field = DoubleGyre()
    policy = StraightToTarget(params.u_max)
    print(
        "\npart 3: inactive-step shortcut off vs on, N = 30, demo mission (double gyre), "
        "mean filter ms/step over the whole mission"
    )
    print(
        f"{'mission':<14}{'filter':<8}{'skipped %':>11}{'off ms':>9}{'on ms':>9}"
        f"{'speed-up':>10}{'on cpu ms':>11}{'solved ms':>11}{'solved cpu':>12}{'max |du|':>11}"
    )
    for label, h in ((f"benign {hours:g} h", hours), (f"mixed {mixed_hours:g} h", mixed_hours)):
        mission = demo_mission(hours=h)
        for make in (CBFQP, MPCFilter):
            runs = {}
            for skip in (False, True):
                timed = _Timed(make(params, skip_inactive=skip))
                traj = simulate(mission, field, policy, timed, params, forecast=field)
                runs[skip] = (timed, traj["u"].values)
            off, on = runs[False][0], runs[True][0]
            t_off, t_on = 1e3 * np.mean(off.times[1:]), 1e3 * np.mean(on.times[1:])
            c_on = 1e3 * np.mean(on.cpu[1:])
            du = float(np.max(np.abs(runs[True][1] - runs[False][1])))
            print(
                f"{label:<14}{on.name:<8}{100 * np.mean(on.skipped):>11.1f}{t_off:>9.2f}"
                f"{t_on:>9.2f}{t_off / t_on:>9.1f}x{c_on:>11.2f}{on.solved_mean():>11.2f}"
                f"{on.solved_mean(cpu=True):>12.2f}{du:>11.1e}"
            )
    print(
        "max |du|: applied controls, shortcut on vs off. The shortcut returns the exact optimum"
        "\nand the MPC's fast path mostly its polished optimum too (6e-14 m/s apart on the mixed"
        "\nmission); where OSQP's polish fails it stops within its tolerance (eps = 1e-4) of it"
        "\n(the former CasADi path: up to ~3e-3 m/s in the plan) and the closed loops drift"
        "\napart from there; at eps = 1e-8 the two agree to ~1e-7 m/s (tests/test_mpc_skip.py)."
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=200)
    parser.add_argument("--hours", type=float, default=24.0)
    parser.add_argument("--mixed-hours", type=float, default=72.0)
    parser.add_argument("--parts", default="1,2,3", help="which parts to run")
    args = parser.parse_args()
    parts = {int(p) for p in args.parts.split(",")}
    params = SwarmParams()
    print(f"load average (1, 5, 15 min) before: {os.getloadavg()}; {os.cpu_count()} CPUs")
    if 1 in parts:
        static_fleets(params, args.repeat)
    if 2 in parts:
        closed_loop(params, args.hours)
    if 3 in parts:
        shortcut(params, args.hours, args.mixed_hours)
    print(f"load average (1, 5, 15 min) after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
