"""What every world shares: the World protocol, samples, forecasts and their issue times.

A :class:`World` gives, for mission index ``i`` and the study seed, the :class:`Mission`,
the truth :class:`CurrentField` and the :class:`Forecast` (what the planner and the
predictive filters see in the FC-HC setting). Mission ``i`` draws its random numbers from
``numpy.random.default_rng([seed, i, stream])`` (stream 0: the mission, 1: the forecast), so
every mission is reproducible on its own, whichever executor runs it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np

from safeswarm._checks import is_number
from safeswarm.errors import StudyError
from safeswarm.hjr.planner import ForecastSource
from safeswarm.hjr.settings import HJSettings
from safeswarm.hjr.tube import ValueTube
from safeswarm.missions import Mission, lattice_offsets
from safeswarm.ocean.base import CurrentField, Domain
from safeswarm.ocean.forecasts import DAILY_AT_NOON_UTC, IssueSchedule

__all__ = [
    "Forecast",
    "Sample",
    "TimeShifted",
    "World",
    "check_positive_parameters",
    "lattice_offsets",
    "mission_rng",
]


def mission_rng(seed: int, index: int, stream: int) -> np.random.Generator:
    """The random generator of mission ``index``'s ``stream`` (0: mission, 1: forecast)."""
    return np.random.default_rng([seed, index, stream])


@dataclass(frozen=True)
class Forecast:
    """What the planner and the predictive filters see in one setting.

    Attributes
    ----------
    planner : CurrentField or callable
        One field for the whole mission, or ``issue_time -> CurrentField`` (the planner then
        replans at every issue time of ``schedule``).
    filters : CurrentField
        The field predictive filters receive through their observation.
    schedule : IssueSchedule
        Issue times of a callable source (default: daily at 12:00 UTC).
    """

    planner: ForecastSource
    filters: CurrentField
    schedule: IssueSchedule = DAILY_AT_NOON_UTC


@dataclass(frozen=True)
class Sample:
    """A sampled mission, its truth field and, if solved while sampling, the hindcast tube.

    The hindcast value function: the HC-HC planner reuses it instead of solving again.
    """

    mission: Mission
    truth: CurrentField
    hindcast_tube: ValueTube | None = None


class World(Protocol):
    """A source of missions, truth currents and forecasts (see the module docstring).

    ``hj_dx`` [m] is the world's HJ grid spacing (its data's resolution), used when the
    study's planner leaves ``dx`` unset.
    """

    name: ClassVar[str]

    @property
    def hj_dx(self) -> float:
        """The world's HJ grid spacing [m]."""
        ...

    def sample(
        self, index: int, seed: int, n_agents: int, duration: float, hj: HJSettings
    ) -> Sample:
        """Sample mission ``index`` with its truth.

        And, if the world solves one while sampling, the hindcast tube, solved with ``hj``.
        """
        ...

    def mission(self, index: int, seed: int, n_agents: int, duration: float) -> Mission:
        """Sample mission ``index`` (deterministic in ``(seed, index)``)."""
        ...

    def check_mission(self, mission: Mission) -> None:
        """Raise :class:`StudyError` unless the mission lies inside the world's data."""
        ...

    def truth(self, mission: Mission, index: int, seed: int) -> CurrentField:
        """The currents that move the vessels of mission ``index``."""
        ...

    def forecast(self, mission: Mission, index: int, seed: int) -> Forecast:
        """What planner and predictive filters see in the FC-HC setting."""
        ...

    # Optional: ``widened() -> World | None``, the same missions on a larger data box (or
    # None if it cannot grow); the runner reruns a mission on it when vessels left the data.


@dataclass(frozen=True)
class TimeShifted:
    """A field seen ``shift`` seconds ahead: v'(t, x) = v(t + shift, x) (a phase error)."""

    field: CurrentField
    shift: float

    @property
    def domain(self) -> Domain:
        """The field's domain with its time range moved back by ``shift``."""
        d = self.field.domain
        return Domain(x=d.x, y=d.y, t=(d.t[0] - self.shift, d.t[1] - self.shift))

    def velocity(self, t: float, xy: np.ndarray) -> np.ndarray:
        """v(t + shift, xy)."""
        return self.field.velocity(t + self.shift, xy)

    def is_land(self, xy: np.ndarray) -> np.ndarray:
        """The field's land."""
        return self.field.is_land(xy)


def check_positive_parameters(world: object, names: Iterable[str]) -> None:
    """Refuse the first of the world's parameters ``names`` that is not a positive number.

    :class:`StudyError` ``world.NAME: must be a finite positive number, got ...``.
    """
    for name in names:
        value = getattr(world, name)
        if not (is_number(value) and math.isfinite(value) and value > 0):
            raise StudyError(f"world.{name}: must be a finite positive number, got {value!r}")
