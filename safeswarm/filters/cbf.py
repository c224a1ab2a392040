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
    smooth_fiedler,
)
from safeswarm.filters.base import FilterOutput, FilterStatus, Observation, SafetyFilter
from safeswarm.filters.lisic import LISIC

__all__ = ["CBFQP"]

_SLACK_TOL = 1e-5  # [m/s]: a normalised row violated by more than this counts as relaxed
_MAX_DEMAND = 10.0  # [m/s]: cap on a normalised row's lower bound (>> sqrt(2) U_max)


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

    Notes
    -----
    ``weight`` reports the intervention |u - u_perf| / (2 U_max) in [0, 1] (1 on failure);
    ``info`` the OSQP status, iterations and the largest slack.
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
        self._n: int | None = None
        self._lambda2_lost = False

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
        self.fallback.reset(obs)

    def rows(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """Dense barrier rows (K, 2N) and lower bounds (K,) at ``obs`` (-inf: switched off).

        Rows are normalised (|a_k| = 1); the QP asks a_k . u + s_k >= b_k.
        """
        self._barrier_values(obs)
        nb, n_u = self._n_rows_bar, 2 * self._n
        return self._matrix()[:nb, :n_u].toarray(), self._l[:nb].copy()

    def _barrier_values(self, obs: Observation) -> None:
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
        links = connectivity_pairs(q, self.params.r_com, self.edges)
        active_conn = links & (pn > 0) & (b_conn > -reach)
        self._l[k : 2 * k] = np.where(active_conn, b_conn, -np.inf)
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

    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
        self._barrier_values(obs)
        n = self._n
        u_perf = np.asarray(u_perf, dtype=float)
        u_max = self.params.u_max_array(n)
        m = self.normals.shape[0]
        nb = self._n_rows_bar
        self._u[nb : nb + n * m] = np.repeat(u_max * self.apothem, m)
        self._q[: 2 * n] = -2.0 * u_perf.ravel()
        ax = self._coo_vals[self._perm]
        if not (
            np.all(np.isfinite(ax)) and np.all(np.isfinite(self._q)) and np.all(self._l <= self._u)
        ):
            return self._fail(obs, u_perf, "invalid QP data (non-finite or l > u)")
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
            info={"solver_status": reason, "fallback": self.fallback.name},
        )
