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

A row that no admissible control can violate is switched off (lower bound -inf). The rows
and the QP's fixed sparse structure, set up once per pair list and then only updated and
warm-started, are those of :mod:`~safeswarm.filters.cbf_qp`. With ``prune=True`` the QP
carries only the pairs whose rows can be on (collision rows within
:func:`~safeswarm.filters.barriers.collision_reach`, found with a k-d tree; link rows of the
protected links) and the controls of their vessels; the pair list is kept while it covers
each step's rows and rebuilt (OSQP set up again, counted in ``rebuilds``) when a step needs
a pair outside it. The optimum is that of the full problem: the left-out rows are exactly
those it switches off.

Status per vessel: ok; relaxed where a slack of a row involving it is positive; failed when
OSQP does not report "solved" — then the fallback filter (LISIC by default, started afresh
from the threshold graph) gives the control, clipped to |u_i| <= U_max,i. Invalid inputs
(non-finite positions or u_perf, a wrong shape, |u_perf,i| > U_max,i) raise ``ValueError``
naming the vessel before the QP is touched (:func:`~safeswarm.filters.base.check_inputs`),
and so does a non-finite forecast current; the check of the QP data (non-finite or l > u:
failed) stays as a guard against overflow.

Inactive steps (``skip_inactive=True``, the default) are answered without OSQP when every
switched-on barrier row holds at the projected performance control u^_i = Pi_i(u_perf,i)
with zero slack, which makes u^ the unique optimum (the argument: :meth:`CBFQP.nominal_optimum`;
no tolerance). Connectivity rows are first checked on all threshold-graph edges, so that the
spanning tree is only computed when an edge whose row fails might be one of its links.

Checks, counters, output step, fallback and the coordinator's model of dropped links and
stale positions (beyond the paper): :class:`~safeswarm.filters.optimising.OptimisingFilter`.
"""

from __future__ import annotations

import numpy as np
import osqp
import scipy.sparse as sp

from safeswarm.config import SwarmParams
from safeswarm.filters.barriers import (
    EdgeChoice,
    collision_reach,
    in_sorted,
    may_be_linked,
    pair_links,
    pairs_within,
    polygon_projection,
)
from safeswarm.filters.base import FilterOutput, Observation, SafetyFilter, SolverInfo
from safeswarm.filters.cbf_qp import (
    SLACK_TOL,
    BarrierStep,
    fill_lambda2_row,
    fill_pair_rows,
    pair_bounds,
    qp_layout,
    relaxed_vessels,
    row_values,
    separable_warm_start,
)
from safeswarm.filters.optimising import OptimisingFilter, clip_speed

__all__ = ["CBFQP", "BarrierStep"]

_MAX_DEMAND = 10.0  # [m/s]: cap on a normalised row's lower bound (>> sqrt(2) U_max)


class CBFQP(OptimisingFilter):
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
        without calling OSQP (exact: see :meth:`nominal_optimum`). Default True.
    prune : bool
        Carry rows only for the pairs that can bind (the module notes; :meth:`_pruned_pairs`):
        the same optimum as with all pairs, OSQP's iterates differ, so the controls agree to
        solver tolerance. Default True; False gives the formulation over all N (N - 1) / 2
        pairs.
    drift_gain : float or None
        As in :class:`~safeswarm.filters.optimising.OptimisingFilter`.

    Attributes
    ----------
    skipped_steps, solved_steps : int
        Steps since the last :meth:`reset` that the shortcut answered and OSQP solved.

    Notes
    -----
    ``weight`` reports the intervention |u - u_perf| / (2 U_max) in [0, 1] (1 on failure);
    ``info`` is a :class:`~safeswarm.filters.base.SolverInfo`: the OSQP status
    (``"skipped"`` for the shortcut), iterations, the largest slack, ``skipped`` (this call
    used the shortcut) and ``skipped_steps`` (the running count); on failure the reason and
    the ``fallback`` used.
    A skipped step leaves OSQP warm-started at its exact primal-dual optimum, the iterate
    that a solve would have left (to solver tolerance), so the next solve starts alike.

    Examples
    --------
    Two linked vessels d = 8.3 km apart in still water, pulled apart at full thrust. The
    connectivity row of their link (R_c = R_com - 500 m = 8.5 km, gamma = 0.5, dt = 600 s)
    lets them separate at no more than

        (gamma (R_c^2 - d^2) - dt^2 (U_i + U_j)^2) / (2 dt d) = 0.1672 m/s,

    and the QP's solution, the controls closest to u_perf, separates them at exactly that.

    >>> import numpy as np
    >>> from safeswarm import SwarmParams
    >>> from safeswarm.filters import CBFQP, Observation
    >>> from safeswarm.ocean import UniformFlow
    >>> f = CBFQP(SwarmParams())  # dt = 600 s, gamma = 0.5, U_max = 0.1 m/s
    >>> obs = Observation(t=0.0, positions=np.array([[0.0, 0.0], [8300.0, 0.0]]),
    ...                   forecast=UniformFlow())  # the forecast: no current
    >>> f.reset(obs)
    >>> out = f(obs, np.array([[-0.1, 0.0], [0.1, 0.0]]))
    >>> out.info.solver_status, out.status.tolist()
    ('solved', [0, 0])
    >>> d, r_c, dt, gamma = 8300.0, 8500.0, 600.0, 0.5
    >>> bound = (gamma * (r_c**2 - d**2) - dt**2 * (0.1 + 0.1) ** 2) / (2 * dt * d)
    >>> round(bound, 4), round(float(out.u[1, 0] - out.u[0, 0]), 4)
    (0.1672, 0.1672)
    >>> bool(np.all(np.linalg.norm(out.u, axis=1) <= 0.1 + 1e-12))
    True
    """

    name = "cbf"
    edge_choices = ("mst", "all", "lambda2")

    def __init__(
        self,
        params: SwarmParams,
        dt: float = 600.0,  # [s]
        gamma: float = 0.5,
        collision_margin: float = 100.0,  # [m]
        connectivity_margin: float = 500.0,  # [m]
        edges: EdgeChoice = "mst",
        lambda_min: float = 0.05,
        slack_weight: float = 10.0,
        polygon_sides: int = 8,
        fallback: SafetyFilter | None = None,
        eps: float = 1e-6,
        max_iter: int = 20000,
        skip_inactive: bool = True,
        prune: bool = True,
        drift_gain: float | None = None,
    ) -> None:
        if not 0 < gamma <= 1:
            raise ValueError(f"gamma: must be in (0, 1], got {gamma!r}")
        super().__init__(
            params, dt, collision_margin, connectivity_margin, edges, slack_weight,
            polygon_sides, fallback, eps, skip_inactive, drift_gain,
        )  # fmt: skip
        self.gamma, self.lambda_min, self.max_iter = float(gamma), float(lambda_min), int(max_iter)
        self.prune, self.rebuilds = bool(prune), 0

    # ---- pruning: the pair list that the QP carries -------------------------------------
    def _new_fleet(self, n: int) -> None:
        if not self.prune:
            super()._new_fleet(n)
            return
        empty = np.zeros(0, dtype=np.int64)
        self._pairs, self._keys, self._built = (empty, empty), empty, False

    def _pruned_pairs(self, q: np.ndarray, v_hat: np.ndarray, u_max: np.ndarray) -> np.ndarray:
        """Make the QP's pair list cover every row that can bind; the links over it.

        Candidates (a k-d tree, :func:`pairs_within`): pairs closer than
        max(d_c, R_com (1 + 1e-9)), d_c = :func:`collision_reach` with v_max = max_i |v^_i|
        (the currents at the fleet, exactly those the rows use) and U_max = max_i U_max,i.
        A pair beyond d_c has its collision row switched off, a pair beyond R_com is no
        link: in the full formulation their rows are -inf, so leaving them out changes
        nothing. Needed: the candidates whose collision row is on or that are protected
        links (:func:`pair_links`, the same tree as :func:`connectivity_pairs`). When the
        current list lacks one, it is rebuilt as the needed pairs, the candidates within
        1.25 d_c + 500 m and the old pairs still candidates, and OSQP set up again.

        Returns the link mask (P,) over the (possibly new) pair list ``self._pairs``.
        """
        n = q.shape[0]
        v_max = float(np.hypot(v_hat[:, 0], v_hat[:, 1]).max(initial=0.0)) * (1.0 + 1e-6)
        d_c = collision_reach(self.r_coll, self.gamma, self.dt, float(u_max.max()), v_max)
        linked = self.edges != "lambda2"
        ci, cj = pairs_within(q, max(d_c, self.params.r_com * (1.0 + 1e-9) if linked else 0.0))
        keys = ci * n + cj
        links = pair_links(q, ci, cj, self.params.r_com, self.edges, self._delivered)
        b = self._pair_bounds(q, v_hat, u_max, ci, cj)
        needed = b["active_coll"] | (links & b["active_conn"])
        # keys and self._keys are increasing (row-major pair lists)
        if not self._built or not np.all(in_sorted(keys[needed], self._keys)):
            keep = needed | in_sorted(keys, self._keys)  # the old pairs still candidates
            self._pairs, self._keys = (ci[keep], cj[keep]), keys[keep]
            self._build(n)
            self._built = True
            self.rebuilds += 1
        return in_sorted(self._keys, keys[links])

    def _pair_bounds(self, q, v_hat, u_max, iu, ju) -> dict:
        """:func:`~safeswarm.filters.cbf_qp.pair_bounds` with this filter's dt, gamma, r_c, R_c."""
        return pair_bounds(q, v_hat, u_max, iu, ju, self.dt, self.gamma, self.r_coll, self.r_conn)

    # ---- structure, built once per pair list --------------------------------------------
    def _build(self, n: int) -> None:
        """The QP's structure over ``self._pairs`` and OSQP set up on it.

        The structure is :func:`~safeswarm.filters.cbf_qp.qp_layout`'s.
        """
        lay = qp_layout(self._pairs, n, self.normals, self.edges == "lambda2", self.prune,
                        self.slack_weight)  # fmt: skip
        self._vessels, self._a_template, self._perm = lay.vessels, lay.a_template, lay.perm
        self._coo_vals, self._n_pairs, self._n_rows_bar = lay.coo_vals, lay.n_pairs, lay.n_rows_bar
        self._l, self._u, self._q = lay.lower, lay.upper, lay.q
        if lay.q.size == 0:  # pruned, no pair can bind: the optimum is the projection (__call__)
            self._solver = None
            return
        self._solver = osqp.OSQP()
        self._solver.setup(
            P=lay.p,
            q=lay.q,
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
    def rows(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        """Dense barrier rows (K, 2N) and lower bounds (K,) at ``obs`` (-inf: switched off).

        Rows are normalised (|a_k| = 1); the QP asks a_k . u + s_k >= b_k.
        """
        self._protect_links(self.barrier_step(obs))
        nb, n_u = self._n_rows_bar, 2 * self._vessels.size
        cols = np.ravel(np.column_stack([2 * self._vessels, 2 * self._vessels + 1]))
        rows = np.zeros((nb, 2 * self._n))
        rows[:, cols] = self._matrix()[:nb, :n_u].toarray()
        return rows, self._l[:nb].copy()

    def barrier_step(self, obs: Observation) -> BarrierStep:
        """Fill the QP data at ``obs``, the connectivity rows still all switched off.

        Writes the matrix entries a_k and the lower bounds b_k of the collision (and
        lambda_2) rows into the QP arrays and returns the rest of the step's data:
        :meth:`_protect_links` switches on the rows of the protected links from its
        ``conn_open`` bounds.
        """
        q = self._positions(obs)
        u_max = self.params.u_max_array(q.shape[0])
        v_hat = self._forecast_velocity(obs, obs.t, q)
        known_links = self._pruned_pairs(q, v_hat, u_max) if self.prune else None
        iu, ju = self._pairs
        k = self._n_pairs
        b = self._pair_bounds(q, v_hat, u_max, iu, ju)
        unit, q2, b_coll, b_conn = b["unit"], b["q2"], b["b_coll"], b["b_conn"]
        vals = self._coo_vals
        fill_pair_rows(vals, unit, k)  # collision rows +unit on u_i, connectivity the opposite
        self._l[:k] = np.where(b["active_coll"], b_coll, -np.inf)
        # a connectivity row is on where its pair is a protected link (_protect_links) and
        # the row can bind; the demand cap below is elementwise, so it is applied here too
        conn_open = np.minimum(np.where(b["active_conn"], b_conn, -np.inf), _MAX_DEMAND)
        if self.edges == "lambda2":
            maybe_linked = np.zeros(k, dtype=bool)
        elif known_links is not None:
            maybe_linked = known_links
        else:
            maybe_linked = may_be_linked(np.sqrt(q2), self.params.r_com)
        self._l[k : 2 * k] = -np.inf
        lambda2_lost = self.edges == "lambda2" and fill_lambda2_row(
            vals, self._l, q, v_hat, k, self.params.r_com, self.gamma, self.lambda_min, self.dt
        )
        # a row can ask for at most what no control gives (|a . u| <= sqrt(2) U_max): bounding
        # the demand keeps the QP data finite without changing which rows need slack
        np.minimum(self._l[: self._n_rows_bar], _MAX_DEMAND, out=self._l[: self._n_rows_bar])
        return BarrierStep(q, conn_open, maybe_linked, lambda2_lost, self.params.r_com,
                           self.edges, known_links, self._delivered)  # fmt: skip

    def _protect_links(self, step: BarrierStep) -> None:
        """Switch on the connectivity rows of the links chosen by ``edges``.

        A spanning tree by default; a subset of the threshold-graph edges, hence of
        ``maybe_linked``.
        """
        k = self._n_pairs
        self._l[k : 2 * k] = np.where(step.links, step.conn_open, -np.inf)

    def _row_values(self, u: np.ndarray) -> np.ndarray:
        """a_k . u for every barrier row k (n_rows_bar,), read from the QP's own matrix data."""
        lambda2 = self.edges == "lambda2"
        return row_values(self._coo_vals, self._pairs, self._n_rows_bar, lambda2, u)

    def nominal_optimum(
        self, step: BarrierStep, u_perf: np.ndarray, u_max: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """The QP's optimum when no barrier row binds, else None (``step``: the data fill's).

        Dropping the barrier rows leaves ``min sum_i |u_i - u_perf,i|^2 + w sum_k s_k`` over the
        input polygons and s >= 0, whose unique minimiser is s = 0, u^_i = Pi_i(u_perf,i)
        (:func:`polygon_projection`). If every switched-on row holds there,

            a_k . u^ >= b_k   (b_k = -inf for a row that is off),

        then (u^, 0) is feasible for the QP and minimises a relaxation of it, so it is the
        QP's unique optimum. Collision (and lambda_2) rows are checked first; connectivity
        rows on every pair that any link choice could protect next. For ``edges="mst"``,
        pairs whose row fails there but which no spanning tree can contain
        (:func:`~safeswarm.filters.barriers.outside_every_tree`) do not count; only if some
        other pair fails is the spanning tree computed and its own rows checked (its rows
        are then switched on in the QP data).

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
        failing = np.flatnonzero(step.maybe_linked & ~(conn >= step.conn_open))
        if self._tree_settles(step.positions, failing):
            return u_hat, mult
        self._protect_links(step)
        if np.all(conn >= self._l[k : 2 * k]):
            return u_hat, mult
        return None

    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
        """The QP's controls: skipped (the nominal optimum) or solved; the fallback on failure."""
        u_perf = self._checked_inputs(obs, u_perf)
        self._observe_drift(obs)
        step = self.barrier_step(obs)
        n = self._n
        u_max = self.params.u_max_array(n)
        m = self.normals.shape[0]
        nb = self._n_rows_bar
        vs = self._vessels
        nv = vs.size
        self._u[nb : nb + nv * m] = np.repeat(u_max[vs] * self.apothem, m)
        self._q[: 2 * nv] = -2.0 * u_perf[vs].ravel()
        # the link choice only switches connectivity rows between -inf and finite bounds, so
        # the data check does not depend on it; _coo_vals holds the matrix entries permuted
        if not (
            np.all(np.isfinite(self._coo_vals))
            and np.all(np.isfinite(self._q))
            and np.all(self._l <= self._u)
        ):
            return self._fail(obs, u_perf, "invalid QP data (non-finite or l > u)")
        if self.skip_inactive:
            optimum = self.nominal_optimum(step, u_perf, u_max)
            if optimum is not None:
                return self._skipped(step, u_perf, u_max, *optimum)
        self._protect_links(step)  # the same bounds again if the shortcut test set them
        self.solved_steps += 1
        if self._solver is None:  # pruned and no row can bind: the separable optimum
            u_hat = polygon_projection(u_perf, self.normals, u_max * self.apothem)[0]
            info = SolverInfo(solver_status="solved", skipped_steps=self.skipped_steps,
                              iterations=0, max_slack=0.0)  # fmt: skip
            return self._output(clip_speed(u_hat, u_max), u_perf, u_max, np.zeros(n, bool), info)
        ax = self._coo_vals[self._perm]
        self._solver.update(q=self._q, l=self._l, u=self._u, Ax=ax)
        res = self._solver.solve(raise_error=False)
        if res.info.status_val != osqp.SolverStatus.OSQP_SOLVED or res.x is None:
            return self._fail(obs, u_perf, res.info.status)
        # inside the polygon up to solver tolerance
        if nv == n:
            u = clip_speed(res.x[: 2 * n].reshape(n, 2), u_max)
        else:  # the vessels outside the QP: their separate optimum Pi_i(u_perf,i)
            u = polygon_projection(u_perf, self.normals, u_max * self.apothem)[0]
            u[vs] = res.x[: 2 * nv].reshape(nv, 2)
            u = clip_speed(u, u_max)
        slack = res.x[2 * nv :]
        lambda2_relaxed = self.edges == "lambda2" and bool(
            step.lambda2_lost or slack[2 * self._n_pairs] > SLACK_TOL
        )
        relaxed = relaxed_vessels(slack, self._pairs, n, lambda2_relaxed)
        info = SolverInfo(
            solver_status=res.info.status,
            skipped_steps=self.skipped_steps,
            iterations=res.info.iter,
            max_slack=float(slack.max(initial=0.0)),
        )
        return self._output(u, u_perf, u_max, relaxed, info)

    def _skipped(self, step: BarrierStep, u_perf, u_max, u_hat, mult) -> FilterOutput:
        """Output of a step answered by :meth:`nominal_optimum`; warm-starts OSQP there."""
        n = self._n
        info = self._skip_info()
        if self._solver is not None:
            x, y = separable_warm_start(u_hat, mult, self._vessels, self._n_rows_bar,
                                        self._l.size, self.slack_weight)  # fmt: skip
            self._solver.warm_start(x=x, y=y)
        # as after a solve: the rounding guard on |u| <= U_max; a lost lambda_2 barrier
        return self._output(
            clip_speed(u_hat, u_max), u_perf, u_max, np.full(n, step.lambda2_lost), info
        )
