"""The decentralised CBF-QP's rows: whom a vessel hears, its share of each pair row, its links.

For :class:`~safeswarm.filters.dcbf.DecentralisedCBF`: vessel i's QP carries, over its own
control u_i, the rows g_k . u_i + s_k >= beta_k built here from what it knows (its own
position q_i, the positions of the vessels it hears, the forecast current v^ there).

Neighbours. Vessel i hears j when j's message reached it and j is within R_com by what i
believes: N_i = {j != i : d_ij < R_com, links[i, j]}, d_ij = |q_i - q^i_j| with
q^i_j = views[i, j] (``Observation.views``; q_j without it) and links[i, j] True without
``Observation.links``. Pairs farther apart get no row: for the default r_c, gamma, dt and
U_max the collision row of a pair beyond R_com = 9 km can only bind where a forecast current
of 1.99 m/s or more flows at one of the two vessels
(:func:`~safeswarm.filters.barriers.collision_reach` < R_com below it), so in slower currents
a vessel misses no collision row that CBFQP carries.

The pair rows. For a heard pair, vessel i predicts p_ij = q_ij + dt (v^_i - v^_j) under the
forecast at its own and its belief of j's position, and takes the two normalised barrier
rows of CBFQP (:func:`~safeswarm.filters.cbf_qp.pair_bounds`, the same barriers and bounds)

    collision (every heard pair)         a . (u_i - u_j) >= b_coll,   a = p_ij / (sqrt 2 |p_ij|),
    connectivity (the protected links)  -a . (u_i - u_j) >= b_conn,

which it cannot impose alone: it does not choose u_j. The pair row is split between the two
vessels (Wang, Ames and Egerstedt, "Safety barrier certificates for collisions-free
multirobot systems", IEEE T-RO 33(3), 2017): vessel i asks of its own control only its
share sigma_ij of the rate,

    a . u_i >= sigma_ij b_coll,        -a . u_i >= sigma_ij b_conn,

assuming that vessel j does its own share sigma_ji = 1 - sigma_ij from its side (its
prediction is p_ji = -p_ij, so its row reads -a . u_j >= sigma_ji b_coll). Both shares met,
their sum is the pair row, a . (u_i - u_j) >= (sigma_ij + sigma_ji) b_coll = b_coll: the
decentralised controls keep every barrier that the centralised QP keeps, without a
coordinator. ``split="even"``: sigma_ij = 1/2 (Wang et al.'s choice); ``split="thrust"``:
sigma_ij = U_max,i / (U_max,i + U_max,j), the stronger vessel doing more. For a symmetric
pair (even split, equal U_max, mirrored performance controls a . u_perf,i = -a . u_perf,j,
no other active row) the two decentralised optima are the centralised one: the centralised
QP moves each vessel by the same amount along a, and each half asks exactly that.

The assumption is that the other vessel runs this layer on the same relative position and
meets its share. It holds without stale positions and while both solve without slack; it
fails where j's share needs slack (vessel j's status relaxed), where j falls back (status
failed), or under ``views``, where the two ends predict from different positions (then
p_ji != -p_ij and the shares need not add up). A row that no control of vessel i can violate,
sigma_ij b <= -U_max,i / sqrt 2 (|a . u_i| <= U_max,i / sqrt 2), or whose pair row no pair of
controls can violate (CBFQP's rule, b <= -(U_i + U_j) / sqrt 2), is left out; the shares of
the rows left in still add up to the pair row wherever it can bind. Each bound is capped at
10 m/s as in CBFQP, far beyond what any control gives, which keeps the data finite and
changes no optimum.

Which links are protected (``edges``), and when both ends agree:

- ``"rng"`` (default): the links of the relative neighbourhood graph of the threshold graph,
  a link (i, j) being dropped when a third vessel k that i hears is closer to both ends,
  max(d_ik, d_jk) < d_ij (1 - 1e-9) - 1e-6 m (the strict triangle test of
  :func:`~safeswarm.filters.barriers.outside_every_tree`). By the cycle property such a
  link is the strictly longest edge of the triangle (i, j, k) and lies in no minimum
  spanning tree, so the protected links contain every minimum spanning tree of the threshold
  graph: they connect it wherever it is connected, like CBFQP's ``edges="mst"``, yet each
  vessel decides them locally, in O(K^2) per vessel (K its neighbour count). Without dropped
  links the witness k is within d_ij < R_com of both ends, so both hear it, and both
  evaluate the same three distances (``np.hypot`` of exact opposites): vessel i protects
  (i, j) exactly when vessel j protects (j, i) (without stale positions). With dropped links
  (``Observation.links``) the witnesses are the vessels i hears, and whether j heard k this
  step is j's knowledge (links[j, k]), not i's: where the message between j and k was
  dropped, the triangle is not in the delivered graph and the two ends may decide
  differently. No rule that uses a witness can avoid that (the two ends share only
  links[i, j] and the pair's distance), and the one that uses none, ``"all"``,
  over-constrains: on the demo mission (:func:`~safeswarm.missions.demo_mission`, 72 h)
  ``"all"``, like CBFQP's ``edges="all"``, collides and disconnects with or without drops,
  while ``"rng"`` keeps the fleet whole as CBFQP's spanning tree does; with LinkDrop(p=0.1)
  3 % of its held pairs were protected by one end only (three seeds; ``tests/test_dcbf.py``
  checks that the ends differ only where a witness's message to one of them was dropped).
- ``"all"``: every held link (j in N_i), the analogue of CBFQP's ``edges="all"``; both ends
  agree with dropped links too (they share links[i, j] and the distance).

Where only one end protects a link, that end still asks its share of the rate, so the link
keeps half of its row. Under stale positions (``views``) each vessel judges range, witnesses
and predictions on its own beliefs (its current position, the others' old messages), so the
two ends of a pair see different distances: they may disagree on a pair whose two believed
distances straddle R_com or a witness's, and their shares need not add up to one pair row.
On the demo mission (72 h, one seed) StalePositions(k=1) left 9 % of the held pairs
protected by one end only and the fleet connected; with k=3, 26 %, and the fleet
disconnected where CBFQP, whose coordinator poses the whole problem at one set of messages,
kept it connected. The layer is made for fresh positions.

Cost: the neighbours from a k-d tree (:func:`~safeswarm.filters.barriers.pairs_within`,
O(N log N) and O(1) per pair found; with ``views`` every row views[i] is read, O(N^2), the
input's own size), O(K) rows and O(K^2) witness tests per vessel (K its neighbour count),
compiled: O(N K^2) in all.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numba import njit

from safeswarm.config import SwarmParams
from safeswarm.filters.barriers import pairs_within
from safeswarm.filters.base import Observation
from safeswarm.filters.cbf_qp import pair_bounds
from safeswarm.filters.optimising import checked_forecast, first_nonfinite
from safeswarm.ocean.base import CurrentField

__all__ = ["LocalEdges", "LocalRows", "Split", "heard_pairs", "local_rows"]

#: The choices of ``edges`` and ``split`` (module docstring).
LocalEdges = Literal["rng", "all"]
Split = Literal["even", "thrust"]

_DEMAND_CAP = 10.0  # [m/s]: cap on a row's bound (>> U_max), as CBFQP's
# the strict triangle test of barriers.outside_every_tree: shorter by 1e-9 relative and 1 um
_SHORTER, _SHORTER_ABS = 1.0 - 1e-9, 1e-6
# candidates of the k-d tree search, so that rounding cannot lose a pair with d < R_com
_RANGE_SUPERSET = 1.0 + 1e-9


def heard_pairs(
    q: np.ndarray,
    r_com: float,
    links: np.ndarray | None = None,
    views: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The directed pairs (i, j), j in N_i, that each vessel i hears, and where i believes j is.

    N_i = {j != i : |q_i - q^i_j| < R_com and links[i, j]} with q^i_j = views[i, j] (q_j
    without views) and links[i, j] True without links. The distance is ``np.hypot`` of the
    difference, so that without views d_ij and d_ji are the same number.

    Parameters
    ----------
    q : array (N, 2)
        Positions [m] (each vessel's own).
    r_com : float
        R_com [m].
    links : array (N, N) of bool, optional
        Delivered pairs (:attr:`~safeswarm.filters.base.Observation.links`).
    views : array (N, N, 2), optional
        Believed positions (:attr:`~safeswarm.filters.base.Observation.views`).

    Returns
    -------
    src, dst : int arrays (P,)
        The pairs, sorted by ``src`` then ``dst``.
    believed : array (P, 2)
        q^src_dst [m].

    Notes
    -----
    Without views the candidates come from a k-d tree
    (:func:`~safeswarm.filters.barriers.pairs_within` at R_com (1 + 1e-9)), O(N log N + P);
    with views every row views[i] is read, O(N^2) (the input's own size).
    """
    n = q.shape[0]
    if views is None:
        ci, cj = pairs_within(q, r_com * _RANGE_SUPERSET)
        rel = q[ci] - q[cj]
        keep = np.hypot(rel[:, 0], rel[:, 1]) < r_com
        if links is not None:
            keep &= links[ci, cj]
        ci, cj = ci[keep], cj[keep]
        src, dst = np.concatenate([ci, cj]), np.concatenate([cj, ci])
        order = np.lexsort((dst, src))
        src, dst = src[order], dst[order]
        return src, dst, q[dst]
    rel = q[:, None, :] - views
    heard = np.hypot(rel[..., 0], rel[..., 1]) < r_com
    heard[np.arange(n), np.arange(n)] = False
    if links is not None:
        heard &= links
    src, dst = np.nonzero(heard)  # row-major: sorted by src, then dst
    return src.astype(np.int64), dst.astype(np.int64), views[src, dst]


def _witnessed(q: np.ndarray, src: np.ndarray, believed: np.ndarray, n: int) -> np.ndarray:
    """Mask (P,): a third vessel that src hears is closer to both ends of the pair (src, dst).

    For pair k = (i, j): some k' in N_i with |q_i - q^i_k'| < t and |q^i_j - q^i_k'| < t,
    t = d_ij (1 - 1e-9) - 1e-6 m, every distance from vessel i's beliefs (``np.hypot``).
    O(sum_i |N_i|^2) = O(N K^2), compiled (:func:`_witness_kernel`).
    """
    if src.size == 0:
        return np.zeros(0, dtype=bool)
    degree = np.bincount(src, minlength=n)
    first = np.cumsum(degree) - degree
    return _witness_kernel(np.ascontiguousarray(q), np.ascontiguousarray(believed),
                           src, first, degree)  # fmt: skip


@njit(cache=True)
def _witness_kernel(q, believed, src, first, degree):  # pragma: no cover - compiled
    """The loop of :func:`_witnessed`: pairs k, then the other pairs m of the same vessel.

    ``believed`` rows first[i] .. first[i] + degree[i] - 1 are vessel i's neighbours. The
    distances are np.hypot of q_i - q^i_j, q_i - q^i_m and q^i_m - q^i_j: at the other end
    of the pair (without views) the same numbers, the differences being exact opposites.
    """
    out = np.zeros(src.size, dtype=np.bool_)
    for k in range(src.size):
        i = src[k]
        d = np.hypot(q[i, 0] - believed[k, 0], q[i, 1] - believed[k, 1])
        reach = d * _SHORTER - _SHORTER_ABS
        for m in range(first[i], first[i] + degree[i]):
            near_i = np.hypot(q[i, 0] - believed[m, 0], q[i, 1] - believed[m, 1])
            near_j = np.hypot(believed[m, 0] - believed[k, 0], believed[m, 1] - believed[k, 1])
            if near_i < reach and near_j < reach:
                out[k] = True
                break
    return out


@dataclass(frozen=True, eq=False)
class LocalRows:
    """The vessels' barrier rows at one observation (:func:`local_rows`).

    Attributes
    ----------
    src, dst : int arrays (P,)
        The heard pairs (i hears j), sorted by ``src`` then ``dst`` (:func:`heard_pairs`).
    protected : array (P,) of bool
        Vessel i protects its link to j (``edges``).
    owner : int array (R,)
        The vessel whose QP carries each switched-on row, sorted (stable: per vessel its
        collision rows, then its connectivity rows, each in the order of ``dst``).
    pair : int array (R,)
        Each row's pair (index into ``src`` / ``dst``).
    collision : array (R,) of bool
        A collision row (else a connectivity row).
    normal : array (R, 2)
        g_k: +-p_ij / (sqrt 2 |p_ij|), + for collision rows.
    bound : array (R,)
        beta_k = sigma_ij b_k [m/s], capped at 10 m/s.
    n : int
        The fleet size N.
    """

    src: np.ndarray
    dst: np.ndarray
    protected: np.ndarray
    owner: np.ndarray
    pair: np.ndarray
    collision: np.ndarray
    normal: np.ndarray
    bound: np.ndarray
    n: int

    def neighbours(self) -> np.ndarray:
        """|N_i| per vessel (N,)."""
        return np.bincount(self.src, minlength=self.n)

    def rows_per_vessel(self) -> np.ndarray:
        """R_i, the switched-on rows of each vessel's QP (N,); R_i <= 2 |N_i|."""
        return np.bincount(self.owner, minlength=self.n)

    def of(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Vessel ``i``'s rows: the normals g_k (R_i, 2) and bounds beta_k (R_i,)."""
        lo, hi = np.searchsorted(self.owner, [i, i + 1])
        return self.normal[lo:hi], self.bound[lo:hi]


def local_rows(
    obs: Observation,
    params: SwarmParams,
    *,
    dt: float,
    gamma: float,
    r_coll: float,
    r_conn: float,
    edges: LocalEdges,
    split: Split,
    name: str = "dcbf",
) -> LocalRows:
    """Every vessel's switched-on barrier rows at ``obs`` (module docstring); inputs unchecked.

    Per heard pair (i, j) (:func:`heard_pairs`), from vessel i's view: the prediction
    p_ij = q_i - q^i_j + dt (v^(t, q_i) - v^(t, q^i_j)) and the bounds b of
    :func:`~safeswarm.filters.cbf_qp.pair_bounds` (on the two points i knows), the share
    sigma_ij, and the rows a . u_i >= sigma_ij b_coll (every heard pair) and
    -a . u_i >= sigma_ij b_conn (protected links), each kept where its pair row can bind
    (CBFQP's rule) and vessel i's half can be violated (sigma_ij b > -U_max,i / sqrt 2).

    Parameters
    ----------
    obs : Observation
        Positions, forecast (required: ``ValueError`` without it, or where it is not finite,
        naming the vessel), ``links`` and ``views``.
    params : SwarmParams
        R_com and U_max.
    dt, gamma : float
        Prediction step [s] and barrier decay rate.
    r_coll, r_conn : float
        r_c = R_coll + collision margin and R_c = R_com - connectivity margin [m].
    edges, split : str
        The protected links and the shares (module docstring).
    name : str
        The filter's name, which starts the error messages.

    Returns
    -------
    LocalRows
    """
    if obs.forecast is None:
        raise ValueError(
            f"{name} at t={obs.t}: the observation carries no forecast field (it "
            "predicts the currents): pass forecast=FIELD to simulate(), or build "
            "Observation(t, positions, forecast=FIELD)"
        )
    q = np.asarray(obs.positions, dtype=float)
    n = q.shape[0]
    links = None if obs.links is None else np.asarray(obs.links, dtype=bool)
    views = None if obs.views is None else np.asarray(obs.views, dtype=float)
    src, dst, believed = heard_pairs(q, params.r_com, links, views)
    v_own = checked_forecast(name, obs, obs.t, q)
    if views is None:  # the very numbers vessel j predicts with at its own position
        v_other = v_own[dst]
    else:
        v_other = _believed_currents(name, obs.forecast, obs.t, src, dst, believed)
    u_max = params.u_max_array(n)
    p = src.size
    first, second = np.arange(p), p + np.arange(p)
    b = pair_bounds(np.vstack([q[src], believed]), np.vstack([v_own[src], v_other]),
                    np.concatenate([u_max[src], u_max[dst]]), first, second, dt,
                    gamma, r_coll, r_conn)  # fmt: skip
    if edges == "rng":
        protected = ~_witnessed(q, src, believed, n)
    else:
        protected = np.ones(p, dtype=bool)
    share = 0.5 if split == "even" else u_max[src] / (u_max[src] + u_max[dst])
    own_reach = u_max[src] / np.sqrt(2.0)  # max |a . u_i| over vessel i's disc
    # a pair at p = 0 has NaN bounds and its rows off (pair_bounds' active masks)
    beta_coll = np.minimum(share * b["b_coll"], _DEMAND_CAP)
    beta_conn = np.minimum(share * b["b_conn"], _DEMAND_CAP)
    on_coll = b["active_coll"] & (beta_coll > -own_reach)
    on_conn = protected & b["active_conn"] & (beta_conn > -own_reach)
    pair = np.concatenate([np.flatnonzero(on_coll), np.flatnonzero(on_conn)])
    order = np.argsort(src[pair], kind="stable")
    pair = pair[order]
    collision = (np.arange(pair.size) < np.count_nonzero(on_coll))[order]
    sign = np.where(collision, 1.0, -1.0) / np.sqrt(2.0)
    return LocalRows(
        src=src,
        dst=dst,
        protected=protected,
        owner=src[pair],
        pair=pair,
        collision=collision,
        normal=sign[:, None] * b["unit"][pair],
        bound=np.where(collision, beta_coll[pair], beta_conn[pair]),
        n=n,
    )


def _believed_currents(
    name: str,
    forecast: CurrentField,
    t: float,
    src: np.ndarray,
    dst: np.ndarray,
    believed: np.ndarray,
) -> np.ndarray:
    """The forecast (P, 2) [m/s] at each vessel's belief of its neighbours' positions.

    ``ValueError`` naming the vessel and the neighbour where it is not finite.
    """
    v = np.asarray(forecast.velocity(t, believed), dtype=float)
    if (k := first_nonfinite(v)) is not None:
        raise ValueError(
            f"{name} at t={t}: vessel {src[k]}: the forecast gives the non-finite "
            f"current {v[k].tolist()} at t={t} at its belief of vessel {dst[k]}'s "
            f"position {believed[k].tolist()}"
        )
    return v
