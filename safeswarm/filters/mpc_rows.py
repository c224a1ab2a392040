"""The MPC filter's pair rows: which pairs get slots, the rows' geometry, and the row test.

:class:`~safeswarm.filters.mpc.MPCFilter` poses its pair constraints in K = K_coll + K_conn
slots, each bound to one pair (i, j) of its pair list at every step (:func:`bind_slots`): the
collision pairs that could come closer than r_c within the horizon, closest first
(:func:`near_pairs`), then the protected links. Along the nominal trajectory q^_k (k = 1..H)
with n_k = q^_i,k - q^_j,k, a plan's positions are q_k = q^_k + dt e_k, and each slot's row
at step k is, for the QP solvers, linear in the deviations e (:func:`slot_geometry`),

    normal_pk . (e_i,k - e_j,k) + offset_pk + s_p >= 0,

    collision:  normal d, offset (n_k . d - r_c) / dt, with d = n_k / |n_k|, or the current
                direction q_ij / |q_ij| where the nominal pair has crossed (n_k . q_ij <= 0):
                the halfspace r . d >= r_c lies inside |r| >= r_c, so the row is conservative
                and never pulls a pair through itself;
    link:       |r|^2 <= R_c^2 linearised at n_k: normal -n_k / |n_k|,
                offset (R_c^2 - |n_k|^2) / (2 dt |n_k|),

and, for IPOPT, the exact side (|n_k + dt (e_i,k - e_j,k)|^2 - r^2) >= 0 (side +1 and r_c for
collisions, -1 and R_c for links). :func:`rows_hold_each` evaluates these rows at a
:class:`CandidatePlan` with zero slack, the test of the filter's inactive-step shortcut:

The cost pulls every u_k towards u_perf and every slack to 0, and nothing but the pair rows
couples the steps or the vessels: without them the unique minimiser is s = 0 and
u_k = u^ := Pi(u_perf) at every step (Pi: the projection onto each vessel's input polygon,
or disc for IPOPT; the box |u_x|, |u_y| <= U_max contains both), with the deviations that
the dynamics then give, e_k = sum_{j<=k} (u^ - u^_nom,j) (the nominal u^_nom is the shifted
plan, not u_perf). If every bound pair row holds there with zero slack, this point is
feasible and optimal for a relaxation, hence the optimum (unique for ``later_weight`` > 0;
with ``later_weight`` = 0 the later steps of the plan are not determined by the cost, so the
shortcut is never taken).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = [
    "CandidatePlan",
    "bind_slots",
    "candidate_radius",
    "near_pairs",
    "rows_hold_each",
    "slot_geometry",
]


class CandidatePlan(NamedTuple):
    """A plan to test against the pair rows, as deviations from the nominal trajectory.

    Attributes
    ----------
    q : array (N, 2)
        Positions now [m].
    q_nom : array (H, N, 2)
        Nominal positions q^_k after each step [m].
    e : array (H, N, 2)
        The plan's deviations e_k = (q_k - q^_k) / dt [m/s].
    """

    q: np.ndarray
    q_nom: np.ndarray
    e: np.ndarray


def slot_geometry(
    q: np.ndarray,
    q_nom: np.ndarray,
    slots: np.ndarray,
    active: np.ndarray,
    n_coll: int,
    r_coll: float,
    r_conn: float,
    dt: float,
    exact: bool,
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """Per-slot rel (H, K, 2) = n_k and the linear rows' normal (H, K, 2) and offset (H, K).

    Normal and offset are None, None when ``exact``; slots[:n_coll] are collision rows, the
    rest links.

    Unused slots (``active`` False) get the finite rel (1, 0) (their bounds are open).
    Every entry depends on its own slot only.
    """
    rel = q_nom[:, slots[:, 0]] - q_nom[:, slots[:, 1]]  # (H, K, 2)
    rel[:, ~active] = (1.0, 0.0)
    if exact:
        return rel, None, None
    now = q[slots[:, 0]] - q[slots[:, 1]]
    now_unit = now / np.maximum(np.hypot(now[:, 0], now[:, 1]), 1e-9)[:, None]
    dist = np.maximum(np.hypot(rel[..., 0], rel[..., 1]), 1e-9)
    unit = rel / dist[..., None]
    crossed = np.einsum("hkc,kc->hk", rel, now) <= 0
    c = n_coll
    d_coll = np.where(crossed[:, :c, None], now_unit[None, :c], unit[:, :c])
    normal = np.concatenate([d_coll, -unit[:, c:]], axis=1)
    offset = np.concatenate(
        [
            (np.einsum("hkc,hkc->hk", rel[:, :c], d_coll) - r_coll) / dt,
            (r_conn**2 - dist[:, c:] ** 2) / (2 * dt * dist[:, c:]),
        ],
        axis=1,
    )
    return rel, normal, offset


def rows_hold_each(
    plan: CandidatePlan,
    pairs: tuple[np.ndarray, np.ndarray],
    near: np.ndarray,
    links: np.ndarray,
    r_coll: float,
    r_conn: float,
    dt: float,
    exact: bool,
) -> np.ndarray:
    """Per pair (``near`` then ``links``): whether its rows hold at s = 0 at every step.

    Parameters
    ----------
    plan : CandidatePlan
        Positions now, the nominal positions and the plan's deviations e_k.
    pairs : (iu, ju) int arrays (P,)
        The filter's pair list (:func:`~safeswarm.filters.barriers.all_pairs`; pruned, the
        step's candidate pairs).
    near, links : int arrays
        Indices into ``pairs`` of the collision pairs and of the links whose rows are
        checked (the slots' pairs, or a superset).
    r_coll, r_conn, dt : float
        r_c and R_c [m], the step [s].
    exact : bool
        The exact rows (IPOPT) instead of the linear ones.

    Returns
    -------
    array (len(near) + len(links),) of bool
        True for pair p = (i, j) when, at every step k, the row as posed holds with zero
        slack: normal_pk . (e_i,k - e_j,k) + offset_pk >= 0 (linear rows,
        :func:`slot_geometry`), or side_p (|n_pk + dt (e_i,k - e_j,k)|^2 - r_p^2) >= 0
        (exact rows; side +1 and r_c for collisions, -1 and R_c for links).
    """
    q, q_nom, e = plan
    iu, ju = pairs
    chosen = np.concatenate([near, links])
    if chosen.size == 0:
        return np.ones(0, dtype=bool)
    slots = np.column_stack([iu[chosen], ju[chosen]])
    active = np.ones(chosen.size, dtype=bool)
    rel, normal, offset = slot_geometry(q, q_nom, slots, active, near.size, r_coll, r_conn, dt,
                                        exact)  # fmt: skip
    de = e[:, slots[:, 0]] - e[:, slots[:, 1]]  # (H, K, 2)
    if normal is None or offset is None:  # exact: the rows themselves
        coll = np.arange(chosen.size) < near.size
        side = np.where(coll, 1.0, -1.0)
        radius2 = np.where(coll, r_coll**2, r_conn**2)
        nxt = rel + dt * de
        value = side * (nxt[..., 0] ** 2 + nxt[..., 1] ** 2 - radius2)
    else:
        value = np.einsum("hkc,hkc->hk", normal, de) + offset
    return np.all(value >= 0.0, axis=0)


def candidate_radius(
    horizon: int, dt: float, r_coll: float, r_com: float, v_max: float, u_max: float
) -> float:
    """The distance [m] within which lie all pairs that the slots can use this step.

    Along the rollout the nominal displacement q^_i,k - q_i = dt sum_{m<k} (v^_m + u^_m)
    is at most k dt (v_max + U_max) long (v_max: the largest forecast current evaluated
    along the rollout, exactly the currents used; |u^| <= U_max), so a pair's nominal
    distance stays above d - 2 H dt (v_max + U_max). A collision pair is near when its
    closest nominal distance is below r_c + 2 H dt U_max (:func:`near_pairs`), so only
    pairs with d < r_c + 2 H dt (v_max + 2 U_max) can be near; links are threshold-graph
    edges, d < R_com. The pairs within the larger of both radii (with a relative 1e-6 and
    1 m against rounding) hold every pair the full formulation would use.
    """
    hdt = horizon * dt
    r_near = (r_coll + 2.0 * hdt * (v_max + 2.0 * u_max)) * (1 + 1e-6) + 1.0
    return max(r_near, r_com * (1.0 + 1e-6))


def near_pairs(
    q_nom: np.ndarray, pairs: tuple[np.ndarray, np.ndarray], r_near: float, k_coll: int
) -> tuple[np.ndarray, int]:
    """The collision pairs (indices into ``pairs``) and how many near pairs were left out.

    A pair is near when its closest nominal distance over the horizon is below ``r_near``
    (r_c + H dt 2 U_max: it could come closer than r_c); near pairs are taken closest
    first, and beyond ``k_coll`` the farthest are left out (and counted).
    """
    iu, ju = pairs
    rel = q_nom[:, iu] - q_nom[:, ju]
    closest = np.hypot(rel[..., 0], rel[..., 1]).min(axis=0)  # (P,)
    near = np.flatnonzero(closest < r_near)
    near = near[np.argsort(closest[near], kind="stable")]
    dropped = max(near.size - k_coll, 0)
    return near[:k_coll], int(dropped)


def bind_slots(
    pairs: tuple[np.ndarray, np.ndarray],
    near: np.ndarray,
    links: np.ndarray,
    k_coll: int,
    k_conn: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Bind pairs to slots: (K, 2) vessel indices and (K,) in-use mask.

    The collision pairs ``near`` take slots 0..k_coll-1 and the links ``links`` the k_conn
    slots after, both indices into ``pairs``; unused slots point at the valid pair (0, 1).
    """
    iu, ju = pairs
    slots = np.zeros((k_coll + k_conn, 2), dtype=np.int64)
    slots[:, 1] = 1  # unused slots point at a valid pair
    active = np.zeros(slots.shape[0], dtype=bool)
    slots[: near.size] = np.column_stack([iu[near], ju[near]])
    active[: near.size] = True
    c = k_coll
    slots[c : c + links.size] = np.column_stack([iu[links], ju[links]])
    active[c : c + links.size] = True
    return slots, active
