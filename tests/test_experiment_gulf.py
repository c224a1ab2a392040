"""The synthetic Gulf as a study world: missions, truth and daily forecasts fit together."""

import numpy as np
import pytest

import safeswarm as ss
from safeswarm.experiment.sampling import data_box
from safeswarm.experiment.spec import StudyError
from safeswarm.experiment.worlds import WORLDS
from safeswarm.experiment.worlds.gulf import GulfWorld
from safeswarm.hjr.settings import HJSettings
from safeswarm.missions import Mission
from safeswarm.ocean.forecasts import IssuedForecast
from safeswarm.ocean.synthetic import GOM_EXTENT, in_gulf_basin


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


def test_the_data_box_holds_the_target_and_every_start_with_the_margin(world_and_mission):
    world, m = world_and_mission
    assert world.fleet == "disk" and world.box == "fleet"
    lon, lat = m.frame.to_lonlat(m.starts[:, 0], m.starts[:, 1])
    assert np.all(in_gulf_basin(lon, lat)) and in_gulf_basin(m.frame.lon0, m.frame.lat0)
    lon, lat = np.append(lon, m.frame.lon0), np.append(lat, m.frame.lat0)
    box = world._bounds(m)
    e = GOM_EXTENT
    expected = (max(lon.min() - 2.0, e[0]), min(lon.max() + 2.0, e[1]),
                max(lat.min() - 2.0, e[2]), min(lat.max() + 2.0, e[3]))  # fmt: skip
    assert box == pytest.approx(expected)
    # the truth and the forecasts cover every start +-1.5 degrees east, west, north, south
    # (the metric grid is the rectangle inside the projected box), within the Gulf's extent
    shifts = np.array([[1.5, 0.0], [-1.5, 0.0], [0.0, 1.5], [0.0, -1.5]])
    ll = (np.column_stack([lon, lat])[:, None, :] + shifts).reshape(-1, 2)
    ll = np.clip(ll, [e[0] + 0.5, e[2] + 0.5], [e[1] - 0.5, e[3] - 0.5])
    xy = np.column_stack(m.frame.to_xy(ll[:, 0], ll[:, 1]))
    assert np.all(world.truth(m, 0, 5).domain.contains(xy))
    fc = world.forecast(m, 0, 5)
    assert np.all(fc.planner(fc.filters.issue_time(m.t0)).domain.contains(xy))
    # the old box: +-2 degrees around the target
    old = GulfWorld(world_seed=1, box="target")
    assert old._bounds(m) == data_box(m.frame.lon0, m.frame.lat0, 2.0)


def test_a_sampled_mission_brings_the_samplers_tube_only_when_solved_on_its_truth(
    world_and_mission,
):
    world, m = world_and_mission
    hj = HJSettings(dx=4000.0)
    sample = world.sample(0, 5, 12, 24 * 3600.0, hj)
    assert sample.mission == m  # the same draw as world.mission
    # the mission's box is larger than the sampler's: truth on that box, no tube
    assert sample.hindcast_tube is None
    assert sample.truth.domain == world.truth(m, 0, 5).domain
    # with the sampler's box the sampler's hindcast is the world's truth, with its tube
    old = GulfWorld(world_seed=1, box="target")
    sample = old.sample(0, 5, 12, 24 * 3600.0, hj)
    assert sample.mission == m
    truth = old.truth(m, 0, 5)
    for t in (m.t0, m.t0 + 7.3 * 3600.0):
        np.testing.assert_array_equal(
            sample.truth.velocity(t, m.starts), truth.velocity(t, m.starts)
        )
    tube = sample.hindcast_tube
    assert tube.ds.attrs["dx"] == 4000.0 and tube.ds.attrs["scheme"] == "weno5"
    assert tube.t0 == m.t0 and np.all(np.isfinite(tube.time_to_reach(m.t0, m.starts)))


def test_the_lattice_fleet_is_a_world_option():
    from safeswarm.experiment import StudySpec, WorldSpec
    from safeswarm.experiment.builders import build_world

    spec = StudySpec(world=WorldSpec("gulf", (("fleet", "lattice"), ("box", "target"))))
    world = build_world(spec)
    assert world.fleet == "lattice" and world.box == "target"
    m = world.mission(0, 5, 9, 24 * 3600.0)
    nearest = np.sort(ss.graph.pairwise_distances(m.starts), axis=1)[:, 1]
    assert np.all(np.abs(nearest - 3000.0) < 900.0)  # spacing 3 km, jitter +-300 m
    for bad, value, message in (
        ("fleet", "ring", r"argument 'fleet': expected one of 'disk', 'lattice', got str 'ring'"),
        ("box", "world", r"argument 'box': expected one of 'fleet', 'target', got str 'world'"),
        ("box_margin", -1.0, r"world\.box_margin: must be a finite positive number"),
    ):
        with pytest.raises(StudyError, match=message):
            build_world(StudySpec(world=WorldSpec("gulf", ((bad, value),))))


def test_hc_hc_flies_on_the_sampling_tube_unless_the_planner_or_the_box_differs(tmp_path):
    from safeswarm.experiment import (
        FilterSpec,
        PlannerSpec,
        StudySpec,
        WorldSpec,
        replay,
        run_study,
    )

    world = WorldSpec("gulf", (("world_seed", 1), ("box", "target")))
    spec = StudySpec(world=world, n_missions=1, n_agents=6, hours=12.0,
                     filters=(FilterSpec("passthrough"),), settings=("hc-hc",))  # fmt: skip
    df = run_study(spec, tmp_path / "reuse", progress=False)
    assert df["hj_reused"].dtype == "boolean"
    assert bool(df["hj_reused"].iloc[0]) and df["hj_seconds"].iloc[0] == 0.0
    trajs, _ = replay(tmp_path / "reuse", 0, "hc-hc")
    traj = trajs["passthrough"]
    sample = GulfWorld(world_seed=1, box="target").sample(0, 0, 6, 12 * 3600.0,
                                                          HJSettings(dx=4000.0))  # fmt: skip
    t0 = float(traj.time[0])
    np.testing.assert_allclose(traj["u_perf"].values[0],
                               sample.hindcast_tube.control(t0, sample.mission.starts))  # fmt: skip
    # another horizon: the planner solves its own tube
    other = StudySpec(**{**spec.__dict__, "planner": PlannerSpec(horizon=10 * 3600.0)})
    df2 = run_study(other, tmp_path / "solve", progress=False)
    assert not bool(df2["hj_reused"].iloc[0]) and df2["hj_seconds"].iloc[0] > 0.0
    # the default box (target and fleet, padded) is not the sampler's: solved on the truth
    default = StudySpec(**{**spec.__dict__, "world": WorldSpec("gulf", (("world_seed", 1),))})
    df3 = run_study(default, tmp_path / "fleet-box", progress=False)
    assert not bool(df3["hj_reused"].iloc[0]) and df3["hj_seconds"].iloc[0] > 0.0
    assert df3["error"].iloc[0] == ""


def test_the_target_radius_is_a_world_option():
    from safeswarm.experiment import StudySpec, WorldSpec
    from safeswarm.experiment.builders import build_world
    from safeswarm.geo import deg_to_m

    spec = StudySpec(world=WorldSpec("gulf", (("target_radius", 0.25),)))
    m = build_world(spec).mission(0, 5, 9, 72 * 3600.0)
    assert m.target_radius == pytest.approx(deg_to_m(0.25))
    assert GulfWorld().target_radius == 0.1  # the paper's
    with pytest.raises(StudyError, match=r"world\.target_radius"):
        build_world(StudySpec(world=WorldSpec("gulf", (("target_radius", 0.0),))))
