"""The MPC filter's OSQP settings against OSQP's defaults, on the stressed fleet, in one run.

The stressed fleet of ``bench_scaling.py --fleet stressed`` (a square lattice 8.2 km apart,
R_com 9 km, alternate rows pulled apart so that every link binds every step), N vessels, the
pruned MPC filter (``MPCFilter(prune=True)``, OSQP). Each round runs ``--steps`` steps with
the filter's settings (``mpc_qp.RHO``, ``mpc_qp.ALPHA``, set for the run) and then with
OSQP's defaults (rho 0.1, alpha 1.6), so that both meet the same load; the median CPU ms of
steps 2.. of each round, the best over ``--rounds``, and the mean ADMM iterations are printed
with their ratio.

    python benchmarks/bench_mpc_osqp.py [--sizes 300,1000] [--steps 4] [--rounds 2]
"""

from __future__ import annotations

import argparse
import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from bench_scaling import P, run  # noqa: E402

from safeswarm.filters import MPCFilter, mpc_qp  # noqa: E402

SETTINGS = {"filter": (mpc_qp.RHO, mpc_qp.ALPHA), "OSQP defaults": (0.1, 1.6)}


def _filter(rho: float, alpha: float) -> MPCFilter:
    """The pruned MPC filter whose OSQP starts from ``rho`` and relaxes by ``alpha``."""
    f = MPCFilter(P, prune=True)
    mpc_qp.RHO, mpc_qp.ALPHA = rho, alpha  # read by OSQPConic when reset builds it
    return f


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="300,1000")
    ap.add_argument("--steps", type=int, default=4)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args()
    print(f"load average before: {os.getloadavg()}")
    print(f"{'N':>5} {'settings':<28} {'cpu ms':>8} {'iterations':>10}")
    for n in (int(s) for s in args.sizes.split(",")):
        best: dict[str, dict] = {}
        for _ in range(args.rounds):
            for name, (rho, alpha) in SETTINGS.items():
                r = run(lambda a=rho, b=alpha: _filter(a, b), n, args.steps, "stressed")
                if name not in best or r["cpu"] < best[name]["cpu"]:
                    best[name] = r
        for name, (rho, alpha) in SETTINGS.items():
            r = best[name]
            label = f"{name} ({rho:g}, {alpha:g})"
            print(f"{n:>5} {label:<28} {r['cpu']:>8.1f} {r['iterations']:>10.1f}")
        ratio = best["OSQP defaults"]["cpu"] / best["filter"]["cpu"]
        print(f"{n:>5} {'defaults / filter':<28} {ratio:>8.2f}")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
