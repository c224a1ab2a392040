"""``safeswarm fetch``: the real fetching code on local stand-ins of the servers.

No network here, so the HYCOM OPeNDAP path reads local NetCDF files shaped like the HYCOM
server's datasets (water_u/water_v int16 with scale_factor 0.001 on (time, depth, lat,
lon), time in hours since 2000-01-01, lon 0..360 or -180..180) through the same
``xarray.open_dataset`` call, and the Copernicus path has ``copernicusmarine.open_dataset``
replaced by a function that records its arguments and returns a local dataset in the
product's layout. The values are analytic functions of the place, so every written node
can be checked against the function, whatever the grid's longitude convention.
"""

from __future__ import annotations

import copernicusmarine
import netCDF4
import numpy as np
import pytest
import requests
import xarray as xr
from test_cf_files import _assert_cf, cf_checker, compliance  # noqa: F401 (fixtures)

from safeswarm.cli import main
from safeswarm.ocean import open_copernicus, open_currents, open_hycom
from safeswarm.ocean.fetch import (
    DEFAULT_DATASET_ID,
    FetchError,
    FetchRequest,
    fetch_copernicus,
    fetch_hycom,
    parse_time,
)
from safeswarm.ocean.fetch.request import check_velocity, covering, spans

HOUR = np.timedelta64(1, "h")
T0 = np.datetime64("2022-04-01T00:00", "ns")
#: Times of the stand-ins: 60 hourly stamps from T0.
TIMES = T0 + np.arange(60) * HOUR
HYCOM_DEPTHS = np.array([0.0, 2.0, 10.0, 30.0])
COPERNICUS_DEPTHS = np.array([0.494025, 1.541375, 9.572997])
LATS = np.arange(20.0, 30.01, 0.25)
BOX = (-88.2, -86.9, 24.3, 25.6)
UNREACHABLE = "http://127.0.0.1:9/thredds/dodsC/GOMu0.04/expt_90.1m000"


def _speed(t: np.ndarray, depth: np.ndarray, lat: np.ndarray, lon: np.ndarray, k: int):
    """Component k of an analytic current [m/s] on the 1 mm/s grid, NaN on "land".

    A function of the geographic place (lon taken modulo 360), the hour and the depth, on
    the (time, depth, lat, lon) grid; land is a disk around (-87, 25.5).
    """
    hours = ((t - T0) / HOUR)[:, None, None, None]
    z = depth[None, :, None, None]
    y = lat[None, None, :, None]
    x = np.radians(lon)[None, None, None, :]
    value = 0.4 * np.cos(x + k) + 0.02 * (y - 25.0) + 0.003 * hours - 0.004 * z
    value = np.round(value * 1000.0) * 0.001  # as int16 * scale_factor 0.001 decodes
    east = (np.asarray(lon) + 180.0) % 360.0 - 180.0
    land = np.hypot(east[None, :] + 87.0, lat[:, None] - 25.5) < 0.3
    return np.where(land[None, None], np.nan, value)


def _hycom_server(path, lon: np.ndarray, names=("water_u", "water_v")) -> str:
    """A file shaped like a HYCOM THREDDS dataset (GOMu0.04 / GLBy0.08 / ESPC)."""
    data = {
        name: (
            ("time", "depth", "lat", "lon"),
            _speed(TIMES, HYCOM_DEPTHS, LATS, lon, k),
            {"units": "m/s", "long_name": name, "NAVO_code": 17 + k},
        )
        for k, name in enumerate(("water_u", "water_v"))
        if name in names
    }
    ds = xr.Dataset(
        data,
        coords={
            "time": ("time", TIMES, {"long_name": "Valid Time", "axis": "T"}),
            "depth": ("depth", HYCOM_DEPTHS, {"units": "m", "positive": "down", "axis": "Z"}),
            "lat": ("lat", LATS, {"units": "degrees_north", "axis": "Y"}),
            "lon": ("lon", lon, {"units": "degrees_east", "axis": "X"}),
        },
        attrs={"Conventions": "CF-1.6 NAVO_netcdf_v1.1", "source": "HYCOM stand-in"},
    )
    packed = {"dtype": "int16", "scale_factor": 0.001, "add_offset": 0.0, "_FillValue": -30000}
    encoding = {name: dict(packed) for name in data}
    encoding["time"] = {"units": "hours since 2000-01-01 00:00:00", "calendar": "gregorian"}
    ds.to_netcdf(path, engine="netcdf4", encoding=encoding)
    return str(path)


#: The two longitude conventions of HYCOM's grids, global at 0.5 degree.
LON_360 = np.arange(0.0, 360.0, 0.5)
LON_180 = np.arange(-180.0, 180.0, 0.5)


@pytest.fixture(scope="module", params=["lon 0..360", "lon -180..180"])
def hycom_url(request, tmp_path_factory) -> str:
    lon = LON_360 if request.param == "lon 0..360" else LON_180
    return _hycom_server(tmp_path_factory.mktemp("hycom") / "server.nc", lon)


def _request(box=BOX, start="2022-04-01T01:30", end="2022-04-02T02:00", **kw) -> FetchRequest:
    return FetchRequest(box=box, start=parse_time(start, "start"), end=parse_time(end, "end"),
                        **kw)  # fmt: skip


def _expected(times, depth, lon, k, lat=None):
    lat = np.arange(24.25, 25.751, 0.25) if lat is None else lat
    return _speed(times, np.array([depth]), lat, lon, k)[:, 0]


def test_hycom_writes_only_the_covering_box_window_and_surface(hycom_url, tmp_path):
    paths = fetch_hycom(_request(), tmp_path, urls=(hycom_url,))
    assert [p.name for p in paths] == ["hycom_20220401T0000.nc", "hycom_20220402T0000.nc"]
    assert sorted(tmp_path.iterdir()) == paths  # no temporary file left
    back = open_hycom(paths)
    # covering nodes: the last node <= each lower edge to the first >= each upper edge,
    # written in the box's convention whatever the server's
    lon = np.arange(-88.5, -86.49, 0.5)
    np.testing.assert_allclose(back["lon"].values, lon, rtol=0, atol=1e-12)
    np.testing.assert_allclose(back["lat"].values, np.arange(24.25, 25.751, 0.25))
    times = T0 + np.arange(1, 27) * HOUR  # 01:00 (before 01:30) to 02:00 next day
    np.testing.assert_array_equal(back["time"].values, times)
    for k, name in enumerate(("water_u", "water_v")):
        np.testing.assert_array_equal(back[name].values, _expected(times, 0.0, lon, k))
    assert np.isnan(back["water_u"].values).any()  # the land disk came through as NaN
    with xr.open_dataset(paths[0]) as first, xr.open_dataset(paths[1]) as second:
        assert first.sizes["time"] == 23 and second.sizes["time"] == 3  # one file per day
        assert first["depth"].values.tolist() == [0.0]
    with netCDF4.Dataset(paths[0]) as nc:
        u = nc["water_u"]
        assert u.dimensions == ("time", "depth", "lat", "lon") and u.dtype == np.int16
        assert u.scale_factor == np.float32(0.001) or u.scale_factor == 0.001
        assert u._FillValue == -30000 and u.units == "m/s"
        assert nc["time"].units == "hours since 2000-01-01"
        assert nc.Conventions == "CF-1.8" and hycom_url in nc.source


def test_hycom_takes_the_depth_level_nearest_the_one_asked_for(tmp_path):
    url = _hycom_server(tmp_path / "server.nc", LON_360)
    paths = fetch_hycom(_request(depth=12.0, span=np.timedelta64(72, "h")), tmp_path / "o",
                        urls=(url,))  # fmt: skip
    assert len(paths) == 1
    back = open_currents(paths, depth=10.0)
    assert back.attrs["depth"] == 10.0  # the only level written: 10 m, nearest to 12 m
    times = T0 + np.arange(1, 27) * HOUR
    lon = np.arange(-88.5, -86.49, 0.5)
    np.testing.assert_array_equal(back["water_u"].values, _expected(times, 10.0, lon, 0))


@pytest.mark.parametrize(
    ("lon", "box", "written"),
    [
        (LON_360, (-1.2, 1.3, 24.3, 25.6), np.arange(-1.5, 1.51, 0.5)),  # across 0 on 0..360
        (LON_180, (178.8, 181.2, 24.3, 25.6), np.arange(178.5, 181.51, 0.5)),  # across 180
        (LON_180, (271.8, 273.1, 24.3, 25.6), np.arange(271.5, 273.51, 0.5)),  # 0..360 box
    ],
    ids=["0-360 grid across 0", "-180-180 grid across 180", "0-360 box on -180-180 grid"],
)
def test_hycom_box_across_the_grid_seam_reads_as_one_axis(tmp_path, lon, box, written):
    url = _hycom_server(tmp_path / "server.nc", lon)
    paths = fetch_hycom(_request(box=box), tmp_path / "o", urls=(url,))
    with xr.open_dataset(paths[0]) as ds:
        np.testing.assert_allclose(ds["lon"].values, written, rtol=0, atol=1e-9)
        times = ds["time"].values
        np.testing.assert_array_equal(ds["water_v"].values[:, 0], _expected(times, 0.0, written, 1))
    assert open_hycom(paths).sizes["lon"] == written.size


def test_box_edges_on_float32_nodes_of_a_regional_grid_are_inside(tmp_path):
    """GOMu0.04's grid: lon -98..-76.4 (signed) at 1/25 degree, stored as float32."""
    lon = (-98.0 + np.arange(541) / 25.0).astype(np.float32)
    url = _hycom_server(tmp_path / "gom.nc", lon)
    paths = fetch_hycom(_request(box=(-98.0, -76.4, 24.3, 25.6)), tmp_path / "o", urls=(url,))
    back = open_hycom(paths)
    assert back.sizes["lon"] == 541  # both edge nodes, though float32 misses -76.4 by 2e-6
    with pytest.raises(FetchError, match="lon covers"):
        fetch_hycom(_request(box=(-98.5, -90.0, 24.3, 25.6)), tmp_path / "p", urls=(url,))


def test_hycom_components_from_two_urls_as_espc_serves_them(tmp_path):
    u_url = _hycom_server(tmp_path / "u3z.nc", LON_360, names=("water_u",))
    v_url = _hycom_server(tmp_path / "v3z.nc", LON_360, names=("water_v",))
    paths = fetch_hycom(_request(), tmp_path / "o", urls=(u_url, v_url))
    back = open_hycom(paths)
    lon = np.arange(-88.5, -86.49, 0.5)
    np.testing.assert_array_equal(
        back["water_v"].values, _expected(back["time"].values, 0.0, lon, 1)
    )
    with pytest.raises(FetchError, match="water_v: expected in exactly one of the URLs"):
        fetch_hycom(_request(), tmp_path / "none", urls=(u_url,))


def test_hycom_files_pass_the_cf_checkers(tmp_path, cf_checker, compliance):  # noqa: F811
    url = _hycom_server(tmp_path / "server.nc", LON_360)
    for path in fetch_hycom(_request(), tmp_path / "o", urls=(url,)):
        _assert_cf(path, cf_checker, compliance)
        assert cf_checker(path)["WARN"] == []


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"box": (-86.0, -88.0, 24.0, 25.0)}, "lon_min < lon_max"),
        ({"box": (-88.0, -86.0, 26.0, 24.0)}, "lat_min < lat_max"),
        ({"box": (-88.0, -86.0, 24.0, 95.0)}, "lat_min < lat_max <= 90"),
        ({"box": (-170.0, 200.0, 24.0, 25.0)}, "less than 360"),
        ({"start": "2022-04-02T00:00", "end": "2022-04-01T00:00"}, "ends .* before it starts"),
        ({"depth": -5.0}, "depth -5.0"),
        ({"span": np.timedelta64(90, "m")}, "whole number of hours"),
    ],
)
def test_a_bad_request_is_refused(kwargs, message):
    with pytest.raises(FetchError, match=message):
        _request(**kwargs)


def test_a_window_or_box_beyond_the_dataset_is_refused_before_writing(tmp_path):
    url = _hycom_server(tmp_path / "server.nc", LON_360)
    with pytest.raises(FetchError, match=r"time covers .* does not contain"):
        fetch_hycom(_request(end="2022-04-05T00:00"), tmp_path / "o", urls=(url,))
    with pytest.raises(FetchError, match="lat covers"):
        fetch_hycom(_request(box=(-88.0, -87.0, 29.0, 31.0)), tmp_path / "o", urls=(url,))
    assert not (tmp_path / "o").exists()


def test_an_unreachable_server_is_one_error_naming_the_url(tmp_path, capfd):
    with pytest.raises(FetchError) as caught:
        fetch_hycom(_request(), tmp_path / "o", urls=(UNREACHABLE,))
    message = str(caught.value)
    assert UNREACHABLE in message and "network access" in message and "\n" not in message
    assert capfd.readouterr().err == ""  # netCDF-C's curl complaint went into the message
    assert not (tmp_path / "o").exists()


def test_covering_and_spans_on_their_own():
    values = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    assert covering(values, 1.0, 3.0, "x", "w") == slice(1, 4)  # nodes on the edges
    assert covering(values, 1.2, 2.8, "x", "w") == slice(1, 4)
    assert covering(values[::-1], 1.2, 2.8, "x", "w") == slice(1, 4)  # decreasing axis
    with pytest.raises(FetchError, match="not strictly monotonic"):
        covering(np.array([0.0, 1.0, 1.0]), 0.0, 1.0, "x", "w")
    times = T0 + np.array([22, 23, 24, 25, 49]) * HOUR
    got = [(s.start, s.index) for s in spans(times, np.timedelta64(24, "h"))]
    assert got == [(T0, slice(0, 2)), (T0 + 24 * HOUR, slice(2, 4)), (T0 + 48 * HOUR, slice(4, 5))]


def test_check_velocity_names_the_source_the_variable_and_the_layout():
    var = xr.DataArray(np.zeros((1, 1, 1)), dims=("time", "lat", "lon"), name="u")
    var.attrs["units"] = "m s-1"
    check_velocity(var, "src", ("time", "lat", "lon"), "layout")
    with_depth = var.expand_dims(depth=1, axis=1)
    check_velocity(with_depth, "src", ("time", "lat", "lon"), "layout", optional=("depth",))
    with pytest.raises(FetchError) as err:
        check_velocity(with_depth, "src", ("time", "lat", "lon"), "the layout is (time, lat, lon)")
    assert str(err.value) == (
        "src: u has dims ('time', 'depth', 'lat', 'lon'); the layout is (time, lat, lon)"
    )
    var.attrs["units"] = "cm/s"
    with pytest.raises(FetchError) as err:
        check_velocity(var, "src", ("time", "lat", "lon"), "layout")
    assert str(err.value) == "src: u has units 'cm/s', not metres per second"


def test_parse_time_reads_iso_in_utc():
    assert parse_time("2022-04-01T12:00", "t") == np.datetime64("2022-04-01T12:00", "ns")
    assert parse_time("2022-04-01T14:00+02:00", "t") == np.datetime64("2022-04-01T12:00", "ns")
    assert parse_time("2022-04-01T12:00Z", "t") == np.datetime64("2022-04-01T12:00", "ns")
    with pytest.raises(FetchError, match="--start: cannot read 'April'"):
        parse_time("April", "--start")


# --- Copernicus Marine: the toolbox replaced by a local stand-in --------------------------

COPERNICUS_LON = np.arange(-180.0, 180.0, 0.5)


def _copernicus_server(path, variables=("uo", "vo"), depth=True) -> xr.Dataset:
    """A lazily opened dataset in the Copernicus layout, as the toolbox's open_dataset gives."""
    standard = {"uo": "eastward_sea_water_velocity", "vo": "northward_sea_water_velocity",
                "ugos": "surface_geostrophic_eastward_sea_water_velocity",
                "vgos": "surface_geostrophic_northward_sea_water_velocity"}  # fmt: skip
    depths = COPERNICUS_DEPTHS if depth else np.array([0.0])
    dims = (
        ("time", "depth", "latitude", "longitude") if depth else ("time", "latitude", "longitude")
    )
    data = {}
    for k, name in enumerate(variables):
        values = _speed(TIMES, depths, LATS, COPERNICUS_LON, k).astype(np.float32)
        attrs = {"units": "m s-1", "standard_name": standard[name], "valid_max": 5.0}
        data[name] = (dims, values if depth else values[:, 0], attrs)
    coords = {
        "time": ("time", TIMES, {"standard_name": "time", "axis": "T"}),
        "latitude": ("latitude", LATS, {"units": "degrees_north", "axis": "Y"}),
        "longitude": ("longitude", COPERNICUS_LON, {"units": "degrees_east", "axis": "X"}),
    }
    if depth:
        coords["depth"] = ("depth", depths, {"units": "m", "positive": "down", "axis": "Z"})
    xr.Dataset(data, coords=coords).to_netcdf(path)
    return xr.open_dataset(path, chunks={})  # dask-backed, like the toolbox's


@pytest.fixture
def toolbox(monkeypatch, tmp_path):
    """``copernicusmarine.open_dataset`` replaced: records its calls, returns the stand-in."""
    calls: list[dict] = []
    served: dict[str, xr.Dataset] = {}

    def open_dataset(**kwargs):
        calls.append(kwargs)
        return served["ds"]

    served["ds"] = _copernicus_server(tmp_path / "copernicus.nc")
    monkeypatch.setattr(copernicusmarine, "open_dataset", open_dataset)
    return calls, served


def test_copernicus_passes_id_box_window_and_depth_to_the_toolbox(toolbox, tmp_path):
    calls, _ = toolbox
    issued = np.datetime64("2022-04-01T12:00", "ns")
    paths = fetch_copernicus(_request(), tmp_path / "o", issued=issued)
    assert calls == [
        {
            "dataset_id": DEFAULT_DATASET_ID,
            "variables": ["uo", "vo"],
            "minimum_longitude": -88.2,
            "maximum_longitude": -86.9,
            "minimum_latitude": 24.3,
            "maximum_latitude": 25.6,
            "start_datetime": "2022-04-01T01:30:00",
            "end_datetime": "2022-04-02T02:00:00",
            "minimum_depth": 0.0,  # equal bounds: the toolbox takes the nearest level
            "maximum_depth": 0.0,
            "coordinates_selection_method": "outside",
        }
    ]  # and no credentials: the toolbox finds them itself
    assert [p.name for p in paths] == [
        f"{DEFAULT_DATASET_ID}_R20220401T1200_20220401T0000.nc",
        f"{DEFAULT_DATASET_ID}_R20220401T1200_20220402T0000.nc",
    ]
    back = open_copernicus(paths)
    lon = np.arange(-88.5, -86.49, 0.5)
    np.testing.assert_array_equal(back["lon"].values, lon)
    times = T0 + np.arange(1, 27) * HOUR
    np.testing.assert_array_equal(back["time"].values, times)
    expected = _expected(times, COPERNICUS_DEPTHS[0], lon, 1).astype(np.float32)
    np.testing.assert_array_equal(back["water_v"].values, expected)
    for path in paths:
        with netCDF4.Dataset(path) as nc:
            frt = nc["forecast_reference_time"]
            assert frt.standard_name == "forecast_reference_time" and frt.shape == ()
            assert frt.units == "seconds since 1970-01-01"
            assert frt[...] == (issued - np.datetime64("1970-01-01", "ns")) / np.timedelta64(1, "s")
            assert (
                nc["uo"].dtype == np.float32 and "forecast_reference_time" in nc["uo"].coordinates
            )
            assert nc["time"].units == "hours since 1950-01-01"
            assert nc["depth"][:].tolist() == [pytest.approx(COPERNICUS_DEPTHS[0])]


def test_copernicus_depth_and_span(toolbox, tmp_path):
    calls, _ = toolbox
    request = _request(depth=8.0, span=np.timedelta64(6, "h"))
    paths = fetch_copernicus(request, tmp_path / "o")
    assert calls[0]["minimum_depth"] == calls[0]["maximum_depth"] == 8.0
    assert len(paths) == 5 and paths[0].name.endswith("_20220401T0000.nc")  # 01-05, 06-11, ...
    back = open_currents(paths, depth=9.572997)
    assert back.attrs["depth"] == pytest.approx(9.572997)  # nearest 8 m


def test_copernicus_l4_geostrophic_currents_read_back_with_open_currents(toolbox, tmp_path):
    calls, served = toolbox
    served["ds"] = _copernicus_server(tmp_path / "l4.nc", ("ugos", "vgos"), depth=False)
    l4 = "cmems_obs-sl_glo_phy-ssh_nrt_allsat-l4-duacs-0.125deg_P1D"
    paths = fetch_copernicus(_request(), tmp_path / "o", dataset_id=l4)
    assert calls[0]["variables"] == ["ugos", "vgos"] and calls[0]["dataset_id"] == l4
    back = open_currents(paths)
    assert back.attrs["variables"] == "ugos, vgos"
    lon = np.arange(-88.5, -86.49, 0.5)
    u = _speed(back["time"].values, np.array([0.0]), np.arange(24.25, 25.751, 0.25), lon, 0)
    np.testing.assert_array_equal(back["water_u"].values, u[:, 0].astype(np.float32))
    with pytest.raises(FetchError, match="has no depth axis"):
        fetch_copernicus(_request(depth=5.0), tmp_path / "p", dataset_id=l4)
    with pytest.raises(FetchError, match="give them"):
        fetch_copernicus(_request(), tmp_path / "p", dataset_id="some_other_dataset")


def test_copernicus_files_pass_the_cf_checkers(toolbox, tmp_path, cf_checker, compliance):  # noqa: F811
    issued = np.datetime64("2022-04-01T12:00", "ns")
    for path in fetch_copernicus(_request(), tmp_path / "o", issued=issued):
        _assert_cf(path, cf_checker, compliance)
        assert cf_checker(path)["WARN"] == []


@pytest.mark.parametrize(
    ("failure", "message"),
    [
        (copernicusmarine.CredentialsCannotBeNone("username"), "copernicusmarine login"),
        (copernicusmarine.InvalidUsernameOrPassword("bad"), "COPERNICUSMARINE_SERVICE_USERNAME"),
        (None, "found no credentials: log in once"),
        (copernicusmarine.CouldNotConnectToAuthenticationSystem(), "needs network access"),
        (requests.exceptions.ConnectionError("no route"), "needs network access"),
        (copernicusmarine.DatasetNotFound("nope"), "refused the request"),
    ],
    ids=["no credentials", "bad credentials", "toolbox aborted", "offline", "no route", "id"],
)
def test_copernicus_failures_are_one_line_with_a_hint(monkeypatch, tmp_path, failure, message):
    def open_dataset(**kwargs):
        if failure is None:
            return None  # what the toolbox returns when it cannot ask for credentials
        raise failure

    monkeypatch.setattr(copernicusmarine, "open_dataset", open_dataset)
    with pytest.raises(FetchError, match=message) as caught:
        fetch_copernicus(_request(), tmp_path / "o")
    assert "\n" not in str(caught.value)
    assert not (tmp_path / "o").exists()


# --- the command ---------------------------------------------------------------------------


def test_the_fetch_command_writes_the_files(tmp_path, capsys):
    url = _hycom_server(tmp_path / "server.nc", LON_360)
    out = tmp_path / "out"
    argv = ["fetch", "hycom", "--box", "-88.2", "-86.9", "24.3", "25.6", "--start",
            "2022-04-01T01:30", "--end", "2022-04-02T02:00", "--out", str(out),
            "--url", url]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert printed.startswith(f"safeswarm fetch hycom: wrote 2 files to {out}")
    assert open_hycom(sorted(out.glob("hycom_*.nc"))).sizes["time"] == 26


def test_the_fetch_copernicus_command_passes_the_issue_time(toolbox, tmp_path, capsys):
    calls, _ = toolbox
    out = tmp_path / "out"
    argv = ["fetch", "copernicus", "--box", "-88.2", "-86.9", "24.3", "25.6", "--start",
            "2022-04-01T01:30", "--end", "2022-04-02T02:00", "--out", str(out),
            "--issued", "2022-04-01T12:00", "--span-hours", "72"]  # fmt: skip
    assert main(argv) == 0
    assert calls[0]["dataset_id"] == DEFAULT_DATASET_ID
    (path,) = out.iterdir()
    with xr.open_dataset(path) as ds:
        assert ds["forecast_reference_time"].values == np.datetime64("2022-04-01T12:00", "ns")


WINDOW = ["--start", "2022-04-01T00:00", "--end", "2022-04-02T00:00"]


@pytest.mark.parametrize(
    ("argv", "prog", "message"),
    [
        (["fetch", "hycom", "--box", "10", "5", "20", "30", *WINDOW, "--out", "o"],
         "safeswarm fetch hycom", "lon_min < lon_max"),
        (["fetch", "hycom", "--box", "-88", "-86", "24", "26", "--start", "2022-04-02",
          "--end", "2022-04-01", "--out", "o"], "safeswarm fetch hycom", "before it starts"),
        (["fetch", "hycom", "--box", "-88", "-86", "24", "26", *WINDOW, "--out", "o",
          "--url", UNREACHABLE], "safeswarm fetch hycom", "fetching needs network access"),
        (["fetch", "copernicus", "--box", "-88", "-86", "24", "26", *WINDOW, "--out", "o",
          "--variables", "uo"], "safeswarm fetch copernicus", "need two names U,V"),
        (["fetch", "copernicus", "--box", "-88", "-86", *WINDOW, "--out", "o"],
         "safeswarm fetch copernicus", "--box: expected 4 arguments"),
        (["fetch", "hycom", "--box", "-88", "-86", "24", "26", "--start", "yesterday",
          "--end", "2022-04-01", "--out", "o"], "safeswarm fetch hycom", "--start: cannot read"),
        (["fetch"], "safeswarm fetch", "required: SOURCE"),
    ],
)  # fmt: skip
def test_fetch_errors_are_one_line_and_exit_status_2(argv, prog, message, tmp_path, monkeypatch,
                                                     capfd):  # fmt: skip
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    captured = capfd.readouterr()
    assert captured.err.startswith(f"{prog}: ") and message in captured.err, captured.err
    assert captured.err.count("\n") == 1 and captured.out == ""
    assert not list(tmp_path.iterdir())


def test_missing_credentials_from_the_command_say_how_to_log_in(monkeypatch, tmp_path, capsys):
    def open_dataset(**kwargs):
        raise copernicusmarine.CredentialsCannotBeNone("username")

    monkeypatch.setattr(copernicusmarine, "open_dataset", open_dataset)
    argv = ["fetch", "copernicus", "--box", "-88", "-86", "24", "26", *WINDOW, "--out",
            str(tmp_path / "o")]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("safeswarm fetch copernicus: Copernicus Marine credentials missing")
    assert "copernicusmarine login" in err and err.count("\n") == 1


@pytest.mark.parametrize("source", [[], ["hycom"], ["copernicus"]])
def test_fetch_has_help(source, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["fetch", *source, "--help"])
    assert stop.value.code == 0
    assert f"usage: safeswarm fetch {' '.join(source)}".strip() in capsys.readouterr().out
