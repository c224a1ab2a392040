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

Three solvers:
- ``solver="osqp"`` (the default fast path, SQP-RTI style): |q_ij,k|^2 linearised around q^
  and the input disc replaced by an inscribed polygon -> one QP per step, assembled directly
  as sparse matrices over the rows and vessels that can matter and solved by OSQP,
  warm-started from the shifted plan and the last multipliers
  (:mod:`~safeswarm.filters.mpc_qp` states the QP and why what it leaves out cannot change
  the optimum);
- ``solver="casadi-osqp"``: the same linearised QP from a CasADi formulation of fixed
  structure (pairs bound to slots by a dense slot x vessel selection parameter, built once
  per fleet size) through CasADi's conic interface (OSQP plugin): slower, an independent
  reference;
- ``solver="ipopt"``: the exact nonlinear problem (distances and input discs) of that
  formulation with IPOPT.
A pair whose constraint cannot bind within the horizon (too far for a collision; not a
protected link) has its bounds opened. On solver failure the filter applies the first step
of the shifted previous plan (clipped to U_max) and, if there is none, the fallback filter
(LISIC by default, its control clipped to U_max too); status "failed" either way, and
``info.fallback`` says which was used. Invalid inputs (non-finite positions or u_perf, a
wrong shape, |u_perf,i| > U_max,i) raise ``ValueError`` naming the vessel before the solver
or the plan is touched (:func:`~safeswarm.filters.base.check_inputs`).

Inactive steps (``skip_inactive=True``, the default) are answered without a solver. The
cost pulls every u_k towards u_perf and every slack to 0, and nothing but the pair rows
couples the steps or the vessels: without them the unique minimiser is s = 0 and
u_k = u^ := Pi(u_perf) at every step (Pi: the projection onto each vessel's input polygon,
or disc for IPOPT; the box |u_x|, |u_y| <= U_max contains both), with the deviations that
the dynamics then give, e_k = sum_{j<=k} (u^ - u^_nom,j) (the nominal u^_nom is the shifted
plan, not u_perf). If every bound pair row holds there with zero slack -- linear rows
normal . (e_i,k - e_j,k) + offset >= 0, or the exact rows side (|q^_ij,k + dt (e_i,k -
e_j,k)|^2 - r^2) >= 0 -- this point is feasible and optimal for a relaxation, hence the
optimum (unique for ``later_weight`` > 0; with ``later_weight`` = 0 the later steps of the
plan are not determined by the cost, so the shortcut is never taken). The plan u^ (every
step) is stored as if solved and, for the fast path, the multipliers of that optimum
(:meth:`MPCFilter._optimal_duals`) become the next dual warm start. Link rows are first
checked on all threshold-graph edges, so that the spanning tree is only computed when an
edge whose row fails might be one of its links. The row test is
:meth:`MPCFilter.pair_rows_hold` (all rows at once) and :meth:`MPCFilter.pair_rows_hold_each`
(a verdict per pair). The constructor checks, counters, output step and fallback are those
of :class:`~safeswarm.filters.optimising.OptimisingFilter`.

Dropped links and stale positions (beyond the paper): the filter is a central coordinator
(:mod:`~safeswarm.filters.optimising`): protected links are chosen among the delivered
links only, collision rows stay on every pair, and with stale positions the whole problem
is posed at the coordinator's k-step-old positions of every vessel.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Literal, NamedTuple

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
    solve_linearised,
    solve_nlp,
)
from safeswarm.filters.mpc_qp import (
    OSQPConic,
    PlanDuals,
    assemble_qp,
    binding_rows,
    fleet_duals,
    warm_duals,
)
from safeswarm.filters.optimising import OptimisingFilter, clip_speed, coordinator_positions

__all__ = ["CandidatePlan", "MPCFilter"]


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
        Weight of |u_k - u_perf|^2 for k >= 1 relative to the first step.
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
        Correct the forecast online (beyond the paper): a
        :class:`~safeswarm.filters.drift.DriftObserver` with this gain beta in (0, 1]
        estimates each vessel's forecast error b from the drift its last step showed, and
        the filter predicts with v^ + b. None (the default): the forecast as it is.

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
        self._duals: tuple | None = None
        self.prune = bool(prune)
        self._v_max_nominal = 0.0

    # ---- the structure, once per fleet size ----------------------------------------------
    def _build(self, n: int) -> None:
        """The slots and the solver: K = ``collision_slots`` collision slots (default
        max(4, N // 3)) + (N - 1) link slots (a spanning tree has N - 1 edges).

        ``solver="osqp"``: an :class:`~safeswarm.filters.mpc_qp.OSQPConic`, the QP assembled
        at each solve (:mod:`~safeswarm.filters.mpc_qp`). The CasADi solvers get the
        symbolic problem of :meth:`_build_casadi`.
        """
        self._k_coll = self.collision_slots or max(4, n // 3)
        self._k_conn = n - 1
        if self.solver == "osqp":
            self._conic = OSQPConic(self.eps)
        else:
            self._build_casadi(n)

    def _build_casadi(self, n: int) -> None:
        """The CasADi formulation of :mod:`~safeswarm.filters.mpc_casadi` for N vessels:
        IPOPT's NLP (``_nlp``) or the linearised QP's data (``_qp_data``) and CasADi's OSQP
        plugin (``_conic``)."""
        problem = casadi_formulation(
            n, self.horizon, self.dt, self._k_coll, self._k_conn, self.r_coll, self.r_conn,
            self.later_weight, self.slack_weight, self.normals, self.apothem, self.eps,
            exact=self.solver == "ipopt",
        )  # fmt: skip
        self._n_input_rows = problem.n_input_rows
        if problem.exact:
            self._nlp = problem.solver
        else:
            self._qp_data, self._conic = problem.qp_data, problem.solver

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

        Along the rollout the nominal displacement q^_i,k - q_i = dt sum_{m<k} (v^_m + u^_m)
        is at most k dt (v_max + U_max) long (v_max: the largest forecast current evaluated
        along the rollout, exactly the currents used; |u^| <= U_max), so a pair's nominal
        distance stays above d - 2 H dt (v_max + U_max). A collision pair is near when its
        closest nominal distance is below r_c + 2 H dt U_max (:meth:`_near_pairs`), so only
        pairs with d < r_c + 2 H dt (v_max + 2 U_max) can be near; links are threshold-graph
        edges, d < R_com. The pairs within the larger of both radii (with a relative 1e-6
        and 1 m against rounding; a k-d tree, in the row-major order of all_pairs, so that
        sorting them breaks ties alike) hold every pair the full formulation would use.
        """
        hdt = self.horizon * self.dt
        u = float(u_max.max())
        r_near = (self.r_coll + 2.0 * hdt * (self._v_max_nominal + 2.0 * u)) * (1 + 1e-6) + 1.0
        self._pairs = pairs_within(q, max(r_near, self.params.r_com * (1.0 + 1e-6)))

    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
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
        slots, active = self._bind_slots(near, links)
        self.solved_steps += 1
        if self.solver == "osqp":
            return self._solve_direct(obs, q, q_nom, u_perf, u_nom, u_max, slots, active, dropped)
        return self._solve_casadi(obs, q, q_nom, u_perf, u_nom, u_max, slots, active, dropped)

    def _solve_direct(self, obs, q, q_nom, u_perf, u_nom, u_max, slots, active, dropped):
        """The fast path: OSQP on the QP of :mod:`~safeswarm.filters.mpc_qp`.

        The kept rows are those of the bound slots that some feasible plan could violate
        (:func:`~safeswarm.filters.mpc_qp.binding_rows`); the vessels they touch are the
        QP's, the others get their own optimum u_k = Pi(u_perf) and its multipliers
        (:meth:`_optimal_duals`). Warm start: the nominal (shifted) plan with e = 0, s = 0,
        and the multipliers of the last optimum
        (:func:`~safeswarm.filters.mpc_qp.warm_duals`).
        """
        n, h = self._n, self.horizon
        _, normal, offset = self._geometry(q, q_nom, slots, active, self._k_coll)
        used = np.flatnonzero(active)
        pairs = slots[used]
        keep = binding_rows(
            normal[:, used], offset[:, used], u_max[pairs[:, 0]] + u_max[pairs[:, 1]]
        )
        with_rows = keep.any(axis=0)
        used, pairs, keep = used[with_rows], pairs[with_rows], keep[:, with_rows]
        u_hat, mult = self._input_projection(u_perf, u_max)
        plan = np.broadcast_to(u_hat, (h, n, 2)).copy()
        duals = self._optimal_duals(mult)
        slack = np.zeros(slots.shape[0])
        status, iterations = "solved", 0
        vessels = np.unique(pairs)
        if vessels.size:  # else no row couples anything: the separable optimum
            qp = assemble_qp(
                vessels, pairs, normal[:, used], offset[:, used], keep, u_perf, u_nom, u_max,
                self._step_weights(), self.slack_weight, self.normals, self.apothem,
            )  # fmt: skip
            keys = self._slot_keys(used, pairs)
            n_u = 2 * h * vessels.size
            x0 = np.concatenate([u_nom[:, vessels].ravel(), np.zeros(n_u + used.size)])
            y0 = warm_duals(self._duals, qp, keys, self.slack_weight)
            sol = self._conic(qp=qp, x0=x0, y0=y0)
            stats = self._conic.stats()
            if not stats.get("success", False):
                return self._fail(obs, u_perf, str(stats.get("return_status", "failed")))
            z = sol["x"]
            plan[:, vessels] = z[:n_u].reshape(h, vessels.size, 2)
            slack[used] = z[2 * n_u :]
            duals = fleet_duals(qp, keys, sol["y"], duals)
            status, iterations = str(stats["return_status"]), int(stats["iter_count"])
        plan = clip_speed(plan, u_max)
        self._plan, self._duals = plan, duals
        return self._solved_output(plan, slack, u_perf, u_max, slots, active, dropped,
                                   status, iterations)  # fmt: skip

    def _solve_casadi(self, obs, q, q_nom, u_perf, u_nom, u_max, slots, active, dropped):
        """IPOPT on the exact NLP or CasADi's OSQP on its linearisation (all K slots)."""
        p = self._casadi_parameters(q, q_nom, u_perf, u_nom, u_max, slots, active)
        if self.solver == "ipopt":
            z, stats = solve_nlp(self._nlp, p, self._n_input_rows, active, u_nom, u_max)
        else:
            z, stats = solve_linearised(self._qp_data, self._conic, p, self._n_input_rows,
                                        active, u_nom, u_max)  # fmt: skip
        if not stats.get("success", False):
            return self._fail(obs, u_perf, str(stats.get("return_status", "failed")))
        n_u = 2 * self._n * self.horizon
        plan = clip_speed(z[:n_u].reshape(self.horizon, self._n, 2), u_max)
        self._plan = plan
        status = str(stats.get("return_status", ""))
        return self._solved_output(plan, z[2 * n_u :], u_perf, u_max, slots, active, dropped,
                                   status, stats.get("iter_count"))  # fmt: skip

    def _casadi_parameters(self, q, q_nom, u_perf, u_nom, u_max, slots, active) -> np.ndarray:
        """The CasADi formulation's parameter vector
        (:func:`~safeswarm.filters.mpc_casadi.formulation_parameters`)."""
        geometry = self._pair_geometry(q, q_nom, slots, active)
        return formulation_parameters(u_perf, u_nom, slots, active, geometry, u_max)

    def _solved_output(self, plan, slack, u_perf, u_max, slots, active, dropped, status,
                       iterations) -> FilterOutput:  # fmt: skip
        """Output of a solved step: the plan's first control; relaxed the vessels of the
        slots whose slack exceeds 10 eps (above the solver's tolerance)."""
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

    def _slot_keys(self, used: np.ndarray, pairs: np.ndarray) -> np.ndarray:
        """Keys 2 (i N + j) + (1 for a link slot) of the slots ``used`` with pairs ``pairs``:
        a pair can hold a collision and a link slot at once."""
        return 2 * (pairs[:, 0].astype(np.int64) * self._n + pairs[:, 1]) + (used >= self._k_coll)

    def _shortcut(self, q, q_nom, u_perf, u_nom, u_max, near, dropped):
        """The skipped step's output if the unconstrained optimum is feasible, else None;
        and the protected links when they had to be computed (else None).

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
        """u^ = Pi(u_perf): onto the input polygon (QP solvers, with its multipliers, see
        :func:`~safeswarm.filters.barriers.polygon_projection`) or the disc (IPOPT, None)."""
        if self.solver == "ipopt":
            return clip_speed(u_perf, u_max), None
        return polygon_projection(u_perf, self.normals, u_max * self.apothem)

    def pair_rows_hold(self, plan: CandidatePlan, near: np.ndarray, links: np.ndarray) -> bool:
        """Whether the pair rows of ``near`` (collision) and ``links`` all hold at s = 0.

        The conjunction of :meth:`pair_rows_hold_each` over the listed pairs (True when
        there are none). For the plan u_k = Pi(u_perf) at every k, True means that plan is
        the optimum.
        """
        return bool(np.all(self.pair_rows_hold_each(plan, near, links)))

    def pair_rows_hold_each(
        self, plan: CandidatePlan, near: np.ndarray, links: np.ndarray
    ) -> np.ndarray:
        """Per pair (``near`` then ``links``): whether its rows hold at s = 0 at every step.

        Parameters
        ----------
        plan : CandidatePlan
            Positions now, the nominal positions and the plan's deviations e_k.
        near, links : int arrays
            Indices into the filter's pair list ``_pairs``
            (:func:`~safeswarm.filters.barriers.all_pairs`; with ``prune=True`` the step's
            candidate pairs) of the collision pairs and of the
            links whose rows are checked (the slots' pairs, or a superset).

        Returns
        -------
        array (len(near) + len(links),) of bool
            True for pair p = (i, j) when, at every step k, the row of the problem as posed
            holds with zero slack: normal_pk . (e_i,k - e_j,k) + offset_pk >= 0 (linear
            rows, :meth:`_pair_geometry`), or side_p (|n_pk + dt (e_i,k - e_j,k)|^2 - r_p^2)
            >= 0 (exact rows; side +1 and r_c for collisions, -1 and R_c for links).
        """
        q, q_nom, e = plan
        iu, ju = self._pairs
        pairs = np.concatenate([near, links])
        if pairs.size == 0:
            return np.ones(0, dtype=bool)
        slots = np.column_stack([iu[pairs], ju[pairs]])
        active = np.ones(pairs.size, dtype=bool)
        rel, normal, offset = self._geometry(q, q_nom, slots, active, near.size)
        de = e[:, slots[:, 0]] - e[:, slots[:, 1]]  # (H, K, 2)
        if self.solver == "ipopt":
            coll = np.arange(pairs.size) < near.size
            side = np.where(coll, 1.0, -1.0)
            radius2 = np.where(coll, self.r_coll**2, self.r_conn**2)
            nxt = rel + self.dt * de
            value = side * (nxt[..., 0] ** 2 + nxt[..., 1] ** 2 - radius2)
        else:
            value = np.einsum("hkc,hkc->hk", normal, de) + offset
        return np.all(value >= 0.0, axis=0)

    def _optimal_duals(self, mult: np.ndarray) -> PlanDuals:
        """The QP's multipliers (:class:`~safeswarm.filters.mpc_qp.PlanDuals`, OSQP's
        convention) at the separable optimum u_k = u^ = Pi(u_perf), s = 0, no pair row binding.

        Stationarity P z + q + A^T y = 0: the e-columns give equal dynamics multipliers at
        every step and the last one is 0, so all are 0; each slack has w_s + y_s = 0 (no pair
        row is stored: their multipliers are 0); each u_k,i has 2 w_k (u^_i - u_perf,i) +
        sum_m nu_kmi n_m = 0, so the polygon rows carry nu_kmi = 2 w_k mu_im (w_0 = 1,
        w_k = ``later_weight``, mu the projection's multipliers).
        """
        n, h = self._n, self.horizon
        nu = 2.0 * self._step_weights()[:, None, None] * mult.T[None]  # (H, M, N)
        empty = np.zeros(0, dtype=np.int64)
        return PlanDuals(np.zeros((h, n, 2)), nu, empty, np.zeros((h, 0)), np.zeros(0))

    def _skipped(self, u_perf, u_max, u_hat, mult, dropped: int) -> FilterOutput:
        """Output of a step answered by :meth:`pair_rows_hold`; stores plan and duals."""
        n = self._n
        info = self._skip_info()
        plan = clip_speed(np.broadcast_to(u_hat, (self.horizon, n, 2)), u_max)
        self._plan = plan
        if self.solver == "osqp":
            self._duals = self._optimal_duals(mult)
        info = replace(info, collision_pairs_dropped=dropped, plan=plan)
        return self._output(plan[0].copy(), u_perf, u_max, np.zeros(n, dtype=bool), info)

    def _pair_geometry(self, q, q_nom, slots, active) -> np.ndarray:
        """The slot rows' parameters, flattened as the CasADi function expects them.

        Exact solver: the nominal relative positions n_k = q^_i,k - q^_j,k. Linear rows
        ``normal . (e_i - e_j) + offset + s >= 0`` (e in m/s, q = q^ + dt e):
        - collision: the halfspace r . d >= r_c with d the unit nominal direction n_k / |n_k|,
          or the current direction q_ij / |q_ij| where the nominal pair has crossed
          (n_k . q_ij <= 0); the halfspace lies inside |r| >= r_c, so the row is
          conservative and never pulls a pair through itself: normal d, offset
          (n_k . d - r_c) / dt;
        - link: |r|^2 <= R_c^2 linearised at n_k: normal -n_k/|n_k|, offset
          (R_c^2 - |n_k|^2) / (2 dt |n_k|).
        Unused slots get any finite values (their bounds are open).
        """
        rel, normal, offset = self._geometry(q, q_nom, slots, active, self._k_coll)
        if self.solver == "ipopt":
            return rel.ravel()
        return np.concatenate([normal.ravel(), offset.ravel()])

    def _geometry(self, q, q_nom, slots, active, n_coll: int):
        """Per-slot arrays of :meth:`_pair_geometry`: rel (H, K, 2) and, for the linear rows,
        normal (H, K, 2) and offset (H, K) (None, None for IPOPT); slots[:n_coll] are
        collision rows, the rest links. Every entry depends on its own slot only."""
        rel = q_nom[:, slots[:, 0]] - q_nom[:, slots[:, 1]]  # (H, K, 2)
        rel[:, ~active] = (1.0, 0.0)
        if self.solver == "ipopt":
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
                (np.einsum("hkc,hkc->hk", rel[:, :c], d_coll) - self.r_coll) / self.dt,
                (self.r_conn**2 - dist[:, c:] ** 2) / (2 * self.dt * dist[:, c:]),
            ],
            axis=1,
        )
        return rel, normal, offset

    def _near_pairs(self, q_nom, u_max) -> tuple[np.ndarray, int]:
        """The collision pairs (indices into all_pairs) and how many near pairs were left out.

        Collision slots take the pairs that could come closer than r_c within the horizon
        (nominal distance < r_c + H dt 2 U_max), closest first; if there are more than
        ``collision_slots``, the farthest are left out (and counted).
        """
        iu, ju = self._pairs
        rel = q_nom[:, iu] - q_nom[:, ju]
        closest = np.hypot(rel[..., 0], rel[..., 1]).min(axis=0)  # (P,)
        reach = self.horizon * self.dt * 2.0 * float(u_max.max())
        near = np.flatnonzero(closest < self.r_coll + reach)
        near = near[np.argsort(closest[near], kind="stable")]
        dropped = max(near.size - self._k_coll, 0)
        return near[: self._k_coll], int(dropped)

    def _protected_links(self, q) -> np.ndarray:
        """The protected links (indices into all_pairs): a spanning tree, N - 1 at most."""
        if self.prune:
            iu, ju = self._pairs
            links = pair_links(q, iu, ju, self.params.r_com, self.edges, self._delivered)
        else:
            links = connectivity_pairs(q, self.params.r_com, self.edges, self._delivered)
        links = np.flatnonzero(links)
        return links[: self._k_conn]

    def _bind_slots(self, near, links) -> tuple[np.ndarray, np.ndarray]:
        """Bind pairs to slots: (K, 2) vessel indices and (K,) in-use mask for the collision
        pairs ``near`` and the links ``links`` (indices into all_pairs)."""
        iu, ju = self._pairs
        slots = np.zeros((self._k_coll + self._k_conn, 2), dtype=np.int64)
        slots[:, 1] = 1  # unused slots point at a valid pair
        active = np.zeros(slots.shape[0], dtype=bool)
        slots[: near.size] = np.column_stack([iu[near], ju[near]])
        active[: near.size] = True
        c = self._k_coll
        slots[c : c + links.size] = np.column_stack([iu[links], ju[links]])
        active[c : c + links.size] = True
        return slots, active

    def _fallback_control(self, obs: Observation, u_perf: np.ndarray) -> tuple[np.ndarray, str]:
        """The first step of the shifted previous plan (clipped to U_max), which becomes the
        plan; without a plan, the fallback filter's control."""
        if self._plan is None:
            return super()._fallback_control(obs, u_perf)
        self._plan = np.concatenate([self._plan[1:], self._plan[-1:]])
        u_max = self.params.u_max_array(self._n)
        return clip_speed(self._plan[:1], u_max)[0], "shifted previous plan"
