"""The synthetic Gulf as a study world: missions, truth and daily forecasts fit together."""

import numpy as np
import pytest

from safeswarm.experiment.gulf import GulfWorld
from safeswarm.experiment.spec import StudyError
from safeswarm.experiment.worlds import WORLDS, IssuedForecast
from safeswarm.missions import Mission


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
