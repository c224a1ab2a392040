"""The synthetic Gulf as a study world: missions, truth and daily forecasts fit together."""

import numpy as np
import pytest

from safeswarm.experiment.spec import StudyError
from safeswarm.experiment.worlds import WORLDS
from safeswarm.experiment.worlds.gulf import GulfWorld
from safeswarm.hjr.settings import HJSettings
from safeswarm.missions import Mission
from safeswarm.ocean.forecasts import IssuedForecast


@pytest.fixture(scope="module")
def world_and_mission():
    world = WORLDS["gulf"](world_seed=1)
    return world, world.mission(0, 5, 12, 24 * 3600.0)


def test_truth_and_forecasts_cover_the_mission(world_and_mission):
    world, m = world_and_mission
    assert isinstance(world, GulfWorld) and m.n_agents == 12 and m.frame is not None
    world.check_mission(m)
    t_end = m.t0 + m.duration
    truth = world.truth(m, 0, 5)
    truth.domain.check(m.t0, t_end, m.starts)
    fc = world.forecast(m, 0, 5)
    assert isinstance(fc.filters, IssuedForecast)
    issue = fc.filters.issue_time(m.t0)
    assert issue <= m.t0 < issue + 86_400.0 and issue % 86_400.0 == 43_200.0  # 12:00 UTC
    first = fc.planner(issue)
    assert fc.planner(issue) is first  # each issue is built once
    first.domain.check(m.t0, t_end, m.starts)
    # a forecast is not the truth, and is close to it: same units, same flow scale
    v_true, v_fc = truth.velocity(m.t0, m.starts), first.velocity(m.t0, m.starts)
    assert not np.allclose(v_true, v_fc)
    assert np.median(np.hypot(*(v_true - v_fc).T)) < 1.0


def test_missions_off_the_world_are_rejected(world_and_mission):
    world, m = world_and_mission
    with pytest.raises(StudyError, match="geographic frame"):
        world.check_mission(Mission(t0=m.t0, starts=m.starts, target=m.target))
    late = Mission.from_dict({**m.to_dict(), "t0": 4.0e9})  # year 2096
    with pytest.raises(StudyError, match="time range"):
        world.check_mission(late)


def test_a_sampled_gulf_mission_brings_its_hindcast_and_tube(world_and_mission):
    world, m = world_and_mission
    sample = world.sample(0, 5, 12, 24 * 3600.0, HJSettings(dx=4000.0))
    assert sample.mission == m  # the same draw as world.mission
    # the sampler's hindcast is the world's truth for that mission
    truth = world.truth(m, 0, 5)
    for t in (m.t0, m.t0 + 7.3 * 3600.0):
        np.testing.assert_array_equal(
            sample.truth.velocity(t, m.starts), truth.velocity(t, m.starts)
        )
    tube = sample.hindcast_tube
    assert tube.ds.attrs["dx"] == 4000.0 and tube.ds.attrs["scheme"] == "weno5"
    assert tube.t0 == m.t0 and np.all(np.isfinite(tube.time_to_reach(m.t0, m.starts)))


def test_hc_hc_flies_on_the_sampling_tube_unless_the_planner_differs(tmp_path):
    from safeswarm.experiment import FilterSpec, PlannerSpec, StudySpec, WorldSpec, run_study
    from safeswarm.experiment.runner import replay

    world = WorldSpec("gulf", (("world_seed", 1),))
    spec = StudySpec(world=world, n_missions=1, n_agents=6, hours=12.0,
                     filters=(FilterSpec("passthrough"),), settings=("hc-hc",))  # fmt: skip
    df = run_study(spec, tmp_path / "reuse", progress=False)
    assert df["hj_reused"].dtype == "boolean"
    assert bool(df["hj_reused"].iloc[0]) and df["hj_seconds"].iloc[0] == 0.0
    trajs, _ = replay(tmp_path / "reuse", 0, "hc-hc")
    traj = trajs["passthrough"]
    sample = GulfWorld(world_seed=1).sample(0, 0, 6, 12 * 3600.0, HJSettings(dx=4000.0))
    t0 = float(traj.time[0])
    np.testing.assert_allclose(traj["u_perf"].values[0],
                               sample.hindcast_tube.control(t0, sample.mission.starts))  # fmt: skip
    # another horizon: the planner solves its own tube
    other = StudySpec(**{**spec.__dict__, "planner": PlannerSpec(horizon=10 * 3600.0)})
    df2 = run_study(other, tmp_path / "solve", progress=False)
    assert not bool(df2["hj_reused"].iloc[0]) and df2["hj_seconds"].iloc[0] > 0.0
