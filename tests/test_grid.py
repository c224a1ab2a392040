import numpy as np
import pytest
import xarray as xr

from safeswarm.geo import LocalFrame
from safeswarm.ocean import GridField, OutOfDomainError, UniformFlow, sample_on_grid


def _linear(t, x, y):
    """A field linear in each of t, x, y (trilinear interpolation reproduces it exactly)."""
    u = 0.3 + 2e-6 * t - 1e-5 * x + 3e-6 * y + 1e-11 * x * y
    v = -0.1 - 1e-6 * t + 4e-6 * x + 2e-6 * y - 3e-12 * t * x
    return u, v


def _linear_dataset():
    x = np.array([-5e3, -2e3, 0.0, 1e3, 4e3, 9e3])  # non-uniform on purpose
    y = np.array([0.0, 1.5e3, 5e3, 6e3, 12e3])
    time = np.array([0.0, 3600.0, 5000.0, 10800.0])
    tt, yy, xx = np.meshgrid(time, y, x, indexing="ij")
    u, v = _linear(tt, xx, yy)
    return xr.Dataset(
        {"u": (("time", "y", "x"), u), "v": (("time", "y", "x"), v)},
        coords={"time": time, "y": y, "x": x},
    )


def test_exact_on_linear_fields():
    f = GridField(_linear_dataset())
    rng = np.random.default_rng(0)
    xy = np.column_stack([rng.uniform(-5e3, 9e3, 500), rng.uniform(0, 12e3, 500)])
    for t in (0.0, 1234.5, 3600.0, 7777.0, 10800.0):
        got = f.velocity(t, xy)
        u, v = _linear(t, xy[:, 0], xy[:, 1])
        np.testing.assert_allclose(got, np.column_stack([u, v]), rtol=1e-12, atol=1e-15)


def test_out_of_domain_raises_and_clamp_evaluates_at_the_edge():
    ds = _linear_dataset()
    f = GridField(ds)
    with pytest.raises(OutOfDomainError, match="outside the field's domain"):
        f.velocity(10.0, np.array([[0.0, 0.0], [10e3, 0.0]]))
    with pytest.raises(OutOfDomainError, match="time range"):
        f.velocity(-1.0, np.array([[0.0, 0.0]]))
    with pytest.raises(OutOfDomainError, match="time range"):
        f.velocity(10800.1, np.array([[0.0, 0.0]]))
    c = GridField(ds, out_of_bounds="clamp")
    np.testing.assert_allclose(
        c.velocity(2e4, np.array([[50e3, -3.0]])), f.velocity(10800.0, np.array([[9e3, 0.0]]))
    )
    with pytest.raises(ValueError, match="out_of_bounds"):
        GridField(ds, out_of_bounds="wrap")


def test_land_cells_have_zero_velocity_and_a_mask():
    ds = _linear_dataset()
    u = ds["u"].values.copy()
    u[:, 0, 0] = np.nan  # land at the south-west corner node
    ds["u"] = (("time", "y", "x"), u)
    f = GridField(ds)
    corner = np.array([[-5e3, 0.0]])
    np.testing.assert_array_equal(f.velocity(100.0, corner), [[0.0, 0.0]])
    assert f.is_land(corner).tolist() == [True]
    assert not np.any(f.is_land(np.array([[8e3, 11e3], [-3.6e3, 1e3]])))
    assert f.land.sum() == 1
    assert not np.any(np.isnan(f.velocity(100.0, np.array([[-4e3, 500.0]]))))
    ds2 = _linear_dataset().assign(land=(("y", "x"), np.eye(5, 6, dtype=bool)))
    assert GridField(ds2).land.sum() == 5


def test_bad_datasets_are_rejected():
    ds = _linear_dataset()
    with pytest.raises(ValueError, match="no variable 'v'"):
        GridField(ds.drop_vars("v"))
    with pytest.raises(ValueError, match="dims"):
        GridField(ds.transpose("time", "x", "y"))
    with pytest.raises(ValueError, match="strictly increasing"):
        GridField(ds.isel(x=[0, 2, 1, 3]))
    with pytest.raises(ValueError, match="every cell"):
        GridField(ds * np.nan)


def test_sampled_analytic_field_and_steady_grid():
    flow = UniformFlow(0.4, -0.25)
    ds = sample_on_grid(flow, np.linspace(0, 1e4, 11), np.linspace(0, 2e4, 5), np.array([0.0]))
    f = GridField(ds)
    assert f.steady and f.domain.t == (-np.inf, np.inf)
    np.testing.assert_allclose(f.velocity(1e9, np.array([[3.3e3, 7.1e3]])), [[0.4, -0.25]])


def _canonical(lon, lat, times, fu, fv):
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    u = np.stack([fu(lo, la) * (1 + k) for k in range(times.size)])
    v = np.stack([fv(lo, la) * (1 + k) for k in range(times.size)])
    return xr.Dataset(
        {"water_u": (("time", "lat", "lon"), u), "water_v": (("time", "lat", "lon"), v)},
        coords={"time": times, "lat": lat, "lon": lon},
    )


def test_from_dataset_regrids_and_rotates_exactly_for_linear_fields():
    frame = LocalFrame(-88.0, 25.0)
    lon = np.arange(-90.0, -86.0 + 1e-9, 0.08)
    lat = np.arange(23.0, 27.0 + 1e-9, 0.08)
    times = np.array(["2022-05-01T00", "2022-05-01T01"], dtype="datetime64[ns]")

    def fu(lo, la):
        return 0.2 + 0.05 * (lo + 88.0) - 0.03 * (la - 25.0)

    def fv(lo, la):
        return -0.1 + 0.02 * (lo + 88.0) + 0.04 * (la - 25.0)

    ds = _canonical(lon, lat, times, fu, fv)
    g = GridField.from_dataset(ds, frame, dx=5000.0)
    np.testing.assert_allclose(g.time, [1651363200.0, 1651366800.0])
    assert g.x[1] - g.x[0] == pytest.approx(5000.0)
    assert g.x[-1] > 150e3 and g.y[-1] > 180e3  # covers most of the 4x4 degree box
    rng = np.random.default_rng(0)
    xs, ys = rng.choice(g.x, 40), rng.choice(g.y, 40)  # grid nodes: no metric interpolation
    lo, la = frame.to_lonlat(xs, ys)
    for k, t in enumerate(g.time):
        ex, ey = frame.vectors_to_frame(lo, la, fu(lo, la) * (1 + k), fv(lo, la) * (1 + k))
        got = g.velocity(float(t), np.column_stack([xs, ys]))
        np.testing.assert_allclose(got, np.column_stack([ex, ey]), rtol=1e-9, atol=1e-12)


def _gulf_like(hours=11, seed=5):
    """A canonical lon/lat Dataset of random currents with a static land corner and NaN rows."""
    rng = np.random.default_rng(seed)
    lon = np.arange(-90.0, -86.0 + 1e-9, 0.1)
    lat = np.arange(23.0, 27.0 + 1e-9, 0.1)
    times = np.datetime64("2022-05-01T00", "ns") + np.arange(hours) * np.timedelta64(1, "h")
    shape = (hours, lat.size, lon.size)
    u, v = rng.normal(0, 0.5, shape), rng.normal(0, 0.5, shape)
    land = (lat[:, None] > 26.2) & (lon[None, :] > -87.3)
    u[:, land], v[:, land] = np.nan, np.nan
    return xr.Dataset(
        {"water_u": (("time", "lat", "lon"), u), "water_v": (("time", "lat", "lon"), v)},
        coords={"time": times, "lat": lat, "lon": lon},
        attrs={"source": "test"},
    )


@pytest.mark.parametrize("window", [1, 3, 4, 11, 40])
def test_from_dataset_in_windows_equals_the_whole_regrid_bit_for_bit(window):
    """Regridding ``window`` instants at a time (the last window shorter when it does not
    divide 11) gives the values, land, axes and attributes of the whole regridding."""
    frame = LocalFrame(-88.0, 25.0)
    ds = _gulf_like()
    whole = GridField.from_dataset(ds, frame, dx=6000.0)
    part = GridField.from_dataset(ds, frame, dx=6000.0, window=window)
    np.testing.assert_array_equal(part._uv, whole._uv)
    np.testing.assert_array_equal(part.land, whole.land)
    for name in ("x", "y", "time"):
        np.testing.assert_array_equal(getattr(part, name), getattr(whole, name))
    assert part.attrs == whole.attrs and whole.land.any() and not whole.land.all()


def test_from_dataset_in_windows_needs_land_known_from_the_first_window():
    """Land that appears after the first window raises (the wet mask of every instant decides
    the regridding); land that disappears later does not, and equals the whole regrid."""
    frame = LocalFrame(-88.0, 25.0)
    grows = _gulf_like()
    grows["water_v"][6:, 10, 10] = np.nan
    with pytest.raises(ValueError, match="land \\(NaN\\) grows at instant 6"):
        GridField.from_dataset(grows, frame, dx=6000.0, window=3)
    shrinks = _gulf_like()
    shrinks["water_u"][:2, 12, 14] = np.nan  # dry in the first window only: dry throughout
    whole = GridField.from_dataset(shrinks, frame, dx=6000.0)
    np.testing.assert_array_equal(
        GridField.from_dataset(shrinks, frame, dx=6000.0, window=2)._uv, whole._uv
    )
    for bad in (0, 2.5, -1):
        with pytest.raises(ValueError, match="window"):
            GridField.from_dataset(shrinks, frame, dx=6000.0, window=bad)


def test_from_dataset_land_and_bad_bounds():
    frame = LocalFrame(-88.0, 25.0)
    lon = np.arange(-90.0, -86.0 + 1e-9, 0.1)
    lat = np.arange(23.0, 27.0 + 1e-9, 0.1)
    times = np.array(["2022-05-01T00", "2022-05-01T01"], dtype="datetime64[ns]")
    ds = _canonical(lon, lat, times, lambda lo, la: 0 * lo + 0.3, lambda lo, la: 0 * lo)
    ds["water_u"] = ds["water_u"].where(~((ds.lon > -87.0) & (ds.lat > 26.0)))  # a land corner
    g = GridField.from_dataset(ds, frame, dx=4000.0)
    x, y = frame.to_xy(np.array([-86.5, -89.0]), np.array([26.5, 24.0]))
    assert g.is_land(np.column_stack([x, y])).tolist() == [True, False]
    with pytest.raises(ValueError, match="outside the data"):
        GridField.from_dataset(ds, frame, bounds=(-400e3, 0.0, 0.0, 10e3))
    with pytest.raises(ValueError, match="canonical"):
        GridField.from_dataset(ds.rename(water_u="uo"), frame)


def test_matches_scipy_regular_grid_interpolator_on_random_data():
    """Independent cross-check of the numba kernel on a non-uniform random grid."""
    from scipy.interpolate import RegularGridInterpolator

    rng = np.random.default_rng(5)
    x = np.cumsum(rng.uniform(100, 900, 30))
    y = np.cumsum(rng.uniform(100, 900, 20))
    time = np.cumsum(rng.uniform(600, 4000, 6))
    u = rng.normal(size=(6, 20, 30))
    v = rng.normal(size=(6, 20, 30))
    ds = xr.Dataset(
        {"u": (("time", "y", "x"), u), "v": (("time", "y", "x"), v)},
        coords={"time": time, "y": y, "x": x},
    )
    f = GridField(ds)
    xy = np.column_stack([rng.uniform(x[0], x[-1], 300), rng.uniform(y[0], y[-1], 300)])
    for t in rng.uniform(time[0], time[-1], 5).tolist() + [float(time[0]), float(time[-1])]:
        pts = np.column_stack([np.full(300, t), xy[:, 1], xy[:, 0]])
        ref_u = RegularGridInterpolator((time, y, x), u)(pts)
        ref_v = RegularGridInterpolator((time, y, x), v)(pts)
        np.testing.assert_allclose(
            f.velocity(t, xy), np.column_stack([ref_u, ref_v]), rtol=1e-12, atol=1e-12
        )


@pytest.mark.parametrize("kind", ["uniform", "stretched", "random"])
def test_compiled_cell_lookup_is_searchsorted(kind):
    """The O(1) guess-and-walk look-up gives searchsorted's cell and weight exactly, on
    uniform, smoothly stretched and irregular axes, at nodes, between, beyond both ends
    and for NaN."""
    from safeswarm.ocean.interp import cell, locate

    rng = np.random.default_rng(3)
    n = 57
    if kind == "uniform":
        axis = -3.0 + 0.7 * np.arange(n)
    elif kind == "stretched":
        axis = np.sinh(np.linspace(-2.0, 3.0, n)) * 1e4
    else:
        axis = np.cumsum(rng.exponential(1.0, n) ** 3 + 1e-6)
    span = axis[-1] - axis[0]
    s = np.concatenate([axis, rng.uniform(axis[0], axis[-1], 2000),
                        [axis[0] - span, axis[-1] + span, np.nan]])  # fmt: skip
    i_ref, w_ref = locate(axis, s)
    got = np.array([cell(axis, float(v)) for v in s])
    np.testing.assert_array_equal(got[:, 0].astype(int), i_ref)
    np.testing.assert_array_equal(got[:, 1], w_ref)  # NaN where s is NaN, in both


def test_advect_equals_the_rk4_loop_on_velocity():
    """One compiled advect call = RK4 sub-steps on GridField.velocity, to rounding."""
    from safeswarm.sim import rk4_step

    rng = np.random.default_rng(5)
    nt, ny, nx = 9, 14, 17
    ds = xr.Dataset(
        {
            "u": (("time", "y", "x"), rng.normal(0, 0.5, (nt, ny, nx))),
            "v": (("time", "y", "x"), rng.normal(0, 0.5, (nt, ny, nx))),
        },
        coords={
            "time": 1800.0 * np.arange(nt),
            "y": 900.0 * np.arange(ny),
            "x": np.cumsum(rng.uniform(500, 1500, nx)),
        },
    )
    field = GridField(ds)
    xy = np.column_stack([rng.uniform(4e3, 8e3, 12), rng.uniform(3e3, 8e3, 12)])
    u = rng.normal(0, 0.05, (12, 2))
    path = field.advect(700.0, xy, u, 60.0, 10)
    q = xy
    for s in range(10):
        q = rk4_step(field, 700.0 + 60.0 * s, q, u, 60.0, np.ones(12, dtype=bool))
        np.testing.assert_allclose(path[s], q, rtol=0, atol=1e-9)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_compiled_regrid_equals_the_numpy_formula(dtype):
    """_regrid = stack the components (dry cells 0), bilinear interpolation (numpy, vectorised),
    then the Jacobian map (einsum), bit for bit, on random data, cells and Jacobians, float32 and
    float64 components; 0 at land nodes, and the water nodes whose value is NaN (an infinite
    source value inside their cell, weighted 0 or met by another infinity) are flagged."""
    from safeswarm.ocean.gridded import _bilinear, _regrid
    from safeswarm.ocean.interp import stack_components, wet_mask

    rng = np.random.default_rng(11)
    nt, nlat, nlon, ny, nx = 5, 9, 12, 7, 6
    u = rng.normal(0, 1, (nt, nlat, nlon)).astype(dtype)
    v = rng.normal(0, 1, (nt, nlat, nlon)).astype(dtype)
    u[:, 4, 5] = np.nan  # a dry source cell: 0 in the interpolation
    v[1, 7, 3] = np.nan
    iy = rng.integers(0, nlat - 1, (ny, nx))
    ix = rng.integers(0, nlon - 1, (ny, nx))
    wy, wx = rng.uniform(0, 1, (ny, nx)), rng.uniform(0, 1, (ny, nx))
    jac = rng.normal(0, 1, (ny, nx, 2, 2))
    land = rng.uniform(0, 1, (ny, nx)) < 0.3
    land[1, 2] = False
    iy[1, 2], ix[1, 2] = 4, 5  # a node on the dry cell
    wx[1, 2] = 0.0  # inf x 0 = NaN at the node
    u[2, 4, 6] = np.inf
    src, wet = stack_components(u, v)
    np.testing.assert_array_equal(wet, wet_mask(u, v))
    assert not wet[4, 5] and not wet[7, 3] and wet[4, 6]
    moved = np.moveaxis(src, 0, 2)  # (lat, lon, time, 2)
    reference = np.einsum(
        "yxij,yxtj->tyxi", jac, _bilinear(moved, iy, wy[..., None, None], ix, wx[..., None, None])
    )
    reference[:, land] = 0.0
    out, nan = np.full((nt + 2, ny, nx, 2), 7.0), np.zeros((ny, nx), dtype=bool)
    _regrid(u, v, wet, iy, wy, ix, wx, jac, land, out, 1, nan)  # in place, from instant 1
    np.testing.assert_array_equal(out[1:-1][:, ~land], reference[:, ~land])
    assert np.all(out[0] == 7.0) and np.all(out[-1] == 7.0) and np.all(out[1:-1][:, land] == 7.0)
    np.testing.assert_array_equal(nan, np.isnan(reference).any(axis=(0, 3)))
    assert nan[1, 2]


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_stack_components_equals_the_numpy_formula(dtype):
    """stack_components = np.stack + astype(float), NaN in any time or component -> dry and
    0, value for value, for float32 and float64 input and non-contiguous views."""
    from safeswarm.ocean.interp import stack_components

    rng = np.random.default_rng(5)
    u = rng.normal(0, 1, (4, 6, 9)).astype(dtype)
    v = rng.normal(0, 1, (4, 6, 9)).astype(dtype)
    u[3, 2, 4] = np.nan  # dry at one time only: dry at every time
    v[:, 5, 0] = np.nan
    u, v = u[:, :, ::2], v[:, :, ::2]  # views
    reference = np.stack([u, v], axis=-1).astype(float)
    wet = ~np.any(np.isnan(reference), axis=(0, 3))
    reference[:, ~wet] = 0.0
    uv, got = stack_components(u, v)
    np.testing.assert_array_equal(got, wet)
    np.testing.assert_array_equal(uv, reference)
    assert uv.dtype == np.float64 and not wet[2, 2] and not wet[5, 0] and wet.sum() == 28
    with pytest.raises(ValueError, match="two"):
        stack_components(u, v[:-1])


def test_at_points_equals_velocity_and_checks_the_points_once():
    """at_points(xy)(t) = velocity(t, xy) bit for bit (nodes, cell edges, the last node, random
    points; times on and between slices) and is exact on a linear field; a point outside the
    domain raises when prepared ("raise") or is clamped as velocity clamps it ("clamp")."""
    ds = _linear_dataset()
    rng = np.random.default_rng(8)
    xy = np.vstack([
        np.column_stack([rng.uniform(-5e3, 9e3, 300), rng.uniform(0, 12e3, 300)]),
        [[-5e3, 0.0], [9e3, 12e3], [1e3, 5e3], [0.0, 6e3]],
    ])  # fmt: skip
    f = GridField(ds)
    at = f.at_points(xy)
    for t in (0.0, 1234.5, 3600.0, 5000.0, 10800.0):
        np.testing.assert_array_equal(at(t), f.velocity(t, xy))
        u, v = _linear(t, xy[:, 0], xy[:, 1])
        np.testing.assert_allclose(at(t), np.column_stack([u, v]), rtol=1e-12, atol=1e-15)
    outside = np.array([[2e4, 1e3]])
    with pytest.raises(OutOfDomainError):
        f.at_points(outside)
    clamped = GridField(ds, out_of_bounds="clamp")
    np.testing.assert_array_equal(
        clamped.at_points(outside)(777.0), clamped.velocity(777.0, outside)
    )
    with pytest.raises(OutOfDomainError):
        at(2e4)  # the time is still checked at every call
