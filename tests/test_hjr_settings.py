"""HJ settings and forecast issue schedules are values: stored with each tube, compared with ==."""

import dataclasses
import math

import numpy as np
import pytest

from safeswarm.experiment.mission_run import _reusable
from safeswarm.hjr import Disk, Grid, HJPlanner, HJSettings, ValueTube, solve
from safeswarm.missions import Mission
from safeswarm.ocean import IssuedForecast, IssueSchedule, UniformFlow

FIELD = UniformFlow(0.05, 0.0)
GRID = Grid.uniform(-20e3, 20e3, -20e3, 20e3, 2000.0)
TARGET = Disk((0.0, 0.0), 5e3)


def test_the_rk_order_is_resolved_so_equal_solves_compare_equal():
    assert HJSettings(scheme="eno2") == HJSettings(scheme="eno2", rk_order=2)
    assert HJSettings().rk_order == 3 and HJSettings(scheme="upwind1").rk_order == 1
    assert HJSettings(scheme="eno2") != HJSettings(scheme="eno2", rk_order=3)
    assert HJSettings(dx=2000) == HJSettings(dx=2000.0)
    assert hash(HJSettings(cfl=0.5)) == hash(HJSettings(cfl=0.5))
    assert HJSettings(scheme="weno5-shared").rk_order == 3
    assert HJSettings(scheme="weno5-shared") != HJSettings()  # not bit for bit the same values


def test_a_weno5_shared_tube_says_so_and_is_close_to_weno5():
    shared = solve(FIELD, GRID, TARGET, 0.0, 4 * 3600.0, 0.1, HJSettings(scheme="weno5-shared"))
    plain = solve(FIELD, GRID, TARGET, 0.0, 4 * 3600.0, 0.1)
    assert shared.settings == HJSettings(dx=2000.0, scheme="weno5-shared")
    a, b = shared.ds["value"].values, plain.ds["value"].values
    np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-4 * np.abs(b).max())


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"scheme": "weno7"}, "scheme"),
        ({"rk_order": 4}, "rk_order"),
        ({"dx": -1.0}, "dx"),
        ({"dx": math.inf}, "dx"),
        ({"cfl": 1.5}, "cfl"),
        ({"sample_interval": 0.0}, "sample_interval"),
        ({"approach_floor": 0.0}, "approach_floor"),
    ],
)
def test_bad_settings_name_the_setting(kwargs, match):
    with pytest.raises(ValueError, match=match):
        HJSettings(**kwargs)


def test_a_tube_records_how_it_was_solved_and_keeps_it_through_netcdf(tmp_path):
    given = HJSettings(scheme="eno2", cfl=0.5, sample_interval=1800.0, approach_floor=0.3)
    tube = solve(FIELD, GRID, TARGET, 0.0, 4 * 3600.0, 0.1, settings=given)
    expected = dataclasses.replace(given, dx=2000.0)  # the tube records the grid's spacing
    assert tube.settings == expected
    assert ValueTube.from_netcdf(tube.to_netcdf(tmp_path / "tube.nc")).settings == expected
    # the recorded settings reproduce the solve exactly
    again = solve(FIELD, GRID, TARGET, 0.0, 4 * 3600.0, 0.1, settings=tube.settings)
    np.testing.assert_array_equal(again.ds["value"].values, tube.ds["value"].values)


def test_the_old_keywords_still_solve_with_a_deprecation_warning():
    with pytest.warns(DeprecationWarning, match="pass settings=HJSettings"):
        old = solve(FIELD, GRID, TARGET, 0.0, 4 * 3600.0, 0.1, scheme="eno2", cfl=0.5)
    with pytest.warns(DeprecationWarning):
        positional = solve(FIELD, GRID, TARGET, 0.0, 4 * 3600.0, 0.1, "eno2")
    new = solve(FIELD, GRID, TARGET, 0.0, 4 * 3600.0, 0.1, HJSettings(scheme="eno2", cfl=0.5))
    np.testing.assert_array_equal(old.ds["value"].values, new.ds["value"].values)
    assert positional.settings.scheme == "eno2"
    with pytest.raises(TypeError, match="not both"):
        solve(FIELD, GRID, TARGET, 0.0, 3600.0, 0.1, HJSettings(), cfl=0.5)
    with pytest.raises(TypeError, match="unexpected keyword"):
        solve(FIELD, GRID, TARGET, 0.0, 3600.0, 0.1, schema="eno2")


def _mission() -> Mission:
    return Mission(t0=0.0, starts=[[-10e3, 0.0], [-10e3, 3e3]], target=TARGET.center,
                   target_radius=TARGET.radius, duration=4 * 3600.0)  # fmt: skip


def test_the_planner_solves_with_its_settings_and_reuses_only_an_equal_tube():
    settings = HJSettings(dx=2000.0, scheme="eno2")
    planner = HJPlanner(FIELD, 0.1, margin=10e3, settings=settings)
    mission = _mission()
    planner.reset(mission)
    assert planner.tube.settings == settings
    tube = solve(FIELD, GRID, TARGET, 0.0, mission.duration, 0.1, HJSettings(scheme="eno2"))
    assert _reusable(tube, planner, mission)
    for other in (HJSettings(dx=2000.0, scheme="eno2", cfl=0.5), HJSettings(dx=1000.0)):
        assert not _reusable(tube, HJPlanner(FIELD, 0.1, settings=other), mission)
    assert not _reusable(tube, HJPlanner(FIELD, 0.1, horizon=3600.0, settings=settings), mission)
    assert not _reusable(tube, HJPlanner(FIELD, 0.2, settings=settings), mission)


def test_the_issue_time_is_the_latest_issue_at_or_before_t():
    daily = IssueSchedule()
    assert (daily.every, daily.offset) == (86_400.0, 43_200.0)
    noon = 19_000 * 86_400.0 + 43_200.0  # a day's 12:00 UTC in POSIX seconds
    assert daily.issue_time(noon) == noon
    assert daily.issue_time(noon - 1e-3) == noon - 86_400.0
    assert daily.issue_time(noon + 86_399.0) == noon
    assert daily.issue_time(np.nextafter(noon, 0.0)) == noon  # rounding counts as the issue
    six_hourly = IssueSchedule(every=6 * 3600.0, offset=0.0)
    for t in np.linspace(-1e5, 1e5, 57):
        issue = six_hourly.issue_time(float(t))
        assert issue <= t < issue + six_hourly.every and issue % six_hourly.every == 0.0
    with pytest.raises(ValueError, match="every"):
        IssueSchedule(every=0.0)


def test_an_issued_forecast_answers_with_the_forecast_in_force():
    schedule = IssueSchedule(every=3600.0, offset=0.0)
    source = {k * 3600.0: UniformFlow(0.01 * k, 0.0) for k in range(5)}
    field = IssuedForecast(source.__getitem__, schedule)
    xy = np.zeros((2, 2))
    for t, k in ((0.0, 0), (3599.0, 0), (3600.0, 1), (4 * 3600.0 + 10.0, 4)):
        np.testing.assert_array_equal(field.velocity(t, xy), [[0.01 * k, 0.0]] * 2)


def test_the_option_aliases_are_the_sets_the_constructor_checks():
    from typing import get_args

    from safeswarm.hjr.schemes import SCHEMES
    from safeswarm.hjr.settings import BOUNDARIES, NEAR_OBSTACLES, TARGET_INTERIORS, Scheme

    assert set(get_args(Scheme)) == set(SCHEMES)
    for name, choices in (("target_interior", TARGET_INTERIORS), ("boundary", BOUNDARIES),
                          ("near_obstacles", NEAR_OBSTACLES)):  # fmt: skip
        for value in choices:
            assert getattr(HJSettings(**{name: value}), name) == value
        with pytest.raises(ValueError, match=f"^{name}: expected one of"):
            HJSettings(**{name: "nope"})
