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
from safeswarm.experiment.fleets import degree_disk_axes, disk_fleet, lattice_fleet
from safeswarm.experiment.sampling import (
    MissionSampler,
    SamplingSettings,
    grid_inside,
    hindcast_field,
    load_tube,
    mission_box,
)
from safeswarm.missions import load_missions, save_missions
from safeswarm.ocean.land import CACHE_ENV, distance_to_land
from safeswarm.ocean.synthetic import GOM_EXTENT, SyntheticGulf, in_gulf_basin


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
    assert st.fleet == "disk" and in_gulf_basin(lon_t, lat_t)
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
    assert d[np.triu_indices(m.n_agents, 1)].min() > st.min_spacing
    lon, lat = m.frame.to_lonlat(m.starts[:, 0], m.starts[:, 1])
    assert min(_coast_distance(a, b) for a, b in zip(lon, lat, strict=True)) >= 38e3
    assert np.all(in_gulf_basin(lon, lat))
    # the original's disk in degrees: within 40 km / 111.12 km per degree of one centre
    assert np.ptp(lat) <= 2 * 40.0 / 111.12 and np.ptp(lon) <= 2 * 40.0 / 111.12
    # time to reach in [72, 144] h, re-solved from scratch on a finer grid
    w = st.box_half_width
    field = hindcast_field(
        sampler.source.store,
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


def test_the_hindcast_is_read_a_day_at_a_time_with_the_values_of_the_whole_box(sampler, drawn):
    """hindcast_field (the store read and regridded READ_HOURS at a time, over 50 h: three
    windows, the last one short) equals the box read whole (read_region) and regridded at once,
    bit for bit, land and axes included."""
    from safeswarm.experiment.hindcasts import READ_HOURS
    from safeswarm.ocean import GridField
    from safeswarm.ocean.regions import read_region

    m = drawn[0]
    store = sampler.source.store
    lon, lat = m.frame.to_lonlat(*m.starts[0])
    box = (float(lon) - 0.6, float(lon) + 0.6, float(lat) - 0.6, float(lat) + 0.6)
    t0 = np.datetime64(int(m.t0), "s")
    t1 = t0 + np.timedelta64(50, "h")
    assert 50 % READ_HOURS and 50 > 2 * READ_HOURS
    part = hindcast_field(store, m.frame, box, t0, t1, dx=4000.0)
    whole = ss.ocean.GridField.from_dataset(
        read_region(store.hindcast(), box, t0, t1), m.frame, method="metric", dx=4000.0
    )
    assert isinstance(part, GridField) and part.time.size == 51
    np.testing.assert_array_equal(part._uv, whole._uv)
    np.testing.assert_array_equal(part.land, whole.land)
    np.testing.assert_array_equal(part.x, whole.x)
    np.testing.assert_array_equal(part.time, whole.time)


def test_sampling_is_deterministic(sampler, drawn):
    again, _ = sampler.sample_one(7, 0)
    assert again == drawn[0]
    other, _ = sampler.sample_one(8, 0)
    assert other != drawn[0]


def test_missions_and_tubes_round_trip(sampler, drawn, tmp_path):
    m, tube = drawn
    path = save_missions([m], tmp_path / "missions.json")
    assert load_missions(path) == [m]
    tube.to_netcdf(tmp_path / "tube.nc")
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
        sampler.source.store, frame, (-91.0, -87.0, 19.5, 23.0), t0, t0 + np.timedelta64(3, "h")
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
    with pytest.raises(ValueError, match="fleet"):
        SamplingSettings(fleet="ring")
    with pytest.raises(ValueError, match="fleet_draws"):
        SamplingSettings(fleet_draws=0)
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


def test_mission_boxes_pad_the_target_and_every_start_and_are_clipped():
    lon, lat = np.array([-90.0, -88.5, -89.2]), np.array([25.0, 24.1, 26.3])
    assert mission_box(lon, lat, 2.0) == pytest.approx((-92.0, -86.5, 22.1, 28.3))
    box = mission_box(np.array([-79.0, -78.0]), np.array([19.5, 21.0]), 2.0)
    assert box == (-81.0, GOM_EXTENT[1], GOM_EXTENT[2], 23.0)


# --- the Gulf basin ---------------------------------------------------------------------


@pytest.mark.parametrize(
    ("lon", "lat", "inside"),
    [
        (-90.0, 25.0, True),  # the central Gulf
        (-84.0, 24.5, True),  # the south-east Gulf, north of Cuba, west of the Keys
        (-94.5, 28.5, True),  # off Texas
        (-88.0, 21.8, True),  # off Yucatan's north coast
        (-82.9, 27.5, True),  # off Tampa Bay
        (-79.0, 27.0, False),  # the Atlantic east of Florida
        (-80.0, 20.0, False),  # the Caribbean south of Cuba
        (-86.0, 21.0, False),  # the Caribbean south of the Yucatan Channel
        (-80.5, 24.6, False),  # the Florida Straits south of the Keys
        (-77.0, 24.0, False),  # the Bahamas
    ],
)
def test_the_gulf_basin_is_closed_by_the_florida_straits_and_the_yucatan_channel(lon, lat, inside):
    assert bool(in_gulf_basin(lon, lat)) is inside


def test_in_gulf_basin_broadcasts():
    got = in_gulf_basin(np.array([[-90.0, -79.0]]), 25.0)
    assert got.shape == (1, 2) and got.tolist() == [[True, False]]


# --- the original's fleet placement ---------------------------------------------------------

R_COM, RADIUS, SPACING, N = 9000.0, 40_000.0, 3000.0, 30


def _always(points):
    return np.ones(len(points), dtype=bool)


def _fleet_statistics(fleets):
    """Mean over fleets of lambda_2, the mean degree, the fraction of vessels with <= 2
    links (threshold graph R_com) and the extent (largest pairwise distance) [m]."""
    rows = []
    for xy in fleets:
        d = ss.graph.pairwise_distances(xy)
        degree = ((d < R_COM) & ~np.eye(len(xy), dtype=bool)).sum(axis=1)
        rows.append((ss.graph.fiedler_value(xy, R_COM), degree.mean(), np.mean(degree <= 2),
                     d.max()))  # fmt: skip
    return np.mean(rows, axis=0)


@pytest.mark.parametrize("axes", [None, np.diag([np.cos(np.deg2rad(25.0)), 1.0])])
def test_disk_fleets_have_the_original_samplers_statistics(axes):
    """The original's fleets (NOTES): lambda_2(t0) ~ 0.19, mean degree ~ 4.6, ~ 19 % of the
    vessels with <= 2 links, extent ~ 45 km. Uniform-in-area radii give lambda_2 ~ 0.165 and
    degree ~ 4.4; without the R_com rule lambda_2 = 0, degree ~ 1.7, extent ~ 73 km."""
    rng = np.random.default_rng(2024)
    fleets = [disk_fleet(rng, (0.0, 0.0), N, RADIUS, R_COM, SPACING, _always, max_draws=3000,
                         axes=axes) for _ in range(400)]  # fmt: skip
    assert all(f is not None for f in fleets)
    lam2, degree, weak, extent = _fleet_statistics(fleets)
    assert 0.175 < lam2 < 0.225
    assert 4.5 < degree < 4.95
    assert 0.15 < weak < 0.23
    assert 42e3 < extent < 52e3


def test_disk_fleets_are_connected_spaced_and_inside_the_disk():
    rng = np.random.default_rng(5)
    centre = np.array([1.0e5, -2.0e4])
    for _ in range(50):
        xy = disk_fleet(rng, centre, N, RADIUS, R_COM, SPACING, _always, max_draws=3000)
        assert xy.shape == (N, 2)
        d = ss.graph.pairwise_distances(xy)
        assert d[np.triu_indices(N, 1)].min() > SPACING
        g = nx.from_numpy_array((d < R_COM) & ~np.eye(N, dtype=bool))
        assert nx.is_connected(g) and ss.graph.is_connected(xy, R_COM)
        # placed in order: each vessel is linked to one placed before it
        assert all(d[k, :k].min() < R_COM for k in range(1, N))
        assert np.all(np.hypot(*(xy - centre).T) <= RADIUS)


def test_disk_fleets_only_hold_accepted_vessels_and_give_up_within_bounds():
    rng = np.random.default_rng(1)
    east = lambda p: p[:, 0] > 0.0  # noqa: E731
    xy = disk_fleet(rng, (0.0, 0.0), N, RADIUS, R_COM, SPACING, east, max_draws=3000)
    assert xy is not None and np.all(xy[:, 0] > 0.0)
    seen = []

    def never(points):
        seen.append(len(points))
        return np.zeros(len(points), dtype=bool)

    # more than max_rejects rejections: the centre is given up (the original's 5 N)
    assert disk_fleet(rng, (0.0, 0.0), N, RADIUS, R_COM, SPACING, never, max_draws=10_000,
                      max_rejects=5 * N) is None  # fmt: skip
    assert 5 * N < sum(seen) <= 5 * N + 2 * N
    # a fleet that cannot be placed (spacing above R_com): at most max_draws candidates
    seen.clear()
    counted = lambda p: (seen.append(len(p)), _always(p))[1]  # noqa: E731
    assert disk_fleet(rng, (0.0, 0.0), N, RADIUS, R_COM, 10_000.0, counted, max_draws=500) is None
    assert sum(seen) == 500


def test_degree_disk_axes_squeeze_east_west_by_cos_latitude():
    frame = ss.geo.LocalFrame(-90.0, 25.0)
    axes = degree_disk_axes(frame, np.zeros(2))
    m_per_deg = 111_120.0
    lon, _ = frame.to_lonlat(np.array([0.0, 1000.0]), np.array([0.0, 0.0]))
    east = 1000.0 / (lon[1] - lon[0]) / m_per_deg  # metres per original "metre" east
    np.testing.assert_allclose(axes[0, 0], east, rtol=1e-3)
    # (WGS84: N cos(lat) / M differs from cos(lat) by 0.6 % at 25 N)
    np.testing.assert_allclose(axes[0, 0] / axes[1, 1], np.cos(np.deg2rad(25.0)), rtol=1e-2)
    assert abs(axes[0, 1]) < 1e-9 and abs(axes[1, 0]) < 1e-9


def test_the_lattice_option_places_a_square_lattice():
    offsets = lattice_fleet(np.random.default_rng(0), 9, 3000.0, 300.0)
    d = ss.graph.pairwise_distances(offsets)
    nearest = np.sort(d, axis=1)[:, 1]
    assert np.all(np.abs(nearest - 3000.0) < 2 * 300.0 * np.sqrt(2) + 1e-9)
