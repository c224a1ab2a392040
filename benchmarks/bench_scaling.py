"""How every filter's step cost grows with the fleet size (the optimising ones pruned and
with all pairs), as a table and a log-log plot.

For N in --sizes: a square lattice of N vessels with ~3 km spacing (300 m jitter) in a
double gyre (u0 0.3 m/s, 200 km wide), vessel 1 put 150-300 m from vessel 0 (a collision-close
pair, head-on) and the last vessel 8.7 km from its neighbour (a stretched link), the other
controls random at 0.6-1 U_max; so the filters act on every step. Each filter (CBF-QP and MPC
with the OSQP fast path, its QP assembled directly over the rows that can bind) is reset,
then stepped --steps times on the moving fleet (positions advanced by dt (v + u) with its
own output); the first call (which builds the structure of a pruned filter) is reported
apart, the table gives the median of the later ones: CPU time (time.process_time, all
threads) and wall time per step [ms], the fraction of steps solved (the others taken by the
exact inactive-step shortcut), the mean OSQP iterations of the solved steps and, for the
pruned CBF, its rebuilds. The growth exponent is the least-squares slope of log(CPU ms) on
log N over N >= 100. Unpruned runs stop at --full-max-cbf / --full-max-mpc vessels, pruned
MPC runs at --pruned-max-mpc (the all-pairs CBF grows as N^2.6, the all-pairs MPC as
N^1.6, the pruned MPC below N^1). The paper's filters (``--filters`` passthrough, reactive,
lisic) run on the same fleets; they have no solver, so every step counts as solved.
``--plot PATH`` draws CPU ms per step against N on log-log axes, one line per filter (and
pruning), the fitted exponent over N >= 100 in the legend.
``--fleet stressed`` is the performance issue's case instead: a square lattice 8.2 km apart
(R_com 9 km, 300 m jitter) whose alternate rows the performance controls pull apart (0.9 U_max
north and south), drawn afresh every step, so that every vertical link binds on every step.
Run single-threaded for one-core numbers (OMP_NUM_THREADS=1 etc. are set here).

    python benchmarks/bench_scaling.py [--sizes 10,30,100,300,1000] [--steps 5]
        [--filters passthrough,reactive,lisic,cbf,mpc] [--full-max-cbf 300]
        [--full-max-mpc 1000] [--pruned-max-mpc 1000] [--plot scaling.png]
        [--fleet lattice|stressed]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from safeswarm.config import SwarmParams  # noqa: E402
from safeswarm.filters import (  # noqa: E402
    CBFQP,
    LISIC,
    MPCFilter,
    Observation,
    Passthrough,
    ReactiveConnectivity,
    SolverInfo,
)
from safeswarm.ocean import DoubleGyre  # noqa: E402

P = SwarmParams()
FIELD = DoubleGyre(u0=0.3, epsilon=0.1, width=200e3)
DT = 600.0


def lattice(n: int, rng: np.random.Generator) -> np.ndarray:
    cols = int(np.ceil(np.sqrt(n)))
    g = np.stack(np.meshgrid(np.arange(cols), np.arange(cols)), -1).reshape(-1, 2)[:n] * 3000.0
    q = g + rng.uniform(-300.0, 300.0, g.shape) + 40e3
    q[1] = q[0] + [rng.uniform(150.0, 300.0), 0.0]
    q[-1] = q[-2] + [8700.0, 0.0]
    return q


def stressed(n: int, rng: np.random.Generator) -> np.ndarray:
    """The stressed fleet: a square lattice 8.2 km apart (R_com 9 km), 300 m jitter."""
    cols = int(np.ceil(np.sqrt(n)))
    g = np.stack(np.meshgrid(np.arange(cols), np.arange(cols)), -1).reshape(-1, 2)[:n] * 8200.0
    return g + rng.uniform(-300.0, 300.0, g.shape) + 40e3


def pull_apart(q: np.ndarray) -> np.ndarray:
    """Controls pulling the stressed lattice's rows apart: alternate rows north and south."""
    row = np.round((q[:, 1] - q[:, 1].min()) / 8200.0).astype(int)
    u = np.zeros_like(q)
    u[:, 1] = np.where(row % 2 == 0, -0.9, 0.9) * P.u_max
    return u


def controls(q: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    n = q.shape[0]
    ang = rng.uniform(0, 2 * np.pi, n)
    u = rng.uniform(0.6, 1.0, n)[:, None] * P.u_max * np.column_stack([np.cos(ang), np.sin(ang)])
    d = (q[1] - q[0]) / np.linalg.norm(q[1] - q[0])
    u[0], u[1], u[-1] = 0.9 * P.u_max * d, -0.9 * P.u_max * d, [0.9 * P.u_max, 0.0]
    return u


def run(make, n: int, steps: int, fleet: str = "lattice") -> dict:
    rng = np.random.default_rng(n)
    q = lattice(n, rng) if fleet == "lattice" else stressed(n, rng)
    f = make()
    t0c, t0w = time.process_time(), time.perf_counter()
    f.reset(Observation(0.0, q, FIELD))
    build = (time.process_time() - t0c, time.perf_counter() - t0w)
    cpu, wall, solved, iterations = [], [], 0, []
    for k in range(steps):
        if fleet == "stressed" and k > 0:  # the same stress every step: a fresh jittered lattice
            q = stressed(n, rng)
        obs = Observation(k * DT, q, FIELD)
        u_perf = controls(q, rng) if fleet == "lattice" else pull_apart(q)
        c0, w0 = time.process_time(), time.perf_counter()
        out = f(obs, u_perf)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
        info = out.info
        if not isinstance(info, SolverInfo):  # no solver: every step is computed
            solved += 1
        else:
            solved += not info.skipped and info.fallback is None
            if not info.skipped and info.iterations is not None:
                iterations.append(info.iterations)
        q = q + DT * (FIELD.velocity(obs.t, q) + out.u)
        # keep the close pair close: the filters act every step
        q[1] = q[0] + (q[1] - q[0]) / np.linalg.norm(q[1] - q[0]) * rng.uniform(150.0, 300.0)
    later = slice(1, None) if steps > 1 else slice(None)
    return {
        "build": build,
        "first": (cpu[0], wall[0]),
        "cpu": 1e3 * float(np.median(cpu[later])),
        "wall": 1e3 * float(np.median(wall[later])),
        "solved": solved / steps,
        "rebuilds": getattr(f, "rebuilds", None),
        "iterations": float(np.mean(iterations)) if iterations else float("nan"),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="10,30,100,300,1000")
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--filters", default="passthrough,reactive,lisic,cbf,mpc")
    ap.add_argument("--full-max-cbf", type=int, default=300)
    ap.add_argument("--full-max-mpc", type=int, default=1000)
    ap.add_argument("--pruned-max-mpc", type=int, default=1000)
    ap.add_argument("--plot", default=None, help="write the log-log figure here (PNG, PDF)")
    ap.add_argument("--fleet", choices=("lattice", "stressed"), default="lattice")
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    print(f"load average (1, 5, 15 min) before: {os.getloadavg()}; {os.cpu_count()} CPUs")
    makers = {
        "cbf": lambda prune: lambda: CBFQP(P, prune=prune),
        "mpc": lambda prune: lambda: MPCFilter(P, prune=prune),
        "passthrough": lambda _: lambda: Passthrough(P),
        "reactive": lambda _: lambda: ReactiveConnectivity(P),
        "lisic": lambda _: lambda: LISIC(P),
    }
    limits = {
        ("cbf", False): args.full_max_cbf,
        ("cbf", True): max(sizes),
        ("mpc", False): args.full_max_mpc,
        ("mpc", True): args.pruned_max_mpc,
    }
    curves = []  # (label, N, CPU ms, exponent or None)
    print(
        f"{'filter':6} {'prune':5} {'N':>5} {'cpu ms':>10} {'wall ms':>10} {'first cpu ms':>12}"
        f" {'reset s':>8} {'solved':>6} {'rebuilds':>8} {'iterations':>10}"
    )
    for name in args.filters.split(","):
        if name not in makers:
            raise SystemExit(f"--filters: unknown filter {name!r}; known: {sorted(makers)}")
        for prune in (True, False) if name in ("cbf", "mpc") else (None,):
            ns, ms = [], []
            for n in sizes:
                if n > limits.get((name, prune), max(sizes)):
                    continue
                r = run(makers[name](prune), n, args.steps, args.fleet)
                ns.append(n)
                ms.append(r["cpu"])
                print(
                    f"{name:6} {prune!s:5} {n:5d} {r['cpu']:10.2f} {r['wall']:10.2f}"
                    f" {1e3 * r['first'][0]:12.1f} {r['build'][0]:8.2f} {r['solved']:6.2f}"
                    f" {r['rebuilds']!s:>8} {r['iterations']:10.1f}",
                    flush=True,
                )
            slope = growth_exponent(ns, ms)
            if slope is not None:
                print(f"{name:6} {prune!s:5} growth exponent (N >= 100): {slope:.2f}")
            label = name if prune is None else f"{name} ({'pruned' if prune else 'all pairs'})"
            curves.append((label, ns, ms, slope))
    print(f"load average (1, 5, 15 min) after: {os.getloadavg()}")
    if args.plot:
        plot(curves, args.plot, args.steps)
        print(f"wrote {args.plot}")


def growth_exponent(ns: list[int], ms: list[float]) -> float | None:
    """Least-squares slope of log(ms) on log(N) over N >= 100 (None with fewer than 2)."""
    big = [(a, b) for a, b in zip(ns, ms, strict=True) if a >= 100]
    if len(big) < 2:
        return None
    x, y = np.log([a for a, _ in big]), np.log([b for _, b in big])
    return float(np.polyfit(x, y, 1)[0])


def plot(curves: list, path: str, steps: int) -> None:
    """CPU ms per step against N, log-log, the fitted exponents in the legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4), layout="constrained")
    for label, ns, ms, slope in curves:
        dashed = "all pairs" in label
        text = f"{label}: N^{slope:.2f}" if slope is not None else label
        ax.loglog(ns, ms, "o--" if dashed else "o-", label=text, alpha=0.6 if dashed else 1.0)
    ax.set_xlabel("fleet size N")
    ax.set_ylabel("CPU time per step [ms]")
    ax.set_title(f"filter step cost (median of {steps - 1} steps, one core)", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, title="exponent fitted over N >= 100", title_fontsize=8)
    fig.savefig(path, dpi=150)
    plt.close(fig)


if __name__ == "__main__":
    main()
