"""Worlds: where a study's missions happen, which currents are true, which are forecast.

A :class:`World` gives, for mission index ``i`` and the study seed, the :class:`Mission`,
the truth :class:`CurrentField` and the :class:`Forecast` (what the planner and the
predictive filters see in the FC-HC setting). Worlds are looked up by name in
:data:`WORLDS` (name -> factory taking the world's keyword parameters). Mission ``i`` draws
its random numbers from ``numpy.random.default_rng([seed, i, stream])`` (stream 0:
the mission, 1: the forecast), so every mission is reproducible on its own, whichever
executor runs it.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, Protocol

import numpy as np

from safeswarm.experiment.spec import StudyError
from safeswarm.hjr.planner import ForecastSource
from safeswarm.hjr.tube import ValueTube
from safeswarm.missions import Mission
from safeswarm.ocean.analytic import DoubleGyre
from safeswarm.ocean.base import CurrentField, Domain, OutOfDomainError

__all__ = [
    "WORLDS",
    "DoubleGyreWorld",
    "Forecast",
    "IssuedForecast",
    "Sample",
    "TimeShifted",
    "World",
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
        replans at every issue time ``offset + k every``).
    filters : CurrentField
        The field predictive filters receive through their observation.
    every, offset : float
        Issue times of a callable source [s] (default: daily at 12:00 UTC).
    """

    planner: ForecastSource
    filters: CurrentField
    every: float = 86_400.0
    offset: float = 43_200.0


@dataclass(frozen=True)
class Sample:
    """A sampled mission, its truth field and, when the world solved one while sampling, the
    hindcast value function (the HC-HC planner reuses it instead of solving again)."""

    mission: Mission
    truth: CurrentField
    hindcast_tube: ValueTube | None = None


class World(Protocol):
    """A source of missions, truth currents and forecasts (see the module docstring).

    ``hj_dx`` [m] is the world's HJ grid spacing, used when the study's planner leaves
    ``dx`` unset.
    """

    name: ClassVar[str]
    hj_dx: float

    def sample(
        self,
        index: int,
        seed: int,
        n_agents: int,
        duration: float,
        hj_dx: float,
        scheme: str = "weno5",
    ) -> Sample:
        """Sample mission ``index`` with its truth (and, if the world solves one while
        sampling, the hindcast tube on a grid of ``hj_dx`` with ``scheme``)."""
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


@dataclass(frozen=True)
class TimeShifted:
    """A field seen ``shift`` seconds ahead: v'(t, x) = v(t + shift, x) (a phase error)."""

    field: CurrentField
    shift: float

    @property
    def domain(self) -> Domain:
        d = self.field.domain
        return Domain(x=d.x, y=d.y, t=(d.t[0] - self.shift, d.t[1] - self.shift))

    def velocity(self, t: float, xy: np.ndarray) -> np.ndarray:
        return self.field.velocity(t + self.shift, xy)

    def is_land(self, xy: np.ndarray) -> np.ndarray:
        return self.field.is_land(xy)


@dataclass(frozen=True)
class IssuedForecast:
    """The forecast issued last at or before the query time, as one field.

    v(t, x) = F(issue(t)).v(t, x) with issue(t) = offset + floor((t - offset) / every) every
    and F the source ``issue_time -> CurrentField``. The domain is that of the first issue's
    field.
    """

    source: Callable[[float], CurrentField]
    every: float
    offset: float

    def issue_time(self, t: float) -> float:
        return self.offset + math.floor((t - self.offset) / self.every + 1e-9) * self.every

    @property
    def domain(self) -> Domain:
        return self.source(self.offset).domain

    def velocity(self, t: float, xy: np.ndarray) -> np.ndarray:
        return self.source(self.issue_time(t)).velocity(t, xy)

    def is_land(self, xy: np.ndarray) -> np.ndarray:
        return self.source(self.offset).is_land(xy)


def lattice_offsets(n: int, spacing: float) -> np.ndarray:
    """Offsets (n, 2) [m] of a near-square lattice (ceil(sqrt n) columns), centred on 0."""
    cols = math.ceil(math.sqrt(n))
    idx = np.arange(n)
    lattice = np.column_stack([idx % cols, idx // cols]).astype(float)
    return spacing * (lattice - lattice.mean(axis=0))


@dataclass(frozen=True)
class DoubleGyreWorld:
    """Missions in the analytic :class:`DoubleGyre` on the square [0, width]^2.

    Mission i: N vessels on a lattice with ``spacing`` (connected and collision-free for
    R_coll < spacing < R_com), rotated by a uniform angle, centred uniformly where every
    vessel is at least ``edge_buffer`` from the edge; a target disk of ``target_radius`` at a
    uniform direction and a distance uniform in ``target_distance`` (redrawn until the disk is
    inside the square); t0 uniform in [0, period). The forecast is the double gyre with
    U0 and epsilon scaled by factors uniform in [1 - e, 1 + e] (e = ``forecast_error``) and
    seen ahead by a time shift uniform in [-phase_error, phase_error] s. With
    ``daily_forecasts`` every daily issue draws its own perturbation (the planner replans
    daily); otherwise one perturbed field holds for the mission.
    """

    name: ClassVar[str] = "double-gyre"
    width: float = 200_000.0
    u0: float = 0.5
    epsilon: float = 0.25
    period: float = 86_400.0
    spacing: float = 4000.0
    edge_buffer: float = 5000.0
    target_radius: float = 10_000.0
    target_distance: tuple[float, float] = (50_000.0, 120_000.0)
    forecast_error: float = 0.3
    phase_error: float = 3 * 3600.0
    daily_forecasts: bool = False
    hj_dx: float = 2000.0

    def __post_init__(self) -> None:
        for key in ("width", "u0", "period", "spacing", "target_radius", "hj_dx"):
            value = getattr(self, key)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise StudyError(f"world.{key}: must be a finite positive number, got {value!r}")
        lo, hi = self.target_distance
        if not 0 < lo <= hi < self.width:
            raise StudyError(f"world.target_distance: need 0 < lo <= hi < width, got {(lo, hi)}")
        if not 0 <= self.forecast_error < 1:
            raise StudyError(f"world.forecast_error: must be in [0, 1), got {self.forecast_error}")
        if not self.phase_error >= 0 or not self.edge_buffer >= 0:
            raise StudyError("world.phase_error and world.edge_buffer: must be >= 0")

    def _gyre(self, scale_u0: float = 1.0, scale_eps: float = 1.0) -> DoubleGyre:
        return DoubleGyre(self.width, self.u0 * scale_u0, self.epsilon * scale_eps, self.period)

    def sample(
        self,
        index: int,
        seed: int,
        n_agents: int,
        duration: float,
        hj_dx: float,
        scheme: str = "weno5",
    ) -> Sample:
        """The mission and the (analytic) truth; nothing is solved while sampling."""
        return Sample(self.mission(index, seed, n_agents, duration), self._gyre())

    def mission(self, index: int, seed: int, n_agents: int, duration: float) -> Mission:
        rng = mission_rng(seed, index, 0)
        angle = rng.uniform(0.0, 2.0 * np.pi)
        c, s = math.cos(angle), math.sin(angle)
        offsets = lattice_offsets(n_agents, self.spacing) @ np.array([[c, s], [-s, c]])
        reach = float(np.max(np.abs(offsets))) + self.edge_buffer
        if 2.0 * reach >= self.width:
            raise StudyError(
                f"double-gyre: a lattice of {n_agents} vessels {self.spacing:g} m apart does not "
                f"fit in the {self.width:g} m square"
            )
        centre = rng.uniform(reach, self.width - reach, size=2)
        r = self.target_radius
        for _ in range(1000):
            dist = rng.uniform(*self.target_distance)
            phi = rng.uniform(0.0, 2.0 * np.pi)
            target = centre + dist * np.array([math.cos(phi), math.sin(phi)])
            if np.all((target >= r) & (target <= self.width - r)):
                break
        else:
            raise StudyError(f"double-gyre: no target disk fits for mission {index}")
        return Mission(
            t0=float(rng.uniform(0.0, self.period)),
            starts=centre + offsets,
            target=(float(target[0]), float(target[1])),
            target_radius=r,
            duration=duration,
            name=f"double-gyre-{index:05d}",
        )

    def check_mission(self, mission: Mission) -> None:
        if mission.frame is not None:
            raise StudyError(f"mission {mission.name!r}: double-gyre missions have no frame")
        domain = self._gyre().domain
        target = np.array([mission.target])
        try:
            domain.check(
                mission.t0,
                mission.t0 + mission.duration,
                mission.starts,
                f"mission {mission.name!r}",
            )
            domain.check_positions(target, f"mission {mission.name!r} target")
        except OutOfDomainError as err:
            raise StudyError(str(err)) from err

    def truth(self, mission: Mission, index: int, seed: int) -> CurrentField:
        return self._gyre()

    def _perturbed(self, rng: np.random.Generator) -> CurrentField:
        e = self.forecast_error
        scale_u0, scale_eps = rng.uniform(1.0 - e, 1.0 + e, size=2)
        shift = rng.uniform(-self.phase_error, self.phase_error)
        return TimeShifted(self._gyre(float(scale_u0), float(scale_eps)), float(shift))

    def issued(self, index: int, seed: int, issue_time: float) -> CurrentField:
        """The forecast of mission ``index`` issued at ``issue_time`` (daily mode)."""
        (bits,) = struct.unpack("<Q", struct.pack("<d", float(issue_time)))
        return self._perturbed(np.random.default_rng([seed, index, 1, bits]))

    def forecast(self, mission: Mission, index: int, seed: int) -> Forecast:
        if not self.daily_forecasts:
            field = self._perturbed(mission_rng(seed, index, 1))
            return Forecast(planner=field, filters=field)
        source = _IssuedSource(self, index, seed)
        every, offset = 86_400.0, 43_200.0
        return Forecast(source, IssuedForecast(source, every, offset), every, offset)


@dataclass(frozen=True)
class _IssuedSource:
    """``issue_time -> field`` of one double-gyre mission (picklable, unlike a closure)."""

    world: DoubleGyreWorld
    index: int
    seed: int

    def __call__(self, issue_time: float) -> CurrentField:
        return self.world.issued(self.index, self.seed, issue_time)


def _gulf_world(**params) -> World:
    """The synthetic Gulf world (imported on use: it pulls in the land mask and the world)."""
    from safeswarm.experiment.gulf import GulfWorld

    return GulfWorld(**params)


#: Worlds by name: factories taking the world's keyword parameters (``[world]`` table).
WORLDS: dict[str, Callable[..., World]] = {"double-gyre": DoubleGyreWorld, "gulf": _gulf_world}
