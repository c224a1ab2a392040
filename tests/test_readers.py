"""HYCOM and Copernicus readers on small files written in the products' own encodings.

The files are written with netCDF4 directly (not through xarray), so the packing (HYCOM: int16,
scale_factor 0.001, _FillValue -30000, lon 0..360, hours since 2000; Copernicus: float32 with
NaN on land, latitude/longitude, hours since 1950, CF axis attributes) is the real one. The
surface field is a known function of time and position; the second depth level is offset so a
reader that takes the wrong layer fails.
"""

from __future__ import annotations

import re
from datetime import datetime

import netCDF4
import numpy as np
import pytest

from safeswarm.ocean.readers import OceanDataError, open_copernicus, open_hycom

T0 = np.datetime64("2022-04-01T00:00", "ns")
HOUR = np.timedelta64(3600, "s")
LAT = np.array([25.0, 25.04, 25.08])
LON_GOM_360 = np.array([270.0, 270.04, 270.08, 270.12])  # -90.0 .. -89.88 degrees east
LON_GOM = LON_GOM_360 - 360.0
DEEP_OFFSET = 0.5  # added to the 2 m layer


def u_true(hours: np.ndarray, lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """Surface u [m/s] at hours since T0, lat, lon (degrees east in -180..180), broadcast."""
    return 0.01 * lon + 0.5 * (lat - 25.0) + 0.001 * hours


def v_true(hours: np.ndarray, lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """Surface v [m/s], a different function so u and v cannot be swapped unnoticed."""
    return -0.02 * lon + 0.075 * (lat - 25.0) - 0.002 * hours


def is_land(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """Land: the southern row at the westernmost longitude in the file (by value)."""
    return (np.abs(lat - 25.0) < 1e-9) & (np.abs(lon - np.min(lon)) < 1e-9)


def signed(lon: np.ndarray) -> np.ndarray:
    return (np.asarray(lon) + 180.0) % 360.0 - 180.0


def fields(hours, lat, lon_east, offset=0.0):
    """(u, v, land) on the file's (time, depth=2, lat, lon) grid, in the file's axis order."""
    h, la, lo = np.meshgrid(hours, lat, signed(lon_east), indexing="ij")
    land = is_land(la, lo)
    levels = [(u_true(h, la, lo) + offset, v_true(h, la, lo) + offset)]
    levels.append((levels[0][0] + DEEP_OFFSET, levels[0][1] + DEEP_OFFSET))
    u = np.stack([lv[0] for lv in levels], axis=1)
    v = np.stack([lv[1] for lv in levels], axis=1)
    return u, v, np.broadcast_to(land[:, None], u.shape)


def write_hycom(
    path,
    hours=(0, 1, 2),
    lat=LAT,
    lon=LON_GOM_360,
    names=("water_u", "water_v"),
    units="m/s",
    dims=("time", "depth", "lat", "lon"),
    offset=0.0,
    all_land=False,
):
    """A GOMu0.04 expt_90.1m000-like file; ``hours`` count from T0 (2022-04-01 00:00)."""
    hours = np.asarray(hours, dtype=float)
    u, v, land = fields(hours, lat, lon, offset)
    land = np.ones_like(land) if all_land else land
    since_2000 = (datetime(2022, 4, 1) - datetime(2000, 1, 1)).total_seconds() / 3600.0
    with netCDF4.Dataset(path, "w", format="NETCDF4") as nc:
        td, zd, yd, xd = dims
        nc.createDimension(td, None)
        nc.createDimension(zd, 2)
        nc.createDimension(yd, len(lat))
        nc.createDimension(xd, len(lon))
        t = nc.createVariable(td, "f8", (td,))
        t.units = "hours since 2000-01-01 00:00:00"
        t.calendar = "gregorian"
        t[:] = since_2000 + hours
        z = nc.createVariable(zd, "f8", (zd,))
        z.units, z.positive = "m", "down"
        z[:] = [0.0, 2.0]
        nc.createVariable(yd, "f8", (yd,))[:] = lat
        nc.createVariable(xd, "f8", (xd,))[:] = lon
        nc[yd].units, nc[xd].units = "degrees_north", "degrees_east"
        for name, values in zip(names, (u, v), strict=True):
            var = nc.createVariable(name, "i2", dims, fill_value=np.int16(-30000))
            var.scale_factor, var.add_offset, var.units = 0.001, 0.0, units
            var.set_auto_maskandscale(False)  # write the packed shorts ourselves
            packed = np.round(values / 0.001).astype(np.int16)
            var[:] = np.where(land, np.int16(-30000), packed)
    return path


def write_copernicus(
    path,
    hours=(0, 1, 2),
    lat=LAT,
    lon=LON_GOM,
    names=("uo", "vo"),
    units="m s-1",
    offset=0.0,
    all_land=False,
):
    """A GLOBAL_ANALYSISFORECAST_PHY_001_024-like file; ``hours`` count from T0."""
    hours = np.asarray(hours, dtype=float)
    u, v, land = fields(hours, lat, lon, offset)
    land = np.ones_like(land) if all_land else land
    since_1950 = (datetime(2022, 4, 1) - datetime(1950, 1, 1)).total_seconds() / 3600.0
    with netCDF4.Dataset(path, "w", format="NETCDF4") as nc:
        nc.createDimension("time", None)
        nc.createDimension("depth", 2)
        nc.createDimension("latitude", len(lat))
        nc.createDimension("longitude", len(lon))
        coords = {
            "time": ("hours since 1950-01-01", "T", "time", since_1950 + hours),
            "depth": ("m", "Z", "depth", [0.494025, 1.541375]),
            "latitude": ("degrees_north", "Y", "latitude", lat),
            "longitude": ("degrees_east", "X", "longitude", lon),
        }
        for name, (unit, axis, standard_name, values) in coords.items():
            var = nc.createVariable(name, "f8" if name == "time" else "f4", (name,))
            var.units, var.axis, var.standard_name = unit, axis, standard_name
            var[:] = values
        nc["depth"].positive = "down"
        standard = ("eastward_sea_water_velocity", "northward_sea_water_velocity")
        for name, std, values in zip(names, standard, (u, v), strict=True):
            var = nc.createVariable(
                name, "f4", ("time", "depth", "latitude", "longitude"), fill_value=np.nan
            )
            var.units, var.standard_name = units, std
            var.set_auto_maskandscale(False)
            var[:] = np.where(land, np.nan, values).astype(np.float32)
    return path


def hours_of(ds) -> np.ndarray:
    return (ds["time"].values - T0) / HOUR


def check_canonical(ds, source, hours, atol):
    """The canonical layout, and the known field back to within ``atol`` (NaN on land)."""
    assert ds["water_u"].dims == ("time", "lat", "lon")
    assert ds["water_v"].dims == ("time", "lat", "lon")
    assert ds.attrs["source"] == source
    assert ds["time"].dtype == np.dtype("datetime64[ns]")
    np.testing.assert_array_equal(ds["time"].values, T0 + np.asarray(hours) * HOUR)
    lat, lon = ds["lat"].values, ds["lon"].values
    assert np.all(np.diff(lat) > 0) and np.all(np.diff(lon) > 0)
    assert np.all((lon >= -180.0) & (lon < 180.0))
    h, la, lo = np.meshgrid(hours_of(ds), lat, lon, indexing="ij")
    land = is_land(la, lo)
    for name, truth in (("water_u", u_true), ("water_v", v_true)):
        values = ds[name].values
        assert values.dtype == np.float64
        assert ds[name].attrs["units"] == "m s-1"
        np.testing.assert_array_equal(np.isnan(values), land)
        np.testing.assert_allclose(values[~land], truth(h, la, lo)[~land], rtol=0, atol=atol)


def test_hycom_decodes_packing_time_surface_and_longitude(tmp_path):
    path = write_hycom(tmp_path / "hycom.nc")
    ds = open_hycom(path)
    check_canonical(ds, "hycom", [0, 1, 2], atol=0.0005 + 1e-12)
    np.testing.assert_allclose(ds["lon"].values, LON_GOM)
    np.testing.assert_allclose(ds["lat"].values, LAT)
    assert ds.attrs["files"] == "hycom.nc"
    assert set(ds.data_vars) == {"water_u", "water_v"}
    assert set(ds.coords) == {"time", "lat", "lon"}


def test_hycom_longitudes_across_greenwich_are_wrapped_and_resorted(tmp_path):
    lon = np.array([0.0, 1.0, 2.0, 358.0, 359.0])  # -> -2, -1, 0, 1, 2 after re-sorting
    ds = open_hycom(write_hycom(tmp_path / "greenwich.nc", lon=lon))
    np.testing.assert_array_equal(ds["lon"].values, [-2.0, -1.0, 0.0, 1.0, 2.0])
    check_canonical(ds, "hycom", [0, 1, 2], atol=0.0005 + 1e-12)  # values follow their lon


def test_copernicus_reads_float32_with_nan_land(tmp_path):
    ds = open_copernicus(str(write_copernicus(tmp_path / "cmems.nc")))
    check_canonical(ds, "copernicus", [0, 1, 2], atol=1e-6)
    np.testing.assert_allclose(ds["lon"].values, LON_GOM, atol=1e-5)


def test_copernicus_merged_uv_product_and_descending_latitude(tmp_path):
    path = write_copernicus(tmp_path / "merged.nc", names=("utotal", "vtotal"), lat=LAT[::-1])
    ds = open_copernicus([path])
    check_canonical(ds, "copernicus", [0, 1, 2], atol=1e-6)


@pytest.mark.parametrize("units", ["m/s", "m s-1", "m.s-1", "meter second-1", "m sec-1"])
def test_all_spellings_of_metres_per_second_are_accepted(tmp_path, units):
    ds = open_hycom(write_hycom(tmp_path / "u.nc", units=units))
    assert ds["water_u"].attrs["units"] == "m s-1"


def test_files_given_in_reverse_order_are_concatenated_in_time(tmp_path):
    late = write_hycom(tmp_path / "late.nc", hours=(3, 4, 5))
    early = write_hycom(tmp_path / "early.nc", hours=(0, 1, 2))
    ds = open_hycom([late, early])
    check_canonical(ds, "hycom", [0, 1, 2, 3, 4, 5], atol=0.0005 + 1e-12)
    assert ds.attrs["files"] == "early.nc, late.nc"


def test_duplicate_time_stamps_across_files_keep_the_first(tmp_path):
    first = write_copernicus(tmp_path / "a.nc", hours=(0, 1, 2))
    second = write_copernicus(tmp_path / "b.nc", hours=(2, 3), offset=1.0)  # hour 2 twice
    ds = open_copernicus([second, first])
    np.testing.assert_array_equal(hours_of(ds), [0, 1, 2, 3])
    alone = open_copernicus(first)["water_u"].values
    np.testing.assert_array_equal(ds["water_u"].values[:3], alone)  # the first file's hour 2
    h, la, lo = np.meshgrid([3.0], ds["lat"].values, ds["lon"].values, indexing="ij")
    expected = u_true(h, la, lo)[0] + 1.0
    land = is_land(la, lo)[0]
    np.testing.assert_allclose(ds["water_u"].values[3][~land], expected[~land], atol=1e-6)
    assert ds.attrs["files"] == "a.nc, b.nc"


def test_missing_file(tmp_path):
    path = tmp_path / "absent.nc"
    with pytest.raises(OceanDataError, match=r"absent\.nc: file does not exist"):
        open_hycom(path)


def test_no_files():
    with pytest.raises(OceanDataError, match="no files"):
        open_copernicus([])


def test_missing_velocity_variables_name_expected_and_present(tmp_path):
    path = write_hycom(tmp_path / "renamed.nc", names=("u", "v"))
    with pytest.raises(OceanDataError, match=r"renamed\.nc.*expected water_u/water_v.*\bu, v\b"):
        open_hycom(path)
    with pytest.raises(OceanDataError, match=r"renamed\.nc.*expected uo/vo or utotal/vtotal"):
        open_copernicus(path)


def test_wrong_units_are_rejected_not_converted(tmp_path):
    path = write_copernicus(tmp_path / "cms.nc", units="cm/s")
    with pytest.raises(OceanDataError, match=r"cms\.nc: uo has units 'cm/s'"):
        open_copernicus(path)


def test_all_nan_velocity(tmp_path):
    with pytest.raises(OceanDataError, match=r"dry\.nc: water_u is all NaN"):
        open_hycom(write_hycom(tmp_path / "dry.nc", all_land=True))
    with pytest.raises(OceanDataError, match=r"dry2\.nc: uo is all NaN"):
        open_copernicus(write_copernicus(tmp_path / "dry2.nc", all_land=True))


def test_time_not_increasing_within_a_file(tmp_path):
    path = write_hycom(tmp_path / "shuffled.nc", hours=(0, 2, 1))
    with pytest.raises(OceanDataError, match=r"shuffled\.nc: time is not strictly increasing"):
        open_hycom(path)


def test_interleaved_time_ranges_across_files(tmp_path):
    even = write_hycom(tmp_path / "even.nc", hours=(0, 2, 4))
    odd = write_hycom(tmp_path / "odd.nc", hours=(1, 3))
    with pytest.raises(OceanDataError, match=r"odd\.nc: time range overlaps"):
        open_hycom([even, odd])


def test_grids_differ_between_files(tmp_path):
    a = write_hycom(tmp_path / "a.nc", hours=(0, 1))
    b = write_hycom(tmp_path / "b.nc", hours=(2, 3), lat=LAT + 0.04)
    with pytest.raises(OceanDataError, match=r"b\.nc: lat grid differs from .*a\.nc"):
        open_hycom([a, b])


def test_unknown_dimension_layout(tmp_path):
    path = write_hycom(tmp_path / "xy.nc", dims=("t", "z", "y", "x"))
    with pytest.raises(OceanDataError, match=re.escape("xy.nc: unknown dimension layout")):
        open_hycom(path)
