"""Time per filter call (one control step of the whole fleet) for N = 30, 100, 300, 1000.

Filters: Passthrough (B), ReactiveConnectivity (RC), LISIC. As a peer for LISIC the same
maths written as plain vectorised numpy over all pairs (the obvious implementation) is timed
in the same run and the ratio printed. Fleets: random positions with about 4 km spacing,
random performance headings at full thrust. Target (issue): LISIC <= 100 us at N = 30.

    python benchmarks/bench_filters.py [--repeat 200]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.special import expit

from safeswarm.config import SwarmParams
from safeswarm.filters import LISIC, Observation, Passthrough, ReactiveConnectivity
from safeswarm.graph import adjacency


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=200)
    args = parser.parse_args()
    params = SwarmParams()
    rng = np.random.default_rng(0)
    print("median time per filter call [us] (whole fleet, one step)")
    print(f"{'N':>6}{'passthrough':>13}{'reactive':>11}{'lisic':>9}{'numpy lisic':>13}{'ratio':>8}")
    for n in (30, 100, 300, 1000):
        q, u_perf = _fleet(n, rng)
        obs = Observation(t=0.0, positions=q)
        row = []
        for f in (Passthrough(), ReactiveConnectivity(params), LISIC(params)):
            f.reset(obs)
            row.append(_median_call(lambda f=f, o=obs, u=u_perf: f(o, u), args.repeat))
        lisic = LISIC(params)
        lisic.reset(obs)
        np.testing.assert_allclose(
            lisic(obs, u_perf).u, numpy_lisic(q, u_perf, params), rtol=1e-9, atol=1e-15
        )
        peer = _median_call(
            lambda q=q, u=u_perf: numpy_lisic(q, u, params), max(args.repeat // 4, 5)
        )
        us = [x * 1e6 for x in row]
        print(
            f"{n:>6}{us[0]:>13.1f}{us[1]:>11.1f}{us[2]:>9.1f}{peer * 1e6:>13.1f}"
            f"{peer / row[2]:>7.1f}x"
        )


if __name__ == "__main__":
    main()
