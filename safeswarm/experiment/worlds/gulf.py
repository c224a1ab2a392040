"""The synthetic Gulf of Mexico as a study world (the paper's setting, offline).

- missions: :class:`~safeswarm.experiment.sampling.MissionSampler` (the paper's
  constraints; ``fleet`` "disk", the original's one-at-a-time placement, or "lattice");
  a sampled mission comes with the hindcast field and the hindcast value function the
  sampler solved on +-``box_half_width`` degrees around its target;
- truth: the hindcast (HYCOM encoding, read through ``open_hycom``) over the mission's data
  box, on the mission's local frame. The box (``box``) is "fleet" (default): the bounding
  box of the target and every start padded by ``box_margin`` degrees
  (:func:`~safeswarm.experiment.hindcasts.mission_box`), so that fleets starting far from
  their target do not sail out of their data; or "target" (the earlier behaviour): the
  sampler's +-``box_half_width`` degrees around the target
  (:func:`~safeswarm.experiment.hindcasts.data_box`). Both are clipped to the Gulf's extent;
- FC-HC: the daily forecasts issued at 12:00 UTC (Copernicus encoding, read through
  ``open_copernicus``) over the same box; the planner replans at every issue, predictive
  filters see the latest issue. Each issued forecast is built once per world object and
  reused (an instance cache, so the numbers do not depend on it).

HC-HC reuses the sampler's value function only when it was solved on the truth itself:
when the mission's box is the sampler's box and ``dx`` is unset (always with
``box = "target"``; with "fleet" only where clipping makes the boxes equal). Otherwise the
sample carries no tube and the HC-HC planner solves its own on the truth (one HJ solve per
mission, on the planner's box around fleet and target), rather than fly a tube of a
differently gridded field.

Both products are read from the Gulf's block store
(:class:`~safeswarm.ocean.synthetic.store.GulfStore`: each day and tile evaluated once, for
every mission and worker, with the values the products' files would hold): the nodes of
:func:`~safeswarm.ocean.regions.select_region`, those the file world's reader reads, read and
regridded a day at a time (:data:`~safeswarm.experiment.hindcasts.READ_HOURS`).
"""

from __future__ import annotations

import functools
import typing
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import numpy as np

from safeswarm.errors import StudyError
from safeswarm.experiment.hindcasts import READ_HOURS, data_box, hindcast_field
from safeswarm.experiment.sampling import MissionSampler
from safeswarm.experiment.worlds.base import Forecast
from safeswarm.experiment.worlds.sampled import (
    SampledWorld,
    geographic_frame,
    posix_to_datetime,
)
from safeswarm.hjr.settings import HJSettings
from safeswarm.missions import Mission
from safeswarm.ocean.base import CurrentField
from safeswarm.ocean.forecasts import DAILY_AT_NOON_UTC, IssuedForecast
from safeswarm.ocean.gridded import GridField
from safeswarm.ocean.land import is_land
from safeswarm.ocean.regions import select_region
from safeswarm.ocean.synthetic import GOM_EXTENT, SyntheticGulf
from safeswarm.ocean.synthetic.store import GulfStore

__all__ = ["GulfBox", "GulfWorld"]

#: The truth and forecast box of a Gulf mission (:attr:`GulfWorld.box`).
GulfBox = Literal["fleet", "target"]
_BOXES: tuple[GulfBox, ...] = typing.get_args(GulfBox)


@functools.lru_cache(maxsize=2)
def _synthetic_gulf(seed: int) -> SyntheticGulf:
    """SyntheticGulf(seed=seed), built once per process and seed.

    A study builds its world in every task; the Gulf's coastal fields and feature schedule
    (its cached properties, about 0.5 s) are a deterministic function of the seed and never
    change after they are computed, so every task of a process may share them: the answers
    are the same, only the rebuilding is saved.
    """
    return SyntheticGulf(seed=seed)


@dataclass(kw_only=True)
class GulfWorld(SampledWorld):
    """Missions, hindcast truth and daily forecasts of :class:`SyntheticGulf`.

    Parameters
    ----------
    world_seed : int
        Seed of the synthetic Gulf (truth and every forecast follow from it).
    box : {"fleet", "target"}
        The mission's truth and forecast box: the target and all starts padded by
        ``box_margin`` ("fleet"), or the sampler's box around the target ("target").
    dx : float, optional
        Spacing [m] of the metric grids (default: the data's latitude spacing).
    box_half_width, fleet, fleet_radius, fleet_draws, target_radius, box_margin, hj_dx
        The sampling parameters of every sampled world
        (:class:`~safeswarm.experiment.worlds.sampled.SampledWorld`).
    """

    name: ClassVar[str] = "gulf"
    world_seed: int = 0
    box: GulfBox = "fleet"
    dx: float | None = None
    _gulf: SyntheticGulf | None = field(default=None, init=False, repr=False)
    _store: GulfStore | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.box not in _BOXES:
            raise StudyError(f"world.box: must be one of {_BOXES}, got {self.box!r}")

    @property
    def gulf(self) -> SyntheticGulf:
        """The synthetic Gulf of ``world_seed`` (:func:`_synthetic_gulf`: one per process)."""
        if self._gulf is None:
            self._gulf = _synthetic_gulf(self.world_seed)
        return self._gulf

    @property
    def store(self) -> GulfStore:
        """The Gulf's block store (:class:`~safeswarm.ocean.synthetic.store.GulfStore`)."""
        if self._store is None:
            self._store = GulfStore(self.gulf)
        return self._store

    def widened(self) -> GulfWorld | None:
        """The same world with twice the ``box_margin``, or None.

        The same missions, a larger truth and forecast box, for a mission whose vessels left their
        data; None with ``box = "target"`` or once the margin spans the whole synthetic Gulf.
        """
        return self._wider(GOM_EXTENT) if self.box == "fleet" else None

    def _bounds(self, mission: Mission) -> tuple[float, float, float, float]:
        """The mission's truth and forecast box (``box``; see the module docstring)."""
        if self.box == "target":
            frame = geographic_frame(mission)
            return data_box(frame.lon0, frame.lat0, self.box_half_width)
        return self._fleet_box(mission, GOM_EXTENT)

    def _new_sampler(self, n_agents: int, duration: float, hj: HJSettings) -> MissionSampler:
        settings = self._sampling_settings(n_agents, duration, hj)
        return MissionSampler(self.gulf, settings=settings)

    def _sampler_box(self, mission: Mission) -> tuple[float, float, float, float] | None:
        """The sampler's box around the target.

        None with ``dx`` set (the sampler's field is on the data's own spacing, so it is never the
        truth then).
        """
        if self.dx is not None:
            return None
        frame = geographic_frame(mission)
        return data_box(frame.lon0, frame.lat0, self.box_half_width)

    def check_mission(self, mission: Mission) -> None:
        """Refuse a mission without a frame, outside the world's epoch, or starting on land."""
        if mission.frame is None:
            raise StudyError(f"mission {mission.name!r}: gulf missions need a geographic frame")
        start, end = np.datetime64(self.gulf.epoch_start), np.datetime64(self.gulf.epoch_end)
        t0, t1 = posix_to_datetime(mission.t0), posix_to_datetime(mission.t0 + mission.duration)
        if t0 < start or t1 > end:
            raise StudyError(f"mission {mission.name!r}: [{t0}, {t1}] is outside the world's "
                             f"time range [{start}, {end}]")  # fmt: skip
        lon, lat = mission.frame.to_lonlat(mission.starts[:, 0], mission.starts[:, 1])
        if np.any(is_land(lon, lat)):
            raise StudyError(f"mission {mission.name!r}: vessels start on land")

    def truth(self, mission: Mission, index: int, seed: int) -> CurrentField:
        """The synthetic Gulf's hindcast over the mission's box, t0 to the end + 1 h."""
        t0 = posix_to_datetime(mission.t0)
        return hindcast_field(self.store, geographic_frame(mission), self._bounds(mission), t0,
                              t0 + np.timedelta64(round(mission.duration) + 3600, "s"),
                              dx=self.dx)  # fmt: skip

    def forecast(self, mission: Mission, index: int, seed: int) -> Forecast:
        """The synthetic Gulf's daily forecasts (issued at noon UTC)."""
        source = _DailyForecasts(self, mission)
        return Forecast(source, IssuedForecast(source, DAILY_AT_NOON_UTC), DAILY_AT_NOON_UTC)


@dataclass
class _DailyForecasts:
    """issue_time [s] -> the forecast issued then, as a metric GridField (cached)."""

    world: GulfWorld
    mission: Mission
    _cache: dict = field(default_factory=dict, init=False, repr=False)

    def __call__(self, issue_time: float) -> CurrentField:
        if issue_time not in self._cache:
            end = self.mission.t0 + self.mission.duration
            lead = np.timedelta64(round(end - issue_time) + 2 * 3600, "s")
            issued = posix_to_datetime(issue_time)
            bounds = self.world._bounds(self.mission)
            part = select_region(self.world.store.forecast(issued), bounds, issued, issued + lead)
            frame = geographic_frame(self.mission)
            self._cache[issue_time] = GridField.from_dataset(part, frame, method="metric",
                                                             dx=self.world.dx,
                                                             window=READ_HOURS)  # fmt: skip
        return self._cache[issue_time]
