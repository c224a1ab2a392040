"""The MPC filter's linearised QP, assembled directly as sparse matrices and solved by OSQP.

The fast path of :class:`~safeswarm.filters.mpc.MPCFilter` (``solver="osqp"``) solves, over
H steps, the vessels V that a pair row couples and the slots p with a row, in the variables
z = (u, e, s) (u_k,a and e_k,a for a in V step-major, (k |V| + a) 2 + c, then s_p)

    min  1/2 z^T P z + q^T z,   P = diag(2 w_k on u_k, 0 on e, 2 on s),
                                q = (-2 w_k u_perf on u_k, 0 on e, w_s on s)
    s.t. e_k - e_{k-1} - u_k = -u^_k                           dynamics (e_{-1} = 0)
         normal_pk . (e_i,k - e_j,k) + s_p >= -offset_pk       kept pair rows (i, j) = pair p
         n_m . u_k,a <= U_a cos(pi / M)                        input polygon
         s_p >= 0,

with w_0 = 1, w_k = ``later_weight`` (k >= 1), u^ the nominal controls and the normals and
offsets of :func:`~safeswarm.filters.mpc_rows.slot_geometry`. It is the QP of the
CasADi formulation (:meth:`~safeswarm.filters.mpc.MPCFilter._build`, the rows in the same
order) less what cannot change its optimum:

- the rows of unused slots (open bounds) and their slacks (0 at the optimum);
- the box |u_x|, |u_y| <= U_max, which holds inside the polygon;
- the pair rows that every feasible point satisfies (:func:`binding_rows`): inside the
  polygon |u| <= U, and so is the nominal (a speed-clipped plan, or u_perf), hence
  |e_k,i| <= sum_{m<=k} |u_m,i - u^_m,i| <= 2 (k + 1) U_i and a row with
  offset_pk >= |normal_pk| 2 (k + 1) (U_i + U_j) holds whatever the plan; a slot left
  without rows goes with its slack;
- the vessels that no kept row touches: their cost and constraints are their own, and
  their minimiser, u_k = Pi(u_perf) at every step (the polygon projection), is set by the
  filter without the solver (with ``later_weight`` = 0 the cost leaves their later steps
  free, and this is one of the minimisers).

Removing rows that hold on the whole feasible set leaves the feasible set, hence the
optimum, as it was. The pattern changes whenever the slots' pairs or the kept rows do, so
OSQP is set up afresh for every solve (:class:`OSQPConic`), warm-started from the shifted
plan and the multipliers of the last optimum (:class:`PlanDuals`; without them OSQP takes
about 7 times the iterations on the demo mission). Updating the values of an unchanged
pattern instead would save about 0.5 ms of a 2 ms solve at N = 30, but would carry OSQP's
own state (its adapted step size) from step to step and through ``reset``.

OSQP runs with the step size rho = :data:`RHO` and relaxation alpha = :data:`ALPHA` (OSQP's
defaults are 0.1 and 1.6): the variables are speeds of about U_max = 0.1 m/s, and on 24 QPs of
stressed fleets (N = 30 to 1000, every link row binding; benchmarks/README.md, "The MPC's OSQP
settings") these took 3275 ADMM iterations in all against 6600, and their polishing failed on
3 against 8 (where it fails, the plan is OSQP's eps-accurate iterate).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import osqp
import scipy.sparse as sp

__all__ = [
    "ALPHA",
    "RHO",
    "LinearQP",
    "OSQPConic",
    "PlanDuals",
    "QPSettings",
    "assemble_qp",
    "binding_rows",
    "fleet_duals",
    "separable_duals",
    "slot_keys",
    "solve_direct",
    "warm_duals",
]

#: OSQP's initial ADMM step size rho for the filter's QPs (module notes).
RHO = 0.01
#: OSQP's relaxation parameter alpha for the filter's QPs (module notes).
ALPHA = 1.8

# relative margin of the redundancy test, far above the rounding of offsets and bounds
_REACH_MARGIN = 1.0 + 1e-6


class LinearQP(NamedTuple):
    """The QP min 1/2 z^T P z + q^T z s.t. l <= A z <= u and what its variables stand for.

    Attributes
    ----------
    P : sparse (n_z, n_z)
        Upper triangle (diagonal) of the Hessian.
    q : array (n_z,)
    A : sparse (m, n_z)
        Rows: dynamics (2 H |V|), kept pair rows (in the order of ``rows``), input polygon
        ((k M + m) |V| + a), slacks s_p >= 0.
    lower, upper : arrays (m,)
        The bounds l and u (+-inf where open).
    vessels : int array (V,)
        Fleet indices of the vessels in z, sorted.
    pairs : int array (S, 2)
        Fleet indices (i, j) of the slots with a slack in z.
    rows : int array (R, 2)
        (step k, slot p) of each kept pair row, step-major.
    """

    P: sp.csc_matrix
    q: np.ndarray
    A: sp.csc_matrix
    lower: np.ndarray
    upper: np.ndarray
    vessels: np.ndarray
    pairs: np.ndarray
    rows: np.ndarray


class PlanDuals(NamedTuple):
    """Multipliers of the last optimum over the whole fleet, in OSQP's convention.

    P z + q + A^T y = 0, y > 0 on an active upper bound and < 0 on an active lower one;
    vessels outside the QP carry the multipliers of their own optimum (see
    :func:`separable_duals`).

    Attributes
    ----------
    dynamics : array (H, N, 2)
    inputs : array (H, M, N)
        Of the polygon rows n_m . u_k,i <= U_i cos(pi / M).
    pairs : int array (S,)
        Keys 2 (i N + j) + (1 for a link slot, 0 for a collision slot) of the slots that had
        a slack, sorted (a pair can hold both).
    rows : array (H, S)
        Of their pair rows (0 where a row was dropped).
    slacks : array (S,)
        Of s_p >= 0.
    """

    dynamics: np.ndarray
    inputs: np.ndarray
    pairs: np.ndarray
    rows: np.ndarray
    slacks: np.ndarray


class QPSettings(NamedTuple):
    """What the QP takes from the filter's settings: its weights and input polygon.

    Attributes
    ----------
    weights : array (H,)
        w_k of |u_k - u_perf|^2.
    slack_weight : float
        w_s.
    normals : array (M, 2)
        The input polygon's outward unit normals.
    apothem : float
        cos(pi / M).
    """

    weights: np.ndarray
    slack_weight: float
    normals: np.ndarray
    apothem: float


def binding_rows(normal: np.ndarray, offset: np.ndarray, u_sum: np.ndarray) -> np.ndarray:
    """Which pair rows some feasible plan could violate: (H, K) bool.

    Row (k, p) reads normal_pk . (e_i,k - e_j,k) + offset_pk + s_p >= 0 with s_p >= 0 and
    |e_i,k - e_j,k| <= 2 (k + 1) (U_i + U_j) on the feasible set (module notes); it holds
    there whenever offset_pk >= |normal_pk| 2 (k + 1) (U_i + U_j) (with a relative 1e-6),
    and is kept otherwise.

    Parameters
    ----------
    normal : array (H, K, 2)
    offset : array (H, K)
    u_sum : array (K,)
        U_i + U_j of each slot's pair [m/s].
    """
    h = normal.shape[0]
    reach = 2.0 * np.arange(1, h + 1)[:, None] * u_sum[None, :]
    return offset < np.hypot(normal[..., 0], normal[..., 1]) * reach * _REACH_MARGIN


def assemble_qp(
    vessels: np.ndarray,
    pairs: np.ndarray,
    normal: np.ndarray,
    offset: np.ndarray,
    keep: np.ndarray,
    u_perf: np.ndarray,
    u_nom: np.ndarray,
    u_max: np.ndarray,
    settings: QPSettings,
) -> LinearQP:
    """The QP of the module notes for the given vessels, slots and kept rows.

    Parameters
    ----------
    vessels : int array (V,)
        Sorted fleet indices; every pair's vessels among them.
    pairs : int array (S, 2)
        The slots' pairs (i, j) [fleet indices], each with a slack.
    normal, offset : arrays (H, S, 2), (H, S)
        The linear pair rows normal . (e_i - e_j) + offset + s >= 0.
    keep : bool array (H, S)
        Which of them enter.
    u_perf : array (N, 2)
    u_nom : array (H, N, 2)
        Nominal controls u^_k [m/s].
    u_max : array (N,)
    settings : QPSettings
        The step weights, slack weight and input polygon.
    """
    weights, slack_weight, normals, apothem = settings
    h, m = weights.size, normals.shape[0]
    nv, ns = vessels.size, pairs.shape[0]
    n_u = 2 * h * nv
    step, slot = np.nonzero(keep)  # row-major: step-major kept rows
    n_pair = step.size
    # columns: u (k nv + a) 2 + c, e = n_u + the same, s_p = 2 n_u + p
    u_col = np.arange(n_u).reshape(h, nv, 2)
    e_col = u_col + n_u
    # dynamics rows e_k - e_{k-1} - u_k = -u^_k
    dyn = np.arange(n_u)
    r_dyn = [dyn, dyn, dyn[2 * nv :]]
    c_dyn = [e_col.ravel(), u_col.ravel(), e_col[:-1].ravel()]
    v_dyn = [np.ones(n_u), -np.ones(n_u), -np.ones(n_u - 2 * nv)]
    # pair rows: +-normal on e_i,k and e_j,k, 1 on s_p
    local = np.searchsorted(vessels, pairs)  # (S, 2)
    r_p = n_u + np.arange(n_pair)
    nrm = normal[step, slot]  # (R, 2)
    ci, cj = e_col[step, local[slot, 0]], e_col[step, local[slot, 1]]  # (R, 2)
    r_pair = [np.repeat(r_p, 2), np.repeat(r_p, 2), r_p]
    c_pair = [ci.ravel(), cj.ravel(), 2 * n_u + slot]
    v_pair = [nrm.ravel(), -nrm.ravel(), np.ones(n_pair)]
    # input rows (k M + m) nv + a: n_m . u_k,a
    first_in = n_u + n_pair
    r_in = first_in + np.arange(h * m * nv)
    cols_in = np.broadcast_to(u_col[:, None], (h, m, nv, 2))
    vals_in = np.broadcast_to(normals[None, :, None, :], (h, m, nv, 2))
    # slack rows s_p >= 0
    first_s = first_in + h * m * nv
    rows = np.concatenate([*r_dyn, *r_pair, np.repeat(r_in, 2), first_s + np.arange(ns)])
    cols = np.concatenate([*c_dyn, *c_pair, cols_in.ravel(), 2 * n_u + np.arange(ns)])
    vals = np.concatenate([*v_dyn, *v_pair, vals_in.ravel(), np.ones(ns)])
    n_z, n_rows = 2 * n_u + ns, first_s + ns
    a = sp.csc_matrix((vals, (rows, cols)), shape=(n_rows, n_z))
    w_u = np.repeat(weights, 2 * nv)
    diag = np.concatenate([2.0 * w_u, np.zeros(n_u), np.full(ns, 2.0)])
    p = sp.csc_matrix((diag, (np.arange(n_z), np.arange(n_z))), shape=(n_z, n_z))
    lin = np.concatenate(
        [-w_u * np.tile(2.0 * u_perf[vessels].ravel(), h), np.zeros(n_u), np.full(ns, slack_weight)]
    )
    bound_in = np.tile(u_max[vessels] * apothem, h * m)
    dyn_rhs = -u_nom[:, vessels].ravel()
    lower = np.concatenate(
        [dyn_rhs, -offset[step, slot], np.full(h * m * nv, -np.inf), np.zeros(ns)]
    )
    upper = np.concatenate([dyn_rhs, np.full(n_pair, np.inf), bound_in, np.full(ns, np.inf)])
    return LinearQP(p, lin, a, lower, upper, vessels, pairs, np.column_stack([step, slot]))


def warm_duals(
    last: PlanDuals | None, qp: LinearQP, keys: np.ndarray, slack_weight: float
) -> np.ndarray | None:
    """Dual warm start for ``qp`` from the multipliers ``last`` of the last optimum.

    The QP's vessels' dynamics and polygon rows as they were; the pair rows and slacks of
    the slots (``keys``, :class:`PlanDuals`) that had them, the others 0 and -w_s (their
    values at an optimum where the row does not bind); None without a last optimum.
    """
    if last is None:
        return None
    pos = np.searchsorted(last.pairs, keys)
    found = np.zeros(keys.size, dtype=bool)
    inside = pos < last.pairs.size
    found[inside] = last.pairs[pos[inside]] == keys[inside]
    step, slot = qp.rows.T
    rows = np.zeros(step.size)
    hit = found[slot]
    rows[hit] = last.rows[step[hit], pos[slot[hit]]]
    slacks = np.full(keys.size, -slack_weight)
    slacks[found] = last.slacks[pos[found]]
    v = qp.vessels
    return np.concatenate([last.dynamics[:, v].ravel(), rows, last.inputs[:, :, v].ravel(), slacks])


def fleet_duals(qp: LinearQP, keys: np.ndarray, y: np.ndarray, outside: PlanDuals) -> PlanDuals:
    """The fleet's multipliers after a solve of ``qp`` (slots ``keys``).

    OSQP's ``y`` for the QP's rows, those of ``outside`` (the separable optimum) for the
    other vessels.
    """
    h, nv = outside.dynamics.shape[0], qp.vessels.size
    m = outside.inputs.shape[1]
    n_dyn, n_rows = 2 * h * nv, qp.rows.shape[0]
    first_in = n_dyn + n_rows
    dynamics = outside.dynamics.copy()
    dynamics[:, qp.vessels] = y[:n_dyn].reshape(h, nv, 2)
    inputs = outside.inputs.copy()
    inputs[:, :, qp.vessels] = y[first_in : first_in + h * m * nv].reshape(h, m, nv)
    rows = np.zeros((h, keys.size))
    rows[qp.rows[:, 0], qp.rows[:, 1]] = y[n_dyn:first_in]
    order = np.argsort(keys)
    slacks = y[first_in + h * m * nv :]
    return PlanDuals(dynamics, inputs, keys[order], rows[:, order], slacks[order])


def separable_duals(weights: np.ndarray, mult: np.ndarray) -> PlanDuals:
    """The QP's multipliers (OSQP's convention) at the separable optimum u_k = u^ = Pi(u_perf).

    There s = 0 and no pair row binds; ``weights`` are the step weights w_k (H,) and
    ``mult`` (N, M) the projection's multipliers
    (:func:`~safeswarm.filters.barriers.polygon_projection`).

    Stationarity P z + q + A^T y = 0: the e-columns give equal dynamics multipliers at
    every step and the last one is 0, so all are 0; each slack has w_s + y_s = 0 (no pair
    row is stored: their multipliers are 0); each u_k,i has 2 w_k (u^_i - u_perf,i) +
    sum_m nu_kmi n_m = 0, so the polygon rows carry nu_kmi = 2 w_k mu_im (w_0 = 1,
    w_k = ``later_weight``, mu the projection's multipliers).
    """
    n, h = mult.shape[0], weights.size
    nu = 2.0 * weights[:, None, None] * mult.T[None]  # (H, M, N)
    empty = np.zeros(0, dtype=np.int64)
    return PlanDuals(np.zeros((h, n, 2)), nu, empty, np.zeros((h, 0)), np.zeros(0))


def slot_keys(used: np.ndarray, pairs: np.ndarray, n: int, k_coll: int) -> np.ndarray:
    """Keys 2 (i N + j) + (1 for a link slot) of the slots ``used`` with pairs ``pairs``.

    A pair can hold a collision and a link slot at once (slots from ``k_coll`` on are
    links).
    """
    return 2 * (pairs[:, 0].astype(np.int64) * n + pairs[:, 1]) + (used >= k_coll)


def solve_direct(
    conic: OSQPConic,
    slots: np.ndarray,
    active: np.ndarray,
    normal: np.ndarray,
    offset: np.ndarray,
    k_coll: int,
    plan: np.ndarray,
    mult: np.ndarray,
    last: PlanDuals | None,
    u_perf: np.ndarray,
    u_nom: np.ndarray,
    u_max: np.ndarray,
    settings: QPSettings,
) -> tuple[np.ndarray, PlanDuals, dict]:
    """Solve the QP of the module notes for the bound slots, in place of the separable optimum.

    The kept rows are those of the slots in use (``active``) that some feasible plan could
    violate (:func:`binding_rows`); the vessels they touch are the QP's, the others keep
    their own optimum u_k = Pi(u_perf), given in ``plan`` (H, N, 2), and its multipliers
    (:func:`separable_duals` of the projection's ``mult``). Warm start: the nominal plan
    ``u_nom`` with e = 0, s = 0, and the multipliers ``last`` of the last optimum
    (:func:`warm_duals`).

    Returns
    -------
    (slack, duals, stats)
        The slots' slacks (K,) (0 without rows), the fleet's multipliers and the solver's
        stats (``success``, ``return_status``, ``iter_count``; "solved" in 0 iterations when
        no row is kept). ``plan`` holds the QP's controls of its vessels after a success.
    """
    h = settings.weights.size
    duals = separable_duals(settings.weights, mult)
    used = np.flatnonzero(active)
    pairs = slots[used]
    keep = binding_rows(normal[:, used], offset[:, used], u_max[pairs[:, 0]] + u_max[pairs[:, 1]])
    with_rows = keep.any(axis=0)
    used, pairs, keep = used[with_rows], pairs[with_rows], keep[:, with_rows]
    slack = np.zeros(slots.shape[0])
    vessels = np.unique(pairs)
    if not vessels.size:  # no row couples anything: the separable optimum
        return slack, duals, {"success": True, "return_status": "solved", "iter_count": 0}
    qp = assemble_qp(vessels, pairs, normal[:, used], offset[:, used], keep, u_perf, u_nom,
                     u_max, settings)  # fmt: skip
    keys = slot_keys(used, pairs, plan.shape[1], k_coll)
    n_u = 2 * h * vessels.size
    x0 = np.concatenate([u_nom[:, vessels].ravel(), np.zeros(n_u + used.size)])
    y0 = warm_duals(last, qp, keys, settings.slack_weight)
    sol = conic(qp=qp, x0=x0, y0=y0)
    stats = conic.stats()
    if not stats.get("success", False):
        return slack, duals, stats
    z = sol["x"]
    plan[:, vessels] = z[:n_u].reshape(h, vessels.size, 2)
    slack[used] = z[2 * n_u :]
    return slack, fleet_duals(qp, keys, sol["y"], duals), stats


class OSQPConic:
    """OSQP on one :class:`LinearQP` per call, set up afresh and warm-started.

    Called with keywords ``qp``, ``x0`` and ``y0``, it returns ``{"x", "y"}`` (None when
    OSQP gave none); :meth:`stats` tells whether the last solve succeeded (OSQP's status
    "solved"), its status text and iterations, as CasADi's solvers do.

    Parameters
    ----------
    eps : float
        Absolute and relative tolerance.
    max_iter : int
        Iteration limit (ADMM, then solution polishing).
    """

    def __init__(self, eps: float, max_iter: int = 20000) -> None:
        self.settings = {
            "verbose": False,
            "eps_abs": eps,
            "eps_rel": eps,
            "rho": RHO,
            "alpha": ALPHA,
            "polishing": True,
            "max_iter": max_iter,
            "warm_starting": True,
        }
        self._stats: dict = {}

    def __call__(self, *, qp: LinearQP, x0: np.ndarray, y0: np.ndarray | None) -> dict:
        """OSQP on ``qp`` from ``x0`` and the duals ``y0`` (None: no dual start): ``{"x", "y"}``."""
        solver = osqp.OSQP(algebra="builtin")  # named: no search for other algebras' modules
        solver.setup(qp.P, qp.q, qp.A, qp.lower, qp.upper, **self.settings)
        solver.warm_start(x=x0, y=y0)
        res = solver.solve(raise_error=False)
        self._stats = {
            "success": res.info.status_val == osqp.SolverStatus.OSQP_SOLVED and res.x is not None,
            "return_status": res.info.status,
            "iter_count": int(res.info.iter),
        }
        return {"x": res.x, "y": res.y}

    def stats(self) -> dict:
        """``success``, ``return_status`` and ``iter_count`` of the last call."""
        return dict(self._stats)
