import hashlib
import os
import subprocess
import sys
import textwrap

import networkx as nx
import numpy as np
import pytest

import safeswarm as ss
from safeswarm.experiment import sampling
from safeswarm.experiment.sampling import MissionSampler, grid_inside, hindcast_field, load_tube
from safeswarm.missions import load_missions, save_missions
from safeswarm.ocean.land import CACHE_ENV, distance_to_land
from safeswarm.ocean.synthetic import SyntheticGulf


@pytest.fixture(scope="module")
def sampler(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:  # the rasters go to a temporary cache
        mp.setenv(CACHE_ENV, str(tmp_path_factory.mktemp("cache")))
        yield MissionSampler(SyntheticGulf(seed=3))


SMALL_BOX = (-89.6, -89.2, 28.8, 29.2)  # the Mississippi delta and the sea south of it


def test_the_coast_raster_is_cached_bit_for_bit_and_reused_by_a_second_process(
    tmp_path, monkeypatch
):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    sampling._coast_raster.cache_clear()
    try:
        lon, lat, coast = sampling._coast_raster(SMALL_BOX, 0.01)
    finally:
        sampling._coast_raster.cache_clear()
    np.testing.assert_array_equal(lon, np.arange(-89.6, -89.2 + 1e-9, 0.01))
    fresh = distance_to_land(lon, lat)
    assert coast.tobytes() == fresh.tobytes()  # bit for bit
    assert coast.min() < 20_000.0 and coast.max() > 20_000.0  # the coast is in the box
    assert isinstance(coast.base, np.memmap) and not coast.flags.writeable
    (path,) = tmp_path.glob("coast_distance-*.npy")
    mtime = path.stat().st_mtime_ns
    script = textwrap.dedent(
        f"""
        import hashlib
        from safeswarm.experiment import sampling
        def recompute(*args, **kwargs):
            raise SystemExit("recomputed")
        sampling.distance_to_land = recompute
        _, _, coast = sampling._coast_raster({SMALL_BOX!r}, 0.01)
        print(hashlib.sha256(coast.tobytes()).hexdigest())
        """
    )
    out = subprocess.run([sys.executable, "-c", script], env=dict(os.environ),
                         capture_output=True, text=True, check=True)  # fmt: skip
    assert out.stdout.strip() == hashlib.sha256(fresh.tobytes()).hexdigest()
    assert path.stat().st_mtime_ns == mtime


@pytest.fixture(scope="module")
def drawn(sampler):
    return sampler.sample_one(7, 0)


def _coast_distance(lon, lat):
    """Independent distance to land on a fine local raster (1/100 degree)."""
    lon_axis = np.arange(lon - 0.5, lon + 0.5 + 1e-9, 0.01)
    lat_axis = np.arange(lat - 0.5, lat + 0.5 + 1e-9, 0.01)
    d = distance_to_land(lon_axis, lat_axis)
    return d[50, 50]


def test_every_constraint_holds_rechecked_independently(sampler, drawn):
    m, tube = drawn
    st, p = sampler.settings, sampler.params
    lon_t, lat_t = m.frame.lon0, m.frame.lat0
    lo, hi, la, lb = st.target_box
    assert lo <= lon_t <= hi and la <= lat_t <= lb
    assert _coast_distance(lon_t, lat_t) >= st.min_target_land - 2e3  # raster resolution
    assert m.target == (0.0, 0.0) and m.target_radius == pytest.approx(11_119.5, abs=1.0)
    t0 = np.datetime64(int(m.t0), "s")
    assert np.datetime64(st.start) <= t0 <= np.datetime64(st.end)
    assert m.n_agents == st.n_agents and m.duration == 144 * 3600.0
    # fleet: connected (networkx), collision-free, far from land
    d = ss.graph.pairwise_distances(m.starts)
    g = nx.from_numpy_array((d < p.r_com) & ~np.eye(m.n_agents, dtype=bool))
    assert nx.is_connected(g)
    assert d[np.triu_indices(m.n_agents, 1)].min() > p.r_coll
    lon, lat = m.frame.to_lonlat(m.starts[:, 0], m.starts[:, 1])
    assert min(_coast_distance(a, b) for a, b in zip(lon, lat, strict=True)) >= 38e3
    # time to reach in [72, 144] h, re-solved from scratch on a finer grid
    w = st.box_half_width
    field = hindcast_field(
        sampler.world,
        m.frame,
        (lon_t - w, lon_t + w, lat_t - w, lat_t + w),
        t0,
        t0 + np.timedelta64(145, "h"),
    )
    grid = grid_inside(field, 3000.0)
    fresh = ss.hjr.solve(
        field,
        grid,
        ss.hjr.Disk((0.0, 0.0), m.target_radius),
        t0=m.t0,
        horizon=m.duration,
        u_max=p.u_max,
    )
    ttr = fresh.time_to_reach(m.t0, m.starts) / 3600.0
    assert np.all((ttr > 72.0 - 3.0) & (ttr < 144.0 + 3.0))  # grid-to-grid tolerance
    np.testing.assert_array_equal(np.isfinite(tube.time_to_reach(m.t0, m.starts)), True)


def test_sampling_is_deterministic(sampler, drawn):
    again, _ = sampler.sample_one(7, 0)
    assert again == drawn[0]
    other, _ = sampler.sample_one(8, 0)
    assert other != drawn[0]


def test_missions_and_tubes_round_trip(sampler, drawn, tmp_path):
    m, tube = drawn
    path = save_missions([m], tmp_path / "missions.json")
    assert load_missions(path) == [m]
    tube.ds.to_netcdf(tmp_path / "tube.nc")
    back = load_tube(tmp_path / "tube.nc")
    np.testing.assert_allclose(
        back.time_to_reach(m.t0, m.starts), tube.time_to_reach(m.t0, m.starts)
    )
    with pytest.raises(ValueError, match="missions file not found"):
        load_missions(tmp_path / "nope.json")
    with pytest.raises(ValueError, match=r"must end in \.json"):
        save_missions([m], tmp_path / "missions.nc")


def test_sample_missions_is_the_samplers_draw(sampler, drawn):
    from safeswarm.experiment.sampling import sample_missions

    missions = sample_missions(1, 7, sampler.world, sampler.params, sampler.settings)
    assert missions == [drawn[0]]


def test_a_mission_starting_on_land_is_rejected(sampler):
    frame = ss.geo.LocalFrame(-89.0, 20.5)  # the Yucatan peninsula
    t0 = np.datetime64("2022-06-01T00:00:00")
    field = hindcast_field(
        sampler.world, frame, (-91.0, -87.0, 19.5, 23.0), t0, t0 + np.timedelta64(3, "h")
    )
    m = ss.Mission(
        t0=float((t0 - np.datetime64("1970-01-01T00:00:00")) / np.timedelta64(1, "s")),
        starts=np.array([[0.0, 0.0], [2000.0, 0.0]]),
        target=(0.0, 200e3),
        duration=3600.0,
        frame=frame,
    )
    with pytest.raises(ValueError, match="start on land"):
        ss.simulate(m, field, ss.policies.Drift(), ss.filters.Passthrough(), ss.SwarmParams())


def test_bad_settings():
    from safeswarm.experiment.sampling import SamplingSettings

    with pytest.raises(ValueError, match="ttr_range_h"):
        SamplingSettings(ttr_range_h=(100.0, 50.0))
    with pytest.raises(ValueError, match="n_agents"):
        SamplingSettings(n_agents=0)


def test_data_boxes_are_clipped_to_the_gulf_extent():
    from safeswarm.experiment.sampling import data_box
    from safeswarm.ocean.synthetic import GOM_EXTENT

    assert data_box(-90.0, 25.0, 2.0) == (-92.0, -88.0, 23.0, 27.0)
    lon0, lon1, lat0, lat1 = data_box(-78.2, 20.03, 2.0)  # near the box's corner
    assert (lon0, lon1, lat0, lat1) == (-80.2, GOM_EXTENT[1], GOM_EXTENT[2], 22.03)
