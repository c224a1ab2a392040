"""The synthetic Gulf: kernels against brute force, the defining properties of the world, its
realism, the forecast error model, and the HYCOM/Copernicus round trip through the readers.

One world (seed 0) is shared by the module; the first use builds the GSHHG mask (seconds).
"""

from __future__ import annotations

import dataclasses
import datetime
import itertools
import time

import netCDF4
import numpy as np
import pytest
import xarray as xr

from safeswarm.geo import EARTH_RADIUS, LocalFrame
from safeswarm.ocean import GridField, open_copernicus, open_hycom
from safeswarm.ocean.land import distance_to_land
from safeswarm.ocean.synthetic import (
    SyntheticGulf,
    stored_copernicus,
    stored_hycom,
    to_copernicus_netcdf,
    to_hycom_netcdf,
)
from safeswarm.ocean.synthetic._paths import _polyline_distance, _segment, path_distance
from safeswarm.ocean.synthetic._streams import (
    LAT_REF,
    fourier_modes,
    gaussian_eddies,
    inertial_events,
    loop_current,
)
from safeswarm.ocean.synthetic.features import (
    EddyParams,
    LoopCurrentParams,
    SmallScaleParams,
)

R = EARTH_RADIUS
BOX = (-88.0, -87.0, 25.0, 26.0)  # open Gulf, on the Loop Current's tongue most of 2022
ISSUE = np.datetime64("2022-05-03T12:00")
HOUR = np.timedelta64(1, "h")


@pytest.fixture(scope="module")
def world() -> SyntheticGulf:
    return SyntheticGulf(seed=0)


def speed(ds, u="water_u", v="water_v") -> np.ndarray:
    return np.hypot(ds[u].values, ds[v].values)


def spherical_divergence(u, v, lon, lat):
    """(1/(R cos phi)) [du/dlambda + d(v cos phi)/dphi] by central differences; and |grad u|."""
    phi = np.deg2rad(lat)[:, None]
    dlam, dphi = np.deg2rad(lon[1] - lon[0]), np.deg2rad(lat[1] - lat[0])
    du = (u[1:-1, 2:] - u[1:-1, :-2]) / (2 * dlam)
    dvc = ((v * np.cos(phi))[2:, 1:-1] - (v * np.cos(phi))[:-2, 1:-1]) / (2 * dphi)
    metric = R * np.cos(phi[1:-1])
    dudx = du / metric
    dvdy = (v[2:, 1:-1] - v[:-2, 1:-1]) / (2 * dphi * R)
    return (du + dvc) / metric, dudx + dvdy, np.sqrt(np.nanmean(dudx**2 + dvdy**2))


# -- kernels against brute force ------------------------------------------------------------
def test_gaussian_eddies_match_a_direct_sum():
    rng = np.random.default_rng(0)
    lon, lat = np.linspace(-90, -89, 9), np.linspace(24, 25, 7)
    nt, ne = 2, 3
    lon_c, lat_c = rng.uniform(-90, -89, (nt, ne)), rng.uniform(24, 25, (nt, ne))
    sigma, amp = rng.uniform(2e4, 5e4, (nt, ne)), rng.normal(0, 1e4, (nt, ne))
    out = gaussian_eddies(lon, lat, lon_c, lat_c, sigma, amp)
    for t, j, i in itertools.product(range(nt), range(lat.size), range(lon.size)):
        dx = R * np.cos(np.deg2rad(lat_c[t])) * np.deg2rad(lon[i] - lon_c[t])
        dy = R * np.deg2rad(lat[j] - lat_c[t])
        g = amp[t] * np.exp(-(dx**2 + dy**2) / (2 * sigma[t] ** 2))
        ratio = np.cos(np.deg2rad(lat_c[t])) / np.cos(np.deg2rad(lat[j]))
        assert out.psi[t, j, i] == pytest.approx(g.sum(), abs=1e-9)
        assert out.psi_x[t, j, i] == pytest.approx((-ratio * dx / sigma[t] ** 2 * g).sum())
        assert out.psi_y[t, j, i] == pytest.approx((-dy / sigma[t] ** 2 * g).sum())


def test_inertial_events_match_a_direct_sum_and_turn_clockwise():
    """psi = -sum_e A_e Im(e^{i theta_e} sum_p q_p (dx + i dy) g_p); u + iv = A e^{-i theta} q*."""
    rng = np.random.default_rng(4)
    lon, lat = np.linspace(-90, -88, 9), np.linspace(24, 26, 8)
    n = 5
    patches = (
        rng.uniform(-90, -88, n),
        rng.uniform(24, 26, n),
        rng.uniform(4e4, 8e4, n),
        rng.uniform(0.5, 1, n) * np.exp(1j * rng.normal(0, 0.4, n)),
        np.array([0, 0, 1, 1, 1]),
    )
    size, theta = rng.uniform(0.1, 0.3, (3, 2)), rng.uniform(0, 6, (3, 2))
    out = inertial_events(lon, lat, patches, -size * np.sin(theta), -size * np.cos(theta))
    for t, j, i in itertools.product(range(3), range(lat.size), range(lon.size)):
        psi = 0.0
        for p in range(n):
            dx = R * np.cos(np.deg2rad(patches[1][p])) * np.deg2rad(lon[i] - patches[0][p])
            dy = R * np.deg2rad(lat[j] - patches[1][p])
            g = np.exp(-(dx**2 + dy**2) / (2 * patches[2][p] ** 2))
            e = patches[4][p]
            psi += (
                -np.imag(size[t, e] * np.exp(1j * theta[t, e]) * patches[3][p] * (dx + 1j * dy)) * g
            )
        assert out.psi[t, j, i] == pytest.approx(psi, abs=1e-6)
    # a lone patch: at its centre the current is A e^{-i theta} conj(q), turning clockwise
    lone = (
        np.array([-89.0]),
        np.array([25.0]),
        np.array([6e4]),
        np.array([0.8 + 0.0j]),
        np.array([0]),
    )
    angles = np.linspace(0, 2 * np.pi, 9)[:, None]
    at = inertial_events(
        np.array([-89.0]), np.array([25.0]), lone, -0.2 * np.sin(angles), -0.2 * np.cos(angles)
    )
    w = -at.psi_y[:, 0, 0] + 1j * at.psi_x[:, 0, 0]
    np.testing.assert_allclose(w, 0.2 * 0.8 * np.exp(-1j * angles[:, 0]), atol=1e-12)


def test_fourier_modes_match_a_direct_sum():
    rng = np.random.default_rng(1)
    lon, lat = np.linspace(-90, -89, 7), np.linspace(24, 25, 5)
    kx, ky = rng.normal(size=6) * 1e-4, rng.normal(size=6) * 1e-4
    coef = rng.normal(size=(3, 6)) + 1j * rng.normal(size=(3, 6))
    out = fourier_modes(lon, lat, kx, ky, coef)
    x = R * np.cos(np.deg2rad(LAT_REF)) * np.deg2rad(lon)
    y = R * np.deg2rad(lat)
    wave = np.exp(1j * (kx * x[None, :, None] + ky * y[:, None, None]))  # (ny, nx, M)
    ratio = (np.cos(np.deg2rad(LAT_REF)) / np.cos(np.deg2rad(lat)))[:, None]
    psi = np.einsum("tm,yxm->tyx", coef, wave).real
    psi_x = np.einsum("tm,yxm->tyx", coef * 1j * kx, wave).real * ratio
    psi_y = np.einsum("tm,yxm->tyx", coef * 1j * ky, wave).real
    np.testing.assert_allclose(out.psi, psi, atol=1e-9)
    np.testing.assert_allclose(out.psi_x, psi_x, atol=1e-12)
    np.testing.assert_allclose(out.psi_y, psi_y, atol=1e-12)


def test_polyline_search_matches_brute_force():
    rng = np.random.default_rng(2)
    s = np.linspace(0, 3, 200)
    vx, vy = 1e6 * np.cos(s) + rng.normal(0, 1e3, s.size), 1e6 * np.sin(2 * s)
    px, py = rng.uniform(-1.5e6, 1.5e6, 500), rng.uniform(-1.5e6, 1.5e6, 500)
    dist, _, _ = _polyline_distance(px, py, vx, vy)
    for k in range(px.size):
        best = min(
            (_segment(px[k], py[k], vx[a], vy[a], vx[a + 1], vy[a + 1]) for a in range(s.size - 1)),
            key=lambda r: r[0],
        )
        assert dist[k] == pytest.approx(best[3] * np.sqrt(best[0]), rel=1e-12, abs=1e-6)


def _capsule_distance(lon, lat, cap):
    glon, glat = np.meshgrid(lon, lat)
    dx = R * np.cos(np.deg2rad(cap[1])) * np.deg2rad(glon - cap[0])
    dy = R * np.deg2rad(glat - cap[1])
    s = np.clip(dx * np.cos(cap[2]) + dy * np.sin(cap[2]), 0, cap[3])
    return cap[4] - np.sqrt((dx - s * np.cos(cap[2])) ** 2 + (dy - s * np.sin(cap[2])) ** 2 + 1)


def test_loop_current_matches_its_formula_and_never_exceeds_the_core_speed():
    """psi = psi0 E[S(smax(d_path, d_tongue, rings present))]; |v| <= psi0 / (2 W)."""
    lon, lat = np.linspace(-90, -85, 201), np.linspace(22, 27, 201)
    bend = np.linspace(0, np.pi / 2, 60)  # north along -87.5, then a 250 km bend to the east
    path = (np.r_[-87.5, -87.5 + 2.5 * (1 - np.cos(bend))], np.r_[18.0, 22.0 + 2.25 * np.sin(bend)])
    width, psi0 = 30e3, 1e5
    caps = np.array(
        [
            [[-87.0, 23.5, np.deg2rad(110), 150e3, 120e3, 1.0],
             [-88.5, 25.8, 0.0, 0.0, 110e3, 0.7],  # touching the tongue
             [-88.3, 24.0, 0.0, 0.0, 90e3, 0.4]],
        ]
    )  # fmt: skip
    dist = path_distance(lon, lat, *path)
    out = loop_current(lon, lat, dist, caps, width, psi0)
    parts = [dist.psi, _capsule_distance(lon, lat, caps[0, 0])]
    rings = [_capsule_distance(lon, lat, c) for c in caps[0, 1:]]
    expected = 0.0
    for present in itertools.product((False, True), repeat=len(rings)):
        weight = np.prod([a if p else 1 - a for a, p in zip(caps[0, 1:, 5], present, strict=True)])
        d = [*parts, *(r for r, p in zip(rings, present, strict=True) if p)]
        smax = width * np.logaddexp.reduce(np.stack(d) / width, axis=0)
        expected = expected + weight * 0.5 * (1 + np.tanh(smax / width))
    np.testing.assert_allclose(out.psi[0], psi0 * expected, rtol=1e-9, atol=1e-6)
    assert np.hypot(out.psi_x, out.psi_y).max() <= psi0 / (2 * width) * (1 + 1e-9)
    # the gradient is the derivative of psi: central differences on the grid
    dphi = np.deg2rad(lat[1] - lat[0])
    fd_y = (out.psi[0, 2:, 1:-1] - out.psi[0, :-2, 1:-1]) / (2 * R * dphi)
    core = np.abs(out.psi_y[0, 1:-1, 1:-1]).max()
    assert np.abs(fd_y - out.psi_y[0, 1:-1, 1:-1]).max() < 0.05 * core


# -- the world's defining properties --------------------------------------------------------
def test_same_seed_same_world_other_seed_other_world(world):
    again = SyntheticGulf(seed=0)
    a = world.hindcast(BOX, "2022-05-01T00", "2022-05-01T06")
    b = again.hindcast(BOX, "2022-05-01T00", "2022-05-01T06")
    np.testing.assert_array_equal(a["water_u"].values, b["water_u"].values)
    np.testing.assert_array_equal(a["water_v"].values, b["water_v"].values)
    fa = world.forecast(ISSUE, BOX, np.timedelta64(6, "h"))
    fb = again.forecast(ISSUE, BOX, np.timedelta64(6, "h"))
    np.testing.assert_array_equal(fa["uo"].values, fb["uo"].values)
    other = SyntheticGulf(seed=1).hindcast(BOX, "2022-05-01T00", "2022-05-01T06")
    diff = np.hypot(a["water_u"] - other["water_u"], a["water_v"] - other["water_v"])
    assert float(np.sqrt((diff**2).mean())) > 0.1


def test_divergence_free_to_discretisation_error(world):
    """Relative divergence on the sphere falls with h^2; the planar form to the metric term."""
    relative = []
    for h in (0.01, 0.005):
        lon = -87.6 + h * np.arange(int(0.5 / h))
        lat = 25.2 + h * np.arange(int(0.5 / h))
        ds = world.surface_current(["2022-03-01T00"], lon, lat)
        u, v = ds["water_u"].values[0], ds["water_v"].values[0]
        div, planar, scale = spherical_divergence(u, v, lon, lat)
        relative.append(np.sqrt(np.mean(div**2)) / scale)
        assert np.sqrt(np.mean(planar**2)) / scale < 1e-2  # lon/lat grid in metres
    assert relative[1] < 2e-3
    assert relative[0] / relative[1] > 3.0  # second order


def test_velocity_is_the_curl_of_the_stream_function_at_the_coast(world):
    """u = -psi_y, v = psi_x including the coastal blend (Florida Keys, Loop Current nearby)."""
    h = 0.002
    lon, lat = -81.6 + h * np.arange(200), 24.2 + h * np.arange(200)
    ds = world.surface_current(["2022-06-01T00"], lon, lat)
    psi, u, v = (ds[n].values[0] for n in ("psi", "water_u", "water_v"))
    dphi, dlam = np.deg2rad(h), np.deg2rad(h)
    fd_u = -(psi[2:, 1:-1] - psi[:-2, 1:-1]) / (2 * R * dphi)
    fd_v = (psi[1:-1, 2:] - psi[1:-1, :-2]) / (2 * R * np.cos(np.deg2rad(lat))[1:-1, None] * dlam)
    err = np.hypot(fd_u - u[1:-1, 1:-1], fd_v - v[1:-1, 1:-1])
    assert np.isnan(u).any() and np.nanmax(np.hypot(u, v)) > 0.3  # coast and current both here
    assert np.nanmax(err) < 0.03 * np.nanmax(np.hypot(u, v))


def test_speed_falls_to_zero_at_the_coast(world):
    bounds = (-98.0, -76.4, 18.09, 31.97)
    lon = -98.0 + 0.04 * np.arange(541)
    lat = 18.09 + 0.04 * np.arange(348)
    ds = world.surface_current(["2022-03-01T00"], lon, lat)
    assert bounds[0] == lon[0]
    sp = np.hypot(ds["water_u"].values[0], ds["water_v"].values[0])
    d = distance_to_land(lon, lat)
    bands = [(0, 5e3), (5e3, 15e3), (15e3, 35e3), (60e3, np.inf)]
    means = [np.nanmean(sp[(d > lo) & (d <= hi)]) for lo, hi in bands]
    assert np.all(np.diff(means) > 0.0)
    assert means[0] < 0.3 * means[-1]
    np.testing.assert_array_equal(np.isnan(sp), d < 0)  # NaN exactly on land nodes


def test_realism_statistics_on_a_coarse_subsample(world):
    lon, lat = np.arange(-98, -76.4, 0.1), np.arange(18.1, 31.95, 0.1)
    times = [f"2022-{m:02d}-15T06" for m in (1, 3, 5, 7, 9, 11)]
    sp = speed(world.surface_current(times, lon, lat))
    sp = sp[np.isfinite(sp)]
    assert 0.2 <= sp.mean() <= 0.4
    assert 0.8 <= np.percentile(sp, 95) <= 1.2
    assert 1.5 <= sp.max() <= 2.0


def test_rings_size_swirl_and_shedding_intervals(world):
    months = np.diff(world.shedding_times()) / np.timedelta64(1, "D") / 30.44
    assert months.min() >= 2.0 and months.max() <= 18.0
    assert 8.0 <= months.mean() <= 11.5
    for shed in world.shedding_times()[10:13]:
        when = shed + np.timedelta64(30, "D")
        rings = world.rings(when)
        k = int(np.argmin(np.abs(rings["shed_time"].values - shed)))
        lon0, lat0 = float(rings["lon"][k]), float(rings["lat"][k])
        lon, lat = lon0 + np.arange(-2.5, 2.5, 0.025), lat0 + np.arange(-2.0, 2.0, 0.025)
        ds = world.surface_current([when], lon, lat)
        x = R * np.cos(np.deg2rad(lat0)) * np.deg2rad(lon - lon0)
        gx, gy = np.meshgrid(x, R * np.deg2rad(lat - lat0))
        r = np.hypot(gx, gy)
        swirl = (gy * ds["water_u"].values[0] - gx * ds["water_v"].values[0]) / np.maximum(r, 1)
        edges = np.arange(0, 230e3, 5e3)
        profile = [np.nanmean(swirl[(r >= a) & (r < a + 5e3)]) for a in edges]
        rim = int(np.nanargmax(profile))
        assert 200e3 <= 2 * (edges[rim] + 2.5e3) <= 400e3  # anticyclone 200-400 km across
        assert 1.0 <= profile[rim] <= 1.9  # clockwise swirl of a young ring


def test_loop_current_extent_varies_over_weeks_to_months(world):
    times = np.arange(
        np.datetime64("2022-01-01"), np.datetime64("2023-01-01"), np.timedelta64(1, "D")
    )
    north = world.loop_current_north(times)
    assert north.max() - north.min() > 1.5
    assert 24.0 < north.min() and north.max() < 28.5
    weekly = np.abs(north[7:] - north[:-7])
    assert np.median(weekly) > 0.02  # it moves from week to week


def test_inertial_patches_turn_clockwise_at_the_inertial_period(world):
    """At the centre of a strong patch the current turns clockwise once per 2 pi / f."""
    quiet = dataclasses.replace(
        world,
        loop=LoopCurrentParams(psi0=0.0, frontal_speed=(0.0, 0.0)),
        eddies=EddyParams(speed=(0.0, 0.0)),
        small_scale=SmallScaleParams(rms_speed=0.0),
    )
    for month in (5, 7, 9, 11):
        start = np.datetime64(f"2022-{month:02d}-10T00")
        patches = quiet.inertial_patches(start)
        k = int(np.argmax(patches["speed"].values))
        assert patches["speed"][k] > 0.1
        lon0, lat0 = float(patches["lon"][k]), float(patches["lat"][k])
        times = start + np.arange(48) * HOUR
        ds = quiet.surface_current(times, [lon0 - 0.01, lon0 + 0.01], [lat0 - 0.01, lat0 + 0.01])
        u, v = ds["water_u"].values[:, 0, 0], ds["water_v"].values[:, 0, 0]
        assert np.mean(u[:-1] * np.diff(v) - v[:-1] * np.diff(u) < 0) > 0.9  # clockwise
        hours_per_turn = 2 * np.pi / np.abs(np.mean(np.diff(np.unwrap(np.arctan2(v, u)))))
        assert hours_per_turn == pytest.approx(float(patches["period"][k]), rel=0.1)


def test_subboxes_and_subwindows_agree_with_the_larger_request(world):
    big = world.hindcast((-89.0, -86.0, 24.0, 27.0), "2022-04-28T00", "2022-05-01T03")
    small = world.hindcast(BOX, "2022-05-01T00", "2022-05-01T03")
    part = big.sel(lon=small["lon"], lat=small["lat"], time=small["time"])
    np.testing.assert_allclose(part["water_u"].values, small["water_u"].values, atol=1e-4)
    np.testing.assert_allclose(part["water_v"].values, small["water_v"].values, atol=1e-4)
    fbig = world.forecast(ISSUE, (-89.0, -86.0, 24.0, 27.0), np.timedelta64(3, "h"))
    fsmall = world.forecast(ISSUE, BOX, np.timedelta64(3, "h"))
    fpart = fbig.sel(longitude=fsmall["longitude"], latitude=fsmall["latitude"])
    np.testing.assert_allclose(fpart["uo"].values, fsmall["uo"].values, atol=1e-5)


# -- forecasts ------------------------------------------------------------------------------
def _rmse(a, b) -> np.ndarray:
    e2 = (a["water_u"] - b["water_u"]) ** 2 + (a["water_v"] - b["water_v"]) ** 2
    return np.sqrt(e2.mean(dim=("lat", "lon")).values)


def test_forecast_error_grows_with_lead(world):
    lon = -180 + np.arange(984, 1244, 2) / 12
    lat = -80 + np.arange(1178, 1344, 2) / 12
    leads = np.array([0, 3, 7]) * np.timedelta64(1, "D")
    total = np.zeros(leads.size)
    issues = [np.datetime64(f"2022-{m:02d}-03T12") for m in (2, 6, 10)]
    for issue in issues:
        truth = world.surface_current(issue + leads, lon, lat)
        total += _rmse(world.surface_current(issue + leads, lon, lat, issue_time=issue), truth) ** 2
    rmse = np.sqrt(total / len(issues))
    assert 0.12 <= rmse[0] <= 0.28  # lead-0 budget
    assert rmse[0] < rmse[1] < rmse[2]
    assert 0.27 <= rmse[2] <= 0.45


def test_consecutive_issues_differ_yet_both_start_near_the_truth(world):
    lon, lat = -180 + np.arange(1032, 1092) / 12, -80 + np.arange(1236, 1284) / 12
    day = np.timedelta64(1, "D")
    t = ISSUE + day
    truth = world.surface_current([t], lon, lat)
    old = world.surface_current([t], lon, lat, issue_time=ISSUE)  # lead 24 h
    new = world.surface_current([t], lon, lat, issue_time=ISSUE + day)  # lead 0
    assert _rmse(old, new)[0] > 0.05  # new information
    assert _rmse(new, truth)[0] < 0.3
    assert _rmse(old, truth)[0] < 0.35


# -- products and the readers ---------------------------------------------------------------
def test_products_sample_the_same_world(world):
    """hindcast = truth and forecast = the issue's view, both from surface_current."""
    hc = world.hindcast(BOX, "2022-05-04T00", "2022-05-04T02")
    truth = world.surface_current(hc["time"].values, hc["lon"].values, hc["lat"].values)
    np.testing.assert_array_equal(hc["water_u"].values[:, 0], truth["water_u"].values)
    fc = world.forecast(ISSUE, BOX, np.timedelta64(2, "h"))
    view = world.surface_current(
        fc["time"].values, fc["longitude"].values, fc["latitude"].values, issue_time=ISSUE
    )
    np.testing.assert_array_equal(fc["vo"].values[:, 0], view["water_v"].values.astype(np.float32))


def test_hindcast_layout_and_hycom_round_trip(world, tmp_path):
    ds = world.hindcast(BOX, "2022-05-01T00:30", np.datetime64("2022-05-01T02:10"))
    assert ds["water_u"].dims == ("time", "depth", "lat", "lon")
    assert ds["water_u"].attrs["units"] == "m/s" and ds["depth"].values.tolist() == [0.0]
    hours = (ds["time"].values - np.datetime64("2022-05-01T00")) / np.timedelta64(1, "h")
    np.testing.assert_array_equal(hours, [0, 1, 2, 3])  # hourly steps covering the range
    k_lon = (ds["lon"].values + 98.0) * 25
    k_lat = (ds["lat"].values - 18.09) * 25
    np.testing.assert_allclose(k_lon, np.round(k_lon), atol=1e-6)  # GOMu0.04 nodes
    np.testing.assert_allclose(k_lat, np.round(k_lat), atol=1e-6)
    assert ds["lon"][0] <= BOX[0] and ds["lon"][-1] >= BOX[1]  # covers the bounds
    assert ds.attrs["seed"] == 0 and "loop_psi0" in ds.attrs
    path = to_hycom_netcdf(ds, tmp_path / "hycom.nc")
    with netCDF4.Dataset(path) as nc:
        var = nc["water_u"]
        assert var.dtype == np.int16 and var.scale_factor == pytest.approx(0.001)
        assert var._FillValue == -30000
        assert nc["time"].units.startswith("hours since 2000-01-01")
    back = open_hycom(path)
    np.testing.assert_allclose(back["water_u"].values, ds["water_u"].values[:, 0], atol=5e-4 + 1e-9)
    field = GridField.from_dataset(back, LocalFrame(-87.5, 25.5))
    assert field.velocity(float(field.time[1]), np.zeros((1, 2))).shape == (1, 2)


def test_forecast_layout_and_copernicus_round_trip(world, tmp_path):
    lead = datetime.timedelta(hours=30)
    ds = world.forecast("2022-05-03T12:00", (-82.0, -80.0, 24.0, 26.0), lead)
    assert ds["uo"].dims == ("time", "depth", "latitude", "longitude")
    assert ds["uo"].dtype == np.float32 and ds["uo"].attrs["units"] == "m s-1"
    assert ds["time"].size == 31 and ds["time"].values[0] == ISSUE.astype("datetime64[ns]")
    partial = world.forecast(ISSUE, BOX, np.timedelta64(150, "m"))  # covered by whole hours
    np.testing.assert_array_equal(partial["time"].values, ISSUE + np.arange(4) * HOUR)
    k = (ds["longitude"].values + 180.0) * 12
    np.testing.assert_allclose(k, np.round(k), atol=1e-6)  # the global 1/12 degree nodes
    assert np.isnan(ds["uo"].values).any()  # Florida and the Keys are land
    path = to_copernicus_netcdf(ds, tmp_path / "cmems.nc")
    with netCDF4.Dataset(path) as nc:
        assert nc["uo"].dtype == np.float32 and nc["time"].units.startswith("hours since 1950")
        assert nc["latitude"].axis == "Y" and nc["longitude"].axis == "X"
    back = open_copernicus(path)
    np.testing.assert_array_equal(back["water_u"].values, ds["uo"].values[:, 0])
    GridField.from_dataset(back, LocalFrame(-81.0, 25.0))


@pytest.mark.parametrize("product", ["hycom", "copernicus"])
def test_stored_products_equal_their_files_bit_for_bit(world, tmp_path, product):
    """stored_hycom / stored_copernicus (in memory) decode to exactly what the file holds,
    int16 packing included, and the readers give the same canonical Dataset from both."""
    if product == "hycom":
        ds = world.hindcast(BOX, "2022-05-01T00", "2022-05-01T05")
        write, stored, read = to_hycom_netcdf, stored_hycom, open_hycom
        names = ("water_u", "water_v")
    else:
        ds = world.forecast(ISSUE, BOX, np.timedelta64(5, "h"))
        write, stored, read = to_copernicus_netcdf, stored_copernicus, open_copernicus
        names = ("uo", "vo")
    path = write(ds, tmp_path / f"{product}.nc")
    memory = stored(ds)
    with xr.open_dataset(path) as from_file:
        for name in (*names, *ds.coords):
            assert memory[name].dtype == from_file[name].dtype
            np.testing.assert_array_equal(memory[name].values, from_file[name].values)
    if product == "hycom":  # the packing really happened: multiples of 1 mm/s
        u = memory["water_u"].values
        np.testing.assert_allclose(u[~np.isnan(u)] * 1000, np.round(u[~np.isnan(u)] * 1000))
        assert not np.array_equal(u, ds["water_u"].values, equal_nan=True)
    a, b = read(path), read(memory)
    for name in ("water_u", "water_v", "time", "lat", "lon"):
        np.testing.assert_array_equal(a[name].values, b[name].values)
    assert b.attrs == {"source": product, "files": "<dataset 0>"}


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda w: w.hindcast((-99.0, -97.0, 25.0, 26.0), "2022-01-01", "2022-01-02"), "extent"),
        (lambda w: w.hindcast((-90.0, -91.0, 25.0, 26.0), "2022-01-01", "2022-01-02"), "lon_min"),
        (lambda w: w.hindcast((-90.0, -89.0, 25.0), "2022-01-01", "2022-01-02"), "bounds"),
        (lambda w: w.hindcast(BOX, "2022-01-02", "2022-01-01"), "before start"),
        (lambda w: w.hindcast(BOX, "not a time", "2022-01-01"), "UTC time"),
        (lambda w: w.hindcast(BOX, "1999-12-31", "2000-01-02"), "epoch"),
        (lambda w: w.forecast("2022-05-03T00:00", BOX), "12:00 UTC"),
        (lambda w: w.forecast(ISSUE, BOX, np.timedelta64(0, "h")), "lead"),
        (lambda w: w.forecast(ISSUE, BOX, np.timedelta64(11, "D")), "lead"),
        (lambda w: w.forecast(ISSUE, BOX, np.timedelta64(-3, "h")), "lead"),
        (lambda w: w.forecast(ISSUE, BOX, 7), "lead"),
        (lambda w: w.surface_current([ISSUE], [-90.0], [25.0], issue_time=ISSUE + 1), "12:00"),
        (lambda w: SyntheticGulf(seed=-1), "seed"),
    ],
)
def test_bad_arguments_raise_clear_errors(world, call, match):
    with pytest.raises(ValueError, match=match):
        call(world)


@pytest.mark.slow
def test_a_mission_box_is_generated_in_under_two_seconds(world):
    bounds = (-90.0, -86.0, 24.0, 28.0)
    world.hindcast(bounds, "2022-05-01", "2022-05-01T03")  # compile and cache
    start = time.perf_counter()
    ds = world.hindcast(bounds, "2022-05-01", "2022-05-08")
    assert time.perf_counter() - start < 2.0
    assert ds["water_u"].shape == (169, 1, 102, 101)


@pytest.mark.slow
def test_realism_statistics_at_full_resolution(world):
    lon, lat = -98.0 + 0.04 * np.arange(541), 18.09 + 0.04 * np.arange(348)
    times = [f"2022-{m:02d}-{d:02d}T{h:02d}" for m in range(1, 13) for d, h in ((1, 0), (16, 12))]
    sp = speed(world.surface_current(times, lon, lat))
    sp = sp[np.isfinite(sp)]
    assert 0.2 <= sp.mean() <= 0.4
    assert 0.8 <= np.percentile(sp, 95) <= 1.2
    assert 1.5 <= sp.max() <= 2.0


@pytest.mark.parametrize("product", ["hycom", "copernicus"])
def test_product_land_is_the_land_mask_of_the_box(product):
    """The slice of the product lattice's land mask equals land_mask of the box's own axes,
    on open sea, coastal and island boxes (Florida, Yucatan, Cuba)."""
    from safeswarm.ocean.land import land_mask
    from safeswarm.ocean.synthetic._cache import product_land
    from safeswarm.ocean.synthetic.products import (
        COPERNICUS_GRID,
        GOM_EXTENT,
        HYCOM_GRID,
        grid_axis,
    )

    grid = HYCOM_GRID if product == "hycom" else COPERNICUS_GRID
    boxes = [(-90.0, -86.0, 24.0, 28.0), (-84.0, -80.0, 23.0, 27.0),
             (-91.5, -86.7, 18.2, 22.3), (-85.0, -81.0, 21.0, 24.0)]  # fmt: skip
    for lon0, lon1, lat0, lat1 in boxes:
        lon = grid_axis(grid[0], grid[2], lon0, lon1, GOM_EXTENT[:2])
        lat = grid_axis(grid[1], grid[2], lat0, lat1, GOM_EXTENT[2:])
        land = product_land(grid, lon, lat)
        np.testing.assert_array_equal(land, land_mask(lon, lat))
        assert 0 <= land.mean() < 1
    with pytest.raises(ValueError, match="not a run"):
        product_land(grid, lon + 0.01, lat)
