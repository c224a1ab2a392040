"""Barrier ingredients shared by the optimisation-based filters (CBF-QP and MPC).

- :func:`all_pairs`: the fixed pair list (i < j) that gives the QPs a sparsity pattern that
  never changes, so that their structure is built once per fleet size;
- :func:`connectivity_pairs`: which links a filter protects — the edges of a minimum
  spanning tree of the communication graph (connectivity without freezing every edge), or
  every current edge; :func:`may_be_linked` a superset of them that is cheap to compute and
  :func:`outside_every_tree` the pairs that no spanning tree can contain;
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
    "may_be_linked",
    "outside_every_tree",
    "polygon_projection",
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


# the threshold-graph edges recomputed with a margin of 1e-9 R_com, so that rounding can never
# leave a protected link (an edge d < R_com, see connectivity_pairs) out of the superset
_LINK_SUPERSET = 1.0 + 1e-9


def may_be_linked(dist: np.ndarray, r_com: float) -> np.ndarray:
    """Pairs that some link choice of :func:`connectivity_pairs` may protect: d < R_com (1 + 1e-9).

    A superset of the threshold-graph edges d < R_com whatever the rounding of the distances
    ``dist`` [m], so that a test on it needs no spanning tree.
    """
    return dist < r_com * _LINK_SUPERSET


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


# "strictly shorter" in the cycle test: by 1e-9 relative and 1 um, far above the rounding of
# the distances (and of the +1 m that connectivity_pairs adds to its weights)
_SHORTER, _SHORTER_ABS = 1.0 - 1e-9, 1e-6


def outside_every_tree(q: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Which pairs (i, j) no minimum spanning forest of the threshold graph can contain.

    By the cycle property, an edge that is the strictly longest of some cycle belongs to no
    minimum spanning tree (forest), whatever the tie-breaking. The test looks at triangles:
    (i, j) is out when some vessel k has |q_ik| and |q_kj| both shorter than |q_ij| by a
    relative 1e-9 and 1 um (for an edge (i, j) both are then edges too, and rounding cannot
    matter; a pair that is no edge is in no tree anyway). It is one-sided: False says
    nothing.

    Parameters
    ----------
    q : array (N, 2)
        Positions [m].
    i, j : int arrays (F,)
        The pairs.

    Returns
    -------
    array (F,) of bool
    """
    dist = pairwise_distances(q)
    d_ij = dist[i, j][:, None] * _SHORTER - _SHORTER_ABS
    return np.any((dist[i] < d_ij) & (dist[j] < d_ij), axis=1)


def polygon_projection(
    u: np.ndarray, normals: np.ndarray, bound: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Euclidean projection of each u_i onto the regular polygon {v : n_m . v <= c_i}.

    Parameters
    ----------
    u : array (N, 2)
        Points to project.
    normals : array (M, 2)
        Outward unit normals of a regular M-gon centred at 0, n_m at angle 2 pi m / M (as
        :func:`~safeswarm.filters.barriers.input_polygon` gives them).
    bound : array (N,)
        Apothems c_i > 0 (U_max,i cos(pi / M) for the inscribed input polygon).

    Returns
    -------
    u_hat : array (N, 2)
        Pi(u_i) = argmin { |v - u_i| : n_m . v <= c_i for all m }; u_i itself (bit for bit)
        where it lies inside.
    multipliers : array (N, M)
        The projection's KKT multipliers mu_im >= 0: u_i - Pi(u_i) = sum_m mu_im n_m, non-zero
        only on the active sides (one side: an edge; two adjacent sides: a vertex).

    Notes
    -----
    With m* = argmax_m n_m . u (the side whose normal is nearest u in angle) and the tangent
    t = (-n_m*,y, n_m*,x), a point outside projects onto the segment of side m*:
    Pi(u) = c n_m* + clip(t . u, -h, h) t with half-length h = c tan(pi / M); a clipped t . u
    means the vertex between side m* and its neighbour m* + sign(t . u).
    """
    u = np.asarray(u, dtype=float)
    n_sides = normals.shape[0]
    rows = np.arange(u.shape[0])
    along = u @ normals.T  # (N, M): n_m . u
    side = np.argmax(along, axis=1)
    nrm = normals[side]
    tan = np.column_stack([-nrm[:, 1], nrm[:, 0]])
    a = along[rows, side]
    b = np.einsum("nc,nc->n", tan, u)
    half = bound * np.tan(np.pi / n_sides)
    outside = a > bound
    b_clip = np.clip(b, -half, half)
    on_poly = bound[:, None] * nrm + b_clip[:, None] * tan
    u_hat = np.where(outside[:, None], on_poly, u)
    mult = np.zeros((u.shape[0], n_sides))
    turn = np.where(b > half, 1, np.where(b < -half, -1, 0))
    edge = outside & (turn == 0)
    mult[rows[edge], side[edge]] = a[edge] - bound[edge]
    corner = outside & (turn != 0)
    if np.any(corner):
        # u - v = alpha n_m* + beta n_m', m' the neighbour: Cramer's rule on the 2 x 2 system
        other = (side + turn) % n_sides
        d = (u - u_hat)[corner]
        n1, n2 = nrm[corner], normals[other[corner]]
        det = n1[:, 0] * n2[:, 1] - n1[:, 1] * n2[:, 0]
        mult[rows[corner], side[corner]] = (d[:, 0] * n2[:, 1] - d[:, 1] * n2[:, 0]) / det
        mult[rows[corner], other[corner]] = (n1[:, 0] * d[:, 1] - n1[:, 1] * d[:, 0]) / det
    return u_hat, mult
