"""The decentralised CBF-QP against the centralised one: step cost against the fleet size.

For N in --sizes, at the same density, on the fleets of ``bench_scaling.py`` (imported from
it): ``lattice``, a square lattice ~3 km apart (300 m jitter) in a double gyre (u0 0.3 m/s)
with a collision-close head-on pair and a stretched link, the other controls random at
0.6-1 U_max; ``stressed``, a lattice 8.2 km apart (R_com 9 km) whose alternate rows the
performance controls pull apart, drawn afresh every step, so every vertical link binds on
every step. Both layers (``dcbf``: DecentralisedCBF; ``cbf``: CBFQP, pruned, its default) are
reset, then stepped --steps times on the moving fleet (as bench_scaling.py moves it) in the
same run. Printed per layer and N: the median over the steps after the first of the CPU time
(time.process_time) and wall time per step [ms], the CPU time per step and vessel [ms], the
ratio dcbf / cbf of the CPU per step; for dcbf the fraction of vessels whose QP was solved,
the mean number of vessels per step whose QP needed slack (solved by OSQP, the others
exactly), the largest neighbour count and rows of one vessel's QP, and the median and
largest time of one vessel's QP solve [us] over the steps after the first
(``solve_vessel_qp`` timed per call: what one vessel computes on its own, apart from its
neighbour search and rows). Single-threaded (bench_scaling.py
sets OMP_NUM_THREADS=1 etc.).

    python benchmarks/bench_dcbf.py [--sizes 10,30,100,300] [--steps 6]
        [--fleets lattice,stressed]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
from bench_scaling import DT, FIELD, P, controls, lattice, pull_apart, stressed

import safeswarm.filters.dcbf as dcbf_module
from safeswarm.filters import CBFQP, DecentralisedCBF, Observation

SOLVE_TIMES: list[float] = []  # [s] per call of solve_vessel_qp, reset per run
_REAL_SOLVE = dcbf_module.solve_vessel_qp


def timed_solve(*args, **kw):
    t0 = time.perf_counter()
    out = _REAL_SOLVE(*args, **kw)
    SOLVE_TIMES.append(time.perf_counter() - t0)
    return out


def run(make, n: int, steps: int, fleet: str) -> dict:
    rng = np.random.default_rng(n)
    q = lattice(n, rng) if fleet == "lattice" else stressed(n, rng)
    f = make()
    f.reset(Observation(0.0, q, FIELD))
    SOLVE_TIMES.clear()
    cpu, wall, solved, osqp_calls, neighbours, rows = [], [], [], [], 0, 0
    for k in range(steps):
        if k == 1:  # the first step (compiled kernels loaded from numba's cache) left out
            SOLVE_TIMES.clear()
        if fleet == "stressed" and k > 0:
            q = stressed(n, rng)
        obs = Observation(k * DT, q, FIELD)
        u_perf = controls(q, rng) if fleet == "lattice" else pull_apart(q)
        c0, w0 = time.process_time(), time.perf_counter()
        out = f(obs, u_perf)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
        info = out.info
        if isinstance(f, DecentralisedCBF):
            solved.append(float(np.mean(info.solved)))
            osqp_calls.append(sum(s not in ("skipped", "exact") for s in info.vessel_status))
            neighbours = max(neighbours, int(info.neighbours.max(initial=0)))
            rows = max(rows, int(info.rows.max(initial=0)))
        q = q + DT * (FIELD.velocity(obs.t, q) + out.u)
        if fleet == "lattice":  # keep the close pair close: the layers act every step
            d = (q[1] - q[0]) / np.linalg.norm(q[1] - q[0])
            q[1] = q[0] + d * rng.uniform(150.0, 300.0)
    later = slice(1, None) if steps > 1 else slice(None)
    solve = np.array(SOLVE_TIMES) * 1e6
    return {
        "cpu": 1e3 * float(np.median(cpu[later])),
        "wall": 1e3 * float(np.median(wall[later])),
        "solved": float(np.mean(solved)) if solved else float("nan"),
        "osqp": float(np.mean(osqp_calls)) if osqp_calls else float("nan"),
        "neighbours": neighbours,
        "rows": rows,
        "solve_median": float(np.median(solve)) if solve.size else float("nan"),
        "solve_max": float(solve.max()) if solve.size else float("nan"),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="10,30,100,300")
    ap.add_argument("--steps", type=int, default=6)
    ap.add_argument("--fleets", default="lattice,stressed")
    args = ap.parse_args()
    dcbf_module.solve_vessel_qp = timed_solve
    print(f"load average (1, 5, 15 min) before: {os.getloadavg()}; {os.cpu_count()} CPUs")
    print(
        f"{'fleet':8} {'N':>4} {'layer':5} {'cpu ms':>9} {'wall ms':>9} {'ms/vessel':>10}"
        f" {'dcbf/cbf':>9} {'solved':>7} {'osqp':>6} {'max nbrs':>8} {'max rows':>8}"
        f" {'solve us med':>12} {'solve us max':>12}"
    )
    for fleet in args.fleets.split(","):
        for n in (int(s) for s in args.sizes.split(",")):
            central = run(lambda: CBFQP(P), n, args.steps, fleet)
            local = run(lambda: DecentralisedCBF(P), n, args.steps, fleet)
            ratio = local["cpu"] / central["cpu"]
            for name, r in (("cbf", central), ("dcbf", local)):
                extra = (
                    f" {ratio:9.2f} {r['solved']:7.2f} {r['osqp']:6.1f} {r['neighbours']:8d}"
                    f" {r['rows']:8d}"
                    f" {r['solve_median']:12.1f} {r['solve_max']:12.1f}"
                    if name == "dcbf"
                    else ""
                )
                print(
                    f"{fleet:8} {n:4d} {name:5} {r['cpu']:9.2f} {r['wall']:9.2f}"
                    f" {r['cpu'] / n:10.4f}{extra}",
                    flush=True,
                )
    print(f"load average (1, 5, 15 min) after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
