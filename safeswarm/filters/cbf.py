"""A discrete-time control-barrier-function QP safety filter (OSQP).

Every step the filter solves, over the fleet's controls u (N, 2) and one slack per barrier row,

    min  sum_i |u_i - u_perf,i|^2 + w sum_k s_k
    s.t. a_k . u + s_k >= b_k,  s_k >= 0           (barrier rows, normalised: |a_k| = 1)
         n_m . u_i <= U_max,i cos(pi / M)           (inscribed M-gon for |u_i| <= U_max,i)

with the barriers of a one-step prediction under the FORECAST current v^ (the filter sees
only the forecast): p_ij = q_ij + dt (v^_i - v^_j), and h(q_{k+1}) >= (1 - gamma) h(q_k):

- collision, every pair, h = |q_ij|^2 - r_c^2 (r_c = R_coll + collision_margin):
  |p|^2 + 2 dt p . u_ij >= r_c^2 + (1 - gamma) h — conservative, since the dropped term
  dt^2 |u_ij|^2 is >= 0;
- connectivity, on the chosen links (default: a minimum spanning tree of the communication
  graph), h = R_c^2 - |q_ij|^2 (R_c = R_com - connectivity_margin):
  R_c^2 - |p|^2 - 2 dt p . u_ij - dt^2 (U_i + U_j)^2 >= (1 - gamma) h — conservative, the
  quadratic term bounded by its largest value;
- or (``edges="lambda2"``) one row on the smooth algebraic connectivity,
  lambda_2 + dt grad lambda_2 . (v^ + u) >= lambda_min + (1 - gamma) (lambda_2 - lambda_min).

A row that no admissible control can violate is switched off (lower bound -inf). The QP's
sparsity is fixed (rows for all N (N-1)/2 pairs), so OSQP is set up once per fleet size and
then only updated and warm-started. Status per vessel: ok; relaxed where a slack of a row
involving it is positive; failed when OSQP does not report "solved" — then the fallback
filter (LISIC by default, started afresh from the threshold graph) gives the control.

Inactive steps (``skip_inactive=True``, the default) are answered without OSQP. Without the
barrier rows the problem separates per vessel and its unique optimum is u^ = (Pi_i(u_perf,i))
with s = 0, Pi_i the Euclidean projection onto vessel i's input polygon (the slacks cost
w s >= 0 and appear nowhere else). The full problem has a smaller feasible set, so when u^
satisfies every barrier row with zero slack,

    a_k . u^ >= b_k   for every row k that is switched on,

(u^, 0) is feasible for it and optimal for a relaxation of it, hence its unique optimum; the
filter then returns u^ directly (see :meth:`CBFQP.nominal_optimal`). The test is exact (no
tolerance): a step where any barrier row binds at u^ is solved as before. Connectivity rows
are first checked on all threshold-graph edges, so that the spanning tree (a large part of
a step's cost) is only computed when an edge whose row fails might be one of its links.
"""

from __future__ import annotations

import numpy as np
import osqp
import scipy.sparse as sp

from safeswarm.config import SwarmParams
from safeswarm.filters.barriers import (
    all_pairs,
    connectivity_pairs,
    input_polygon,
    outside_every_tree,
    polygon_projection,
    smooth_fiedler,
)
from safeswarm.filters.base import FilterOutput, FilterStatus, Observation, SafetyFilter
from safeswarm.filters.lisic import LISIC

__all__ = ["CBFQP"]

_SLACK_TOL = 1e-5  # [m/s]: a normalised row violated by more than this counts as relaxed
_MAX_DEMAND = 10.0  # [m/s]: cap on a normalised row's lower bound (>> sqrt(2) U_max)
# the threshold-graph edges are recomputed here with a margin of 1e-9 R_com, so that rounding
# can never leave a protected link (an edge d < R_com, see connectivity_pairs) out of the
# superset that the cheap test checks before a spanning tree is computed
_LINK_SUPERSET = 1.0 + 1e-9


class CBFQP(SafetyFilter):
    """Control-barrier-function QP safety filter.

    Parameters
    ----------
    params : SwarmParams
        R_com, R_coll and U_max.
    dt : float
        Prediction step [s] of the discrete-time barriers (the control period).
    gamma : float
        Barrier decay rate in (0, 1]: h_{k+1} >= (1 - gamma) h_k.
    collision_margin, connectivity_margin : float
        Safety margins [m] added to R_coll and taken from R_com.
    edges : {"mst", "all", "lambda2"}
        Which links to protect (see :func:`~safeswarm.filters.barriers.connectivity_pairs`).
    lambda_min : float
        Lower bound of the smooth lambda_2 for ``edges="lambda2"``.
    slack_weight : float
        Linear penalty w on each normalised slack [per m/s] (large: an exact penalty).
    polygon_sides : int
        Sides M >= 8 of the inscribed input polygon.
    fallback : SafetyFilter, optional
        Used when OSQP fails (default: LISIC with the same parameters).
    eps, max_iter : float, int
        OSQP absolute and relative tolerances and iteration limit.
    skip_inactive : bool
        Answer a step whose barrier rows all hold at the projected performance control
        without calling OSQP (exact: see :meth:`nominal_optimal`). Default True.

    Attributes
    ----------
    skipped_steps, solved_steps : int
        Calls since the last :meth:`reset` answered by the shortcut and by OSQP.

    Notes
    -----
    ``weight`` reports the intervention |u - u_perf| / (2 U_max) in [0, 1] (1 on failure);
    ``info`` the OSQP status (``"skipped"`` for the shortcut), iterations, the largest slack,
    ``skipped`` (this call used the shortcut) and ``skipped_steps`` (the running count).
    A skipped step leaves OSQP warm-started at its exact primal-dual optimum, the iterate
    that a solve would have left (to solver tolerance), so the next solve starts alike.
    """

    name = "cbf"

    def __init__(
        self,
        params: SwarmParams,
        dt: float = 600.0,
        gamma: float = 0.5,
        collision_margin: float = 100.0,
        connectivity_margin: float = 500.0,
        edges: str = "mst",
        lambda_min: float = 0.05,
        slack_weight: float = 10.0,
        polygon_sides: int = 8,
        fallback: SafetyFilter | None = None,
        eps: float = 1e-6,
        max_iter: int = 20000,
        skip_inactive: bool = True,
    ) -> None:
        if not 0 < gamma <= 1:
            raise ValueError(f"gamma: must be in (0, 1], got {gamma!r}")
        if not dt > 0:
            raise ValueError(f"dt: must be positive, got {dt!r}")
        if edges not in ("mst", "all", "lambda2"):
            raise ValueError(f"edges: expected 'mst', 'all' or 'lambda2', got {edges!r}")
        if not 0 <= connectivity_margin < params.r_com - params.r_coll - collision_margin:
            raise ValueError(f"connectivity_margin: out of range, got {connectivity_margin!r}")
        if collision_margin < 0 or slack_weight <= 0:
            raise ValueError("collision_margin must be >= 0 and slack_weight > 0")
        self.params = params
        self.dt, self.gamma, self.edges = float(dt), float(gamma), edges
        self.r_coll = params.r_coll + collision_margin
        self.r_conn = params.r_com - connectivity_margin
        self.lambda_min = float(lambda_min)
        self.slack_weight = float(slack_weight)
        self.normals, self.apothem = input_polygon(polygon_sides)
        self.fallback = fallback if fallback is not None else LISIC(params)
        self.eps = float(eps)
        self.max_iter = int(max_iter)
        self.skip_inactive = bool(skip_inactive)
        self.skipped_steps = 0
        self.solved_steps = 0
        self._n: int | None = None
        self._lambda2_lost = False
        self._links_on = False

    # ---- structure, built once per fleet size -------------------------------------------
    def _build(self, n: int) -> None:
        iu, ju = all_pairs(n)
        n_pairs, m = iu.size, self.normals.shape[0]
        n_rows_bar = 2 * n_pairs + (1 if self.edges == "lambda2" else 0)
        n_u = 2 * n
        n_var = n_u + n_rows_bar
        r_idx, c_idx = [], []
        # barrier rows: pair rows touch u_i, u_j (x, y) and their own slack
        for block in range(2):
            r = block * n_pairs + np.arange(n_pairs)
            for c in (2 * iu, 2 * iu + 1, 2 * ju, 2 * ju + 1, n_u + r):
                r_idx.append(r)
                c_idx.append(c)
        if self.edges == "lambda2":
            r0 = 2 * n_pairs
            r_idx += [np.full(n_u, r0), np.array([r0])]
            c_idx += [np.arange(n_u), np.array([n_u + r0])]
        # input polygon rows, then slack >= 0 rows
        vessel = np.repeat(np.arange(n), m)
        poly_r = n_rows_bar + np.arange(n * m)
        r_idx += [poly_r, poly_r]
        c_idx += [2 * vessel, 2 * vessel + 1]
        slack_r = n_rows_bar + n * m + np.arange(n_rows_bar)
        r_idx.append(slack_r)
        c_idx.append(n_u + np.arange(n_rows_bar))
        r_idx, c_idx = np.concatenate(r_idx), np.concatenate(c_idx)
        n_rows = n_rows_bar + n * m + n_rows_bar
        # a CSC matrix whose data order we know: tag entries 1..nnz, read the permutation
        tagged = sp.csc_matrix(
            (np.arange(1.0, r_idx.size + 1), (r_idx, c_idx)), shape=(n_rows, n_var)
        )
        self._perm = tagged.data.astype(np.int64) - 1
        self._coo_vals = np.zeros(r_idx.size)
        self._coo_vals[n_pairs * 5 * 2 + (n_u + 1 if self.edges == "lambda2" else 0) :] = (
            np.concatenate(
                [
                    np.tile(self.normals[:, 0], n),
                    np.tile(self.normals[:, 1], n),
                    np.ones(n_rows_bar),
                ]
            )
        )
        self._a_template = tagged
        self._pairs, self._n, self._n_pairs, self._n_rows_bar = (iu, ju), n, n_pairs, n_rows_bar
        self._l = np.full(n_rows, -np.inf)
        self._u = np.full(n_rows, np.inf)
        self._l[n_rows_bar + n * m :] = 0.0
        q_vec = np.concatenate([np.zeros(n_u), np.full(n_rows_bar, self.slack_weight)])
        p_mat = sp.diags(np.concatenate([np.full(n_u, 2.0), np.zeros(n_rows_bar)])).tocsc()
        self._q = q_vec
        self._solver = osqp.OSQP()
        self._solver.setup(
            P=p_mat,
            q=q_vec,
            A=self._matrix(),
            l=self._l,
            u=self._u,
            verbose=False,
            warm_starting=True,
            polishing=True,
            eps_abs=self.eps,
            eps_rel=self.eps,
            max_iter=self.max_iter,
        )

    def _matrix(self) -> sp.csc_matrix:
        a = self._a_template.copy()
        a.data = self._coo_vals[self._perm]
        return a

    # ---- the filter ----------------------------------------------------------------------
    def reset(self, obs: Observation) -> None:
        n = obs.positions.shape[0]
        if self._n != n:
            self._build(n)
        self.skipped_steps = 0
        self.solved_steps = 0
        self.fallback.reset(obs)

    def rows(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """Dense barrier rows (K, 2N) and lower bounds (K,) at ``obs`` (-inf: switched off).

        Rows are normalised (|a_k| = 1); the QP asks a_k . u + s_k >= b_k.
        """
        self._barrier_values(obs)
        self._protect_links(np.asarray(obs.positions, dtype=float))
        nb, n_u = self._n_rows_bar, 2 * self._n
        return self._matrix()[:nb, :n_u].toarray(), self._l[:nb].copy()

    def _barrier_values(self, obs: Observation) -> None:
        """Fill the QP data at ``obs``, the connectivity rows still all switched off.

        :meth:`_protect_links` switches on the rows of the protected links; until then
        ``_conn_open`` holds every pair's connectivity bound (as if it were protected) and
        ``_maybe_linked`` the pairs that any link choice can protect (d < R_com, widened by
        a relative 1e-9 against rounding).
        """
        if obs.forecast is None:
            raise ValueError("CBFQP: the observation carries no forecast field (it predicts)")
        q = np.asarray(obs.positions, dtype=float)
        n = q.shape[0]
        if self._n != n:
            raise RuntimeError(f"CBFQP: call reset(obs) for this {n}-vessel fleet first")
        iu, ju = self._pairs
        k = self._n_pairs
        dt, gam = self.dt, self.gamma
        u_max = self.params.u_max_array(n)
        v_hat = obs.forecast.velocity(obs.t, q)
        qij = q[iu] - q[ju]
        p = qij + dt * (v_hat[iu] - v_hat[ju])
        p2 = np.einsum("kc,kc->k", p, p)
        q2 = np.einsum("kc,kc->k", qij, qij)
        pn = np.sqrt(p2)
        unit = np.divide(p, pn[:, None], out=np.zeros_like(p), where=pn[:, None] > 0)
        reach = (u_max[iu] + u_max[ju]) / np.sqrt(2.0)  # max |a . u| over admissible u
        norm = 2.0 * dt * pn * np.sqrt(2.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            b_coll = (self.r_coll**2 + (1 - gam) * (q2 - self.r_coll**2) - p2) / norm
            hc = self.r_conn**2 - q2
            b_conn = (1 - gam) * hc - self.r_conn**2 + p2 + (dt * (u_max[iu] + u_max[ju])) ** 2
            b_conn = b_conn / norm
        s2 = 1.0 / np.sqrt(2.0)
        vals = self._coo_vals
        # collision rows: +unit on u_i, -unit on u_j; connectivity rows: the opposite
        for block, sign in ((0, 1.0), (1, -1.0)):
            base = block * 5 * k
            vals[base : base + k] = sign * s2 * unit[:, 0]
            vals[base + k : base + 2 * k] = sign * s2 * unit[:, 1]
            vals[base + 2 * k : base + 3 * k] = -sign * s2 * unit[:, 0]
            vals[base + 3 * k : base + 4 * k] = -sign * s2 * unit[:, 1]
            vals[base + 4 * k : base + 5 * k] = 1.0
        active_coll = (pn > 0) & (b_coll > -reach)
        self._l[:k] = np.where(active_coll, b_coll, -np.inf)
        # a connectivity row is on where its pair is a protected link (_protect_links) and
        # the row can bind; the demand cap below is elementwise, so it is applied here too
        active_conn = (pn > 0) & (b_conn > -reach)
        self._conn_open = np.minimum(np.where(active_conn, b_conn, -np.inf), _MAX_DEMAND)
        if self.edges == "lambda2":
            self._maybe_linked = np.zeros(k, dtype=bool)
        else:
            self._maybe_linked = np.sqrt(q2) < self.params.r_com * _LINK_SUPERSET
        self._l[k : 2 * k] = -np.inf
        self._links_on = False
        if self.edges == "lambda2":
            lam, grad = smooth_fiedler(q, self.params.r_com)
            gn = np.linalg.norm(grad)
            # a disconnected smooth graph (lambda_2 = 0, a repeated eigenvalue) has no usable
            # gradient: the barrier is already violated and cannot be enforced this step
            self._lambda2_lost = lam <= 1e-9 or gn <= 1e-12
            if self._lambda2_lost:
                vals[10 * k : 10 * k + 2 * n] = 0.0
                self._l[2 * k] = -np.inf
            else:
                vals[10 * k : 10 * k + 2 * n] = grad.ravel() / gn
                rhs = -gam * (lam - self.lambda_min) / dt - np.sum(grad * v_hat)
                self._l[2 * k] = rhs / gn
            vals[10 * k + 2 * n] = 1.0
        # a row can ask for at most what no control gives (|a . u| <= sqrt(2) U_max): bounding
        # the demand keeps the QP data finite without changing which rows need slack
        np.minimum(self._l[: self._n_rows_bar], _MAX_DEMAND, out=self._l[: self._n_rows_bar])

    def _protect_links(self, q: np.ndarray) -> None:
        """Switch on the connectivity rows of the links chosen by ``edges`` (a spanning tree
        by default); a subset of the threshold-graph edges, hence of ``_maybe_linked``."""
        k = self._n_pairs
        links = connectivity_pairs(q, self.params.r_com, self.edges)
        self._l[k : 2 * k] = np.where(links, self._conn_open, -np.inf)
        self._links_on = True

    def _row_values(self, u: np.ndarray) -> np.ndarray:
        """a_k . u for every barrier row k (n_rows_bar,), read from the QP's own matrix data."""
        k, n = self._n_pairs, self._n
        iu, ju = self._pairs
        vals = self._coo_vals
        out = np.empty(self._n_rows_bar)
        for block in range(2):
            c = vals[block * 5 * k : (block * 5 + 4) * k].reshape(4, k)
            out[block * k : (block + 1) * k] = (
                c[0] * u[iu, 0] + c[1] * u[iu, 1] + c[2] * u[ju, 0] + c[3] * u[ju, 1]
            )
        if self.edges == "lambda2":
            out[2 * k] = vals[10 * k : 10 * k + 2 * n] @ u.ravel()
        return out

    def nominal_optimal(
        self, q: np.ndarray, u_perf: np.ndarray, u_max: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """The QP's optimum when no barrier row binds, else None (call after the data fill).

        Dropping the barrier rows leaves min sum_i |u_i - u_perf,i|^2 + w sum_k s_k over the
        input polygons and s >= 0, whose unique minimiser is s = 0, u^_i = Pi_i(u_perf,i)
        (:func:`polygon_projection`). If every switched-on row holds there,

            a_k . u^ >= b_k   (b_k = -inf for a row that is off),

        then (u^, 0) is feasible for the QP and minimises a relaxation of it, so it is the
        QP's unique optimum. Collision (and lambda_2) rows are checked first; connectivity
        rows on every pair that any link choice could protect next. For ``edges="mst"``,
        pairs whose row fails there but which no spanning tree can contain
        (:func:`outside_every_tree`) do not count; only if some other pair fails is the
        spanning tree computed and its own rows checked.

        Returns
        -------
        (u_hat, multipliers) or None
            u^ (N, 2) and the polygon multipliers (N, M) of the projection (see
            :func:`polygon_projection`), from which the optimal duals follow.
        """
        k = self._n_pairs
        u_hat, mult = polygon_projection(u_perf, self.normals, u_max * self.apothem)
        a_u = self._row_values(u_hat)
        if not np.all(a_u[:k] >= self._l[:k]):
            return None
        if self.edges == "lambda2" and not a_u[2 * k] >= self._l[2 * k]:
            return None
        conn = a_u[k : 2 * k]
        failing = np.flatnonzero(self._maybe_linked & ~(conn >= self._conn_open))
        if failing.size == 0:
            return u_hat, mult
        iu, ju = self._pairs
        if self.edges == "mst" and np.all(outside_every_tree(q, iu[failing], ju[failing])):
            return u_hat, mult
        self._protect_links(q)
        if np.all(conn >= self._l[k : 2 * k]):
            return u_hat, mult
        return None

    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
        self._barrier_values(obs)
        q = np.asarray(obs.positions, dtype=float)
        n = self._n
        u_perf = np.asarray(u_perf, dtype=float)
        u_max = self.params.u_max_array(n)
        m = self.normals.shape[0]
        nb = self._n_rows_bar
        self._u[nb : nb + n * m] = np.repeat(u_max * self.apothem, m)
        self._q[: 2 * n] = -2.0 * u_perf.ravel()
        # the link choice only switches connectivity rows between -inf and finite bounds, so
        # the data check does not depend on it; _coo_vals holds the matrix entries permuted
        if not (
            np.all(np.isfinite(self._coo_vals))
            and np.all(np.isfinite(self._q))
            and np.all(self._l <= self._u)
        ):
            return self._fail(obs, u_perf, "invalid QP data (non-finite or l > u)")
        if self.skip_inactive:
            optimum = self.nominal_optimal(q, u_perf, u_max)
            if optimum is not None:
                return self._skipped(u_perf, u_max, *optimum)
        if not self._links_on:
            self._protect_links(q)
        self.solved_steps += 1
        ax = self._coo_vals[self._perm]
        self._solver.update(q=self._q, l=self._l, u=self._u, Ax=ax)
        res = self._solver.solve(raise_error=False)
        if res.info.status_val != osqp.SolverStatus.OSQP_SOLVED or res.x is None:
            return self._fail(obs, u_perf, res.info.status)
        u = res.x[: 2 * n].reshape(n, 2)
        speed = np.hypot(u[:, 0], u[:, 1])  # inside the polygon up to solver tolerance
        u *= np.minimum(1.0, u_max / np.maximum(speed, 1e-300))[:, None]
        slack = res.x[2 * n :]
        relaxed = np.zeros(n, dtype=bool)
        iu, ju = self._pairs
        k = self._n_pairs
        for block in range(2):
            hot = slack[block * k : (block + 1) * k] > _SLACK_TOL
            relaxed[iu[hot]] = True
            relaxed[ju[hot]] = True
        if self.edges == "lambda2" and (self._lambda2_lost or slack[2 * k] > _SLACK_TOL):
            relaxed[:] = True
        du = np.hypot(*(u - u_perf).T)
        return FilterOutput(
            u=u,
            weight=np.minimum(du / (2.0 * u_max), 1.0),
            status=np.where(relaxed, FilterStatus.RELAXED, FilterStatus.OK).astype(np.int8),
            info={
                "solver_status": res.info.status,
                "iterations": res.info.iter,
                "max_slack": float(slack.max(initial=0.0)),
                "skipped": False,
                "skipped_steps": self.skipped_steps,
            },
        )

    def _skipped(
        self, u_perf: np.ndarray, u_max: np.ndarray, u_hat: np.ndarray, mult: np.ndarray
    ) -> FilterOutput:
        """Output of a step answered by :meth:`nominal_optimal`; warm-starts OSQP there.

        The optimal duals (OSQP: P x + q + A^T y = 0, y < 0 on active lower bounds) are
        y = 0 on the barrier rows (none binds), 2 mu on the polygon rows (mu the projection's
        multipliers: 2 (u^ - u_perf) + sum_m y_m n_m = 0) and -w on the rows s >= 0
        (w + y_k = 0 for each slack).
        """
        n, nb = self._n, self._n_rows_bar
        self.skipped_steps += 1
        y = np.zeros(self._l.size)
        y[nb : nb + mult.size] = 2.0 * mult.ravel()
        y[nb + mult.size :] = -self.slack_weight
        self._solver.warm_start(x=np.concatenate([u_hat.ravel(), np.zeros(nb)]), y=y)
        # as after a solve: the same rounding guard on |u| <= U_max (a no-op inside the
        # polygon), and a lost lambda_2 barrier could not be enforced this step
        speed = np.hypot(u_hat[:, 0], u_hat[:, 1])
        u = u_hat * np.minimum(1.0, u_max / np.maximum(speed, 1e-300))[:, None]
        relaxed = self.edges == "lambda2" and self._lambda2_lost
        du = np.hypot(*(u - u_perf).T)
        return FilterOutput(
            u=u,
            weight=np.minimum(du / (2.0 * u_max), 1.0),
            status=np.full(n, FilterStatus.RELAXED if relaxed else FilterStatus.OK, np.int8),
            info={
                "solver_status": "skipped",
                "iterations": 0,
                "max_slack": 0.0,
                "skipped": True,
                "skipped_steps": self.skipped_steps,
            },
        )

    def _fail(self, obs: Observation, u_perf: np.ndarray, reason: str) -> FilterOutput:
        """The documented fallback: the fallback filter's control, status failed for all."""
        n = self._n
        self.fallback.reset(obs)
        out = self.fallback(obs, u_perf)
        return FilterOutput(
            u=out.u,
            weight=np.ones(n),
            status=np.full(n, FilterStatus.FAILED, np.int8),
            info={
                "solver_status": reason,
                "fallback": self.fallback.name,
                "skipped": False,
                "skipped_steps": self.skipped_steps,
            },
        )
