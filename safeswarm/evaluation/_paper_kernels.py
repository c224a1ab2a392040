"""Compiled loops of the notebooks' metrics (:mod:`~safeswarm.evaluation.paper_code`).

Each does what the notebook's numpy did over all pairs or instants, with the same arithmetic
operations in the same order, so the values are the same bit for bit: the haversine formula's
pair differences and cosine products over one triangle and its mirror, the hysteresis graph
updated instant after instant with its isolated counts and collisions, and both at once over a
whole trajectory (:func:`haversine_graph`), where a pair's distance is computed only when a
bound on it cannot decide what the notebook compared it with.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["haversine_graph", "hysteresis_steps", "mirrored", "triangle_terms"]

#: np.degrees' factor (numpy multiplies by 180 / pi in double precision).
_DEGREES = 180.0 / math.pi
#: Relative margin of a decision taken on a bound of the haversine term instead of the distance:
#: a thousand times the bounds' own rounding, a million times the distance's (a few ulp).
_MARGIN = 1e-9
#: Relative slack on the bounds of the haversine term for their own rounding.
_SLACK = 1e-12


@njit(cache=True)
def triangle_terms(lam, phi, cos):  # pragma: no cover - compiled
    """lam_j - lam_i, phi_j - phi_i and cos_i cos_j over the pairs i < j (row by row), (T, P)."""
    nt, n = lam.shape
    m = n * (n - 1) // 2
    dlam, dphi, cos_cos = np.empty((nt, m)), np.empty((nt, m)), np.empty((nt, m))
    for t in range(nt):
        p = 0
        for i in range(n):
            for j in range(i + 1, n):
                dlam[t, p] = lam[t, j] - lam[t, i]
                dphi[t, p] = phi[t, j] - phi[t, i]
                cos_cos[t, p] = cos[t, i] * cos[t, j]
                p += 1
    return dlam, dphi, cos_cos


@njit(cache=True)
def mirrored(pairs, n):  # pragma: no cover - compiled
    """The symmetric (T, N, N) matrices with the pairs i < j (row by row) of ``pairs`` (T, P)."""
    nt = pairs.shape[0]
    out = np.zeros((nt, n, n))
    for t in range(nt):
        p = 0
        for i in range(n):
            for j in range(i + 1, n):
                out[t, i, j] = pairs[t, p]
                out[t, j, i] = pairs[t, p]
                p += 1
    return out


@njit(cache=True)
def hysteresis_steps(distances, r_com, eps, r_coll, previous, has_previous):  # pragma: no cover
    """(graph after the last instant, isolated counts (K,), collisions) over distances (K, N, N).

    An edge is kept while d < R_com and added only when d < R_com - eps (every pair at the
    first instant when ``has_previous`` is False); the diagonal is never an edge. An isolated
    vessel has no edge; a collision is an edge i < j with d < R_coll, summed over instants.
    """
    nt, n = distances.shape[0], distances.shape[1]
    adj = previous.copy()
    isolated = np.zeros(nt)
    collisions = 0
    for k in range(nt):
        new = np.zeros((n, n), dtype=np.bool_)
        for i in range(n):
            for j in range(n):
                if i == j:
                    continue
                d = distances[k, i, j]
                new[i, j] = d < r_com if (adj[i, j] or not has_previous) else d < r_com - eps
        lonely = 0
        for i in range(n):
            linked = False
            for j in range(n):
                if new[i, j]:
                    linked = True
                if j > i and new[i, j] and distances[k, i, j] < r_coll:
                    collisions += 1
            if not linked:
                lonely += 1
        isolated[k] = lonely
        adj = new
        has_previous = True
    return adj, isolated, collisions


@njit(cache=True, inline="always")
def _haversine(dlam, dphi, cos_cos, meters_per_degree):  # pragma: no cover - compiled
    """(a, d) of one pair: the haversine term and the distance, as :func:`haversine_distances`.

    a = sin^2(dphi / 2) + cos_i cos_j sin^2(dlam / 2), d = degrees(2 asin(sqrt(clip(a, 0, 1))))
    x meters_per_degree, operation for operation as the numpy formula: C's asin, as
    ``safeswarm._libm.arcsin``, and C's sin, whose bits numpy's float64 sin matched on every
    value tried (20 million, and the CPU code paths of ``tests/test_regression_study.py``).
    """
    s_phi = math.sin(dphi / 2)
    s_lam = math.sin(dlam / 2)
    a = s_phi * s_phi + cos_cos * (s_lam * s_lam)
    return a, 2 * math.asin(math.sqrt(min(max(a, 0.0), 1.0))) * _DEGREES * meters_per_degree


@njit(cache=True, inline="always")
def _below(lo, hi, term, radius, d, dlam, dphi, cos_cos, meters_per_degree):  # pragma: no cover
    """(d < R as 1 or 0, d): decided on bounds [lo, hi] of the pair's term against R's, or on d.

    a < term (1 - margin) means d < R and a > term (1 + margin) means d >= R; between, d is
    used (computed by :func:`_haversine` when ``d`` < 0, i.e. not yet known) and returned.
    """
    if hi < term * (1.0 - _MARGIN):
        return 1, d
    if lo > term * (1.0 + _MARGIN):
        return 0, d
    if d < 0.0:
        d = _haversine(dlam, dphi, cos_cos, meters_per_degree)[1]
    return (1 if d < radius else 0), d


@njit(cache=True)
def haversine_graph(lam, phi, cos, radii, mpd):  # pragma: no cover - compiled
    """The hysteresis graph over a trajectory from its positions, without every distance.

    For (K, N) longitudes ``lam``, latitudes ``phi`` [rad] and ``cos`` = cos(phi), and
    ``radii`` = (R_com, R_com - eps, R_coll) [m] (``mpd``: metres per degree): the isolated
    count of the graph at each instant (K,), the collisions sum_k #{edges i < j with
    d_ij < R_coll} and the least pair distance [m] over all instants (inf for one vessel),
    with d_ij the haversine distance of :func:`_haversine` and the graph of
    :func:`hysteresis_steps` (every pair an edge at the first instant iff d < R_com; then kept
    while d < R_com, added when d < R_com - eps).

    The same values as :func:`hysteresis_steps` and the minimum of the haversine matrices, bit
    for bit, with fewer sines: with x = dphi / 2 and y = dlam / 2 (|x|, |y| <= 1/2), the term
    a = sin^2 x + c sin^2 y (c = cos_i cos_j >= 0) lies in [x^2 - x^4/3 + c (y^2 - y^4/3),
    x^2 + c y^2] (sin t lies in [t - t^3/6, t] for 0 <= t <= 1/2), widened by 1e-12 for
    rounding; d is increasing in a, and R's term is A_R = sin^2(R / (2 x 180/pi x mpd)).
    A comparison d < R is read off the bounds where they lie beyond A_R (1 -+ 1e-9), the
    least distance is updated only where the lower bound does not exceed the least term so far
    (1 + 1e-9); elsewhere d is computed as the notebooks' formula does and compared itself.
    """
    nt, n = lam.shape
    terms = np.empty(3)
    for r in range(3):
        s = math.sin(radii[r] / (2.0 * _DEGREES * mpd))
        terms[r] = s * s
    m = n * (n - 1) // 2
    edge = np.zeros(m, dtype=np.bool_)
    isolated = np.zeros(nt)
    degree = np.zeros(n, dtype=np.int64)
    collisions = 0
    least, least_a = math.inf, math.inf
    for k in range(nt):
        degree[:] = 0
        p = 0
        for i in range(n):
            for j in range(i + 1, n):
                dlam = lam[k, j] - lam[k, i]
                dphi = phi[k, j] - phi[k, i]
                cos_cos = cos[k, i] * cos[k, j]
                x, y = 0.5 * dphi, 0.5 * dlam
                d = -1.0
                if abs(x) <= 0.5 and abs(y) <= 0.5 and cos_cos >= 0.0:
                    x2, y2 = x * x, y * y
                    hi = (x2 + cos_cos * y2) * (1.0 + _SLACK)
                    lo = (x2 - x2 * x2 / 3.0 + cos_cos * (y2 - y2 * y2 / 3.0)) * (1.0 - _SLACK)
                else:  # no bounds: every comparison on d
                    hi, lo = math.inf, -math.inf
                if lo <= least_a * (1.0 + _MARGIN):  # may be the least distance so far
                    a, d = _haversine(dlam, dphi, cos_cos, mpd)
                    if d < least:
                        least, least_a = d, a
                r = 0 if k == 0 or edge[p] else 1  # kept below R_com, added below R_com - eps
                linked, d = _below(lo, hi, terms[r], radii[r], d, dlam, dphi, cos_cos, mpd)
                edge[p] = linked == 1
                if linked == 1:
                    degree[i] += 1
                    degree[j] += 1
                    close, d = _below(lo, hi, terms[2], radii[2], d, dlam, dphi, cos_cos, mpd)
                    collisions += close
                p += 1
        lonely = 0
        for i in range(n):
            if degree[i] == 0:
                lonely += 1
        isolated[k] = lonely
    return isolated, collisions, least
