"""No layer reads the future: a predictive filter acting at ``obs.t`` sees only the forecast
issued at or before ``obs.t``, whatever the lead of its predictions, in every world.

Each world's forecast family is wrapped so that reading an issue later than the mission's
last step raises; a mission of 1 h 50 min that ends 10 minutes before the next issue then
runs the MPC (horizon 3000 s: from 11:10 its rollout reaches past 12:00) to the end, and its
controls equal those of the unwrapped forecast. Before issue 28 the MPC read the 12:00
issue from 11:10 on.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from safeswarm.config import SimSettings, SwarmParams
from safeswarm.experiment.worlds import DoubleGyreWorld, FileWorld, GulfWorld
from safeswarm.filters import MPCFilter
from safeswarm.geo import LocalFrame
from safeswarm.missions import Mission, lattice_offsets
from safeswarm.ocean.forecasts import IssuedForecast, MissingForecastError
from safeswarm.policies import FunctionPolicy
from safeswarm.sim import simulate

PARAMS = SwarmParams()
HOUR = 3600.0
NOON = 12 * HOUR
DURATION = 1 * HOUR + 50 * 60.0  # ends at 11:50, ten minutes before the next issue


class FutureRead(AssertionError):
    """A controller read a forecast issued after the mission's last step."""


def _guarded(forecast: IssuedForecast, cutoff: float) -> IssuedForecast:
    """The same issues; reading one issued at ``cutoff`` or later raises :class:`FutureRead`."""

    def source(issue: float):
        if issue >= cutoff - 1e-6:
            raise FutureRead(f"read the forecast issued at {issue} (cut-off {cutoff})")
        return forecast.source(issue)

    return IssuedForecast(source, forecast.schedule)


def _fleet(t0: float, frame: LocalFrame | None, centre=(0.0, 0.0), target=None) -> Mission:
    """Six vessels 8.6 km apart (near R_com, so that the MPC solves), target 60 km east."""
    starts = np.asarray(centre) + lattice_offsets(6, 8_600.0)
    target = (centre[0] + 60_000.0, centre[1]) if target is None else target
    return Mission(t0=t0, starts=starts, target=target, duration=DURATION, frame=frame)


def _posix(day: str) -> float:
    return float(np.datetime64(day, "s").astype(np.int64))


@functools.cache
def _file_world(directory: Path, missing_day_1: bool) -> FileWorld:
    from test_world_files import ISSUES, write_forecasts, write_hindcast

    write_hindcast(directory / "hindcast", "hycom", days=3)
    issues = [ISSUES[0], ISSUES[2]] if missing_day_1 else ISSUES
    write_forecasts(directory / "forecasts", "copernicus", issues, ["coordinate"] * len(issues))
    return FileWorld(
        hindcast=(str(directory / "hindcast" / "*.nc"),),
        forecasts=(str(directory / "forecasts" / "*.nc"),),
    )


def _world_case(name: str, tmp_path_factory) -> tuple[Mission, IssuedForecast]:
    """A mission whose last step is at 11:40 and the world's forecast family for it."""
    if name == "double-gyre":
        world = DoubleGyreWorld(daily_forecasts=True)
        base = world.mission(0, 3, 6, DURATION)
        mission = _fleet(NOON - 2 * HOUR, None, base.starts.mean(axis=0), base.target_xy)
    elif name == "gulf":
        world = GulfWorld()
        frame = LocalFrame(-88.5, 25.5)
        mission = _fleet(_posix("2022-06-01T10:00"), frame)
    else:
        world = _file_world(tmp_path_factory.mktemp("files"), missing_day_1=False)
        frame = LocalFrame(-89.0, 25.0)
        mission = _fleet(_posix("2020-06-02T10:00"), frame)
    forecast = world.forecast(mission, 0, 3).filters
    assert isinstance(forecast, IssuedForecast)
    return mission, forecast


def _run(mission: Mission, forecast, truth) -> xr.Dataset:
    """The trajectory of the MPC on ``mission`` with a performance control of 0."""
    policy = FunctionPolicy(lambda t, xy: np.zeros_like(xy), name="still")
    return simulate(mission, truth, policy, MPCFilter(PARAMS), PARAMS, SimSettings(),
                    forecast=forecast)  # fmt: skip


@pytest.mark.parametrize("world", ["double-gyre", "gulf", "files"])
def test_no_filter_output_depends_on_a_later_issue(world, tmp_path_factory):
    mission, forecast = _world_case(world, tmp_path_factory)
    next_issue = forecast.issue_time(mission.t0) + forecast.schedule.every
    assert mission.t0 + mission.duration < next_issue < mission.t0 + mission.duration + 3000.0
    truth = forecast.issued_at(mission.t0)
    guarded = _run(mission, _guarded(forecast, next_issue), truth)
    free = _run(mission, forecast, truth)
    np.testing.assert_array_equal(guarded["u"].values, free["u"].values)
    assert np.abs(guarded["u"].values).max() > 0.0  # the MPC acted (u_perf is 0), not skipped


def test_a_missing_issue_fails_the_filter_only_when_it_is_due(tmp_path):
    world = _file_world(tmp_path, missing_day_1=True)
    frame = LocalFrame(-89.0, 25.0)
    before = _fleet(_posix("2020-06-02T10:00"), frame)  # ends 11:50, before the missing 12:00
    forecast = world.forecast(before, 0, 3).filters
    truth = forecast.issued_at(before.t0)
    _run(before, forecast, truth)  # the previous day's issue serves every step
    across = dataclasses.replace(before, duration=DURATION + HOUR)  # on to 12:50
    with pytest.raises(MissingForecastError) as err:
        _run(across, forecast, truth)
    message = str(err.value)
    assert "the forecast issued at 2020-06-02T12:00:00 is missing" in message
    assert "asked for at 2020-06-02T12:00:00Z" in message


@pytest.mark.parametrize("missing", ["previous", "error"])
def test_the_planner_records_the_issue_it_used_and_names_the_time_asked(missing, tmp_path):
    from safeswarm.hjr import HJPlanner, HJSettings

    world = dataclasses.replace(_file_world(tmp_path, missing_day_1=True), missing_forecast=missing)
    mission = _fleet(_posix("2020-06-02T10:00"), LocalFrame(-89.0, 25.0))
    source = world.forecast(mission, 0, 3).planner
    planner = HJPlanner(source, u_max=PARAMS.u_max, settings=HJSettings(dx=10_000.0))
    planner.reset(mission)  # 10:00: the issue of day 0, there
    asked = _posix("2020-06-02T12:30")
    if missing == "previous":
        planner.plan(asked, mission.starts)
        day0 = _posix("2020-06-01T12:00")
        assert [s.issue_time for s in planner.solves] == [day0, day0]  # not the missing slot
    else:
        with pytest.raises(MissingForecastError, match="asked for at 2020-06-02T12:30:00Z"):
            planner.plan(asked, mission.starts)


def test_an_issued_family_is_a_field_and_its_issue_at_a_time_is_the_one_in_force():
    from safeswarm.ocean import UniformFlow
    from safeswarm.ocean.base import CurrentField
    from safeswarm.ocean.forecasts import forecast_as_issued

    family = IssuedForecast(lambda issue: UniformFlow(issue / 1e6, 0.0))
    assert isinstance(family, CurrentField)
    xy = np.zeros((1, 2))
    assert family.is_land(xy).tolist() == [False]
    frozen = forecast_as_issued(family, NOON - 600.0)  # 11:50: yesterday's noon issue
    assert frozen.velocity(NOON + 3000.0, xy)[0, 0] == (NOON - 86_400.0) / 1e6
    assert family.velocity(NOON + 3000.0, xy)[0, 0] == NOON / 1e6  # the family moves on
    single = UniformFlow(0.2, 0.0)
    assert forecast_as_issued(single, 0.0) is single and forecast_as_issued(None, 0.0) is None
