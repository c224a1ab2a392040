"""Compiled loops of the notebooks' metrics (:mod:`~safeswarm.evaluation.paper_code`).

Each does what the notebook's numpy did over all pairs or instants, with the same arithmetic
operations in the same order, so the values are the same bit for bit: the haversine formula's
pair differences and cosine products over one triangle and its mirror, and the hysteresis
graph updated instant after instant with its isolated counts and collisions.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["hysteresis_steps", "mirrored", "triangle_terms"]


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
