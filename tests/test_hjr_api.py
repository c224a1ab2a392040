"""safeswarm.hjr public API: grid, target, ValueTube semantics, obstacles and bad input."""

import tracemalloc

import numpy as np
import pytest
import xarray as xr

from safeswarm.hjr import Disk, Grid, HJSettings, ValueTube, solve
from safeswarm.hjr.solver import _Samples
from safeswarm.ocean import (
    AnalyticFlow,
    Domain,
    DoubleGyre,
    GridField,
    UniformFlow,
    sample_on_grid,
)

HOUR = 3600.0
U_MAX = 0.1
SMALL = Grid.uniform(0.0, 40_000.0, 0.0, 40_000.0, 1000.0)
TARGET = Disk((20_000.0, 20_000.0), 3_000.0)


def test_grid_uniform_places_cell_centres():
    grid = Grid.uniform(0.0, 200_000.0, 0.0, 100_000.0, 1000.0)
    assert grid.shape == (100, 200)
    assert grid.x[0] == 500.0 and grid.x[-1] == 199_500.0
    assert grid.bounds == (0.0, 200_000.0, 0.0, 100_000.0)
    nodes = grid.nodes()
    assert nodes.shape == (20_000, 2) and np.all(nodes[1] == [1500.0, 500.0])
    assert Grid.uniform(0.0, 10_500.0, 0.0, 10_000.0, 1000.0).shape == (10, 11)  # ceil
    land = np.zeros(grid.shape, bool)
    land[3, 4] = True
    assert grid.with_land(land).land[3, 4] and not grid.land[3, 4]
    east = grid.with_land_of(_EastIsLand())
    np.testing.assert_array_equal(east.land, np.broadcast_to(grid.x > 150e3, grid.shape))


class _EastIsLand(UniformFlow):
    def is_land(self, xy):
        return np.asarray(xy)[:, 0] > 150e3


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((0.0, 10e3, 0.0, 10e3, 0.0), "dx must be positive"),
        ((0.0, -10e3, 0.0, 10e3, 1e3), "empty box"),
        ((0.0, np.nan, 0.0, 10e3, 1e3), "non-finite"),
        ((0.0, 3e3, 0.0, 10e3, 1e3), "at least 7 cells"),
    ],
)
def test_grid_rejects_bad_boxes(args, match):
    with pytest.raises(ValueError, match=match):
        Grid.uniform(*args)


def test_disk_signed_distance_and_normal():
    disk = Disk((1.0, 2.0), 3.0)
    xy = np.array([[1.0, 2.0], [4.0, 2.0], [1.0, 7.0]])
    np.testing.assert_allclose(disk.signed_distance(xy), [-3.0, 0.0, 2.0])
    np.testing.assert_allclose(disk.outward_normal(xy), [[0, 0], [1, 0], [0, 1]])
    with pytest.raises(ValueError, match="radius"):
        Disk((0.0, 0.0), -1.0)


@pytest.fixture(scope="module")
def still_tube():
    return solve(UniformFlow(), SMALL, TARGET, 1000.0, 48 * HOUR, U_MAX)


def test_tube_layout_and_target_pinning(still_tube):
    ds = still_tube.ds
    assert ds["value"].dims == ("time", "y", "x") and ds.sizes["time"] == 49
    np.testing.assert_allclose(ds["time"].values[[0, -1]], [1000.0, 1000.0 + 48 * HOUR])
    nodes = SMALL.nodes()
    sd = TARGET.signed_distance(nodes).reshape(SMALL.shape)
    inside = sd < 0
    for k in (0, 20, 48):  # V_target(t) = sd / u_max - (T - t) in still water
        left = still_tube.t_end - ds["time"].values[k]
        np.testing.assert_allclose(ds["value"].values[k][inside], sd[inside] / U_MAX - left,
                                   rtol=1e-5, atol=1.0)  # fmt: skip
    ttr = still_tube.time_to_reach(1000.0, nodes[inside.ravel()])
    assert np.all(ttr == 0.0)


def test_control_points_into_the_target_and_is_defined_inside(still_tube):
    rng = np.random.default_rng(0)
    ang = rng.uniform(0, 2 * np.pi, 40)
    rad = rng.uniform(0.3, 15.0, 40) * 1000.0  # inside and outside the disk
    xy = np.array(TARGET.center) + np.column_stack([rad * np.cos(ang), rad * np.sin(ang)])
    for t in (1000.0, 1000.0 + 17.5 * HOUR):
        u = still_tube.control(t, xy)
        np.testing.assert_allclose(np.hypot(*u.T), U_MAX, rtol=1e-9)
        inward = -(xy - TARGET.center) / rad[:, None]
        cosine = np.sum(u * inward, axis=1) / U_MAX
        assert np.all(cosine > 0.98), cosine.min()


def test_reachable_and_ttr_agree_and_outside_is_unreachable(still_tube):
    xy = np.array([[20_000.0, 30_000.0], [500.0, 500.0], [-5_000.0, 20_000.0]])
    ttr = still_tube.time_to_reach(1000.0, xy)
    assert ttr[0] == pytest.approx((10_000.0 - 3_000.0) / U_MAX, abs=300.0)  # bilinear on a cone
    assert np.array_equal(still_tube.reachable(1000.0, xy), np.isfinite(ttr))
    assert ttr[2] == np.inf  # outside the grid
    with pytest.raises(ValueError, match="outside the tube's time range"):
        still_tube.time_to_reach(0.0, xy)


def test_tube_interpolation_is_exact_on_linear_fields():
    x = np.arange(5) * 1000.0 + 500.0
    y = np.arange(4) * 1000.0 + 500.0
    t = np.array([0.0, 3600.0, 7200.0])
    a, bx, by, c = 3.0, 0.02, -0.05, 0.5
    value = a + bx * x[None, None, :] + by * y[None, :, None] + c * t[:, None, None]
    ds = xr.Dataset(
        {"value": (("time", "y", "x"), value), "land": (("y", "x"), np.zeros((4, 5), bool))},
        coords={"time": t, "y": y, "x": x},
        attrs={"t_end": 7200.0, "u_max": U_MAX, "dx": 1000.0},
    )
    tube = ValueTube(ds)
    rng = np.random.default_rng(1)
    xy = np.column_stack([rng.uniform(500, 4500, 30), rng.uniform(500, 3500, 30)])
    for tt in (0.0, 1234.5, 7200.0):
        want = a + bx * xy[:, 0] + by * xy[:, 1] + c * tt
        np.testing.assert_allclose(tube.value(tt, xy), want, rtol=1e-12)
        np.testing.assert_allclose(tube.gradient(tt, xy), np.tile([bx, by], (30, 1)), rtol=1e-9)
        np.testing.assert_allclose(
            tube.control(tt, xy), np.tile(-U_MAX * np.array([bx, by]) / np.hypot(bx, by), (30, 1))
        )


def test_hourly_144h_tube_on_200x200_stays_under_200_mb():
    grid = Grid.uniform(0.0, 200_000.0, 0.0, 200_000.0, 1000.0)
    tracemalloc.start()
    try:
        tube = solve(UniformFlow(), grid, Disk((1e5, 1e5), 5e3), 0.0, 144 * HOUR, U_MAX)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert tube.ds.sizes == {"time": 145, "y": 200, "x": 200}
    assert tube.nbytes < 200e6 and peak < 200e6
    print(f"tube: {tube.nbytes / 2**20:.1f} MiB, solve peak {peak / 2**20:.1f} MiB")


def test_land_is_an_obstacle():
    grid = Grid.uniform(0.0, 100_000.0, 0.0, 100_000.0, 1000.0)
    wall = (np.abs(grid.x - 50e3) <= 1e3)[None, :] & (np.abs(grid.y - 50e3) <= 15e3)[:, None]
    target = Disk((30e3, 50e3), 5e3)
    open_sea = solve(UniformFlow(), grid, target, 0.0, 144 * HOUR, U_MAX)
    walled = solve(UniformFlow(), grid.with_land(wall), target, 0.0, 144 * HOUR, U_MAX)
    behind = np.array([[70e3, 50e3]])
    around = 2 * np.hypot(19e3, 15e3) + 2e3 - 5e3  # via the wall's end at y = 65 km
    assert open_sea.time_to_reach(0.0, behind)[0] == pytest.approx(35e3 / U_MAX, rel=0.01)
    ttr = walled.time_to_reach(0.0, behind)[0]
    assert around / U_MAX - HOUR <= ttr <= around / U_MAX + 8 * HOUR
    wall_cells = grid.nodes()[wall.ravel()]
    assert not np.any(walled.reachable(0.0, wall_cells))


class _HolesInTheSea(AnalyticFlow):
    """Uniform flow that returns NaN at one water point."""

    def velocity(self, t, xy):
        vel = np.full((np.asarray(xy).shape[0], 2), 0.05)
        vel[7] = np.nan
        return vel


class _GoesBad(AnalyticFlow):
    """Uniform flow, NaN at one water point up to ``t_bad``; records the times asked for."""

    def __init__(self, t_bad):
        self.t_bad = t_bad
        self.asked = []

    def velocity(self, t, xy):
        self.asked.append(t)
        vel = np.full((np.asarray(xy).shape[0], 2), 0.05)
        if t <= self.t_bad:
            vel[7] = np.nan
        return vel


def test_field_samples_overlap_the_solve_but_change_nothing_and_errors_surface():
    """The field is sampled on a worker thread while the solve steps through earlier hours;
    the values are those of sampling first (hourly samples, one per output interval), and a
    bad sample late in the horizon fails the solve with its time, sampling nothing after it."""
    field = UniformFlow(0.05, -0.02)
    tube = solve(field, SMALL, TARGET, 0.0, 6 * HOUR, U_MAX, n_out=4)
    again = solve(field, SMALL, TARGET, 0.0, 6 * HOUR, U_MAX, n_out=4)
    np.testing.assert_array_equal(tube.ds["value"].values, again.ds["value"].values)
    assert tube.ds.attrs["sample_seconds"] > 0.0
    late = _GoesBad(t_bad=2 * HOUR)
    bad = r"non-finite currents at 1 water cell\(s\) at t = 7200 s"
    with pytest.raises(ValueError, match=bad):
        solve(late, SMALL, TARGET, 0.0, 6 * HOUR, U_MAX)
    # samples run backward in time from T = 6 h: 6 h to 3 h are fine, 2 h is bad, the rest never
    # ran
    assert late.asked == [6 * HOUR, 5 * HOUR, 4 * HOUR, 3 * HOUR, 2 * HOUR]


@pytest.mark.parametrize("overlap", [True, False], ids=["worker", "inline"])
def test_field_samples_on_a_worker_thread_or_inline_are_the_same(overlap):
    field, times = UniformFlow(0.05, -0.02), np.array([0.0, HOUR, 2 * HOUR])
    land = np.zeros(SMALL.shape, bool)
    land[0, :3] = True
    with _Samples(field, SMALL, times, land, U_MAX / SMALL.dx, overlap) as samples:
        samples.wait(5)  # clipped to the last sample
        u, v, rate = samples.u.copy(), samples.v.copy(), samples.rate.copy()
    want_u = np.where(land, 0.0, 0.05 / SMALL.dx).astype(np.float32)
    want_v = np.where(land, 0.0, -0.02 / SMALL.dx).astype(np.float32)
    for k in range(3):
        np.testing.assert_array_equal(u[k], want_u)
        np.testing.assert_array_equal(v[k], want_v)
    want_rate = np.float32(np.max(np.abs(want_u) + np.abs(want_v))) + 2 * U_MAX / SMALL.dx
    np.testing.assert_array_equal(rate, np.full(3, want_rate, np.float32))
    with _Samples(_GoesBad(t_bad=HOUR), SMALL, times, land, 1e-4, overlap) as samples:
        with pytest.raises(ValueError, match="at t = 0 s"):
            samples.wait(2)


class _Boxed(UniformFlow):
    @property
    def domain(self):
        return Domain(x=(0.0, 30_000.0), y=(0.0, 40_000.0))


def test_bad_input_raises_value_errors_that_name_the_problem():
    field = UniformFlow(0.05, 0.0)
    with pytest.raises(ValueError, match="outside the grid"):
        solve(field, SMALL, Disk((90_000.0, 20_000.0), 3_000.0), 0.0, HOUR, U_MAX)
    for horizon in (0.0, -HOUR, np.inf):
        with pytest.raises(ValueError, match="horizon"):
            solve(field, SMALL, TARGET, 0.0, horizon, U_MAX)
    with pytest.raises(ValueError, match="u_max"):
        solve(field, SMALL, TARGET, 0.0, HOUR, 0.0)
    with pytest.raises(ValueError, match="scheme"):
        solve(field, SMALL, TARGET, 0.0, HOUR, U_MAX, HJSettings(scheme="weno7"))
    with pytest.raises(ValueError, match="no water cell centre"):
        solve(field, SMALL, Disk((20_000.0, 20_000.0), 200.0), 0.0, HOUR, U_MAX)
    with pytest.raises(ValueError, match="non-finite currents"):
        solve(_HolesInTheSea(), SMALL, TARGET, 0.0, HOUR, U_MAX)
    with pytest.raises(ValueError, match="does not cover the grid"):
        solve(_Boxed(), SMALL, TARGET, 0.0, HOUR, U_MAX)
    axis = np.arange(0.0, 40_001.0, 2000.0)
    day = GridField(sample_on_grid(field, axis, axis, np.array([0.0, 12 * HOUR, 24 * HOUR])))
    with pytest.raises(ValueError, match="does not cover the time window"):
        solve(day, SMALL, TARGET, 0.0, 48 * HOUR, U_MAX)
    land = np.zeros(SMALL.shape, bool)
    land[18:23, 18:23] = True
    with pytest.raises(ValueError, match="no water cell centre"):
        solve(field, SMALL.with_land(land), Disk((20_000.0, 20_000.0), 2_000.0), 0.0, HOUR, U_MAX)


def test_gridfield_land_and_nan_on_land_are_obstacles_not_errors():
    axis = np.arange(0.0, 40_001.0, 1000.0)
    ds = sample_on_grid(UniformFlow(0.02, 0.0), axis, axis, np.array([0.0, 24 * HOUR]))
    ds["u"][:, :, 30:33] = np.nan  # a north-south strip of land
    field = GridField(ds)
    tube = solve(field, SMALL, TARGET, 0.0, 24 * HOUR, U_MAX)
    assert tube.ds["land"].values[:, 31].all()
    assert np.isinf(tube.time_to_reach(0.0, np.array([[36_000.0, 20_000.0]]))[0])


def _reference_gradient(v, t_axis, x, y, dx, t, xy):
    """Slow, obvious reference of ValueTube.gradient: per point, per corner, per time slab."""
    k = int(np.clip(np.searchsorted(t_axis, t, side="right") - 1, 0, t_axis.size - 2))
    w = float(np.clip((t - t_axis[k]) / (t_axis[k + 1] - t_axis[k]), 0.0, 1.0))
    ny, nx = v.shape[1:]
    out = np.zeros((len(xy), 2))
    for p, (px, py) in enumerate(xy):
        fx = min(max((px - x[0]) / dx, 0.0), nx - 1.0)
        fy = min(max((py - y[0]) / dx, 0.0), ny - 1.0)
        i, j = min(int(fx), nx - 2), min(int(fy), ny - 2)
        wx, wy = fx - i, fy - j
        corners = ((j, i, (1 - wx) * (1 - wy)), (j, i + 1, wx * (1 - wy)),
                   (j + 1, i, (1 - wx) * wy), (j + 1, i + 1, wx * wy))  # fmt: skip
        for jj, ii, wc in corners:
            for slab, wt in ((v[k], 1 - w), (v[k + 1], w)):
                il, ir = max(ii - 1, 0), min(ii + 1, nx - 1)
                jl, jr = max(jj - 1, 0), min(jj + 1, ny - 1)
                out[p, 0] += wt * wc * (slab[jj, ir] - slab[jj, il]) / ((ir - il) * dx)
                out[p, 1] += wt * wc * (slab[jr, ii] - slab[jl, ii]) / ((jr - jl) * dx)
    return out


def test_tube_gradient_kernel_matches_the_reference_inside_on_edges_and_outside():
    rng = np.random.default_rng(4)
    x, y, t = (
        np.arange(7) * 500.0 + 250.0,
        np.arange(5) * 500.0 + 250.0,
        np.array([0.0, 60.0, 200.0]),
    )
    for dtype in (np.float64, np.float32):
        value = rng.normal(0.0, 1e3, (3, 5, 7)).astype(dtype)
        ds = xr.Dataset(
            {"value": (("time", "y", "x"), value), "land": (("y", "x"), np.zeros((5, 7), bool))},
            coords={"time": t, "y": y, "x": x},
            attrs={"t_end": 200.0, "u_max": U_MAX, "dx": 500.0},
        )
        tube = ValueTube(ds)
        xy = np.column_stack([rng.uniform(-600, 4200, 200), rng.uniform(-600, 3200, 200)])
        xy[:4] = [[x[0], y[0]], [x[-1], y[-1]], [x[3], y[2]], [x[-1], y[0]]]  # on nodes and edges
        for tt in (0.0, 37.0, 60.0, 199.0, 200.0):
            want = _reference_gradient(value.astype(float), t, x, y, 500.0, tt, xy)
            np.testing.assert_allclose(tube.gradient(tt, xy), want, rtol=1e-12, atol=1e-15)


def test_compiled_control_is_the_normalised_gradient_bit_for_bit(still_tube):
    """control = -u_max g / |g| from gradient(), 0 where g vanishes (a flat value slab),
    exactly, at random points and times (between outputs and at them)."""
    rng = np.random.default_rng(4)
    x, y = still_tube.ds["x"].values, still_tube.ds["y"].values
    xy = np.column_stack([rng.uniform(x[0] - 500, x[-1] + 500, 200),
                          rng.uniform(y[0] - 500, y[-1] + 500, 200)])  # fmt: skip
    ds = still_tube.ds.copy(deep=True)
    ds["value"][-1] = 7.0  # a flat last slab: zero gradient at t_end
    for tube in (still_tube, ValueTube(ds)):
        for t in (tube.t0, tube.t0 + 1234.5, tube.times[7], tube.t_end):
            g = tube.gradient(t, xy)
            norm = np.hypot(g[:, 0], g[:, 1])
            scale = np.divide(-tube.u_max, norm, out=np.zeros_like(norm), where=norm > 0)
            np.testing.assert_array_equal(tube.control(t, xy), g * scale[:, None])
    assert np.all(ValueTube(ds).control(ds["time"].values[-1], xy) == 0.0)


def test_flat_target_interior_holds_the_target_level_and_gives_no_control_inside():
    big = Disk(TARGET.center, 8_000.0)
    flat = solve(UniformFlow(), SMALL, big, 1000.0, 48 * HOUR, U_MAX,
                 HJSettings(target_interior="flat"))  # fmt: skip
    profile = solve(UniformFlow(), SMALL, big, 1000.0, 48 * HOUR, U_MAX)
    nodes = SMALL.nodes()
    sd = big.signed_distance(nodes).reshape(SMALL.shape)
    inside = sd < 0
    times = flat.ds["time"].values
    for k in (0, 20, 48):  # V = -(T - t) on the whole disk
        level = -(flat.t_end - times[k])
        np.testing.assert_allclose(flat.ds["value"].values[k][inside], level, rtol=1e-6)
    # deep inside (more than 3 cells from the circle) the gradient vanishes: no control
    deep = nodes[(sd < -3 * SMALL.dx).ravel()]
    assert deep.shape[0] > 0
    assert np.all(flat.control(1000.0, deep) == 0.0)
    assert np.all(np.hypot(*profile.control(1000.0, deep).T) > 0.99 * U_MAX)
    # outside the disk the time to reach is the still-water distance, to within a cell for
    # the flat interior (its first water cells outside see a level, not a sloped, inside)
    far = np.array([[20_000.0, 35_000.0], [35_000.0, 20_000.0]])
    np.testing.assert_allclose(profile.time_to_reach(1000.0, far), 7000.0 / U_MAX, atol=400.0)
    np.testing.assert_allclose(flat.time_to_reach(1000.0, far), 7000.0 / U_MAX,
                               atol=SMALL.dx / U_MAX)  # fmt: skip
    assert flat.settings.target_interior == "flat"
    assert ValueTube(flat.ds.copy()).settings == flat.settings
    assert flat.settings != profile.settings
    with pytest.raises(ValueError, match="target_interior"):
        solve(UniformFlow(), SMALL, TARGET, 0.0, HOUR, U_MAX, HJSettings(target_interior="hollow"))


def test_a_non_finite_value_stops_the_solve_with_an_error_naming_it(monkeypatch):
    import safeswarm.hjr.solver as solver

    real = solver.advance

    def poisoned(bufs, cur, *args):
        cur = real(bufs, cur, *args)
        bufs[cur, 10, 12] = np.nan  # one water cell of the next output slice
        return cur

    monkeypatch.setattr(solver, "advance", poisoned)
    with pytest.raises(FloatingPointError, match=r"not finite at 1 water cell\(s\) at t = "):
        solve(UniformFlow(), SMALL, TARGET, 0.0, 3 * HOUR, U_MAX)


def test_a_wall_at_the_grid_edge_obeys_the_comparison_principle_and_extrapolation_does_not():
    """A box cut out of a double gyre knows fewer paths than the whole basin, so on the same
    cells its times to reach can only be longer (the comparison principle of a monotone
    scheme; first-order upwind is monotone). With walls at the cut edge that holds exactly;
    extrapolated ghost values let low values flow in where the gyre enters the box and give
    shorter times, even cells that only the cut box can "reach"."""
    gyre = DoubleGyre(width=100_000.0, u0=0.5)
    target = Disk((60_000.0, 50_000.0), 3_000.0)
    whole = Grid.uniform(0.0, 100_000.0, 0.0, 100_000.0, 2000.0)
    cut = Grid.uniform(30_000.0, 90_000.0, 20_000.0, 80_000.0, 2000.0)  # the same cells
    nodes = cut.nodes()

    def ttr(grid, boundary):
        tube = solve(gyre, grid, target, 0.0, 48 * HOUR, U_MAX,
                     HJSettings(scheme="upwind1", boundary=boundary))  # fmt: skip
        assert tube.settings.boundary == boundary
        return tube.time_to_reach(0.0, nodes)

    reference = ttr(whole, "obstacle")
    walls, extrapolated = ttr(cut, "obstacle"), ttr(cut, "extrapolate")
    both = np.isfinite(reference) & np.isfinite(walls)
    assert np.all(walls[both] >= reference[both] - 1.0)  # seconds: float32 rounding
    assert not np.any(np.isfinite(walls) & ~np.isfinite(reference))
    assert np.sum(np.isfinite(reference) & ~np.isfinite(walls)) > 0  # paths that left the cut
    finite = np.isfinite(extrapolated) & np.isfinite(reference)
    assert np.min(extrapolated[finite] - reference[finite], initial=0.0) < -5 * HOUR
    assert np.any(np.isfinite(extrapolated) & ~np.isfinite(reference))
    with pytest.raises(ValueError, match="boundary"):
        solve(gyre, cut, target, 0.0, HOUR, U_MAX, HJSettings(boundary="open"))


def test_cells_next_to_land_take_first_order_so_no_value_falls_below_the_target_level():
    """Scattered land (12 % of the cells) in still water and in a weak current, with the
    flat target interior, so that V >= -(T - t) must hold on every water cell (no vessel
    arrives in less than no time). WENO5 and ENO2 across the jumps to the obstacle value
    break that by thousands of hours; first-order differences next to obstacles keep it."""
    from safeswarm.hjr.solver import near_obstacles

    land = np.random.default_rng(1).uniform(size=(50, 50)) < 0.12
    land[20:30, 25:35] = False  # around the target
    grid = Grid.uniform(0.0, 100_000.0, 0.0, 100_000.0, 2000.0).with_land(land)
    target = Disk((60_000.0, 50_000.0), 3_000.0)
    for flow in (UniformFlow(), UniformFlow(0.05, 0.02)):
        for scheme in ("weno5", "eno2"):
            lows = {}
            for near in ("scheme", "upwind1"):
                tube = solve(flow, grid, target, 0.0, 24 * HOUR, U_MAX,
                             HJSettings(scheme=scheme, target_interior="flat",
                                        near_obstacles=near))  # fmt: skip
                assert tube.settings.near_obstacles == near
                level = tube.ds["time"].values - tube.t_end
                excess = tube.ds["value"].values - level[:, None, None]
                lows[near] = float(np.min(excess[:, ~tube.ds["land"].values]))
            assert lows["scheme"] < -100 * HOUR, (flow, scheme, lows)
            assert lows["upwind1"] > -60.0, (flow, scheme, lows)
    # the mask: free cells within three cells (along x or y) of a pinned one or a wall
    pinned = np.zeros((9, 9), bool)
    pinned[4, 4] = True
    near = near_obstacles(pinned, walls=False)
    assert near[4, 1] and near[4, 7] and near[1, 4] and near[7, 4] and not near[4, 4]
    assert not near[4, 0] and not near[3, 3] and not near[0, 4]
    assert near_obstacles(pinned, walls=True)[0, 0]
