"""The checks of every source the readers read, and the error they raise.

:class:`OceanDataError` names the file (and, where there is one, the variable and the place)
of what :func:`~safeswarm.ocean.sources.open_sources` refuses: a file the netCDF library
cannot open (:func:`_unreadable` says why) or a classic-format file truncated before its data
(:func:`_check_complete`), wrong units or packing and invalid coordinates
(:func:`check_source`), a surface speed above :data:`MAX_SURFACE_SPEED` (at once, or per
chunk as a lazy Dataset is read), grids that differ between files and a time stamp present
in two files with different values. The whole list is in :mod:`safeswarm.ocean.readers`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from safeswarm.errors import OceanDataError
from safeswarm.ocean.classic_format import CLASSIC_MAGIC, ClassicHeaderError, variable_ends

__all__ = ["MAX_SURFACE_SPEED", "METRES", "METRES_PER_SECOND", "OceanDataError", "check_source"]

#: Spellings of metres per second accepted on velocity variables (anything else is rejected).
METRES_PER_SECOND = frozenset({"m/s", "m s-1", "m.s-1", "meter second-1", "m sec-1"})
#: Spellings of metres accepted on sea surface height and on vertical coordinates.
METRES = frozenset({"m", "meter", "meters", "metre", "metres"})

#: Largest plausible surface current speed |(u, v)| [m/s]. The fastest ocean surface
#: currents (Gulf Stream, Kuroshio, Agulhas, the Loop Current) reach about 2.5-3 m/s, so a
#: speed above 5 m/s in a model or analysis file is damaged bytes or wrong packing (an int16
#: read without its scale_factor is a thousand times too large), never the ocean.
MAX_SURFACE_SPEED = 5.0

_HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"


class DatasetLabel(str):
    """How an in-memory source is named in messages and in ``files``."""

    @property
    def name(self) -> str:
        """The label itself (as ``Path.name`` is a file's name)."""
        return str(self)


#: What names a source in messages: its file, or the label of a Dataset given in memory.
SourceName = Path | DatasetLabel


def _unreadable(path: Path, err: Exception) -> str:
    """Why the netCDF library could not open ``path``: empty, not NetCDF, or damaged."""
    try:
        size = path.stat().st_size
        with path.open("rb") as fp:
            head = fp.read(8)
    except OSError as os_err:  # e.g. no permission to read it
        return f"{path}: cannot be read: {os_err}"
    if size == 0:
        return f"{path}: the file is empty (0 bytes), not a NetCDF file"
    if not (head[:4] in CLASSIC_MAGIC or head == _HDF5_MAGIC):
        return (
            f"{path}: not a NetCDF file (it starts with {head!r}; NetCDF files start with "
            f"b'CDF' or the HDF5 signature b'\\x89HDF'): {err}"
        )
    notes = "; ".join(note.splitlines()[0] for note in getattr(err, "__notes__", []) if note)
    detail = f"{err}{' (' + notes + ')' if notes else ''}"
    if isinstance(err, OSError):
        return f"{path}: cannot be read, the file is damaged or truncated ({size} bytes): {detail}"
    return f"{path}: cannot be decoded: {detail}"


def _check_complete(path: Path, names: list[str]) -> None:
    """Raise if a classic-format file ends before the data of one of ``names``."""
    try:
        ends = variable_ends(path)
    except ClassicHeaderError as err:
        raise OceanDataError(f"{path}: damaged classic-format header: {err}") from err
    if ends is None:  # HDF5-based: the HDF5 library detects truncation itself
        return
    size = path.stat().st_size
    short = sorted((ends[n], n) for n in names if ends.get(n, 0) > size)
    if short:
        raise OceanDataError(
            f"{path}: the file is truncated: {size} bytes, but its header places data of "
            f"{', '.join(n for _, n in short)} beyond that (up to byte {short[-1][0]}; an "
            f"interrupted download?)"
        )


def _check_variable(
    path: SourceName, var: xr.DataArray, units: frozenset[str], meaning: str
) -> None:
    """Raise unless ``var`` is in ``units`` and not stored as integers without scale_factor.

    ``units``: spellings of ``meaning``, e.g. "metres per second".
    """
    found = var.attrs.get("units")
    if found is None or str(found).strip() not in units:
        raise OceanDataError(
            f"{path}: {var.name} has units {found!r}; expected {meaning}, one of {sorted(units)}"
        )
    stored = np.dtype(var.encoding.get("dtype", var.dtype))
    if stored.kind in "iu" and "scale_factor" not in var.encoding:
        raise OceanDataError(
            f"{path}: {var.name} is stored as {stored} without scale_factor, so it would be "
            f"read in whole {meaning}; the packing attributes are missing (HYCOM packs int16 "
            f"with scale_factor 0.001, the sea-level L4 products int32 with 0.0001)"
        )


def _check_finite_coordinate(path: SourceName, name: str, values: np.ndarray, axis: str) -> None:
    """Raise if coordinate ``name`` holds NaN / NaT, or a latitude outside [-90, 90]."""
    values = np.asarray(values)
    bad = np.isnat(values) if np.issubdtype(values.dtype, np.datetime64) else ~np.isfinite(values)
    if axis == "lat":
        bad |= np.abs(np.where(bad, 0.0, values)) > 90.0
    if np.any(bad):
        index = int(np.flatnonzero(bad)[0])
        raise OceanDataError(
            f"{path}: coordinate {name} has {int(bad.sum())} missing or invalid values of "
            f"{values.size} (first at index {index}: {values[index]})"
        )


def _check_speed(path: SourceName, ds: xr.Dataset) -> None:
    """Raise if the surface speed |(u, v)| exceeds :data:`MAX_SURFACE_SPEED` anywhere.

    A component that is NaN where the other is not counts as 0, so a lone implausible
    component is caught too.
    """
    names = (ds["water_u"].attrs["file_name"], ds["water_v"].attrs["file_name"])
    axes = (ds["time"].values, ds["lat"].values, ds["lon"].values)
    message = _speed_problem(path, ds["water_u"].values, ds["water_v"].values, axes, names)
    if message is not None:
        raise OceanDataError(message)


def _speed_problem(
    path: SourceName,
    u: np.ndarray,
    v: np.ndarray,
    axes: tuple[np.ndarray, ...],
    names: tuple[str, str],
) -> str | None:
    """Why |(u, v)| exceeds :data:`MAX_SURFACE_SPEED`, or None.

    On (time, lat, lon) = ``axes``; ``names``: the file's names of u and v.
    """
    speed = np.hypot(np.nan_to_num(u, nan=0.0), np.nan_to_num(v, nan=0.0))
    too_fast = speed > MAX_SURFACE_SPEED
    if not np.any(too_fast):
        return None
    it, iy, ix = np.unravel_index(int(np.argmax(speed)), speed.shape)
    pu, pv = u[it, iy, ix], v[it, iy, ix]
    name, value = (
        (names[0], pu) if abs(np.nan_to_num(pu)) >= abs(np.nan_to_num(pv)) else (names[1], pv)
    )
    time, lat, lon = axes
    return (
        f"{path}: {name} = {value:.4g} m/s at time "
        f"{np.datetime_as_string(time[it], unit='s')}, "
        f"lat {lat[iy]:.4f}, lon {lon[ix]:.4f} gives a surface speed "
        f"of {speed[it, iy, ix]:.4g} m/s, above MAX_SURFACE_SPEED = {MAX_SURFACE_SPEED:g} m/s "
        f"({int(too_fast.sum())} of {speed.size} points are): the file is damaged or its "
        f"packing (scale_factor, add_offset) is wrong"
    )


def _speed_checked_lazily(path: SourceName, ds: xr.Dataset) -> xr.Dataset:
    """``ds`` with its speed checked on every chunk read.

    Its ``water_u``, ``water_v`` (dask) raise :class:`OceanDataError` when a chunk read holds a
    speed above :data:`MAX_SURFACE_SPEED` (:func:`_speed_problem` per chunk).
    """
    u, v = ds["water_u"].data, ds["water_v"].data
    names = (ds["water_u"].attrs["file_name"], ds["water_v"].attrs["file_name"])
    axes = (ds["time"].values, ds["lat"].values, ds["lon"].values)
    import dask.array as da

    out = ds.copy()
    for k, name in enumerate(("water_u", "water_v")):
        checked = da.map_blocks(_checked_block, u, v, k, path=path, axes=axes, names=names,
                                dtype=u.dtype, meta=np.empty((0, 0, 0), u.dtype))  # fmt: skip
        out[name] = (ds[name].dims, checked, ds[name].attrs)
    return out


def _checked_block(
    u: np.ndarray,
    v: np.ndarray,
    which: int,
    *,
    path: Path,
    axes: tuple[np.ndarray, ...],
    names: tuple[str, str],
    block_info: dict | None = None,
) -> np.ndarray:
    """Component ``which`` (0: u, 1: v) of one chunk, after :func:`_speed_problem` on it."""
    if block_info is not None:  # dask's call: the chunk's place in the whole array
        where = block_info[0]["array-location"]
        axes = tuple(a[lo:hi] for a, (lo, hi) in zip(axes, where, strict=True))
    message = _speed_problem(path, u, v, axes, names)
    if message is not None:
        raise OceanDataError(message)
    return (u, v)[which]


def _check_duplicates_agree(
    kept: list[tuple[SourceName, xr.Dataset]], path: SourceName, duplicates: xr.Dataset
) -> None:
    """Raise unless every time stamp of ``duplicates`` holds the same values in ``kept``.

    Values are equal when they are identical or both NaN. The first (earliest) differing
    time stamp is named, with the largest difference there.
    """
    for kept_path, earlier in kept:  # in time order, disjoint in time
        common = np.intersect1d(earlier["time"].values, duplicates["time"].values)
        if common.size == 0:
            continue
        a, b = earlier.sel(time=common), duplicates.sel(time=common)
        differs = np.zeros(common.size, dtype=bool)
        for name in ("water_u", "water_v"):
            x, y = a[name].values, b[name].values
            same = (x == y) | (np.isnan(x) & np.isnan(y))
            differs |= ~same.all(axis=(1, 2))
        if not np.any(differs):
            continue
        i = int(np.argmax(differs))
        details = []
        for name in ("water_u", "water_v"):
            x, y = a[name].values[i], b[name].values[i]
            one_nan = np.isnan(x) != np.isnan(y)
            both = ~np.isnan(x) & ~np.isnan(y)
            largest = float(np.max(np.abs(x - y)[both], initial=0.0))
            original = a[name].attrs.get("file_name", name)
            if np.any(one_nan):
                details.append(f"{original}: {int(one_nan.sum())} cells NaN in only one file")
            if largest > 0.0:
                details.append(f"{original} differs by up to {largest:.4g} m/s")
        raise OceanDataError(
            f"{path}: time {np.datetime_as_string(common[i], unit='s')} is also in {kept_path} "
            f"with different values ({'; '.join(details)}); refusing to choose one: remove "
            f"one of the files or the overlap (identical duplicate time stamps are merged)"
        )


def check_source(
    path: SourceName, raw: xr.Dataset, names: tuple[str, ...], dims: dict[str, str]
) -> None:
    """Raise if a file is truncated, has wrong units or packing, or impossible coordinates.

    Truncated before the data of ``names`` or their coordinates; a variable with the wrong units or
    packing (velocities m/s, a single height m); a coordinate holding NaN or impossible latitudes.
    """
    if isinstance(path, Path):
        _check_complete(path, [*names, *dims.values()])
    for name in names:
        if len(names) == 2:
            _check_variable(path, raw[name], METRES_PER_SECOND, "metres per second")
        else:
            _check_variable(path, raw[name], METRES, "metres")
    for canonical, name in dims.items():
        _check_finite_coordinate(path, name, raw[name].values, canonical)


def _check_same_grid(path_a: SourceName, a: xr.Dataset, path_b: SourceName, b: xr.Dataset) -> None:
    """Raise unless two files share the same lat and lon axes (to 1e-9 degree)."""
    for axis in ("lat", "lon"):
        x, y = a[axis].values, b[axis].values
        if x.shape != y.shape or not np.allclose(x, y, rtol=0.0, atol=1e-9):
            raise OceanDataError(
                f"{path_b}: {axis} grid differs from {path_a} ({y.size} values in "
                f"[{y.min():.6g}, {y.max():.6g}] vs {x.size} in [{x.min():.6g}, {x.max():.6g}])"
            )
