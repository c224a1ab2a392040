"""The CBF-QP's and MPC's protected links: the compiled spanning forest against scipy's.

For fleets of N vessels at the Table I density (a disk of radius 40 km sqrt(N / 30), as
``paper/fleet_size``), the links d < R_com = 9 km over the pairs within R_com
(:func:`~safeswarm.filters.barriers.pairs_within`), weighted d + 1 m as
:func:`~safeswarm.filters.barriers.pair_links` weighs them. Times, per call (best of
``--repeat`` rounds of ``--calls`` calls, CPU time of this process):
:func:`~safeswarm.filters.barriers.spanning_forest` (a compiled Kruskal pass where the
weights are distinct) and the peer, scipy's ``minimum_spanning_tree`` of the same edges as a
CSR matrix (what ``pair_links`` called before), and checks that both give the same forest.

    python benchmarks/bench_spanning_forest.py [--sizes 30 100 300 1000] [--calls 200]
                                               [--repeat 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import minimum_spanning_tree

from safeswarm.filters.barriers import pairs_within, spanning_forest

R_COM = 9000.0


def _scipy_mask(i: np.ndarray, j: np.ndarray, w: np.ndarray, n: int) -> np.ndarray:
    tree = minimum_spanning_tree(sp.csr_matrix((w, (i, j)), shape=(n, n))).tocoo()
    keys = np.minimum(tree.row, tree.col).astype(np.int64) * n + np.maximum(tree.row, tree.col)
    return np.isin(i * n + j, keys)


def _best_cpu(fn, args: tuple, calls: int, repeat: int) -> float:
    """The least CPU time [s] per call over ``repeat`` rounds of ``calls`` calls."""
    best = float("inf")
    for _ in range(repeat):
        start = time.process_time()
        for _ in range(calls):
            fn(*args)
        best = min(best, (time.process_time() - start) / calls)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[30, 100, 300, 1000])
    parser.add_argument("--calls", type=int, default=200)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(
        f"{'N':>6} {'links':>7} {'compiled [us]':>14} {'scipy [us]':>11} {'scipy / compiled':>17}"
    )
    for n in args.sizes:
        radius = 40e3 * np.sqrt(n / 30)
        r = radius * np.sqrt(rng.uniform(0, 1, n))
        a = rng.uniform(0, 2 * np.pi, n)
        q = np.c_[r * np.cos(a), r * np.sin(a)]
        i, j = pairs_within(q, R_COM)
        d = np.hypot(*(q[i] - q[j]).T)
        e = np.flatnonzero(d < R_COM)
        i, j, w = i[e], j[e], d[e] + 1.0
        spanning_forest(i, j, w, n)  # compiled before timing
        if not np.array_equal(spanning_forest(i, j, w, n), _scipy_mask(i, j, w, n)):
            raise SystemExit(f"N = {n}: the compiled forest is not scipy's")
        ours = _best_cpu(spanning_forest, (i, j, w, n), args.calls, args.repeat)
        peer = _best_cpu(_scipy_mask, (i, j, w, n), args.calls, args.repeat)
        print(f"{n:>6} {e.size:>7} {1e6 * ours:>14.1f} {1e6 * peer:>11.1f} {peer / ours:>17.1f}")


if __name__ == "__main__":
    main()
