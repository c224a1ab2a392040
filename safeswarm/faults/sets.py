"""The registry of fault kinds and a set of faults applied together (:class:`FaultSet`)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from safeswarm.faults.base import Fault, FaultMission, FaultState
from safeswarm.faults.comms import LinkDrop, StalePositions
from safeswarm.faults.vessel import Actuation, ActuationState, PositionNoise, VesselFailure

FAULTS: dict[str, type[Fault]] = {
    "noise": PositionNoise,
    "failure": VesselFailure,
    "actuation": Actuation,
    "links": LinkDrop,
    "stale": StalePositions,
}


def fault_from_dict(kind: str, params: dict[str, Any]) -> Fault:
    """The fault of kind ``kind`` (a key of :data:`FAULTS`) with keyword ``params``."""
    if kind not in FAULTS:
        raise ValueError(f"unknown fault {kind!r}; known: {list(FAULTS)}")
    cls = FAULTS[kind]
    known = [f.name for f in fields(cls)]
    unknown = sorted(set(params) - set(known))
    if unknown:
        raise ValueError(f"{kind}: unknown parameters {unknown}; known: {known}")
    return cls(**params)


class FaultRealisation:
    """A started :class:`FaultSet`: the states' hooks combined in the set's order.

    ``observe`` applies every state's in turn; ``failed(t, n)`` is the union of the
    failures; ``delivered`` and ``views`` are those of the one state that gives them (None
    without); ``actuator`` is the set's :class:`ActuationState` (None without actuation).
    """

    def __init__(self, states: list[FaultState]) -> None:
        self.states = states
        self.actuator = next((s for s in states if isinstance(s, ActuationState)), None)

    def observe(self, t: float, q: np.ndarray) -> np.ndarray:
        """Positions (N, 2) seen at t: every state's ``observe`` applied in turn to ``q``."""
        for state in self.states:
            q = state.observe(t, q)
        return q

    def delivered(self, t: float, q: np.ndarray) -> np.ndarray | None:
        """(N, N) bool: the pairs every state delivers at t (None: no state drops links)."""
        out = None
        for state in self.states:
            links = state.delivered(t, q)
            if links is not None:
                out = links if out is None else out & links
        return out

    def views(self, t: float, seen: np.ndarray) -> np.ndarray | None:
        """(N, N, 2) believed positions of the one state that gives them (None: none does).

        ``ValueError`` when two states give views.
        """
        out = None
        for state in self.states:
            views = state.views(t, seen)
            if views is not None:
                if out is not None:
                    raise ValueError("faults: two faults give views")
                out = views
        return out

    def failed(self, t: float, n: int) -> np.ndarray:
        """(n,) bool: the vessels failed by t in any state (the union)."""
        out = np.zeros(n, dtype=bool)
        for state in self.states:
            mask = state.failed(t)
            if mask is not None:
                out |= mask
        return out


@dataclass(frozen=True)
class FaultSet:
    """Faults applied together, at most one of each kind, kept in the order of :data:`FAULTS`.

    That order (noise, failure, actuation, ...) holds whatever order they are given in.

    :meth:`start` gives each fault its own stream, ``rng.spawn``: adding a fault to a set
    does not change the draws of the others.
    """

    faults: tuple[Fault, ...] = ()

    def __post_init__(self) -> None:
        if not all(isinstance(f, Fault) for f in self.faults):
            raise TypeError(f"faults: expected Fault instances, got {self.faults!r}")
        kinds = [f.kind for f in self.faults]
        if len(set(kinds)) != len(kinds):
            raise ValueError(f"faults: at most one fault of each kind, got {kinds}")
        order = list(FAULTS)
        ordered = tuple(sorted(self.faults, key=lambda f: order.index(f.kind)))
        object.__setattr__(self, "faults", ordered)

    def __bool__(self) -> bool:
        return bool(self.faults)

    def kind(self, kind: str) -> Fault | None:
        """The set's fault of ``kind``, or None."""
        return next((f for f in self.faults if f.kind == kind), None)

    @property
    def label(self) -> str:
        """The faults' labels joined with ``+`` (``none`` for the empty set)."""
        return "+".join(f.label for f in self.faults) or "none"

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Kind -> parameters; :meth:`from_dict` gives an equal set."""
        return {f.kind: f.to_dict() for f in self.faults}

    @classmethod
    def from_dict(cls, d: dict[str, dict[str, Any]]) -> FaultSet:
        """The set of the faults ``d`` gives, kind -> parameters (:meth:`to_dict`'s form)."""
        return cls(tuple(fault_from_dict(kind, dict(params)) for kind, params in d.items()))

    def start(self, mission: FaultMission, rng: np.random.Generator) -> FaultRealisation:
        """The set's per-mission state; one child stream of ``rng`` per fault kind.

        The stream is chosen by the kind's place in :data:`FAULTS`, so a fault's draws do not
        depend on the other faults.
        """
        streams = rng.spawn(len(FAULTS))
        order = list(FAULTS)
        states = []
        for f in self.faults:
            states.append(f.start(mission, streams[order.index(f.kind)]))
        return FaultRealisation(states)
