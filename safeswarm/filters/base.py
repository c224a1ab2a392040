"""The SafetyFilter interface shared by every safety layer.

A safety filter maps the fleet's performance controls to the controls actually applied:

    u = filter(obs, u_perf),   |u_i| <= U_max,i for every vessel i.

Filters may keep state between calls (hysteresis edges, warm starts); ``reset`` clears it.

The inputs are checked before any filter uses them (:func:`check_inputs`, called first by
every registered filter): the positions must be finite, ``u_perf`` of shape (N, 2), finite,
and within the thrust bound,

    |u_perf,i| <= U_max,i (1 + THRUST_TOL) + 1e-15,   THRUST_TOL = 1e-9,

the rule by which the simulator refuses a performance policy's controls. Anything else raises
``ValueError`` naming the first offending vessel and why; nothing is projected or replaced,
since an over-limit or non-finite performance control is a bug of the policy that a safety
layer must not hide. A refused call leaves the filter's state as it was. Controls over
U_max,i by less than the tolerance are used as given (a passthrough then returns them).

Every call reports, per vessel, the weight of the safety term and a status, so that a solver
failure is never hidden: the simulator records both and the metrics count them. Diagnostics
that the simulator does not record travel in ``FilterOutput.info``, a typed record: a
:class:`SolverInfo` for the optimising filters (CBF-QP, MPC), the filter's own
:class:`FilterInfo` subclass for LISIC and RC, None for the passthrough.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from safeswarm.config import SwarmParams
from safeswarm.ocean.base import CurrentField
from safeswarm.trajectory import FilterStatus

__all__ = [
    "THRUST_TOL",
    "FilterInfo",
    "FilterOutput",
    "FilterStatus",
    "Observation",
    "Passthrough",
    "SafetyFilter",
    "SolverInfo",
    "check_inputs",
]

#: Relative tolerance of the thrust bound |u_i| <= U_max,i (1 + THRUST_TOL) + 1e-15 on the
#: filters' inputs (:func:`check_inputs`); the simulator refuses controls by the same rule.
THRUST_TOL = 1e-9


@dataclass(frozen=True)
class Observation:
    """What a filter sees at time ``t``.

    Parameters
    ----------
    t : float
        Time [s].
    positions : array (N, 2)
        Vessel positions [m].
    forecast : CurrentField or None
        Forecast currents that predictive filters may use, as issued at ``t``: the simulator
        hands the issue in force at ``t`` (:func:`~safeswarm.ocean.forecasts.forecast_as_issued`),
        so a prediction for t + lead never reads a later issue. LISIC and RC ignore it.
    links : array (N, N) of bool or None
        Pairs whose messages got through this step (dropped links,
        :class:`safeswarm.faults.LinkDrop`): symmetric, False on the diagonal. A pair not in
        links is not seen: neither end knows the other's position this step. None: every
        pair is seen (the fault-free model).
    views : array (N, N, 2) or None
        What each vessel believes (stale positions, :class:`safeswarm.faults.StalePositions`):
        ``views[i, j]`` is where vessel i believes vessel j is [m], ``views[i, i]`` its own
        current position (``positions[i]``). None: every vessel sees ``positions``. The two
        compose: a pair not in ``links`` is not seen, whatever its view.

    A filter that does not model ``links`` or ``views`` refuses an observation that has them
    (:func:`check_inputs` without ``handles``), rather than ignoring them.
    """

    t: float
    positions: np.ndarray
    forecast: CurrentField | None = None
    links: np.ndarray | None = None
    views: np.ndarray | None = None


@dataclass(frozen=True)
class FilterInfo:
    """Base of the typed diagnostics records in :attr:`FilterOutput.info`.

    Each filter that reports diagnostics defines a frozen subclass with typed fields; the
    simulator does not record them.
    """


@dataclass(frozen=True, eq=False)
class SolverInfo(FilterInfo):
    """Diagnostics of one call of an optimising filter (CBF-QP, MPC).

    Attributes
    ----------
    solver_status : str
        The solver's own status text; ``"skipped"`` when the inactive-step shortcut answered
        the call, the reason of the failure when the fallback answered it.
    skipped : bool
        This call was answered by the shortcut (no solver call).
    skipped_steps : int
        Calls answered by the shortcut since the last ``reset``, this one included.
    iterations : int or None
        Solver iterations (0 for a skipped call); None where not reported (MPC solves,
        failures).
    max_slack : float or None
        Largest slack max_k s_k of the solution [m/s] (0 for a skipped call); None on
        failure.
    fallback : str or None
        On failure, what gave the control: the fallback filter's name, or ``"shifted
        previous plan"`` (MPC); None otherwise.
    collision_pairs_dropped : int or None
        MPC: near pairs left out for want of collision slots; None where not reported.
    plan : array (H, N, 2) or None
        MPC: the planned controls u_0 .. u_{H-1} [m/s]; None where not reported.
    """

    solver_status: str
    skipped: bool = False
    skipped_steps: int = 0
    iterations: int | None = None
    max_slack: float | None = None
    fallback: str | None = None
    collision_pairs_dropped: int | None = None
    plan: np.ndarray | None = None


@dataclass(frozen=True)
class FilterOutput:
    """Result of one filter call.

    Attributes
    ----------
    u : array (N, 2)
        Applied controls [m/s], |u_i| <= U_max,i.
    weight : array (N,)
        Weight of the safety term per vessel (c1 for LISIC, 0/1 modes for RC, 0 for B).
    status : array (N,) of int8
        :class:`FilterStatus` per vessel.
    mode : array (N,) of int8 or None
        Index into the filter's ``modes`` names per vessel, for filters that switch between
        modes (recorded by the simulator as ``mode``); None for the others.
    info : FilterInfo or None
        Filter-specific diagnostics, a typed record (not recorded by the simulator); None
        for filters that report none.
    """

    u: np.ndarray
    weight: np.ndarray
    status: np.ndarray
    mode: np.ndarray | None = None
    info: FilterInfo | None = None


class SafetyFilter(abc.ABC):
    """Base class of every safety layer.

    Subclasses implement :meth:`__call__` and, when they keep state, :meth:`reset`.
    :meth:`__call__` checks its inputs first with :func:`check_inputs` (a ``ValueError``
    naming the vessel for non-finite positions or controls, a wrong shape, or
    |u_perf,i| > U_max,i), so that what it returns is finite with |u_i| <= U_max,i or it
    raises; the contract test holds every registered filter to this.
    ``name`` is the short identifier used in study tables; a filter that switches between
    modes names them in ``modes`` and reports the index per vessel in ``FilterOutput.mode``.
    """

    name: str = "filter"
    modes: tuple[str, ...] = ()

    def reset(self, obs: Observation) -> None:  # noqa: B027 - stateless filters need nothing
        """Clear internal state at the start of a mission (default: nothing to clear)."""

    @abc.abstractmethod
    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
        """Return the applied controls for the performance controls ``u_perf`` (N, 2)."""


def _first(bad: np.ndarray) -> int:
    """Index of the first True entry of the mask ``bad`` (N,)."""
    return int(np.flatnonzero(bad)[0])


def _refusal(name: str, obs: Observation, why: str) -> ValueError:
    """The error of a refused call: ``"{name} at t={t}: {why}"``."""
    return ValueError(f"{name} at t={obs.t}: {why}")


def check_inputs(
    obs: Observation,
    u_perf: ArrayLike,
    u_max: ArrayLike | None,
    name: str = "filter",
    *,
    handles: tuple[str, ...] = (),
) -> tuple[np.ndarray, np.ndarray]:
    """The positions and performance controls of one filter call, checked.

    With N = len(obs.positions), the call is refused unless

    - the positions q are an (N, 2) array of finite numbers;
    - ``u_perf`` is an (N, 2) array of finite numbers;
    - |u_perf,i| <= U_max,i (1 + THRUST_TOL) + 1e-15 for every vessel i, with
      |u| = hypot(u_x, u_y) and THRUST_TOL = 1e-9 (not checked when ``u_max`` is None).

    The shapes are checked first, then finiteness (positions before controls), then the
    bound; the first check that fails names the first vessel that fails it. Cost O(N),
    nothing per pair; a call that passes reads the same arrays as before.

    Parameters
    ----------
    obs : Observation
        The observation; its ``positions`` are checked.
    u_perf : array_like (N, 2)
        Performance controls [m/s].
    u_max : float, array (N,) or None
        Thrust bound U_max,i [m/s]: one for the fleet or one per vessel (as
        ``SwarmParams.u_max``); None when the caller does not know it (the bound is then
        not checked).
    name : str
        The filter's name, which starts every message.
    handles : tuple of str
        The per-vessel fields of :class:`Observation` the filter models (``"links"``,
        ``"views"``); an observation with any other of them set is refused, so that no
        filter silently ignores a dropped link or a stale position. Given ones are checked:
        ``links`` an (N, N) bool array, symmetric, False on the diagonal; ``views`` an
        (N, N, 2) array of finite numbers.

    Returns
    -------
    (q, u_perf) : arrays (N, 2)
        The positions and performance controls as float64 arrays (the inputs themselves
        where they already are).

    Raises
    ------
    ValueError
        ``"{name} at t={t}: "`` followed by one of: ``positions of shape S, expected (N,
        2)``; ``vessel i: non-finite position [x, y]``; ``u_perf of shape S, expected (N, 2)
        for the N vessels of the observation``; ``vessel i: non-finite u_perf [ux, uy]``;
        ``U_max has K entries but the fleet has N``; ``vessel i: |u_perf| = s m/s exceeds
        U_max = U m/s (the performance controls must respect the thrust bound)``;
        ``FIELD is not modelled by this filter``; ``links ...`` / ``views ...`` for
        malformed fault fields.
    """
    q = np.asarray(obs.positions, dtype=float)
    u = np.asarray(u_perf, dtype=float)
    if q.ndim != 2 or q.shape[1] != 2:
        raise _refusal(name, obs, f"positions of shape {q.shape}, expected (N, 2)")
    if obs.links is not None or obs.views is not None:
        _check_fault_fields(obs, q, name, handles)
    n = q.shape[0]
    if u.shape != (n, 2):
        raise _refusal(
            name, obs, f"u_perf of shape {u.shape}, expected ({n}, 2) for the {n} vessels "
            "of the observation",
        )  # fmt: skip
    # a NaN or an infinity makes the sum non-finite, so a finite sum clears both arrays at
    # once (a sum that overflows is checked entry by entry)
    if not math.isfinite(float(q.sum()) + float(u.sum())):
        for what, x in (("position", q), ("u_perf", u)):
            finite = np.isfinite(x).all(axis=1)
            if not finite.all():
                i = _first(~finite)
                raise _refusal(name, obs, f"vessel {i}: non-finite {what} {x[i].tolist()}")
    if u_max is None:
        return q, u
    speed = np.hypot(u[:, 0], u[:, 1])
    if isinstance(u_max, float | int):  # one bound for the fleet: compare the largest speed
        if not speed.max(initial=0.0) > u_max * (1.0 + THRUST_TOL) + 1e-15:
            return q, u
        bound = np.full(n, float(u_max))
    else:
        bound = np.asarray(u_max, dtype=float)
        if bound.ndim == 0:
            bound = np.full(n, bound)
        elif bound.shape != (n,):
            raise _refusal(name, obs, f"U_max has {bound.size} entries but the fleet has {n}")
    over = speed > bound * (1.0 + THRUST_TOL) + 1e-15
    if over.any():
        i = _first(over)
        raise _refusal(
            name, obs, f"vessel {i}: |u_perf| = {speed[i]:.6g} m/s exceeds U_max = "
            f"{bound[i]:.6g} m/s (the performance controls must respect the thrust bound)",
        )  # fmt: skip
    return q, u


_FAULT_FIELDS = {"links": "dropped links", "views": "stale positions"}


def _check_fault_fields(obs: Observation, q: np.ndarray, name: str, handles: tuple) -> None:
    """Refuse the per-vessel fields a filter does not model; check the shapes of the others."""
    for field, what in _FAULT_FIELDS.items():
        if getattr(obs, field) is not None and field not in handles:
            raise _refusal(
                name, obs, f"Observation.{field} ({what}) is not modelled by this filter; "
                "run it without that fault",
            )  # fmt: skip
    n = q.shape[0]
    if obs.links is not None:
        links = np.asarray(obs.links)
        if links.dtype != np.bool_ or links.shape != (n, n):
            raise _refusal(name, obs, f"links: expected an ({n}, {n}) bool array, got "
                           f"{links.dtype} {links.shape}")  # fmt: skip
        if links.diagonal().any() or not np.array_equal(links, links.T):
            raise _refusal(name, obs, "links: must be symmetric and False on the diagonal")
    if obs.views is not None:
        views = np.asarray(obs.views, dtype=float)
        if views.shape != (n, n, 2):
            raise _refusal(name, obs, f"views: expected shape ({n}, {n}, 2), got {views.shape}")
        if not np.isfinite(views).all():
            raise _refusal(name, obs, "views: non-finite believed positions")


class Passthrough(SafetyFilter):
    """The no-filter baseline (mt-HJR-B): ``u = u_perf``, weight 0, status ok, info None.

    Parameters
    ----------
    params : SwarmParams, optional
        Gives U_max,i, against which the inputs are checked as by every other layer
        (:func:`check_inputs`; the registry's :func:`~safeswarm.filters.build` passes the
        study's). Default ``SwarmParams()``: the fleet default U_max = 0.1 m/s, so a fleet
        with a larger bound passes its own ``params``.

    Stateless: it needs no :meth:`reset` and takes fleets of any size. It ignores
    ``links`` and ``views`` (it uses no other vessel's position).

    Raises
    ------
    ValueError
        From a call, as :func:`check_inputs` refuses its inputs, e.g. ``passthrough at
        t=0.0: vessel 1: |u_perf| = 1000 m/s exceeds U_max = 0.1 m/s (...)``.

    Examples
    --------
    >>> import numpy as np
    >>> obs = Observation(t=0.0, positions=np.array([[0.0, 0.0], [5e3, 0.0]]))
    >>> out = Passthrough()(obs, np.array([[0.05, 0.0], [0.0, -0.1]]))
    >>> out.u.tolist(), out.weight.tolist(), out.status.tolist()
    ([[0.05, 0.0], [0.0, -0.1]], [0.0, 0.0], [0, 0])
    >>> Passthrough()(obs, np.array([[0.05, 0.0], [1000.0, 0.0]]))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: passthrough at t=0.0: vessel 1: |u_perf| = 1000 m/s exceeds U_max = 0.1 m/s ...
    """

    name = "passthrough"
    #: The fleet default, also for a subclass whose ``__init__`` does not call this one's.
    params: SwarmParams = SwarmParams()

    def __init__(self, params: SwarmParams | None = None) -> None:
        self.params = SwarmParams() if params is None else params

    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
        """``u_perf`` unchanged once checked: weight 0 and status ok for every vessel."""
        _, u = check_inputs(obs, u_perf, self.params.u_max, self.name, handles=("links", "views"))
        n = u.shape[0]
        return FilterOutput(
            u=np.array(u, dtype=float),
            weight=np.zeros(n),
            status=np.full(n, FilterStatus.OK, dtype=np.int8),
        )
