"""A centralised predictive safety filter: minimal intervention over a horizon.

Over H steps of dt (default 6 x 600 s) with controls u_k (N, 2) and positions

    q_{k+1} = q_k + dt (v^_k + u_k),   v^_k = forecast current along the nominal trajectory,

the filter solves (Wabersich & Zeilinger's predictive safety filter, soft constraints)

    min  |u_0 - u_perf|^2 + w_later sum_{k>=1} |u_k - u_perf|^2 + sum_p (w_s s_p + s_p^2)
    s.t. (|q_ij,k|^2 - r_c^2) / (2 dt |q^_ij,k|) + s_p^coll >= 0    every pair, k = 1..H
         (R_c^2 - |q_ij,k|^2) / (2 dt |q^_ij,k|) + s_p^conn >= 0    protected links, k = 1..H
         |u_k,i| <= U_max,i,   s >= 0,

with one slack per pair and constraint type (shared over the horizon), rows normalised by the
nominal distance |q^_ij,k| so that slacks are in m/s, and the same link choice as the CBF
filter (a minimum spanning tree of the communication graph by default). The nominal
trajectory q^ is the shifted previous plan rolled out on the forecast (u_perf at the first
step); the currents are frozen along it.

Three solvers (the class's ``solver``): ``"osqp"``, the fast path (SQP-RTI style: the
squared distances linearised around q^ and the input disc replaced by an inscribed polygon,
one sparse QP per step over the rows and vessels that can matter, warm-started;
:mod:`~safeswarm.filters.mpc_qp` states it and why what it leaves out cannot change the
optimum); ``"casadi-osqp"``, the same QP from a CasADi formulation of fixed structure, an
independent reference; ``"ipopt"``, the exact nonlinear problem. A pair whose constraint
cannot bind within the horizon has its bounds opened. On solver failure the filter applies
the first step of the shifted previous plan, else the fallback filter (LISIC by default),
both clipped to U_max, with status "failed" and ``info.fallback`` saying which. Invalid
inputs raise ``ValueError`` naming the vessel before the solver or the plan is touched
(:func:`~safeswarm.filters.base.check_inputs`).

Inactive steps (``skip_inactive=True``, the default; never with ``later_weight`` = 0) are
answered without a solver when the unconstrained optimum u_k = Pi(u_perf) satisfies every
bound pair row with zero slack, which makes it the optimum (the argument:
:mod:`~safeswarm.filters.mpc_rows`). Checks, counters, fallback and the coordinator's model
of faults: :class:`~safeswarm.filters.optimising.OptimisingFilter`.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Literal

import numpy as np

from safeswarm.config import SwarmParams
from safeswarm.filters.barriers import (
    connectivity_pairs,
    may_be_linked,
    pair_links,
    pairs_within,
    polygon_projection,
)
from safeswarm.filters.base import FilterOutput, Observation, SafetyFilter, SolverInfo
from safeswarm.filters.mpc_casadi import (
    casadi_formulation,
    formulation_parameters,
    solve_formulation,
)
from safeswarm.filters.mpc_qp import (
    OSQPConic,
    PlanDuals,
    QPSettings,
    separable_duals,
    solve_direct,
)
from safeswarm.filters.mpc_rows import (
    CandidatePlan,
    bind_slots,
    candidate_radius,
    near_pairs,
    rows_hold_each,
    slot_geometry,
)
from safeswarm.filters.optimising import OptimisingFilter, clip_speed, coordinator_positions

__all__ = ["CandidatePlan", "MPCFilter"]


class MPCFilter(OptimisingFilter):
    """Predictive safety filter (centralised, soft constraints).

    Parameters
    ----------
    params : SwarmParams
        R_com, R_coll, U_max.
    horizon : int
        Number of predicted control steps H.
    dt : float
        Step length [s] (the control period).
    later_weight : float
        Weight of ``|u_k - u_perf|^2`` for k >= 1 relative to the first step.
    collision_margin, connectivity_margin : float
        Margins [m] added to R_coll and taken from R_com (0 <= connectivity_margin <
        R_com - R_coll - collision_margin).
    edges : {"mst"}
        Protected links: a minimum spanning tree of the communication graph (the N - 1 link
        slots of the fixed structure hold at most a spanning tree).
    slack_weight : float
        Linear penalty on each slack [per m/s].
    solver : {"osqp", "casadi-osqp", "ipopt"}
        The linearised QP assembled directly and solved by OSQP
        (:mod:`~safeswarm.filters.mpc_qp`), the same QP from the CasADi formulation through
        CasADi's conic interface (OSQP plugin; slower, an independent reference), or the
        exact NLP (IPOPT).
    collision_slots : int, optional
        How many pairs the collision constraints can hold (default max(4, N // 3)); extra
        close pairs are left out, closest kept, and counted in ``info``.
    fallback : SafetyFilter, optional
        Backup when the solver fails and there is no previous plan (default: LISIC).
    eps : float
        OSQP absolute and relative tolerance.
    skip_inactive : bool
        Answer a step whose pair rows all hold at the unconstrained optimum without calling
        the solver (exact; see the module notes and :meth:`pair_rows_hold`). Default True;
        never taken when ``later_weight`` is 0.
    prune : bool
        Look only at the pairs that can matter (see :meth:`_candidate_pairs`: a k-d tree
        with the reach bound) instead of all N (N - 1) / 2 in numpy; the slots, hence the
        problem posed and the results, are the same. Default True (False: all pairs).
    drift_gain : float or None
        As in :class:`~safeswarm.filters.optimising.OptimisingFilter`.

    Attributes
    ----------
    skipped_steps, solved_steps : int
        Steps since the last :meth:`reset` that the shortcut answered and the QP or NLP
        solver solved.

    Notes
    -----
    ``info`` is a :class:`~safeswarm.filters.base.SolverInfo`: the solver status
    (``"skipped"`` for the shortcut), the largest slack, the collision pairs left out, the
    plan, ``skipped`` (this call used the shortcut) and ``skipped_steps`` (the running
    count); on failure the reason and the ``fallback`` used.

    Examples
    --------
    Two vessels 300 m apart in still water, heading for each other at full thrust. The
    collision rows (r_c = R_coll + 100 m = 200 m) at every step of the 6 x 600 s horizon
    let them close the 100 m of room in the first step, at 100 m / (2 x 600 s) =
    0.0833 m/s each, and hold them at 200 m for the rest of the plan.

    >>> import numpy as np
    >>> from safeswarm import SwarmParams
    >>> from safeswarm.filters import MPCFilter, Observation
    >>> from safeswarm.ocean import UniformFlow
    >>> f = MPCFilter(SwarmParams())  # horizon 6, dt = 600 s, U_max = 0.1 m/s
    >>> obs = Observation(t=0.0, positions=np.array([[0.0, 0.0], [300.0, 0.0]]),
    ...                   forecast=UniformFlow())  # the forecast: no current
    >>> f.reset(obs)
    >>> out = f(obs, np.array([[0.1, 0.0], [-0.1, 0.0]]))
    >>> out.info.solver_status, round(float(out.u[0, 0]), 4), round(float(out.u[1, 0]), 4)
    ('solved', 0.0833, -0.0833)
    >>> q = obs.positions + 600.0 * np.cumsum(out.info.plan, axis=0)  # planned positions
    >>> np.round(np.linalg.norm(q[:, 1] - q[:, 0], axis=1), 1).tolist()
    [200.0, 200.0, 200.0, 200.0, 200.0, 200.0]
    >>> bool(np.all(np.linalg.norm(out.u, axis=1) <= 0.1 + 1e-12))
    True
    """

    name = "mpc"

    def __init__(
        self,
        params: SwarmParams,
        horizon: int = 6,
        dt: float = 600.0,  # [s]
        later_weight: float = 0.1,
        collision_margin: float = 100.0,  # [m]
        connectivity_margin: float = 500.0,  # [m]
        edges: Literal["mst"] = "mst",
        slack_weight: float = 10.0,
        solver: Literal["osqp", "casadi-osqp", "ipopt"] = "osqp",
        polygon_sides: int = 8,
        collision_slots: int | None = None,
        fallback: SafetyFilter | None = None,
        eps: float = 1e-4,
        skip_inactive: bool = True,
        prune: bool = True,
        drift_gain: float | None = None,
    ) -> None:
        if horizon < 1:
            raise ValueError(f"horizon: must be >= 1, got {horizon!r}")
        if solver not in ("osqp", "casadi-osqp", "ipopt"):
            raise ValueError(f"solver: expected 'osqp', 'casadi-osqp' or 'ipopt', got {solver!r}")
        if later_weight < 0:
            raise ValueError(f"later_weight: must be >= 0, got {later_weight!r}")
        if collision_slots is not None and collision_slots < 1:
            raise ValueError(f"collision_slots: must be >= 1, got {collision_slots!r}")
        super().__init__(
            params, dt, collision_margin, connectivity_margin, edges, slack_weight,
            polygon_sides, fallback, eps, skip_inactive, drift_gain,
        )  # fmt: skip
        self.horizon, self.later_weight = int(horizon), float(later_weight)
        self.solver, self.collision_slots = solver, collision_slots
        self._plan: np.ndarray | None = None
        self._duals: PlanDuals | None = None
        self.prune = bool(prune)
        self._v_max_nominal = 0.0

    # ---- the structure, once per fleet size ----------------------------------------------
    def _build(self, n: int) -> None:
        """The slots and the solver for a fleet of ``n`` vessels.

        K = ``collision_slots`` collision slots (default max(4, N // 3)) + (N - 1) link slots
        (a spanning tree has N - 1 edges). ``solver="osqp"``: an
        :class:`~safeswarm.filters.mpc_qp.OSQPConic`, the QP assembled at each solve
        (:mod:`~safeswarm.filters.mpc_qp`). The CasADi solvers: the formulation of
        :mod:`~safeswarm.filters.mpc_casadi` for N vessels (``_casadi``: IPOPT's NLP, or the
        linearised QP's data ``_qp_data`` and CasADi's OSQP plugin).
        """
        self._k_coll = self.collision_slots or max(4, n // 3)
        self._k_conn = n - 1
        if self.solver == "osqp":
            self._conic = OSQPConic(self.eps)
            return
        problem = casadi_formulation(
            n, self.horizon, self.dt, self._k_coll, self._k_conn, self.r_coll, self.r_conn,
            self.later_weight, self.slack_weight, self.normals, self.apothem, self.eps,
            exact=self.solver == "ipopt",
        )  # fmt: skip
        self._casadi, self._qp_data = problem, problem.qp_data

    # ---- the filter ----------------------------------------------------------------------
    def reset(self, obs: Observation) -> None:
        """As :meth:`OptimisingFilter.reset`, and forget the previous plan and duals."""
        super().reset(obs)
        self._plan = None
        self._duals = None

    def _nominal(self, obs: Observation, u_perf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nominal controls (H, N, 2) and positions after each step (H, N, 2).

        The shifted previous plan (u_perf on the first call) rolled out on the forecast,
        q^_{k+1} = q^_k + dt (v^(q^_k, t_k) + u^_k); the currents are frozen along it.
        """
        h, n = self.horizon, self._n
        if self._plan is None:
            u_nom = np.broadcast_to(u_perf, (h, n, 2)).copy()
        else:
            u_nom = np.concatenate([self._plan[1:], self._plan[-1:]])
        q = coordinator_positions(obs)
        q_nom = np.empty((h, n, 2))
        v_max = 0.0
        for k in range(h):
            v = self._forecast_velocity(obs, obs.t + k * self.dt, q)
            v_max = max(v_max, float(np.hypot(v[:, 0], v[:, 1]).max(initial=0.0)))
            q = q + self.dt * (v + u_nom[k])
            q_nom[k] = q
        self._v_max_nominal = v_max  # the largest current met along the rollout
        return u_nom, q_nom

    def _candidate_pairs(self, q: np.ndarray, u_max: np.ndarray) -> None:
        """Pruned: set ``self._pairs`` to the pairs that can matter this step.

        Those within :func:`~safeswarm.filters.mpc_rows.candidate_radius` (a k-d tree, in the
        row-major order of all_pairs, so that sorting them breaks ties alike).
        """
        radius = candidate_radius(self.horizon, self.dt, self.r_coll, self.params.r_com,
                                  self._v_max_nominal, float(u_max.max()))  # fmt: skip
        self._pairs = pairs_within(q, radius)

    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
        """The plan's first control: skipped (the shortcut) or solved; the fallback on failure."""
        u_perf = self._checked_inputs(obs, u_perf)
        self._observe_drift(obs)
        q = self._positions(obs)
        n = q.shape[0]
        u_max = self.params.u_max_array(n)
        u_nom, q_nom = self._nominal(obs, u_perf)
        if self.prune:
            self._candidate_pairs(q, u_max)
        near, dropped = self._near_pairs(q_nom, u_max)
        links = None
        if self.skip_inactive and self.later_weight > 0:
            skipped, links = self._shortcut(q, q_nom, u_perf, u_nom, u_max, near, dropped)
            if skipped is not None:
                return skipped
        if links is None:
            links = self._protected_links(q)
        slots, active = bind_slots(self._pairs, near, links, self._k_coll, self._k_conn)
        self.solved_steps += 1
        if self.solver == "osqp":
            return self._solve_direct(obs, q, q_nom, u_perf, u_nom, u_max, slots, active, dropped)
        return self._solve_casadi(obs, q, q_nom, u_perf, u_nom, u_max, slots, active, dropped)

    def _solve_direct(self, obs, q, q_nom, u_perf, u_nom, u_max, slots, active, dropped):
        """The fast path: OSQP on the QP of :mod:`~safeswarm.filters.mpc_qp`.

        Over the slots' rows that some feasible plan could violate and their vessels, the
        others at their own optimum u_k = Pi(u_perf)
        (:func:`~safeswarm.filters.mpc_qp.solve_direct`).
        """
        _, normal, offset = self._geometry(q, q_nom, slots, active, self._k_coll)
        if normal is None or offset is None:
            raise RuntimeError("MPCFilter: the direct QP needs the linear rows (solver='osqp')")
        u_hat, mult = polygon_projection(u_perf, self.normals, u_max * self.apothem)
        plan = np.broadcast_to(u_hat, (self.horizon, self._n, 2)).copy()
        slack, duals, stats = solve_direct(
            self._conic, slots, active, normal, offset, self._k_coll, plan, mult, self._duals,
            u_perf, u_nom, u_max,
            QPSettings(self._step_weights(), self.slack_weight, self.normals, self.apothem),
        )  # fmt: skip
        if not stats.get("success", False):
            return self._fail(obs, u_perf, str(stats.get("return_status", "failed")))
        status, iterations = str(stats["return_status"]), int(stats["iter_count"])
        plan = clip_speed(plan, u_max)
        self._plan, self._duals = plan, duals
        return self._solved_output(plan, slack, u_perf, u_max, slots, active, dropped,
                                   status, iterations)  # fmt: skip

    def _solve_casadi(self, obs, q, q_nom, u_perf, u_nom, u_max, slots, active, dropped):
        """IPOPT on the exact NLP or CasADi's OSQP on its linearisation (all K slots)."""
        rel, normal, offset = self._geometry(q, q_nom, slots, active, self._k_coll)
        geometry = rel if self.solver == "ipopt" else (normal, offset)
        p = formulation_parameters(u_perf, u_nom, slots, active, geometry, u_max)
        z, stats = solve_formulation(self._casadi, p, active, u_nom, u_max)
        if not stats.get("success", False):
            return self._fail(obs, u_perf, str(stats.get("return_status", "failed")))
        n_u = 2 * self._n * self.horizon
        plan = clip_speed(z[:n_u].reshape(self.horizon, self._n, 2), u_max)
        self._plan = plan
        status = str(stats.get("return_status", ""))
        return self._solved_output(plan, z[2 * n_u :], u_perf, u_max, slots, active, dropped,
                                   status, stats.get("iter_count"))  # fmt: skip

    def _solved_output(self, plan, slack, u_perf, u_max, slots, active, dropped, status,
                       iterations) -> FilterOutput:  # fmt: skip
        """Output of a solved step: the plan's first control.

        Relaxed: the vessels of the slots whose slack exceeds 10 eps (above the tolerance).
        """
        hot = active & (slack > 10.0 * self.eps)
        relaxed = np.zeros(self._n, dtype=bool)
        relaxed[slots[hot].ravel()] = True
        info = SolverInfo(
            solver_status=status,
            skipped_steps=self.skipped_steps,
            iterations=iterations,
            max_slack=float(slack.max(initial=0.0)),
            collision_pairs_dropped=dropped,
            plan=plan,
        )
        return self._output(plan[0].copy(), u_perf, u_max, relaxed, info)

    def _step_weights(self) -> np.ndarray:
        """w_k of |u_k - u_perf|^2: 1 for the first step, ``later_weight`` after."""
        return np.r_[1.0, np.full(self.horizon - 1, self.later_weight)]

    def _shortcut(self, q, q_nom, u_perf, u_nom, u_max, near, dropped):
        """The skipped step's output (None: not feasible) and the links computed (or None).

        The candidate is u_k = u^ = Pi(u_perf) for every k, so e = cumsum_k (u^ - u^_nom,k).
        The link rows are first checked on every pair that any link choice could protect
        (d < R_com); if the ones that fail are all outside every spanning tree
        (:func:`~safeswarm.filters.barriers.outside_every_tree`), the tree is not needed.
        Otherwise it is computed and its own rows decide.
        """
        u_hat, mult = self._input_projection(u_perf, u_max)
        candidate = CandidatePlan(q, q_nom, np.cumsum(u_hat[None] - u_nom, axis=0))
        iu, ju = self._pairs
        rel = q[iu] - q[ju]
        maybe = np.flatnonzero(may_be_linked(np.hypot(rel[:, 0], rel[:, 1]), self.params.r_com))
        holds = self.pair_rows_hold_each(candidate, near, maybe)
        if not holds[: near.size].all():
            return None, None
        if self._tree_settles(q, maybe[~holds[near.size :]]):
            return self._skipped(u_perf, u_max, u_hat, mult, dropped), None
        links = self._protected_links(q)
        if self.pair_rows_hold(candidate, near, links):
            return self._skipped(u_perf, u_max, u_hat, mult, dropped), links
        return None, links

    def _input_projection(
        self, u_perf: np.ndarray, u_max: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """u^ = Pi(u_perf) with multipliers: on the input polygon, or the disc (None) for IPOPT."""
        if self.solver == "ipopt":
            return clip_speed(u_perf, u_max), None
        return polygon_projection(u_perf, self.normals, u_max * self.apothem)

    def pair_rows_hold(self, plan: CandidatePlan, near: np.ndarray, links: np.ndarray) -> bool:
        """Whether the pair rows of ``near`` (collision) and ``links`` all hold at s = 0.

        :meth:`pair_rows_hold_each` over the listed pairs (True for none). For the plan
        u_k = Pi(u_perf) at every k, True means that plan is the optimum.
        """
        return bool(np.all(self.pair_rows_hold_each(plan, near, links)))

    def pair_rows_hold_each(
        self, plan: CandidatePlan, near: np.ndarray, links: np.ndarray
    ) -> np.ndarray:
        """Per pair: whether its rows of the problem as posed hold at s = 0 at every step.

        Pairs ``near`` then ``links``, indices into the filter's pair list ``_pairs``
        (:func:`~safeswarm.filters.mpc_rows.rows_hold_each`: the linear rows, or the exact
        rows for IPOPT).
        """
        return rows_hold_each(plan, self._pairs, near, links, self.r_coll, self.r_conn, self.dt,
                              self.solver == "ipopt")  # fmt: skip

    def _skipped(self, u_perf, u_max, u_hat, mult, dropped: int) -> FilterOutput:
        """Output of a step answered by :meth:`pair_rows_hold`; stores plan and duals."""
        n = self._n
        info = self._skip_info()
        plan = clip_speed(np.broadcast_to(u_hat, (self.horizon, n, 2)), u_max)
        self._plan = plan
        if self.solver == "osqp":
            self._duals = separable_duals(self._step_weights(), mult)
        info = replace(info, collision_pairs_dropped=dropped, plan=plan)
        return self._output(plan[0].copy(), u_perf, u_max, np.zeros(n, dtype=bool), info)

    def _geometry(self, q, q_nom, slots, active, n_coll: int):
        """:func:`~safeswarm.filters.mpc_rows.slot_geometry` with this filter's radii, dt, solver.

        rel (H, K, 2), normal (H, K, 2), offset (H, K) (None, None for IPOPT).
        """
        return slot_geometry(q, q_nom, slots, active, n_coll, self.r_coll, self.r_conn, self.dt,
                             self.solver == "ipopt")  # fmt: skip

    def _near_pairs(self, q_nom, u_max) -> tuple[np.ndarray, int]:
        """The collision pairs (indices into ``_pairs``) and how many near pairs were left out.

        :func:`~safeswarm.filters.mpc_rows.near_pairs`: nominal distance below
        r_c + H dt 2 U_max, at most ``collision_slots``, closest first.
        """
        reach = self.horizon * self.dt * 2.0 * float(u_max.max())
        return near_pairs(q_nom, self._pairs, self.r_coll + reach, self._k_coll)

    def _protected_links(self, q) -> np.ndarray:
        """The protected links (indices into all_pairs): a spanning tree, N - 1 at most."""
        if self.prune:
            iu, ju = self._pairs
            links = pair_links(q, iu, ju, self.params.r_com, self.edges, self._delivered)
        else:
            links = connectivity_pairs(q, self.params.r_com, self.edges, self._delivered)
        links = np.flatnonzero(links)
        return links[: self._k_conn]

    def _fallback_control(self, obs: Observation, u_perf: np.ndarray) -> tuple[np.ndarray, str]:
        """The first step of the shifted previous plan (clipped to U_max), the new plan.

        Without a plan, the fallback filter's control.
        """
        if self._plan is None:
            return super()._fallback_control(obs, u_perf)
        self._plan = np.concatenate([self._plan[1:], self._plan[-1:]])
        u_max = self.params.u_max_array(self._n)
        return clip_speed(self._plan[:1], u_max)[0], "shifted previous plan"
