"""The SafetyFilter interface shared by every safety layer.

A safety filter maps the fleet's performance controls to the controls actually applied:

    u = filter(obs, u_perf),   |u_i| <= U_max,i for every vessel i.

Filters may keep state between calls (hysteresis edges, warm starts); ``reset`` clears it.
Every call reports, per vessel, the weight of the safety term and a status, so that a solver
failure is never hidden: the simulator records both and the metrics count them. Diagnostics
that the simulator does not record travel in ``FilterOutput.info``, a typed record: a
:class:`SolverInfo` for the optimising filters (CBF-QP, MPC), the filter's own
:class:`FilterInfo` subclass for LISIC and RC, None for the passthrough.
"""

from __future__ import annotations

import abc
import enum
from dataclasses import dataclass

import numpy as np

from safeswarm.ocean.base import CurrentField

__all__ = [
    "FilterInfo",
    "FilterOutput",
    "FilterStatus",
    "Observation",
    "Passthrough",
    "SafetyFilter",
    "SolverInfo",
]


class FilterStatus(enum.IntEnum):
    """Per-vessel outcome of one filter call (stored as int8 in trajectories)."""

    OK = 0  #: the filter solved its problem as posed
    RELAXED = 1  #: constraints were relaxed (slack active) to find a control
    FAILED = 2  #: the solver failed; the control is a documented fallback

    @classmethod
    def meanings(cls) -> str:
        """CF ``flag_meanings`` string: ``"ok relaxed failed"``."""
        return " ".join(s.name.lower() for s in cls)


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
        Forecast currents that predictive filters may use; LISIC and RC ignore it.
    """

    t: float
    positions: np.ndarray
    forecast: CurrentField | None = None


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


class Passthrough(SafetyFilter):
    """The no-filter baseline (mt-HJR-B): ``u = u_perf``, weight 0, status ok, info None.

    Stateless: it needs no :meth:`reset` and takes fleets of any size.
    """

    name = "passthrough"

    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
        n = u_perf.shape[0]
        return FilterOutput(
            u=np.array(u_perf, dtype=float),
            weight=np.zeros(n),
            status=np.full(n, FilterStatus.OK, dtype=np.int8),
        )
