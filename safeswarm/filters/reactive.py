"""The reactive-connectivity baseline (mt-HJR-RC, after Pereira et al.), as originally coded.

Each vessel i looks at its two nearest vessels k in {a, b} and forms

    g_k = |q_i - q_k|^2 - R^2,
    coeff_k = -1 if g_k <= -delta3^2 (repel:  d <~ 1.89 km),
              +1 if g_k >= -delta2^2 (attract: d >~ 8.78 km),   0 otherwise,
    u_pot  = -k1 U_max sum_k coeff_k (q_i - q_k) / |q_i - q_k|.

Mode, per vessel:
  - go-to-goal if both coefficients are 0:                      u = u_perf;
  - achieve-connectivity if g_a > -delta1^2 or g_b > -delta1^2 (d >~ 8.99 km): u <- u_pot;
  - maintain-connectivity otherwise:                             u <- u_pot + k2 u_perf;
and in the two connectivity modes the original applies full thrust in the resulting
direction, u = U_max u / |u| (0 if u = 0). The thresholds compare *squared* deltas with
d^2 - R^2 (not d with R - delta), exactly as the original implementation does; with
R = 9 km, delta = (0.5, 2, 8.8) km they correspond to d = 8.986, 8.775 and 1.887 km.
Caveat (as in the original): two nearest neighbours do not guarantee a connected graph.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from safeswarm.config import SwarmParams
from safeswarm.filters.base import (
    FilterInfo,
    FilterOutput,
    FilterStatus,
    Observation,
    SafetyFilter,
    check_inputs,
)

__all__ = ["RCGains", "ReactiveConnectivity", "ReactiveInfo"]

GO_TO_GOAL, MAINTAIN, ACHIEVE = 0, 1, 2


@dataclass(frozen=True)
class RCGains:
    """Thresholds [m] and gains [-] of the reactive baseline (the original's values)."""

    delta1: float = 500.0  # [m] achieve connectivity: d^2 - R^2 > -delta1^2
    delta2: float = 2000.0  # [m] attract: d^2 - R^2 >= -delta2^2
    delta3: float = 8800.0  # [m] repel: d^2 - R^2 <= -delta3^2
    k1: float = 0.25  # [-] gain of the potential term
    k2: float = 1.0  # [-] gain of u_perf in maintain-connectivity

    def __post_init__(self) -> None:
        for name in ("delta1", "delta2", "delta3", "k1", "k2"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be finite and positive, got {value!r}")
        if not self.delta1 < self.delta2 < self.delta3:
            raise ValueError("delta1, delta2, delta3: must increase (delta1 < delta2 < delta3)")


@dataclass(frozen=True, eq=False)
class ReactiveInfo(FilterInfo):
    """Diagnostics of one RC call: ``neighbours`` (N, 2), each vessel's two nearest ones."""

    neighbours: np.ndarray


def _two_nearest(q: np.ndarray) -> np.ndarray:
    """Indices (N, 2) of each vessel's two nearest other vessels (k-d tree, O(N log N))."""
    _, idx = cKDTree(q).query(q, k=3)
    others = idx != np.arange(q.shape[0])[:, None]  # drop the vessel itself wherever it is
    first_two = np.argsort(~others, axis=1, kind="stable")[:, :2]
    return np.take_along_axis(idx, first_two, axis=1)


class ReactiveConnectivity(SafetyFilter):
    """Reactive two-nearest-neighbour connectivity controller (mt-HJR-RC).

    ``weight`` is 0 in go-to-goal and 1 in the two connectivity modes; ``mode`` indexes
    :attr:`modes` = ("go_to_goal", "maintain", "achieve"); ``info`` is a
    :class:`ReactiveInfo`. Stateless: it needs no :meth:`reset` and takes fleets of any
    size N >= 3. Invalid inputs raise ``ValueError`` naming the vessel
    (:func:`~safeswarm.filters.base.check_inputs`): go-to-goal applies u_perf as given, so
    |u_perf,i| <= U_max,i is needed for |u_i| <= U_max,i.
    """

    name = "reactive"
    modes = ("go_to_goal", "maintain", "achieve")

    def __init__(self, params: SwarmParams, gains: RCGains | None = None) -> None:
        self.params = params
        self.gains = gains or RCGains()

    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
        q, u_perf = check_inputs(obs, u_perf, self.params.u_max, self.name)
        n = q.shape[0]
        if n < 3:
            raise ValueError(f"ReactiveConnectivity: needs at least 3 vessels, got {n}")
        gn, r2 = self.gains, self.params.r_com**2
        u_max = self.params.u_max_array(n)
        nearest = _two_nearest(q)
        rel = q[:, None, :] - q[nearest]  # (N, 2, 2): q_i - q_k
        dist = np.hypot(rel[..., 0], rel[..., 1])
        g = dist**2 - r2  # (N, 2)
        coeff = np.where(g <= -(gn.delta3**2), -1.0, np.where(g >= -(gn.delta2**2), 1.0, 0.0))
        unit = np.divide(rel, dist[..., None], out=np.zeros_like(rel), where=dist[..., None] > 0)
        u_pot = -gn.k1 * u_max[:, None] * np.einsum("nk,nkc->nc", coeff, unit)

        mode = np.where(np.any(g > -(gn.delta1**2), axis=1), ACHIEVE, MAINTAIN)
        mode = np.where(np.all(coeff == 0.0, axis=1), GO_TO_GOAL, mode).astype(np.int8)
        raw = np.where((mode == ACHIEVE)[:, None], u_pot, u_pot + gn.k2 * u_perf)
        norm = np.hypot(raw[:, 0], raw[:, 1])
        scale = np.divide(u_max, norm, out=np.zeros_like(norm), where=norm > 0)
        u = np.where((mode == GO_TO_GOAL)[:, None], u_perf, raw * scale[:, None])
        return FilterOutput(
            u=u,
            weight=(mode != GO_TO_GOAL).astype(float),
            status=np.full(n, FilterStatus.OK, dtype=np.int8),
            mode=mode,
            info=ReactiveInfo(neighbours=nearest),
        )
