"""The HYCOM and Copernicus products of the synthetic Gulf: their grids, layouts and encodings.

The hindcast imitates HYCOM GOMu0.04 expt_90.1m000 (hourly, 1/25 degree nodes
lon = -98 + k/25, lat = 18.09 + k/25, water_u/water_v on (time, depth, lat, lon), one depth
0 m, stored as int16 with scale_factor 0.001 and _FillValue -30000, time in hours since
2000-01-01). The forecast imitates Copernicus Marine GLOBAL_ANALYSISFORECAST_PHY_001_024
(hourly, the global 1/12 degree nodes lon = -180 + k/12, lat = -80 + k/12, uo/vo float32 on
(time, depth, latitude, longitude) with NaN on land, time in hours since 1950-01-01, CF
``axis`` attributes). Files written by :func:`to_hycom_netcdf` and
:func:`to_copernicus_netcdf` are read by ``open_hycom`` and ``open_copernicus`` like the real
ones. :func:`stored_hycom` and :func:`stored_copernicus` give, without a file, the Dataset
that ``xarray.open_dataset`` reads back from those files (the same CF encoding, int16 packing
included, applied and decoded in memory; equal to the file's values bit for bit), for the
readers to take as an opened source: studies pay no NetCDF round trip per mission.
"""

from __future__ import annotations

import datetime
import os
from pathlib import Path

import numpy as np
import xarray as xr

__all__ = [
    "COPERNICUS_DEPTH",
    "COPERNICUS_GRID",
    "GOM_EXTENT",
    "HYCOM_GRID",
    "MAX_LEAD",
    "as_time",
    "check_bounds",
    "check_issue_time",
    "copernicus_dataset",
    "forecast_times",
    "grid_axis",
    "hindcast_times",
    "hycom_dataset",
    "stored_copernicus",
    "stored_hycom",
    "to_copernicus_netcdf",
    "to_hycom_netcdf",
]

#: GOMu0.04 extent (lon_min, lon_max, lat_min, lat_max) [deg].
GOM_EXTENT = (-98.0, -76.4, 18.09, 31.97)
#: Grid origins and spacing [deg]: HYCOM GOMu0.04 (1/25) and Copernicus global (1/12).
HYCOM_GRID = (-98.0, 18.09, 1.0 / 25.0)
COPERNICUS_GRID = (-180.0, -80.0, 1.0 / 12.0)
COPERNICUS_DEPTH = 0.494025  # [m], the product's first level
MAX_LEAD = np.timedelta64(10, "D")  # the Copernicus forecast horizon


HOUR = np.timedelta64(1, "h")


def as_time(value, name: str) -> np.datetime64:
    """A UTC time (datetime64, ISO string or datetime) as datetime64[s]; ValueError if not."""
    try:
        t = np.datetime64(value, "s")
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name}: cannot read {value!r} as a UTC time") from err
    if np.isnat(t):
        raise ValueError(f"{name}: got NaT")
    return t


def hindcast_times(start, end) -> np.ndarray:
    """The hourly steps covering [start, end], as datetime64[ns]."""
    t0, t1 = as_time(start, "start"), as_time(end, "end")
    if t1 < t0:
        raise ValueError(f"hindcast: end {t1} comes before start {t0}")
    first, last = t0.astype("datetime64[h]"), t1.astype("datetime64[h]")
    last = last if last == t1 else last + HOUR
    return np.arange(first, last + HOUR, HOUR).astype("datetime64[ns]")


def check_issue_time(issue_time) -> np.datetime64:
    """A forecast issue time: daily at 12:00 UTC, else ValueError."""
    issue = as_time(issue_time, "issue_time")
    if issue - issue.astype("datetime64[D]") != np.timedelta64(12, "h"):
        raise ValueError(f"issue_time: forecasts are issued daily at 12:00 UTC, got {issue}")
    return issue


def forecast_times(issue: np.datetime64, lead) -> np.ndarray:
    """Hourly steps from ``issue`` covering [issue, issue + lead].

    Lead in (0, ``MAX_LEAD``] given as numpy.timedelta64 or datetime.timedelta.
    """
    if isinstance(lead, datetime.timedelta):
        lead = np.timedelta64(lead)
    if not isinstance(lead, np.timedelta64):
        raise ValueError(f"lead: expected numpy.timedelta64 or datetime.timedelta, got {lead!r}")
    if not np.timedelta64(0, "s") < lead <= MAX_LEAD:
        raise ValueError(f"lead: must lie in (0, 10 days], got {lead}")
    steps = -(-lead // HOUR)  # whole hours, rounded up
    return (issue + np.arange(int(steps) + 1) * HOUR).astype("datetime64[ns]")


def grid_axis(
    origin: float, step: float, lo: float, hi: float, ext: tuple[float, float]
) -> np.ndarray:
    """Nodes origin + k step covering [lo, hi] (the smallest such run), clipped to ``ext``."""
    first = int(np.ceil((ext[0] - origin) / step - 1e-9))
    last = int(np.floor((ext[1] - origin) / step + 1e-9))
    k0 = max(first, int(np.floor((lo - origin) / step + 1e-9)))
    k1 = min(last, int(np.ceil((hi - origin) / step - 1e-9)))
    return np.round(origin + step * np.arange(k0, k1 + 1), 10)


def check_bounds(bounds) -> tuple[float, float, float, float]:
    """(lon_min, lon_max, lat_min, lat_max) as floats, ordered and inside ``GOM_EXTENT``."""
    try:
        lon0, lon1, lat0, lat1 = (float(b) for b in bounds)
    except (TypeError, ValueError) as err:
        raise ValueError(
            f"bounds: expected (lon_min, lon_max, lat_min, lat_max), got {bounds!r}"
        ) from err
    if not (lon0 < lon1 and lat0 < lat1):
        raise ValueError(f"bounds: need lon_min < lon_max and lat_min < lat_max, got {bounds!r}")
    e = GOM_EXTENT
    if lon0 < e[0] - 1e-9 or lon1 > e[1] + 1e-9 or lat0 < e[2] - 1e-9 or lat1 > e[3] + 1e-9:
        raise ValueError(
            f"bounds {bounds!r} reach outside the GOMu0.04 extent lon [{e[0]}, {e[1]}], "
            f"lat [{e[2]}, {e[3]}]"
        )
    return lon0, lon1, lat0, lat1


def _product(times, lon, lat, u, v, names, dims, depth, units, attrs, layout) -> xr.Dataset:
    """(u, v) on (time, depth, lat, lon) with CF-1.8 attributes, under the product's names."""
    full = ("time", "depth", *dims)
    std = ("eastward_sea_water_velocity", "northward_sea_water_velocity")
    data = {
        name: (full, values[:, None], {"units": units, "standard_name": s})
        for name, values, s in zip(names, (u, v), std, strict=True)
    }
    lat_attrs = {"units": "degrees_north", "standard_name": "latitude", "axis": "Y"}
    lon_attrs = {"units": "degrees_east", "standard_name": "longitude", "axis": "X"}
    depth_attrs = {
        "units": "m",
        "standard_name": "depth",
        "long_name": "depth",
        "positive": "down",
        "axis": "Z",
    }
    coords = {
        "time": ("time", times, {"standard_name": "time", "axis": "T"}),
        "depth": ("depth", [depth], depth_attrs),
        dims[0]: (dims[0], lat, lat_attrs),
        dims[1]: (dims[1], lon, lon_attrs),
    }
    history = f"surface currents of safeswarm.ocean.SyntheticGulf in the layout of {layout}"
    return xr.Dataset(
        data, coords=coords, attrs={"Conventions": "CF-1.8", **attrs, "history": history}
    )


def hycom_dataset(times, lon, lat, u, v, attrs: dict) -> xr.Dataset:
    """HYCOM layout: water_u, water_v [m/s] on (time, depth=[0 m], lat, lon), float64."""
    names, dims = ("water_u", "water_v"), ("lat", "lon")
    layout = "HYCOM GOMu0.04 expt_90.1m000"
    return _product(times, lon, lat, u, v, names, dims, 0.0, "m/s", attrs, layout)


def copernicus_dataset(times, lon, lat, u, v, attrs: dict) -> xr.Dataset:
    """Copernicus layout: uo, vo [m s-1] float32 on (time, depth, latitude, longitude)."""
    u, v = np.asarray(u, np.float32), np.asarray(v, np.float32)
    names, dims = ("uo", "vo"), ("latitude", "longitude")
    layout = "Copernicus Marine GLOBAL_ANALYSISFORECAST_PHY_001_024"
    return _product(times, lon, lat, u, v, names, dims, COPERNICUS_DEPTH, "m s-1", attrs, layout)


def _check_product(ds: xr.Dataset, names: tuple[str, str], what: str) -> None:
    missing = [n for n in names if n not in ds.data_vars]
    if missing:
        raise ValueError(f"{what}: dataset lacks {missing} (has {list(ds.data_vars)})")


def _hycom_encoding() -> dict:
    packed = {"dtype": "int16", "scale_factor": 0.001, "add_offset": 0.0, "_FillValue": -30000}
    time = {"units": "hours since 2000-01-01 00:00:00", "calendar": "gregorian", "dtype": "f8"}
    return {"water_u": packed, "water_v": dict(packed), **_coordinates(time, ("lat", "lon"))}


def _copernicus_encoding() -> dict:
    values = {"dtype": "float32", "_FillValue": np.float32(np.nan)}
    time = {"units": "hours since 1950-01-01 00:00:00", "calendar": "gregorian", "dtype": "f8"}
    return {"uo": values, "vo": dict(values), **_coordinates(time, ("latitude", "longitude"))}


def _coordinates(time: dict, horizontal: tuple[str, str]) -> dict:
    """Encodings of the coordinates: ``time`` as given; none has a _FillValue (CF 2.5.1)."""
    return {
        "time": {**time, "_FillValue": None},
        **{name: {"_FillValue": None} for name in ("depth", *horizontal)},
    }


def _check_packable(ds: xr.Dataset, what: str) -> None:
    """Raise unless ``ds`` has water_u, water_v within the int16 packing range."""
    names = ("water_u", "water_v")
    _check_product(ds, names, what)
    for name in names:
        if float(np.nanmax(np.abs(ds[name].values), initial=0.0)) >= 32.767:
            raise ValueError(f"{what}: {name} exceeds the int16 packing range")


def _stored(ds: xr.Dataset, encoding: dict) -> xr.Dataset:
    """``ds`` CF-encoded with ``encoding`` and decoded again, in memory.

    With xarray's coders, those of ``to_netcdf`` and ``open_dataset``.
    """
    ds = ds.copy()
    for name, enc in encoding.items():
        ds[name].encoding = dict(enc)
    variables, attrs = xr.conventions.cf_encoder(dict(ds.variables), dict(ds.attrs))
    return xr.decode_cf(xr.Dataset(variables, attrs=attrs))


def stored_hycom(ds: xr.Dataset) -> xr.Dataset:
    """The Dataset read back from :func:`to_hycom_netcdf`'s file, without the file.

    water_u, water_v rounded to the int16 packing (multiples of 0.001 m/s, NaN where the
    fill value is) and decoded as ``open_dataset`` decodes them; time through its units.
    """
    _check_packable(ds, "stored_hycom")
    return _stored(ds, _hycom_encoding())


def stored_copernicus(ds: xr.Dataset) -> xr.Dataset:
    """The Dataset read back from :func:`to_copernicus_netcdf`'s file, without the file."""
    _check_product(ds, ("uo", "vo"), "stored_copernicus")
    return _stored(ds, _copernicus_encoding())


def to_hycom_netcdf(ds: xr.Dataset, path: str | os.PathLike[str]) -> Path:
    """Write a :meth:`SyntheticGulf.hindcast` Dataset as HYCOM does.

    water_u, water_v as int16 with scale_factor 0.001, add_offset 0, _FillValue -30000 (land);
    time as float64 "hours since 2000-01-01 00:00:00". Speeds must stay below 32.767 m/s.
    """
    _check_packable(ds, "to_hycom_netcdf")
    path = Path(path)
    ds.to_netcdf(path, engine="netcdf4", encoding=_hycom_encoding())
    return path


def to_copernicus_netcdf(ds: xr.Dataset, path: str | os.PathLike[str]) -> Path:
    """Write a :meth:`SyntheticGulf.forecast` Dataset as Copernicus Marine does.

    uo, vo as float32 with NaN on land (_FillValue NaN); time as float64 "hours since
    1950-01-01 00:00:00"; coordinates carry their CF ``axis`` attributes.
    """
    _check_product(ds, ("uo", "vo"), "to_copernicus_netcdf")
    path = Path(path)
    ds.to_netcdf(path, engine="netcdf4", encoding=_copernicus_encoding())
    return path
