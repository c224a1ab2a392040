"""The analytic double gyre as a study world: lattice fleets, perturbed and shifted forecasts."""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from safeswarm.errors import StudyError
from safeswarm.experiment.worlds.base import (
    Forecast,
    Sample,
    TimeShifted,
    check_positive_parameters,
    lattice_offsets,
    mission_rng,
)
from safeswarm.geo import times_matrix_t
from safeswarm.hjr.settings import HJSettings
from safeswarm.missions import Mission
from safeswarm.ocean.analytic import DoubleGyre
from safeswarm.ocean.base import CurrentField, OutOfDomainError
from safeswarm.ocean.forecasts import DAILY_AT_NOON_UTC, IssuedForecast

__all__ = ["DoubleGyreWorld"]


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
        check_positive_parameters(
            self, ("width", "u0", "period", "spacing", "target_radius", "hj_dx")
        )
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
        self, index: int, seed: int, n_agents: int, duration: float, hj: HJSettings
    ) -> Sample:
        """The mission and the (analytic) truth; nothing is solved while sampling."""
        return Sample(self.mission(index, seed, n_agents, duration), self._gyre())

    def mission(self, index: int, seed: int, n_agents: int, duration: float) -> Mission:
        """Mission ``index``: a rotated lattice fleet, a target disk and t0 (module docstring)."""
        rng = mission_rng(seed, index, 0)
        angle = rng.uniform(0.0, 2.0 * np.pi)
        c, s = math.cos(angle), math.sin(angle)
        rotation = np.array([[c, -s], [s, c]])
        offsets = times_matrix_t(lattice_offsets(n_agents, self.spacing), rotation)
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
        """Refuse a mission with a geographic frame, or whose starts or target leave the square."""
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
        """The double gyre of the world's parameters."""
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
        """The perturbed, time-shifted forecast (one field, or one per daily issue)."""
        if not self.daily_forecasts:
            field = self._perturbed(mission_rng(seed, index, 1))
            return Forecast(planner=field, filters=field)
        source = _IssuedSource(self, index, seed)
        return Forecast(source, IssuedForecast(source, DAILY_AT_NOON_UTC), DAILY_AT_NOON_UTC)


@dataclass(frozen=True)
class _IssuedSource:
    """``issue_time -> field`` of one double-gyre mission (picklable, unlike a closure)."""

    world: DoubleGyreWorld
    index: int
    seed: int

    def __call__(self, issue_time: float) -> CurrentField:
        return self.world.issued(self.index, self.seed, issue_time)
