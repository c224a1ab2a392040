"""HJPlanner: solves at mission start, replans on new forecasts, drives the simulator."""

import numpy as np
import pytest

import safeswarm as ss
from safeswarm.filters import Passthrough
from safeswarm.hjr import Disk, HJPlanner, HJSettings
from safeswarm.ocean import DoubleGyre, IssueSchedule, UniformFlow

HOUR = 3600.0
APRIL_1 = 1_648_771_200.0  # 2022-04-01T00:00:00Z
PARAMS = ss.SwarmParams()


def _mission(t0=0.0, duration=48 * HOUR, target=(60e3, 40e3), radius=5e3):
    rng = np.random.default_rng(0)
    starts = np.array([40e3, 40e3]) + rng.uniform(-2e3, 2e3, (5, 2))
    return ss.Mission(t0=t0, starts=starts, target=target, target_radius=radius,
                      duration=duration)  # fmt: skip


def test_reset_solves_on_a_box_around_fleet_and_target():
    planner = HJPlanner(
        UniformFlow(0.05, 0.0), PARAMS.u_max, margin=20e3, settings=HJSettings(dx=2000.0)
    )
    mission = _mission()
    planner.reset(mission)
    assert planner.tube is not None and len(planner.solves) == 1
    assert planner.solve_seconds[0] > 0 and planner.solves[0].issue_time is None
    grid = planner.tube.grid
    xmin, xmax, ymin, ymax = grid.bounds
    assert xmin <= mission.starts[:, 0].min() - 20e3 + 1.0
    assert xmax >= mission.target[0] + 5e3 + 20e3 - 2000.0
    assert ymin <= 40e3 - 25e3 + 1.0 and ymax >= 40e3 + 25e3 - 2000.0
    u = planner(0.0, mission.starts)
    np.testing.assert_allclose(np.hypot(*u.T), PARAMS.u_max, rtol=1e-9)
    assert np.all(u[:, 0] > 0.09)  # heads east, to the target
    assert len(planner.solves) == 1  # a fixed field: no replanning within the tube


def test_box_is_clipped_to_the_field_domain():
    planner = HJPlanner(DoubleGyre(), PARAMS.u_max, margin=500e3, settings=HJSettings(dx=4000.0))
    planner.reset(_mission(target=(100e3, 100e3)))
    xmin, xmax, ymin, ymax = planner.tube.grid.bounds
    assert xmin >= 0.0 and ymin >= 0.0 and xmax <= 200e3 and ymax <= 200e3


def test_replans_when_a_forecast_is_issued_daily_at_noon_utc():
    issued = []

    def forecast(issue_time):
        issued.append(issue_time)
        return UniformFlow(0.02 * len(issued), 0.0)

    planner = HJPlanner(forecast, PARAMS.u_max, margin=20e3, settings=HJSettings(dx=2000.0))
    mission = _mission(t0=APRIL_1, duration=48 * HOUR)
    traj = ss.simulate(mission, UniformFlow(0.02, 0.0), planner, Passthrough(), PARAMS)
    noon = APRIL_1 + 12 * HOUR
    assert issued == [noon - 24 * HOUR, noon, noon + 24 * HOUR]
    assert [s.t for s in planner.solves] == [APRIL_1, noon, noon + 24 * HOUR]
    assert [s.issue_time for s in planner.solves] == issued
    assert planner.tube.t0 == noon + 24 * HOUR
    assert traj.sizes["time"] == 289


def test_replan_interval_is_configurable():
    planner = HJPlanner(
        lambda issue: UniformFlow(),
        PARAMS.u_max,
        margin=20e3,
        settings=HJSettings(dx=2000.0),
        schedule=IssueSchedule(6 * HOUR, 0.0),
    )
    mission = _mission(duration=24 * HOUR)
    ss.simulate(mission, UniformFlow(), planner, Passthrough(), PARAMS)
    assert [s.t / HOUR for s in planner.solves] == [0.0, 6.0, 12.0, 18.0, 24.0]


def test_planned_fleet_reaches_the_target_in_a_cross_current():
    target = (60e3, 40e3)
    planner = HJPlanner(
        UniformFlow(0.0, 0.05), PARAMS.u_max, margin=30e3, settings=HJSettings(dx=1000.0)
    )
    mission = _mission(duration=60 * HOUR, target=target)
    traj = ss.simulate(mission, UniformFlow(0.0, 0.05), planner, Passthrough(), PARAMS)
    dist = np.hypot(*(traj.position.values - np.array(target)).transpose(2, 0, 1))
    arrived = np.argmax(dist <= 5e3, axis=0)
    assert np.all(dist.min(axis=0) <= 5e3)
    assert len(planner.solves) == 1
    predicted = planner.tube.time_to_reach(0.0, mission.starts)
    actual = traj.time.values[arrived]
    assert np.all(actual <= predicted + 1.0 * HOUR)  # controls held 10 min, sampled at 10 min
    # the straight course would drift north; the planner crabs into the current
    assert np.all(traj.u_perf.values[0, :, 1] < -0.01)


def test_planner_errors():
    planner = HJPlanner(UniformFlow(), PARAMS.u_max)
    with pytest.raises(RuntimeError, match="reset"):
        planner(0.0, np.zeros((1, 2)))
    with pytest.raises(ValueError, match="margin"):
        HJPlanner(UniformFlow(), PARAMS.u_max, margin=-1.0)
    with pytest.raises(TypeError, match="not a field"):
        HJPlanner(lambda issue: 42, PARAMS.u_max, margin=20e3).reset(_mission())
    planner = HJPlanner(UniformFlow(), PARAMS.u_max, target=Disk((0.0, 0.0), 5e3), margin=20e3)
    planner.reset(_mission())
    assert planner.target == Disk((0.0, 0.0), 5e3)
