"""The reactive-connectivity baseline (mt-HJR-RC, after Pereira et al.), as originally coded.

Each vessel i looks at its two nearest vessels k in {a, b} and forms

    g_k = |q_i - q_k|^2 - R^2,
    coeff_k = -1 if g_k <= -delta3^2 (repel:  d <~ 1.89 km),
              +1 if g_k >= -delta2^2 (attract: d >~ 8.78 km),   0 otherwise,
    u_pot  = -k1 s sum_k coeff_k (q_i - q_k) / |q_i - q_k|,

with the potential's scale s as the original: it sets the magnitude of the potential term
to k1 |sum_k ...| / U_max in units of U_max (``weighting = "original"``: s = 1 m/s,
so one active neighbour weighs k1 / U_max = 2.5 U_max with k1 = 0.25 and U_max = 0.1 m/s,
against the performance term's 1 U_max), or s = U_max (``"u_max"``: 0.25 U_max, ten times
weaker; the weighting of safeswarm before it matched the original).

Mode, per vessel:
  - go-to-goal if both coefficients are 0:                      u = u_perf;
  - achieve-connectivity if g_a > -delta1^2 or g_b > -delta1^2 (d >~ 8.99 km): u <- u_pot;
  - maintain-connectivity otherwise:                             u <- u_pot + k2 u_perf;
and in the two connectivity modes the original applies full thrust in the resulting
direction, u = U_max u / |u| (0 if u = 0). The thresholds compare *squared* deltas with
d^2 - R^2 (not d with R - delta), exactly as the original implementation does; with
R = 9 km, delta = (0.5, 2, 8.8) km they correspond to d = 8.986, 8.775 and 1.887 km.
Caveat (as in the original): two nearest neighbours do not guarantee a connected graph.

Dropped links and stale positions (:attr:`Observation.links`, :attr:`Observation.views`;
beyond the original): vessel i takes the two nearest among the vessels it sees
(links[i, j]), at the positions it believes (views[i, j]; its own views[i, i]). A vessel
that sees only one vessel uses that one alone; one that sees none has both coefficients 0
and goes to its goal (u = u_perf). Without links and views the k-d tree path runs as before.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.spatial import cKDTree

from safeswarm.config import SwarmParams
from safeswarm.filters.base import FilterInfo, FilterOutput, Observation, SafetyFilter, check_inputs
from safeswarm.trajectory import FilterStatus

__all__ = ["RC_WEIGHTINGS", "RCGains", "ReactiveConnectivity", "ReactiveInfo"]

GO_TO_GOAL, MAINTAIN, ACHIEVE = 0, 1, 2

#: Scales of RC's potential term (``ReactiveConnectivity(weighting=...)``).
RC_WEIGHTINGS: tuple[str, ...] = ("original", "u_max")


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
    """Diagnostics of one RC call: ``neighbours`` (N, 2), each vessel's two nearest ones.

    -1 where a vessel sees fewer than two others.
    """

    neighbours: np.ndarray


def _two_nearest(q: np.ndarray) -> np.ndarray:
    """Indices (N, 2) of each vessel's two nearest other vessels (k-d tree, O(N log N))."""
    _, idx = cKDTree(q).query(q, k=3)
    others = idx != np.arange(q.shape[0])[:, None]  # drop the vessel itself wherever it is
    first_two = np.argsort(~others, axis=1, kind="stable")[:, :2]
    return np.take_along_axis(idx, first_two, axis=1)


def _two_nearest_seen(
    own: np.ndarray, views: np.ndarray, seen: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Each vessel's two nearest seen vessels: (indices (N, 2), believed positions (N, 2, 2)).

    Indices -1 where fewer than two are seen. Distances |own_i - views[i, j]| over the pairs
    with ``seen[i, j]`` (dense, O(N^2)); ties go to the lower index.
    """
    n = own.shape[0]
    diff = own[:, None, :] - views
    dist = np.where(seen, np.hypot(diff[..., 0], diff[..., 1]), np.inf)
    dist[np.arange(n), np.arange(n)] = np.inf
    order = np.argsort(dist, axis=1, kind="stable")[:, :2]
    valid = np.isfinite(np.take_along_axis(dist, order, axis=1))
    others = views[np.arange(n)[:, None], order]
    return np.where(valid, order, -1), others


@njit(cache=True)
def _rc_controls(
    q, u_perf, u_max, pot_scale, others, valid, r2, d1sq, d2sq, d3sq, k1, k2
):  # pragma: no cover
    """(u (N, 2), mode (N,) int8) of the module's formulas for each vessel.

    From the positions ``others`` (N, 2, 2) of its two nearest neighbours (a neighbour with
    ``valid`` False counts with coefficient 0 and does not trigger achieve), with the
    potential's scale s = ``pot_scale`` (N,) [m/s]; one compiled pass, the operations of the
    vectorised formulas in the same order (the same numbers bit for bit).
    """
    n = q.shape[0]
    u = np.empty((n, 2))
    mode = np.empty(n, dtype=np.int8)
    for i in range(n):
        pot_x, pot_y = 0.0, 0.0  # sum_k coeff_k unit_k, accumulated from 0 as einsum does
        achieve, idle = False, True
        for m in range(2):
            if not valid[i, m]:
                continue
            rx, ry = q[i, 0] - others[i, m, 0], q[i, 1] - others[i, m, 1]
            dist = np.hypot(rx, ry)
            g = dist**2 - r2
            coeff = -1.0 if g <= -d3sq else (1.0 if g >= -d2sq else 0.0)
            ux, uy = (rx / dist, ry / dist) if dist > 0 else (0.0, 0.0)
            pot_x += coeff * ux
            pot_y += coeff * uy
            achieve = achieve or g > -d1sq
            idle = idle and coeff == 0.0
        if idle:
            mode[i] = GO_TO_GOAL
            u[i, 0], u[i, 1] = u_perf[i, 0], u_perf[i, 1]
            continue
        gain = -k1 * pot_scale[i]
        pot_x, pot_y = gain * pot_x, gain * pot_y
        if achieve:
            mode[i] = ACHIEVE
            raw_x, raw_y = pot_x, pot_y
        else:
            mode[i] = MAINTAIN
            raw_x, raw_y = pot_x + k2 * u_perf[i, 0], pot_y + k2 * u_perf[i, 1]
        norm = np.hypot(raw_x, raw_y)
        scale = u_max[i] / norm if norm > 0 else 0.0
        u[i, 0], u[i, 1] = raw_x * scale, raw_y * scale
    return u, mode


class ReactiveConnectivity(SafetyFilter):
    """Reactive two-nearest-neighbour connectivity controller (mt-HJR-RC).

    ``weight`` is 0 in go-to-goal and 1 in the two connectivity modes; ``mode`` indexes
    :attr:`modes` = ("go_to_goal", "maintain", "achieve"); ``info`` is a
    :class:`ReactiveInfo`. ``weighting`` scales the potential term (module docstring):
    "original" (default, the original code's: k1 / U_max in units of U_max) or "u_max"
    (k1 U_max). What it applies: u_perf unchanged in go-to-goal, full thrust U_max in the
    connectivity modes. Stateless: it needs no :meth:`reset` and takes fleets of any
    size N >= 3. Invalid inputs raise ``ValueError`` naming the vessel
    (:func:`~safeswarm.filters.base.check_inputs`): go-to-goal applies u_perf as given, so
    |u_perf,i| <= U_max,i is needed for |u_i| <= U_max,i.

    Examples
    --------
    Three vessels on a line at x = 0, 4 and 12.5 km, each asking for 0.05 m/s north. The
    middle one's neighbours (4 and 8.5 km away) are inside the dead band, so it goes to its
    goal; the two ends are 12.5 km apart, beyond R_com - delta1 (8.99 km), so they turn to
    achieve connectivity and head for each other at full thrust.

    >>> import numpy as np
    >>> from safeswarm import SwarmParams
    >>> from safeswarm.filters import Observation, ReactiveConnectivity
    >>> f = ReactiveConnectivity(SwarmParams())  # stateless: no reset needed
    >>> obs = Observation(t=0.0, positions=np.array([[0.0, 0.0], [4e3, 0.0], [12.5e3, 0.0]]))
    >>> out = f(obs, np.array([[0.0, 0.05], [0.0, 0.05], [0.0, 0.05]]))
    >>> [f.modes[m] for m in out.mode]
    ['achieve', 'go_to_goal', 'achieve']
    >>> [round(float(s), 3) for s in np.linalg.norm(out.u, axis=1)]
    [0.1, 0.05, 0.1]
    >>> [round(float(x), 3) for x in out.u[:, 0]]
    [0.1, 0.0, -0.1]
    >>> out.weight.tolist()
    [1.0, 0.0, 1.0]
    """

    name = "reactive"
    modes = ("go_to_goal", "maintain", "achieve")

    def __init__(
        self, params: SwarmParams, gains: RCGains | None = None, weighting: str = "original"
    ) -> None:
        if weighting not in RC_WEIGHTINGS:
            raise ValueError(
                f"ReactiveConnectivity: weighting: expected one of {RC_WEIGHTINGS}, got "
                f"{weighting!r}"
            )
        self.params = params
        self.gains = gains or RCGains()
        self.weighting = weighting

    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
        """The RC control of every vessel from its two nearest seen neighbours."""
        q, u_perf = check_inputs(
            obs, u_perf, self.params.u_max, self.name, handles=("links", "views")
        )
        n = q.shape[0]
        if n < 3:
            raise ValueError(f"ReactiveConnectivity: needs at least 3 vessels, got {n}")
        gn = self.gains
        u_max = self.params.u_max_array(n)
        if obs.links is None and obs.views is None:
            nearest = _two_nearest(q)
            others, valid = q[nearest], np.ones((n, 2), dtype=bool)
        else:
            views = (np.broadcast_to(q[None, :, :], (n, n, 2)) if obs.views is None
                     else np.asarray(obs.views, dtype=float))  # fmt: skip
            q = views[np.arange(n), np.arange(n)]
            seen = np.ones((n, n), dtype=bool) if obs.links is None else obs.links
            nearest, others = _two_nearest_seen(q, views, seen)
            valid = nearest >= 0
        pot_scale = np.ones(n) if self.weighting == "original" else u_max
        u, mode = _rc_controls(q, u_perf, u_max, pot_scale, np.ascontiguousarray(others), valid,
                               self.params.r_com**2, gn.delta1**2, gn.delta2**2, gn.delta3**2,
                               gn.k1, gn.k2)  # fmt: skip
        return FilterOutput(
            u=u,
            weight=(mode != GO_TO_GOAL).astype(float),
            status=np.full(n, FilterStatus.OK, dtype=np.int8),
            mode=mode,
            info=ReactiveInfo(neighbours=nearest),
        )
