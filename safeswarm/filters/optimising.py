"""The common base of the optimising safety filters (CBF-QP and MPC).

Both filters solve, every step, a problem of minimal intervention over the fleet's controls,

    min  |u - u_perf|^2 (+ later steps)  +  slack penalties
    s.t. pair rows (collision: every near pair; connectivity: the protected links),
         |u_i| <= U_max,i (an inscribed M-gon for the QPs),

with radii r_c = R_coll + collision_margin and R_c = R_com - connectivity_margin. This module
holds what they share and nothing that differs:

- the checked constructor options (dt, margins, edges, slack weight, polygon sides,
  fallback, tolerance, ``skip_inactive``) and the counters ``skipped_steps`` and
  ``solved_steps``;
- :meth:`OptimisingFilter.reset`: the structure (QP, CasADi functions) is built once per
  fleet size by the subclass's ``_build`` and only reused afterwards;
- the step output: the speed clip :func:`clip_speed` and the intervention weight
  |u_i - u_perf,i| / (2 U_max,i) in [0, 1];
- the input check (:meth:`OptimisingFilter._checked_inputs`, i.e.
  :func:`~safeswarm.filters.base.check_inputs`), before anything else of a call;
- the failure fallback: status failed for every vessel, weight 1, and the fallback filter's
  control (the MPC first tries its shifted previous plan), clipped to |u_i| <= U_max,i;
- the spanning-tree shortcut of the inactive-step test (:meth:`OptimisingFilter._tree_settles`);
- the hook :meth:`OptimisingFilter._new_fleet` (all pairs and the structure; a pruning filter,
  ``prune=True``, chooses its pairs per step instead);
- the coordinator's model of dropped links and stale positions (beyond the paper). Both
  filters are centralised: one coordinator solves for the fleet from what reached it.
  Stale positions (:attr:`Observation.views`): it knows every vessel's delayed message,
  views[i, j] (the same for every receiver i != j, else ``ValueError``), and builds the
  whole problem at those positions (:func:`coordinator_positions`), the vessels' own
  current positions included: one problem cannot be posed at a different fleet for each
  row. Dropped links (:attr:`Observation.links`): connectivity rows only on delivered
  links (the links chosen, e.g. the spanning tree, over the threshold graph restricted to
  ``links``); collision rows on every pair as without faults (positions are known, if
  stale). ``edges="lambda2"`` refuses ``links`` (its smooth graph has no per-link rows).
  The shortcut's triangle test (:func:`outside_every_tree`, on the full threshold graph)
  is not used with ``links``: the tree's own rows decide;
- the forecast correction (``drift_gain``, beyond the paper): a
  :class:`~safeswarm.filters.drift.DriftObserver` estimates each vessel's forecast error
  b from the drift its last step showed, and every forecast current the filter uses is
  v^ + b. Off (None) by default: the filters then use v^ as before, number for number.
"""

from __future__ import annotations

import abc

import numpy as np

from safeswarm.config import SwarmParams
from safeswarm.filters.barriers import all_pairs, input_polygon, outside_every_tree
from safeswarm.filters.base import FilterOutput, Observation, SafetyFilter, SolverInfo, check_inputs
from safeswarm.filters.drift import DriftObserver
from safeswarm.filters.lisic import LISIC
from safeswarm.trajectory import FilterStatus

__all__ = [
    "SKIPPED",
    "OptimisingFilter",
    "barrier_radii",
    "checked_forecast",
    "clip_speed",
    "coordinator_positions",
    "first_nonfinite",
]

#: ``SolverInfo.solver_status`` of a call answered by the inactive-step shortcut.
SKIPPED = "skipped"


def coordinator_positions(obs: Observation) -> np.ndarray:
    """The positions (N, 2) [m] a central coordinator knows.

    ``positions`` without views, else the message of each vessel j that reached the others,
    q_c,j = views[i, j] (i != j), which must be the same for every receiver i
    (``ValueError`` otherwise; one vessel: its own position).
    """
    q = np.asarray(obs.positions, dtype=float)
    if obs.views is None or q.shape[0] < 2:
        return q
    n = q.shape[0]
    views = np.asarray(obs.views, dtype=float)
    idx = np.arange(n)
    q_c = views[(idx + 1) % n, idx]
    off = ~np.eye(n, dtype=bool)
    if not np.all(views[off] == np.broadcast_to(q_c, (n, n, 2))[off]):
        raise ValueError(
            f"at t={obs.t}: views differ between receivers; a central coordinator needs one "
            "message per vessel (views[i, j] the same for every i != j)"
        )
    return q_c


def checked_forecast(name: str, obs: Observation, t: float, q: np.ndarray) -> np.ndarray:
    """The forecast current ``obs.forecast.velocity(t, q)`` (N, 2) [m/s].

    Raises ``ValueError`` naming the filter ``name`` and the first vessel where it is not
    finite, rather than letting a NaN reach a filter's decisions.
    """
    if obs.forecast is None:
        raise ValueError(f"{name} at t={obs.t}: the observation carries no forecast field")
    v = obs.forecast.velocity(t, q)
    if (i := first_nonfinite(v)) is not None:
        raise ValueError(
            f"{name} at t={obs.t}: vessel {i}: the forecast gives the non-finite "
            f"current {np.asarray(v[i]).tolist()} at t={t}, {q[i].tolist()}"
        )
    return v


def first_nonfinite(v: np.ndarray) -> int | None:
    """The first row of ``v`` (P, 2) with a non-finite entry; None when every row is finite."""
    bad = np.flatnonzero(~np.isfinite(v).all(axis=1))
    return int(bad[0]) if bad.size else None


def clip_speed(u: np.ndarray, u_max: np.ndarray) -> np.ndarray:
    """Scale each control of ``u`` (..., N, 2) into |u_i| <= U_max,i.

    u_i min(1, U_max,i / max(|u_i|, 1e-300)): a guard against the solver's tolerance (and
    rounding), a no-op for controls already inside.
    """
    speed = np.hypot(u[..., 0], u[..., 1])
    return u * np.minimum(1.0, u_max / np.maximum(speed, 1e-300))[..., None]


def barrier_radii(
    params: SwarmParams,
    dt: float,
    collision_margin: float,
    connectivity_margin: float,
    slack_weight: float,
) -> tuple[float, float]:
    """The barrier layers' shared settings, checked: r_c = R_coll + margin, R_c = R_com - margin.

    Raises
    ------
    ValueError
        ``dt`` or ``slack_weight`` not positive, a negative collision margin, or a
        connectivity margin outside [0, R_com - R_coll - collision_margin).
    """
    if not dt > 0:
        raise ValueError(f"dt: must be positive, got {dt!r}")
    if collision_margin < 0:
        raise ValueError(f"collision_margin: must be >= 0, got {collision_margin!r}")
    if not 0 <= connectivity_margin < params.r_com - params.r_coll - collision_margin:
        raise ValueError(f"connectivity_margin: out of range, got {connectivity_margin!r}")
    if not slack_weight > 0:
        raise ValueError(f"slack_weight: must be positive, got {slack_weight!r}")
    return params.r_coll + collision_margin, params.r_com - connectivity_margin


class OptimisingFilter(SafetyFilter):
    """Base of the filters that solve a minimal-intervention problem every step.

    Parameters
    ----------
    params : SwarmParams
        R_com, R_coll, U_max.
    dt : float
        Prediction step [s] (the control period).
    collision_margin, connectivity_margin : float
        Margins [m] added to R_coll and taken from R_com: r_c = R_coll + collision_margin,
        R_c = R_com - connectivity_margin, with 0 <= connectivity_margin < R_com - r_c.
    edges : str
        Which links to protect, one of the subclass's ``edge_choices``.
    slack_weight : float
        Linear penalty w > 0 on each slack [per m/s].
    polygon_sides : int
        Sides M >= 8 of the inscribed input polygon.
    fallback : SafetyFilter, optional
        Gives the control when the solver fails (default: LISIC with the same parameters).
    eps : float
        Solver tolerance.
    skip_inactive : bool
        Answer a step whose rows all hold at the unconstrained optimum without the solver.
    drift_gain : float or None, optional
        Correct the forecast online (beyond the paper): a
        :class:`~safeswarm.filters.drift.DriftObserver` with this gain beta in (0, 1]
        estimates each vessel's forecast error b from the drift its last step showed, and
        the filter predicts with v^ + b. None (the default): the forecast as it is.

    Attributes
    ----------
    skipped_steps, solved_steps : int
        Calls since the last :meth:`reset` answered by the shortcut and by the solver.

    Notes
    -----
    Subclasses build their fixed structure in ``_build(n)`` (called by :meth:`reset` when
    the fleet size changes, with ``_pairs`` = :func:`all_pairs` set) and name the accepted
    ``edges`` in ``edge_choices``; their ``__call__`` starts with :meth:`_checked_inputs`.
    Invalid inputs raise ``ValueError`` naming the vessel (before the solver or the state
    is touched); a call on a fleet size that :meth:`reset` did not see raises
    ``RuntimeError``; a call without a forecast raises ``ValueError``.
    """

    #: The accepted values of ``edges`` (the first one is the default).
    edge_choices: tuple[str, ...] = ("mst",)
    #: Whether the filter carries rows only for the pairs that can bind (set by subclasses).
    prune: bool = False

    def __init__(
        self,
        params: SwarmParams,
        dt: float,
        collision_margin: float,
        connectivity_margin: float,
        edges: str,
        slack_weight: float,
        polygon_sides: int,
        fallback: SafetyFilter | None,
        eps: float,
        skip_inactive: bool,
        drift_gain: float | None = None,
    ) -> None:
        if edges not in self.edge_choices:
            expected = ", ".join(repr(choice) for choice in self.edge_choices)
            raise ValueError(f"edges: expected one of {expected}, got {edges!r}")
        self.r_coll, self.r_conn = barrier_radii(
            params, dt, collision_margin, connectivity_margin, slack_weight
        )
        self.params = params
        self.dt, self.edges = float(dt), edges
        self.slack_weight = float(slack_weight)
        self.normals, self.apothem = input_polygon(polygon_sides)
        self.fallback = fallback if fallback is not None else LISIC(params)
        self.eps = float(eps)
        self.skip_inactive = bool(skip_inactive)
        self.drift = None if drift_gain is None else DriftObserver(drift_gain)
        self.skipped_steps = 0
        self.solved_steps = 0
        self._fleet_size: int | None = None  # N of the structure built by reset
        self._delivered: np.ndarray | None = None  # this step's Observation.links

    @property
    def _n(self) -> int:
        """The fleet size N of the structure :meth:`reset` built."""
        if self._fleet_size is None:
            raise RuntimeError(f"{type(self).__name__}: call reset(obs) first")
        return self._fleet_size

    @abc.abstractmethod
    def _build(self, n: int) -> None:
        """Build the solver structure for a fleet of ``n`` vessels."""

    def reset(self, obs: Observation) -> None:
        """Build the structure if the fleet size changed; zero the counters; reset the fallback."""
        n = obs.positions.shape[0]
        if self._fleet_size != n:
            self._new_fleet(n)
            self._fleet_size = n
        self.skipped_steps = 0
        self.solved_steps = 0
        self.fallback.reset(obs)
        if self.drift is not None:
            self.drift.reset()

    def _new_fleet(self, n: int) -> None:
        """Set the pair list and build the structure for a new fleet size ``n``.

        All pairs (:func:`all_pairs`) and ``_build(n)``; pruned filters build later, per step.
        """
        self._pairs = all_pairs(n)
        self._build(n)

    def _checked_inputs(self, obs: Observation, u_perf: np.ndarray) -> np.ndarray:
        """``u_perf`` as a float64 (N, 2) array once :func:`check_inputs` accepts the call.

        Accepted: finite positions and controls of matching shapes, |u_perf,i| <= U_max,i
        (links and views of the right shapes).
        """
        handles = ("links", "views")
        return check_inputs(obs, u_perf, self.params.u_max, self.name, handles=handles)[1]

    def _positions(self, obs: Observation) -> np.ndarray:
        """The coordinator's positions (N, 2) (:func:`coordinator_positions`).

        After checking the forecast and the fleet size; keeps ``obs.links`` for this step's
        links.
        """
        if obs.forecast is None:
            raise ValueError(
                f"{type(self).__name__}: the observation carries no forecast field (it "
                "predicts the currents): pass forecast=FIELD to simulate(), or build "
                "Observation(t, positions, forecast=FIELD)"
            )
        if obs.links is not None and self.edges == "lambda2":
            raise ValueError(
                f"{self.name} at t={obs.t}: Observation.links (dropped links) is not modelled "
                "with edges='lambda2'; use edges='mst' or 'all'"
            )
        q = np.asarray(obs.positions, dtype=float)
        n = q.shape[0]
        if self._fleet_size != n:
            raise RuntimeError(
                f"{type(self).__name__}: call reset(obs) for this {n}-vessel fleet first"
            )
        self._delivered = None if obs.links is None else np.asarray(obs.links, dtype=bool)
        return coordinator_positions(obs)

    def _observe_drift(self, obs: Observation) -> None:
        """Feed the drift observer (``drift_gain``) this call's positions and the forecast there.

        Before the call's control is chosen; nothing without the observer.
        """
        if self.drift is None:
            return
        q = self._positions(obs)
        self.drift.observe(obs.t, q, self._raw_forecast(obs, obs.t, q))

    def _forecast_velocity(self, obs: Observation, t: float, q: np.ndarray) -> np.ndarray:
        """The current (N, 2) [m/s] the filter predicts with at positions ``q`` (now or predicted).

        The forecast v^(t, q), plus the drift observer's estimate b of its error where
        ``drift_gain`` is set (v^ + b, the same b at every t and q of the call).
        """
        v = self._raw_forecast(obs, t, q)
        return v if self.drift is None else self.drift.corrected(v)

    def _raw_forecast(self, obs: Observation, t: float, q: np.ndarray) -> np.ndarray:
        """The forecast current v^(t, q) (N, 2) [m/s] at positions ``q`` (:func:`checked_forecast`).

        Checked: a barrier row of a vessel with a non-finite current would silently be
        switched off (CBF) or break the solver (MPC).
        """
        return checked_forecast(self.name, obs, t, q)

    def _tree_settles(self, q: np.ndarray, failing: np.ndarray) -> bool:
        """Whether link rows that fail (pair indices ``failing``) cannot matter.

        True when none fails or, for spanning-tree links, when no minimum spanning tree can
        contain any of them (:func:`outside_every_tree`); then the tree need not be computed.
        """
        if failing.size == 0:
            return True
        if self.prune or self._delivered is not None:
            # with dropped links the tree is over the delivered graph, which the triangle
            # test (on the full threshold graph) does not describe
            # the pruned filters compute the (sparse, cheap) tree instead of the dense
            # triangle test: False only sends the caller on to the tree's own rows
            return False
        iu, ju = self._pairs
        return self.edges == "mst" and bool(np.all(outside_every_tree(q, iu[failing], ju[failing])))

    def _skip_info(self) -> SolverInfo:
        """Count a call answered by the shortcut and describe it."""
        self.skipped_steps += 1
        return SolverInfo(
            solver_status=SKIPPED,
            skipped=True,
            skipped_steps=self.skipped_steps,
            iterations=0,
            max_slack=0.0,
        )

    def _output(
        self,
        u: np.ndarray,
        u_perf: np.ndarray,
        u_max: np.ndarray,
        relaxed: np.ndarray,
        info: SolverInfo,
    ) -> FilterOutput:
        """The step's output for the (speed-clipped) controls ``u``.

        ``weight`` is the intervention min(|u_i - u_perf,i| / (2 U_max,i), 1); ``status``
        relaxed where ``relaxed`` (N,) is set, ok elsewhere.
        """
        du = np.hypot(*(u - u_perf).T)
        if self.drift is not None:
            self.drift.applied(u)
        return FilterOutput(
            u=u,
            weight=np.minimum(du / (2.0 * u_max), 1.0),
            status=np.where(relaxed, FilterStatus.RELAXED, FilterStatus.OK).astype(np.int8),
            info=info,
        )

    def _fallback_control(self, obs: Observation, u_perf: np.ndarray) -> tuple[np.ndarray, str]:
        """Control (N, 2) when the solver fails and what gave it: the fallback filter, afresh.

        The fallback filter is started afresh at ``obs``.
        """
        self.fallback.reset(obs)
        return self.fallback(obs, u_perf).u, self.fallback.name

    def _fail(self, obs: Observation, u_perf: np.ndarray, reason: str) -> FilterOutput:
        """The documented fallback: :meth:`_fallback_control` clipped to the thrust bound.

        Weight 1 and status failed for every vessel, ``reason`` as the solver status.

        The control is u_i min(1, U_max,i / |u_i|) (:func:`clip_speed`, a no-op for a
        control already inside), so a fallback that overshoots cannot break
        |u_i| <= U_max,i. A fallback control of the wrong shape or with a non-finite entry
        cannot be repaired: ``RuntimeError`` naming the (first) vessel, the fallback and the
        solver's failure.
        """
        n = self._n
        u, used = self._fallback_control(obs, u_perf)
        u = np.asarray(u, dtype=float)
        where = f"{self.name} at t={obs.t}: the solver failed ({reason}) and the fallback {used}"
        if u.shape != (n, 2):
            raise RuntimeError(f"{where} returned controls of shape {u.shape}, expected ({n}, 2)")
        finite = np.isfinite(u).all(axis=1)
        if not finite.all():
            i = int(np.flatnonzero(~finite)[0])
            raise RuntimeError(
                f"{where} returned the non-finite control {u[i].tolist()} for vessel {i}"
            )
        u = clip_speed(u, self.params.u_max_array(n))
        if self.drift is not None:
            self.drift.applied(u)
        return FilterOutput(
            u=u,
            weight=np.ones(n),
            status=np.full(n, FilterStatus.FAILED, np.int8),
            info=SolverInfo(solver_status=reason, fallback=used, skipped_steps=self.skipped_steps),
        )
