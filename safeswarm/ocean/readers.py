"""Readers for HYCOM and Copernicus Marine surface currents into one canonical Dataset.

Both readers return the *canonical lon/lat Dataset*, the only form in which gridded ocean
data enters the package (``GridField.from_dataset`` projects it onto metres):

- data variables ``water_u``, ``water_v``: float64 [m/s] (attrs ``units="m s-1"``) on dims
  exactly ``("time", "lat", "lon")``; surface layer only; land and missing values are NaN;
- coords ``time`` (datetime64[ns], UTC, strictly increasing), ``lat`` (degrees north,
  increasing) and ``lon`` (degrees east in [-180, 180), increasing);
- attrs ``source`` (``"hycom"`` or ``"copernicus"``) and ``files`` (file names, ", "-joined,
  in time order).

Files are decoded with xarray's CF decoding (scale_factor, add_offset, _FillValue, time
units). Anything unexpected (missing file, variables, units, layout, all-NaN field, time that
does not increase, grids that differ between files) raises :class:`OceanDataError` naming the
file; nothing is converted or guessed silently.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

__all__ = ["OceanDataError", "open_copernicus", "open_hycom"]

PathLike = str | os.PathLike[str]

#: Spellings of metres per second accepted on velocity variables (anything else is rejected).
METRES_PER_SECOND = frozenset({"m/s", "m s-1", "m.s-1", "meter second-1", "m sec-1"})

#: Recognised names of each canonical dimension; depth is optional.
_DIM_NAMES = {
    "time": ("time",),
    "depth": ("depth",),
    "lat": ("lat", "latitude"),
    "lon": ("lon", "longitude"),
}


class OceanDataError(ValueError):
    """An ocean data file is missing, malformed, or inconsistent with the others."""


@dataclass(frozen=True)
class _Product:
    """A data product: its name and the (u, v) variable pairs it may store."""

    source: str
    velocity_pairs: tuple[tuple[str, str], ...]


_HYCOM = _Product("hycom", (("water_u", "water_v"),))
_COPERNICUS = _Product("copernicus", (("uo", "vo"), ("utotal", "vtotal")))


def open_hycom(paths: PathLike | Sequence[PathLike]) -> xr.Dataset:
    """Open HYCOM (GOMu0.04 expt_90.1m000) files as the canonical lon/lat Dataset.

    Parameters
    ----------
    paths
        One NetCDF file or a sequence of them (concatenated along time). Each holds
        ``water_u``, ``water_v`` on (time, depth, lat, lon), stored as short with
        scale_factor 0.001 and _FillValue -30000; lon may be in [0, 360).

    Returns
    -------
    xarray.Dataset
        ``water_u``, ``water_v`` [m/s] of the shallowest layer on (time, lat, lon).

    Raises
    ------
    OceanDataError
        If a file is missing or malformed, or the files do not fit together.
    """
    return _open(paths, _HYCOM)


def open_copernicus(paths: PathLike | Sequence[PathLike]) -> xr.Dataset:
    """Open Copernicus Marine GLOBAL_ANALYSISFORECAST_PHY_001_024 files as the canonical Dataset.

    Parameters
    ----------
    paths
        One NetCDF file or a sequence of them (concatenated along time). Each holds ``uo``,
        ``vo`` (or, for the merged-uv product, ``utotal``, ``vtotal``) on
        (time, depth, latitude, longitude), float32 with NaN on land.

    Returns the same canonical Dataset and raises the same errors as :func:`open_hycom`.
    """
    return _open(paths, _COPERNICUS)


def _open(paths: PathLike | Sequence[PathLike], product: _Product) -> xr.Dataset:
    """Read every file, order them by first time stamp, check the grids and concatenate."""
    files = [Path(paths)] if isinstance(paths, str | os.PathLike) else [Path(p) for p in paths]
    if not files:
        raise OceanDataError(f"open_{product.source}: no files given")
    parts = sorted(
        ((path, _read_file(path, product)) for path in files),
        key=lambda item: item[1]["time"].values[0],
    )
    first_path, first = parts[0]
    kept = [first]
    for path, part in parts[1:]:
        _check_same_grid(first_path, first, path, part)
        kept_times = np.concatenate([k["time"].values for k in kept])
        times = part["time"].values
        new = times > kept_times[-1]  # a suffix, since each file's time increases strictly
        if not np.all(np.isin(times[~new], kept_times)):
            raise OceanDataError(
                f"{path}: time range overlaps the earlier files with time stamps that are not "
                f"exact duplicates (last earlier time {kept_times[-1]}, first here {times[0]})"
            )
        if np.any(new):
            kept.append(part.isel(time=new))
    ds = xr.concat(kept, dim="time", join="exact", combine_attrs="drop") if len(kept) > 1 else first
    for name in ("water_u", "water_v"):
        ds[name].attrs = {"units": "m s-1"}
    ds.attrs = {"source": product.source, "files": ", ".join(path.name for path, _ in parts)}
    return ds


def _read_file(path: Path, product: _Product) -> xr.Dataset:
    """Read the surface (u, v) of one file onto canonical names, dtypes and coordinates."""
    if not path.is_file():
        raise OceanDataError(f"{path}: file does not exist")
    with xr.open_dataset(path, engine="netcdf4") as raw:
        u_name, v_name = _velocity_names(path, raw, product)
        dims = _dim_map(path, raw, u_name, v_name)
        for name in (u_name, v_name):
            units = raw[name].attrs.get("units")
            if units is None or str(units).strip() not in METRES_PER_SECOND:
                raise OceanDataError(
                    f"{path}: {name} has units {units!r}; expected metres per second, one of "
                    f"{sorted(METRES_PER_SECOND)}"
                )
        ds = raw[[u_name, v_name]]
        if "depth" in dims:
            depth = raw[dims["depth"]]
            up = str(depth.attrs.get("positive", "down")).lower() == "up"
            surface = int(np.argmax(depth.values) if up else np.argmin(depth.values))
            ds = ds.isel({dims["depth"]: surface}, drop=True)
        rename = {u_name: "water_u", v_name: "water_v"}
        rename.update({dims[c]: c for c in ("time", "lat", "lon") if dims[c] != c})
        ds = ds.rename(rename).reset_coords(drop=True).transpose("time", "lat", "lon").load()
    if not np.issubdtype(ds["time"].dtype, np.datetime64):
        raise OceanDataError(f"{path}: time did not decode to datetimes (check its units)")
    times = ds["time"].values.astype("datetime64[ns]")
    if np.any(np.diff(times) <= np.timedelta64(0, "ns")):
        raise OceanDataError(f"{path}: time is not strictly increasing")
    lon = (ds["lon"].values.astype(np.float64) + 180.0) % 360.0 - 180.0
    ds = ds.assign_coords(time=times, lat=ds["lat"].values.astype(np.float64), lon=lon)
    ds = ds.sortby(["lat", "lon"])
    for axis in ("lat", "lon"):
        if np.any(np.diff(ds[axis].values) <= 0.0):
            raise OceanDataError(f"{path}: {axis} has repeated values (after wrapping lon)")
    ds = ds.astype(np.float64).drop_encoding()
    for name, original in (("water_u", u_name), ("water_v", v_name)):
        if bool(ds[name].isnull().all()):
            raise OceanDataError(f"{path}: {original} is all NaN in the surface layer")
    ds["lat"].attrs = {"units": "degrees_north", "standard_name": "latitude"}
    ds["lon"].attrs = {"units": "degrees_east", "standard_name": "longitude"}
    return ds


def _velocity_names(path: Path, raw: xr.Dataset, product: _Product) -> tuple[str, str]:
    """The one (u, v) pair of ``product`` present in ``raw``."""
    present = [pair for pair in product.velocity_pairs if all(n in raw.data_vars for n in pair)]
    expected = " or ".join("/".join(pair) for pair in product.velocity_pairs)
    if len(present) != 1:
        problem = "missing" if not present else "ambiguous (several pairs present)"
        raise OceanDataError(
            f"{path}: velocity variables {problem}: expected {expected}; the file has "
            f"variables {', '.join(map(str, raw.variables)) or 'none'}"
        )
    return present[0]


def _dim_map(path: Path, raw: xr.Dataset, u_name: str, v_name: str) -> dict[str, str]:
    """Map canonical dimension names to the file's, checking the velocity layout."""
    file_dims = raw[u_name].dims
    if raw[v_name].dims != file_dims:
        raise OceanDataError(f"{path}: {u_name} has dims {file_dims}, {v_name} {raw[v_name].dims}")
    layout_error = OceanDataError(
        f"{path}: unknown dimension layout {file_dims} of {u_name}; expected time, optional "
        f"depth, lat/latitude and lon/longitude, each with a coordinate variable"
    )
    found: dict[str, str] = {}
    for dim in file_dims:
        canonical = next((c for c, names in _DIM_NAMES.items() if dim in names), None)
        if canonical is None or canonical in found or dim not in raw.coords:
            raise layout_error
        found[canonical] = str(dim)
    if not {"time", "lat", "lon"} <= found.keys():
        raise layout_error
    return found


def _check_same_grid(path_a: Path, a: xr.Dataset, path_b: Path, b: xr.Dataset) -> None:
    """Raise unless two files share the same lat and lon axes (to 1e-9 degree)."""
    for axis in ("lat", "lon"):
        x, y = a[axis].values, b[axis].values
        if x.shape != y.shape or not np.allclose(x, y, rtol=0.0, atol=1e-9):
            raise OceanDataError(
                f"{path_b}: {axis} grid differs from {path_a} ({y.size} values in "
                f"[{y.min():.6g}, {y.max():.6g}] vs {x.size} in [{x.min():.6g}, {x.max():.6g}])"
            )
