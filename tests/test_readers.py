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
import xarray as xr

from safeswarm.geo import LocalFrame
from safeswarm.ocean.gridded import GridField, to_posix_seconds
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
    file_format="NETCDF4",
    unlimited=True,
    scale_factor=0.001,
):
    """A GOMu0.04 expt_90.1m000-like file; ``hours`` count from T0 (2022-04-01 00:00).

    The values are packed with 0.001 m/s per count; ``scale_factor=None`` leaves the
    attribute out (a file whose packing attributes were lost).
    """
    hours = np.asarray(hours, dtype=float)
    u, v, land = fields(hours, lat, lon, offset)
    land = np.ones_like(land) if all_land else land
    since_2000 = (datetime(2022, 4, 1) - datetime(2000, 1, 1)).total_seconds() / 3600.0
    with netCDF4.Dataset(path, "w", format=file_format) as nc:
        td, zd, yd, xd = dims
        nc.createDimension(td, None if unlimited else len(hours))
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
            if scale_factor is not None:
                var.scale_factor, var.add_offset = scale_factor, 0.0
            var.units = units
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


def test_opened_datasets_are_read_and_checked_like_files(tmp_path):
    """A Dataset opened already (e.g. by the Copernicus Marine toolbox) is a source: the
    same canonical result as its file, mixed with files in time order, and the same checks,
    naming the Dataset by its position."""
    early = write_copernicus(tmp_path / "early.nc", hours=(0, 1, 2))
    late = write_copernicus(tmp_path / "late.nc", hours=(3, 4, 5))
    with xr.open_dataset(late) as opened:
        mixed = open_copernicus([opened, early])
        from_files = open_copernicus([early, late])
        for name in ("water_u", "water_v", "time", "lat", "lon"):
            np.testing.assert_array_equal(mixed[name].values, from_files[name].values)
        assert mixed.attrs["files"] == "early.nc, <dataset 0>"
        bad = opened.assign(uo=opened["uo"].assign_attrs(units="cm/s"))
        with pytest.raises(OceanDataError, match=r"<dataset 1>: uo has units 'cm/s'"):
            open_copernicus([early, bad])
        fast = opened.assign(uo=opened["uo"] * 1000.0)
        with pytest.raises(OceanDataError, match=r"<dataset 0>: uo = .* above MAX_SURFACE"):
            open_copernicus(fast)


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


# -- unreadable files: empty, not NetCDF, truncated, damaged -----------------------------------


def big_hycom(path, **kwargs):
    """A 24-hour HYCOM file on a 25 x 25 grid (about 140 kB), for cutting and overwriting."""
    lat = 25.0 + 0.04 * np.arange(25)
    lon = 270.0 + 0.04 * np.arange(25)
    return write_hycom(path, hours=range(24), lat=lat, lon=lon, **kwargs)


def test_empty_file(tmp_path):
    path = tmp_path / "empty.nc"
    path.write_bytes(b"")
    with pytest.raises(OceanDataError, match=r"empty\.nc: the file is empty \(0 bytes\)"):
        open_hycom(path)


def test_a_file_that_is_not_netcdf(tmp_path):
    path = tmp_path / "page.nc"
    path.write_text("<html><body>502 Bad Gateway</body></html>\n")
    with pytest.raises(
        OceanDataError, match=r"page\.nc: not a NetCDF file \(it starts with b'<html>"
    ):
        open_copernicus(path)


def test_a_directory_is_not_a_file(tmp_path):
    folder = tmp_path / "folder.nc"
    folder.mkdir()
    with pytest.raises(OceanDataError, match=r"folder\.nc: is not a regular file"):
        open_hycom(folder)


@pytest.mark.parametrize("keep", [0.01, 0.5, 0.999])
def test_truncated_netcdf4_file(tmp_path, keep):
    data = big_hycom(tmp_path / "whole.nc").read_bytes()
    path = tmp_path / f"cut{keep}.nc"
    path.write_bytes(data[: int(keep * len(data))])
    pattern = rf"cut{re.escape(str(keep))}\.nc: .*(damaged or truncated|truncated)"
    with pytest.raises(OceanDataError, match=pattern):
        open_hycom(path)


CLASSIC = ["NETCDF3_CLASSIC", "NETCDF3_64BIT_OFFSET", "NETCDF3_64BIT_DATA"]


@pytest.mark.parametrize("unlimited", [True, False])
@pytest.mark.parametrize("file_format", CLASSIC)
def test_classic_format_files_read_like_netcdf4(tmp_path, file_format, unlimited):
    path = write_hycom(tmp_path / "cdf.nc", file_format=file_format, unlimited=unlimited)
    check_canonical(open_hycom(path), "hycom", [0, 1, 2], atol=0.0005 + 1e-12)


@pytest.mark.parametrize("unlimited", [True, False])
@pytest.mark.parametrize("file_format", CLASSIC)
@pytest.mark.parametrize("missing", [1, 5000])
def test_truncated_classic_file_is_found_from_its_header(tmp_path, file_format, unlimited, missing):
    """The netCDF library would read the missing bytes as zeros (calm water) without a word."""
    whole = big_hycom(tmp_path / "whole.nc", file_format=file_format, unlimited=unlimited)
    data = whole.read_bytes()
    path = tmp_path / "cut.nc"
    path.write_bytes(data[:-missing])
    pattern = (
        rf"cut\.nc: the file is truncated: {len(data) - missing} bytes, but its header places "
        r"data of (water_u, )?water_v beyond that \(up to byte \d+"
    )
    with pytest.raises(OceanDataError, match=pattern):
        open_hycom(path)


def test_damaged_compressed_data_name_the_variable(tmp_path):
    path = tmp_path / "zip.nc"
    with netCDF4.Dataset(path, "w") as nc:
        for dim, size in (("time", 24), ("lat", 25), ("lon", 25)):
            nc.createDimension(dim, size)
        nc.createVariable("time", "f8", ("time",))[:] = np.arange(24.0)
        nc["time"].units = "hours since 2000-01-01"
        nc.createVariable("lat", "f8", ("lat",))[:] = 25.0 + 0.04 * np.arange(25)
        nc.createVariable("lon", "f8", ("lon",))[:] = -90.0 + 0.04 * np.arange(25)
        noise = np.random.default_rng(0).uniform(-1.0, 1.0, (24, 25, 25))
        for name, values in (("water_u", noise), ("water_v", np.zeros_like(noise))):
            var = nc.createVariable(name, "f4", ("time", "lat", "lon"), zlib=True)
            var.units = "m/s"
            var[:] = values
    data = bytearray(path.read_bytes())
    middle = len(data) // 2  # noise hardly compresses, zeros do: this is inside water_u
    data[middle : middle + 2000] = bytes(2000)
    path.write_bytes(bytes(data))
    pattern = r"zip\.nc: reading water_u failed \(NetCDF: HDF error\): the file is damaged"
    with pytest.raises(OceanDataError, match=pattern):
        open_hycom(path)


# -- plausibility: packing and the speed bound --------------------------------------------------


def test_int16_without_scale_factor_is_refused(tmp_path):
    path = write_hycom(tmp_path / "raw.nc", scale_factor=None)  # 0.3 m/s would read as 300
    pattern = r"raw\.nc: water_u is stored as int16 without scale_factor"
    with pytest.raises(OceanDataError, match=pattern):
        open_hycom(path)


def test_overwritten_bytes_in_the_velocity_data(tmp_path):
    """2000 bytes of 0x55 over the first chunk of water_u: every value there is 21.845 m/s."""
    path = big_hycom(tmp_path / "overwritten.nc")
    data = bytearray(path.read_bytes())
    u, _, land = fields(np.zeros(1), 25.0 + 0.04 * np.arange(25), 270.0 + 0.04 * np.arange(25))
    first_chunk = np.where(land, np.int16(-30000), np.round(u / 0.001).astype("<i2")).tobytes()
    start = bytes(data).index(first_chunk)  # time 0, both depths, every lat and lon
    data[start : start + 2000] = b"\x55" * 2000
    path.write_bytes(bytes(data))
    pattern = (
        r"overwritten\.nc: water_u = 21\.8\d m/s at time 2022-04-01T00:00:00, lat 2\d\.\d{4}, "
        r"lon -(89|90)\.\d{4} gives a surface speed of 2\d\.\d+ m/s, above MAX_SURFACE_SPEED "
        r"= 5 m/s \(625 of 15000 points are\)"
    )
    with pytest.raises(OceanDataError, match=pattern):
        open_hycom(path)


def set_values(path, name, index, value):
    """Overwrite ``path``'s ``name``[index] (decoded units) in place."""
    with netCDF4.Dataset(path, "a") as nc:
        nc[name][index] = value


def test_implausible_speed_names_file_variable_and_place(tmp_path):
    path = write_copernicus(tmp_path / "fast.nc")
    set_values(path, "vo", (1, 0, 2, 3), 500.0)  # hour 1, surface, LAT[2], LON_GOM[3]
    pattern = (
        r"fast\.nc: vo = 500 m/s at time 2022-04-01T01:00:00, lat 25\.0800, lon -89\.8800 gives "
        r"a surface speed of 500 m/s, above MAX_SURFACE_SPEED = 5 m/s \(1 of 36 points are\)"
    )
    with pytest.raises(OceanDataError, match=pattern):
        open_copernicus(path)


@pytest.mark.parametrize(
    ("u", "v", "rejected"),
    [
        (3.5, 3.5, False),  # 4.95 m/s: fast but possible
        (3.6, 3.6, True),  # each component below the bound, the speed 5.09 m/s above it
        (-7.0, np.nan, True),  # a lone component where the other is missing
        (np.inf, 0.0, True),
    ],
)
def test_the_bound_is_on_the_speed(tmp_path, u, v, rejected):
    path = write_copernicus(tmp_path / f"speed{u}_{v}.nc")
    set_values(path, "uo", (2, 0, 1, 1), u)
    set_values(path, "vo", (2, 0, 1, 1), v)
    if rejected:
        with pytest.raises(OceanDataError, match=r"uo = .* lat 25\.0400, lon -89\.9600"):
            open_copernicus(path)
    else:
        ds = open_copernicus(path)
        assert float(ds["water_u"][2, 1, 1]) == pytest.approx(3.5)


# -- files that overlap in time -----------------------------------------------------------------


def test_identical_duplicate_time_stamps_are_merged(tmp_path):
    first = write_copernicus(tmp_path / "a.nc", hours=(0, 1, 2))
    second = write_copernicus(tmp_path / "b.nc", hours=(2, 3))  # hour 2 twice, same values
    ds = open_copernicus([second, first])
    check_canonical(ds, "copernicus", [0, 1, 2, 3], atol=1e-6)
    assert ds.attrs["files"] == "a.nc, b.nc"


def test_duplicate_time_stamps_with_different_values_are_refused(tmp_path):
    first = write_copernicus(tmp_path / "a.nc", hours=(0, 1, 2))
    second = write_copernicus(tmp_path / "b.nc", hours=(2, 3), offset=1.0)  # hour 2 twice
    pattern = (
        rf"b\.nc: time 2022-04-01T02:00:00 is also in {re.escape(str(first))} with different "
        r"values \(uo differs by up to 1 m/s; vo differs by up to 1 m/s\)"
    )
    with pytest.raises(OceanDataError, match=pattern):
        open_copernicus([second, first])


def test_the_first_differing_duplicate_is_named(tmp_path):
    first = write_hycom(tmp_path / "a.nc", hours=(0, 1, 2))
    second = write_hycom(tmp_path / "b.nc", hours=(1, 2, 3))  # hours 1 and 2 twice
    set_values(second, "water_v", (1, 0, 1, 1), 0.25)  # only hour 2 differs
    pattern = rf"b\.nc: time 2022-04-01T02:00:00 is also in {re.escape(str(first))}.*water_v"
    with pytest.raises(OceanDataError, match=pattern):
        open_hycom([first, second])


def test_duplicates_differing_in_land_are_refused(tmp_path):
    first = write_copernicus(tmp_path / "a.nc", hours=(0, 1))
    second = write_copernicus(tmp_path / "b.nc", hours=(1, 2))
    set_values(second, "uo", (0, 0, 2, 2), np.nan)
    with pytest.raises(OceanDataError, match=r"uo: 1 cells NaN in only one file"):
        open_copernicus([first, second])


# -- coordinates: NaN, and longitudes across the 180 degree meridian -----------------------------


@pytest.mark.parametrize(
    ("writer", "name", "index", "value"),
    [
        (write_hycom, "lat", 1, np.nan),
        (write_hycom, "lat", 2, 95.0),
        (write_hycom, "lon", 0, np.nan),
        (write_hycom, "time", 1, np.nan),
        (write_hycom, "depth", 0, np.nan),
        (write_copernicus, "longitude", 3, np.nan),
    ],
)
def test_invalid_coordinate_values_are_refused(tmp_path, writer, name, index, value):
    path = writer(tmp_path / f"coord_{name}{index}.nc")
    set_values(path, name, index, value)
    pattern = rf"coord_{name}{index}\.nc: coordinate {name} has 1 missing or invalid values"
    with pytest.raises(OceanDataError, match=pattern + rf" of \d+ \(first at index {index}"):
        (open_hycom if writer is write_hycom else open_copernicus)(path)


LON_180 = 179.76 + 0.04 * np.arange(13)  # 179.76 .. 180.24 degrees east
LAT_180 = 25.0 + 0.04 * np.arange(7)


def flow_180(hours, lat, lon):
    """(u, v) [m/s], linear in lat and in the continuous longitude (0..360) across 180."""
    lon = np.mod(lon, 360.0)
    u = 0.1 + 0.5 * (lon - 180.0) + 0.2 * (lat - 25.0) + 0.01 * hours
    return u, -0.3 + 0.1 * (lon - 180.0) - 0.05 * (lat - 25.0)


def write_across_180(path, lon):
    """A Copernicus-like float64 file (no depth) whose longitudes are stored as given."""
    hours = np.array([0.0, 1.0])
    h, la, lo = np.meshgrid(hours, LAT_180, lon, indexing="ij")
    since_1950 = (datetime(2022, 4, 1) - datetime(1950, 1, 1)).total_seconds() / 3600.0
    with netCDF4.Dataset(path, "w") as nc:
        for dim, values in (
            ("time", since_1950 + hours),
            ("latitude", LAT_180),
            ("longitude", lon),
        ):
            nc.createDimension(dim, len(values))
            nc.createVariable(dim, "f8", (dim,))[:] = values
        nc["time"].units = "hours since 1950-01-01"
        for name, values in zip(("uo", "vo"), flow_180(h, la, lo), strict=True):
            var = nc.createVariable(name, "f8", ("time", "latitude", "longitude"))
            var.units = "m s-1"
            var[:] = values
    return path


@pytest.mark.parametrize("stored", ["0..360", "-180..180"])
def test_data_across_180_read_continuously_and_project(tmp_path, stored):
    lon = LON_180 if stored == "0..360" else signed(LON_180)  # 179.96, -180.0, -179.96, ...
    ds = open_copernicus(write_across_180(tmp_path / "dateline.nc", lon))
    np.testing.assert_allclose(ds["lon"].values, LON_180, rtol=0, atol=1e-9)
    h, la, lo = np.meshgrid(hours_of(ds), ds["lat"].values, ds["lon"].values, indexing="ij")
    for name, truth in zip(("water_u", "water_v"), flow_180(h, la, lo), strict=True):
        np.testing.assert_allclose(ds[name].values, truth, rtol=0, atol=1e-12)

    frame = LocalFrame(180.0, 25.12)
    field = GridField.from_dataset(ds, frame)
    assert field.domain.x[0] < -15_000.0 and field.domain.x[1] > 15_000.0  # both sides of 180
    gx, gy = np.meshgrid(field.x, field.y)
    nodes = np.column_stack([gx.ravel(), gy.ravel()])
    nlon, nlat = frame.to_lonlat(nodes[:, 0], nodes[:, 1])
    t0 = float(to_posix_seconds(ds["time"].values[:1])[0])
    for hour in (0.0, 1.0):
        east, north = flow_180(hour, nlat, nlon)
        expected = np.column_stack(frame.vectors_to_frame(nlon, nlat, east, north))
        got = field.velocity(t0 + 3600.0 * hour, nodes)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


def test_a_global_longitude_axis_stays_in_minus_180_to_180(tmp_path):
    lon = np.arange(0.0, 360.0, 45.0)  # evenly spaced around the globe: no gap to cut at
    ds = open_hycom(write_hycom(tmp_path / "global.nc", lon=lon))
    np.testing.assert_array_equal(ds["lon"].values, np.arange(-180.0, 180.0, 45.0))
