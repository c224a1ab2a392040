"""A world made of files: a season of hindcast and forecast files as a study world.

``[world] name = "files"``. The hindcast files (any layout :func:`~safeswarm.ocean.open_currents`
reads: HYCOM, Copernicus, the L4 products' ugos/vgos, sea surface height only) are the truth;
the forecast files, each with an issue time (:func:`~safeswarm.experiment.worlds.file_data.
issue_times`), are what the planner and the predictive filters see in FC-HC. All files are
opened lazily (dask): a mission reads only its box and window.

- missions: :class:`~safeswarm.experiment.sampling.MissionSampler` exactly as on the synthetic
  Gulf (the paper's constraints: target and start land distances from GSHHG, the fleet
  placement, time to reach in [T/2, T]), with targets and vessels in ``sampling_box`` on
  water nodes of the hindcast and t0 in the time window (:meth:`FileWorld.t0_range`);
- truth: the hindcast over the mission's box (target and starts padded by ``box_margin``
  degrees, clipped to the files' extent) and window, interpolated exactly on its lon/lat
  nodes (:meth:`GridField.from_dataset`'s default). A mission whose vessels leave it is run
  again with the margin doubled (:meth:`FileWorld.widened`, as the Gulf does), up to the
  files' extent; beyond that the runs that left the data keep their error rows;
- FC-HC: forecasts issued every ``forecast_every`` hours from the first issue
  (:class:`IssueSchedule`); at each replanning time t the planner takes the issue in force,
  s = the latest scheduled issue <= t. A scheduled issue without a file is an error naming
  it (``missing_forecast = "error"``: the planner's, or the filter's, row holds
  :class:`MissingForecastError`), or the latest earlier issue is used (``"previous"``);
  :meth:`FileWorld.forecast_issue` says which issue serves a time.
"""

from __future__ import annotations

import typing
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import numpy as np

from safeswarm.errors import StudyError
from safeswarm.experiment.hindcasts import data_box
from safeswarm.experiment.sampling import MissionSampler
from safeswarm.experiment.worlds.base import Forecast
from safeswarm.experiment.worlds.file_data import FileHindcast, expand, issue_times, open_lazily
from safeswarm.experiment.worlds.sampled import (
    SampledWorld,
    geographic_frame,
    posix_to_datetime,
)
from safeswarm.hjr.settings import HJSettings
from safeswarm.missions import Mission
from safeswarm.ocean.base import CurrentField
from safeswarm.ocean.forecasts import IssuedForecast, IssueSchedule, MissingForecastError
from safeswarm.ocean.gridded import GridField, to_posix_seconds
from safeswarm.ocean.land import is_land
from safeswarm.ocean.regions import extent_of, read_region

__all__ = ["FileWorld", "MissingForecast", "MissingForecastError"]

_HOUR = 3600.0
#: What a scheduled forecast issue without a file is (:attr:`FileWorld.missing_forecast`).
MissingForecast = Literal["error", "previous"]
_MISSING: tuple[MissingForecast, ...] = typing.get_args(MissingForecast)


def _iso(t: float) -> str:
    return str(posix_to_datetime(t))


@dataclass(kw_only=True)
class FileWorld(SampledWorld):
    """Missions, truth and forecasts from files (see the module docstring).

    Parameters
    ----------
    hindcast : tuple of str
        Glob patterns of the hindcast files (the truth).
    forecasts : tuple of str
        Glob patterns of the forecast files (FC-HC); empty: the world has no forecast.
    issue_times : tuple of (str, str)
        Issue times given in the spec: (file name or path, ISO 8601 time) pairs, for files
        whose metadata state none (a file that states one must agree).
    forecast_every : float
        Interval between scheduled issues [h] (default 24: daily).
    missing_forecast : {"error", "previous"}
        A scheduled issue without a file: an error naming it, or the latest earlier issue.
    sampling_box : (lon_min, lon_max, lat_min, lat_max), optional
        Where targets and vessels lie [deg] (default: the hindcast's extent).
    start, end : str, optional
        The time window (ISO 8601, UTC) that whole missions lie in (default: the hindcast's
        time range).
    box_half_width, fleet, fleet_radius, fleet_draws, target_radius, box_margin, hj_dx
        The sampling parameters of every sampled world
        (:class:`~safeswarm.experiment.worlds.sampled.SampledWorld`; degrees, metres).
    min_target_land, min_start_land : float
        Least distance to land [m] of targets (111 km) and of vessels (40 km).
    """

    name: ClassVar[str] = "files"
    hindcast: tuple[str, ...] = ()
    forecasts: tuple[str, ...] = ()
    issue_times: tuple[tuple[str, str], ...] = ()
    forecast_every: float = 24.0
    missing_forecast: MissingForecast = "error"
    sampling_box: tuple[float, float, float, float] | None = None
    start: str | None = None
    end: str | None = None
    min_target_land: float = 111_000.0
    min_start_land: float = 40_000.0

    positive: ClassVar[tuple[str, ...]] = (
        *SampledWorld.positive,
        "forecast_every",
        "min_target_land",
        "hj_dx",
    )

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.missing_forecast not in _MISSING:
            raise StudyError(
                f"world.missing_forecast: must be one of {_MISSING}, got {self.missing_forecast!r}"
            )
        self.hindcast_files = expand(self.hindcast, "world.hindcast")
        self.data = open_lazily(self.hindcast_files)
        extent = extent_of(self.data)
        box = extent
        if self.sampling_box is not None:
            lon0, lon1, lat0, lat1 = map(float, self.sampling_box)
            box = (lon0, lon1, lat0, lat1)
        if not (box[0] < box[1] and box[2] < box[3]):
            raise StudyError(f"world.sampling_box: need lon_min < lon_max, lat_min < lat_max, "
                             f"got {box}")  # fmt: skip
        self.source = FileHindcast(self.data, box)
        self.issues: dict[float, tuple] = {}
        if self.forecasts:
            files = expand(self.forecasts, "world.forecasts")
            by_time = issue_times(files, dict(self.issue_times), "world.issue_times")
            self.issues = {float(to_posix_seconds(np.array([t]))[0]): p for t, p in by_time.items()}
            self._check_schedule()
        elif self.issue_times:
            raise StudyError("world.issue_times: given, but world.forecasts names no files")

    @property
    def schedule(self) -> IssueSchedule | None:
        """Scheduled issues: every ``forecast_every`` h from the first file's issue."""
        if not self.issues:
            return None
        return IssueSchedule(every=self.forecast_every * _HOUR, offset=min(self.issues))

    def _check_schedule(self) -> None:
        every, first = self.forecast_every * _HOUR, min(self.issues)
        for t, paths in self.issues.items():
            steps = (t - first) / every
            if abs(steps - round(steps)) > 1e-9:
                raise StudyError(
                    f"{paths[0]}: issued at {_iso(t)}, not on the schedule of issues every "
                    f"{self.forecast_every:g} h (world.forecast_every) from the first, "
                    f"{_iso(first)}"
                )

    def forecast_issue(self, t: float) -> float:
        """The issue time [POSIX s] of the forecast the planner and filters use at time ``t``.

        s = the latest scheduled issue <= t; s itself if a file was issued then, else (with
        ``missing_forecast = "previous"``) the latest file issue before s.

        Raises
        ------
        MissingForecastError
            No file for s (``"error"``), or no file issued at or before s.
        """
        if self.schedule is None:
            raise StudyError("world files: no forecast files (world.forecasts) for fc-hc")
        slot = self.schedule.issue_time(t)
        if slot in self.issues:
            return slot
        earlier = [s for s in self.issues if s < slot]
        if self.missing_forecast == "previous" and earlier:
            return max(earlier)
        reason = (
            "set world.missing_forecast = 'previous' to use the latest earlier issue"
            if earlier
            else "no earlier issue either"
        )
        raise MissingForecastError(
            f"the forecast issued at {_iso(slot)} is missing: no "
            f"forecast file has that issue time ({len(self.issues)} files issued "
            f"{_iso(min(self.issues))} .. {_iso(max(self.issues))} every "
            f"{self.forecast_every:g} h); {reason}"
        )

    def t0_range(self, duration: float) -> tuple[np.datetime64, np.datetime64]:
        """First and last start time of a mission of ``duration`` [s].

        [t0, t0 + duration + 1 h] inside the window and the hindcast, t0 on the hour and not before
        the first forecast issue.
        """
        times = self.data["time"].values.astype("datetime64[s]")
        lo, hi = times[0], times[-1]
        if self.start is not None:
            lo = max(lo, np.datetime64(self.start, "s"))
        if self.end is not None:
            hi = min(hi, np.datetime64(self.end, "s"))
        if self.issues:
            lo = max(lo, posix_to_datetime(min(self.issues)))
        first = lo.astype("datetime64[h]").astype("datetime64[s]")
        if first < lo:
            first += np.timedelta64(1, "h")
        last = hi - np.timedelta64(round(duration + _HOUR), "s")
        if last < first:
            raise StudyError(
                f"world files: no {duration / _HOUR:g} h mission (plus 1 h) fits between "
                f"{lo} and {hi} (the window, the hindcast and the first forecast issue)"
            )
        return first, last

    def _new_sampler(self, n_agents: int, duration: float, hj: HJSettings) -> MissionSampler:
        first, last = self.t0_range(duration)
        settings = self._sampling_settings(
            n_agents, duration, hj, start=str(first), end=str(last),
            target_box=self.source.box, min_target_land=self.min_target_land,
            min_start_land=self.min_start_land,
        )  # fmt: skip
        return MissionSampler(self.source, settings=settings)

    def widened(self) -> FileWorld | None:
        """The same world with twice the ``box_margin``; None once it spans the files."""
        return self._wider(self.source.extent)

    def _bounds(self, mission: Mission) -> tuple[float, float, float, float]:
        return self._fleet_box(mission, self.source.extent)

    def _sampler_box(self, mission: Mission) -> tuple[float, float, float, float]:
        """The sampler's box around the target, within the files' extent."""
        frame = geographic_frame(mission)
        return data_box(frame.lon0, frame.lat0, self.box_half_width, self.source.extent)

    def check_mission(self, mission: Mission) -> None:
        """Refuse a mission without a frame, outside the files' times or extent, or on land."""
        if mission.frame is None:
            raise StudyError(f"mission {mission.name!r}: file missions need a geographic frame")
        times = self.data["time"].values.astype("datetime64[s]")
        t0 = posix_to_datetime(mission.t0)
        t1 = posix_to_datetime(mission.t0 + mission.duration + _HOUR)
        if t0 < times[0] or t1 > times[-1]:
            raise StudyError(f"mission {mission.name!r}: [{t0}, {t1}] is outside the hindcast "
                             f"files' time range [{times[0]}, {times[-1]}]")  # fmt: skip
        lon, lat = mission.frame.to_lonlat(mission.starts[:, 0], mission.starts[:, 1])
        e = self.source.extent
        if np.any((lon < e[0]) | (lon > e[1]) | (lat < e[2]) | (lat > e[3])):
            raise StudyError(f"mission {mission.name!r}: vessels start outside the hindcast "
                             f"files' extent {e}")  # fmt: skip
        if np.any(is_land(lon, lat)):
            raise StudyError(f"mission {mission.name!r}: vessels start on land")

    def truth(self, mission: Mission, index: int, seed: int) -> CurrentField:
        """The hindcast files over the mission's box, t0 to the end + 1 h."""
        t0 = posix_to_datetime(mission.t0)
        end = t0 + np.timedelta64(round(mission.duration + _HOUR), "s")
        return self.source.field(geographic_frame(mission), self._bounds(mission), t0, end)

    def forecast(self, mission: Mission, index: int, seed: int) -> Forecast:
        """The forecast files in force at each issue (:class:`FileForecasts`)."""
        if self.schedule is None:
            raise StudyError("world files: no forecast files (world.forecasts) for fc-hc")
        # the mission's first scheduled issue as the offset: IssuedForecast's domain and land
        schedule = IssueSchedule(self.schedule.every, self.schedule.issue_time(mission.t0))
        source = FileForecasts(self, mission)
        return Forecast(source, IssuedForecast(source, schedule), schedule)


@dataclass
class FileForecasts:
    """issue_time [s] -> the forecast in force then over the mission's box, as a lon/lat field.

    The issue in force is :meth:`FileWorld.forecast_issue`'s; the field spans from the later of its
    issue and t0 to the mission's end + 2 h (built once per issue used).
    """

    world: FileWorld
    mission: Mission
    _cache: dict = field(default_factory=dict, init=False, repr=False)

    def issue_used(self, issue_time: float) -> float:
        """The issue whose data stands for ``issue_time``.

        Itself, or with ``missing_forecast = "previous"`` the latest earlier file's.
        """
        return self.world.forecast_issue(issue_time)

    def __call__(self, issue_time: float) -> CurrentField:
        used = self.issue_used(issue_time)
        if used not in self._cache:
            m = self.mission
            ds = open_lazily(self.world.issues[used])
            start = posix_to_datetime(max(used, m.t0))
            end = posix_to_datetime(m.t0 + m.duration + 2 * _HOUR)
            part = read_region(ds, self.world._bounds(m), start, end)
            self._cache[used] = GridField.from_dataset(part, geographic_frame(m))
        return self._cache[used]
