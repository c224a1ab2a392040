"""The fault protocol: parameters (:class:`Fault`) and per-mission states (:class:`FaultState`)."""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import Field, dataclass, fields
from typing import Any, ClassVar

import numpy as np


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angle(s) in [-pi, pi): ``wrap(a) = (a + pi) mod 2 pi - pi``.

    ``wrap(b - a)`` is the shortest signed turn from heading a to heading b.
    """
    return np.mod(np.asarray(a, dtype=float) + math.pi, 2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class FaultMission:
    """The mission as a fault's :meth:`Fault.start` sees it.

    Parameters
    ----------
    n_agents : int
        Number of vessels N.
    t0, t_end : float
        The mission's start and end [s].
    r_com : float
        The fleet's communication radius R_com [m] (the links a :class:`LinkDrop` drops).
    """

    n_agents: int
    t0: float
    t_end: float
    r_com: float


class FaultState:
    """Per-mission state of a fault: hooks that leave the world unchanged unless overridden."""

    def observe(self, t: float, q: np.ndarray) -> np.ndarray:
        """Positions (N, 2) [m] the controllers see at control instant t of true ``q``."""
        return q

    def failed(self, t: float) -> np.ndarray | None:
        """(N,) bool of vessels whose thruster has failed by t (None: no failures)."""
        return None

    def delivered(self, t: float, q: np.ndarray) -> np.ndarray | None:
        """(N, N) bool: pairs whose messages got through at t, true positions ``q``.

        None: all of them. Called once per control step.
        """
        return None

    def views(self, t: float, seen: np.ndarray) -> np.ndarray | None:
        """(N, N, 2) believed positions at t from the observed positions ``seen``.

        None: everyone sees ``seen``. Called once per control step.
        """
        return None


class Fault(ABC):
    """A fault: frozen parameters, a registry ``kind`` and a per-mission :meth:`start`."""

    kind: ClassVar[str]
    #: Set by ``@dataclass`` on each concrete fault (which :func:`dataclasses.fields` reads).
    __dataclass_fields__: ClassVar[dict[str, Field[Any]]]

    @abstractmethod
    def start(self, mission: FaultMission, rng: np.random.Generator) -> FaultState:
        """The fault's state for ``mission``, its random draws taken from ``rng``."""

    @property
    def label(self) -> str:
        """Name of the fault with its parameters, e.g. ``noise_sigma50``."""
        parts = []
        for f in fields(self):
            value = getattr(self, f.name)
            shown = "-".join(map(str, value)) if isinstance(value, tuple) else f"{value:g}"
            parts.append(f"{f.name}{shown}")
        return "_".join([self.kind, *parts])

    def to_dict(self) -> dict[str, Any]:
        """Parameters by name (tuples as lists); ``type(self)(**d)`` is an equal fault."""
        return {
            f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v
            for f in fields(self)
        }
