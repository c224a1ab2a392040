"""Barrier ingredients shared by the optimisation-based filters (CBF-QP and MPC).

- :func:`all_pairs`: the fixed pair list (i < j) that gives the QPs a sparsity pattern that
  never changes, so that their structure is built once per fleet size;
- :func:`connectivity_pairs`: which links a filter protects — the edges of a minimum
  spanning tree of the communication graph (connectivity without freezing every edge), or
  every current edge;
- :func:`smooth_fiedler`: lambda_2 of a smoothly weighted Laplacian and its gradient, for a
  single barrier on algebraic connectivity;
- :func:`input_polygon`: the inscribed polygon that replaces |u| <= U_max in a QP.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from scipy.sparse.csgraph import minimum_spanning_tree

from safeswarm.graph import pairwise_distances

__all__ = [
    "EdgeChoice",
    "all_pairs",
    "connectivity_pairs",
    "input_polygon",
    "smooth_fiedler",
    "smooth_weights",
]

EdgeChoice = Literal["mst", "all", "lambda2"]


def all_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Indices (i, j), i < j, of the N (N - 1) / 2 pairs in a fixed (row-major) order."""
    return np.triu_indices(n, k=1)


def connectivity_pairs(q: np.ndarray, r_com: float, choice: str) -> np.ndarray:
    """Boolean mask over :func:`all_pairs` of the links to keep.

    ``"mst"``: the edges of a minimum spanning tree (forest, if the graph is disconnected)
    of the threshold graph weighted by distance; ``"all"``: every current edge (d < R_com);
    ``"lambda2"``: none (that option uses one barrier on :func:`smooth_fiedler` instead).
    """
    n = q.shape[0]
    iu, ju = all_pairs(n)
    dist = pairwise_distances(q)
    linked = dist[iu, ju] < r_com
    if choice == "all":
        return linked
    if choice == "lambda2":
        return np.zeros_like(linked)
    if choice != "mst":
        raise ValueError(f"edges: expected 'mst', 'all' or 'lambda2', got {choice!r}")
    # dense input (0 = no edge); +1 m keeps coincident vessels linked
    weights = np.where(dist < r_com, dist + 1.0, 0.0)
    np.fill_diagonal(weights, 0.0)
    tree = minimum_spanning_tree(np.triu(weights)).tocoo()
    keep = np.zeros((n, n), dtype=bool)
    keep[np.minimum(tree.row, tree.col), np.maximum(tree.row, tree.col)] = True
    return keep[iu, ju]


def smooth_weights(d2: np.ndarray, r_com: float) -> tuple[np.ndarray, np.ndarray]:
    """a(d^2) = exp((1 - d^2/R^2)^2) - 1 inside R (0 outside) and its derivative da/d(d^2)."""
    s = np.maximum(1.0 - d2 / r_com**2, 0.0)  # weights vanish outside R (no overflow)
    inside = s > 0
    e = np.exp(s**2)
    a = np.where(inside, e - 1.0, 0.0)
    da = np.where(inside, e * 2.0 * s * (-1.0 / r_com**2), 0.0)
    return a, da


def smooth_fiedler(q: np.ndarray, r_com: float) -> tuple[float, np.ndarray]:
    """lambda_2 of the Laplacian with weights a_ij = a(|q_ij|^2) and its gradient (N, 2).

    With v the unit Fiedler vector (simple eigenvalue),
    d lambda_2 / d q_i = sum_j (d a_ij / d q_i) (v_i - v_j)^2 and
    d a_ij / d q_i = a'(d^2) 2 (q_i - q_j).
    """
    diff = q[:, None, :] - q[None, :, :]
    d2 = np.einsum("ijc,ijc->ij", diff, diff)
    a, da = smooth_weights(d2, r_com)
    np.fill_diagonal(a, 0.0)
    np.fill_diagonal(da, 0.0)
    lap = np.diag(a.sum(axis=1)) - a
    vals, vecs = np.linalg.eigh(lap)
    v = vecs[:, 1]
    sq = (v[:, None] - v[None, :]) ** 2
    grad = np.einsum("ij,ijc->ic", da * sq * 2.0, diff)
    return float(vals[1]), grad


def input_polygon(sides: int) -> tuple[np.ndarray, float]:
    """Outward normals (sides, 2) and apothem ratio cos(pi / sides) of the inscribed polygon.

    n_m . u <= U cos(pi / sides) for all m keeps u inside the circle |u| <= U, touching it at
    the vertices.
    """
    if sides < 8:
        raise ValueError(f"polygon_sides: need at least 8 sides, got {sides}")
    theta = 2.0 * np.pi * np.arange(sides) / sides
    return np.column_stack([np.cos(theta), np.sin(theta)]), float(np.cos(np.pi / sides))
