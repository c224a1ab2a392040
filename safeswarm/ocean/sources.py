"""Reading sources into the canonical lon/lat Dataset: the one path of every reader.

:func:`open_sources` reads each source (a file, or a Dataset opened already) as a reader's
:class:`Request` finds its variables (:class:`Found`), puts them on canonical names, dtypes
and coordinates, orders the sources by time and concatenates them; with ``lazy`` in chunks
of :data:`LAZY_CHUNKS`, read when a selection is loaded. The canonical Dataset, the lazy
path and what is refused are described in :mod:`safeswarm.ocean.readers`; the checks are
in :mod:`safeswarm.ocean.source_checks`.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import xarray as xr

from safeswarm.ocean.source_checks import (
    DatasetLabel,
    OceanDataError,
    SourceName,
    _check_duplicates_agree,
    _check_same_grid,
    _check_speed,
    _speed_checked_lazily,
    _unreadable,
)

__all__ = ["LAZY_CHUNKS", "Found", "Request", "Source", "open_sources"]

PathLike = str | os.PathLike[str]
#: A file, or a Dataset opened already (CF-decoded).
Source = PathLike | xr.Dataset

#: Chunk sizes of the lazy path (``lazy=True``) along the canonical dims: a day of hourly
#: steps and 128 x 128 nodes (5 degrees at 1/25 degree; 24 x 128 x 128 float64 = 3 MiB).
LAZY_CHUNKS = {"time": 24, "lat": 128, "lon": 128}

#: Errors the netCDF4 library and xarray's CF decoding raise on a file they cannot read:
#: OSError (not NetCDF, HDF5 errors at open), RuntimeError (HDF5 errors while reading data),
#: ValueError (undecodable attributes, e.g. time units), OverflowError (time values beyond
#: datetime64), IndexError (xarray's netCDF4 backend, on a read the library refuses, e.g. a
#: damaged record count).
_DECODE_ERRORS = (OSError, RuntimeError, ValueError, OverflowError, IndexError)


@dataclass(frozen=True)
class Found:
    """The variables of one source to read and where.

    A (u, v) pair read as stored, or one sea surface height (``names`` of length 1, read as ``eta``)
    from which ``derive(path, ds, name)`` gives the Dataset of ``water_u``, ``water_v``.
    """

    names: tuple[str, ...]
    dims: dict[str, str]  # canonical dimension -> the file's
    level: int | None  # index along dims["depth"], None without a depth axis
    attrs: dict[str, str | float]  # what was read, for the result's attrs
    derive: Callable[[SourceName, xr.Dataset, str], xr.Dataset] | None = None


class Request(Protocol):
    """What a reader asks of each source (:func:`open_sources`)."""

    @property
    def source(self) -> str:
        """The result's ``source`` attribute."""
        ...

    @property
    def opener(self) -> str:
        """The reader's name, for messages."""
        ...

    def find(self, path: SourceName, raw: xr.Dataset) -> Found:
        """The variables of ``raw`` (named ``path`` in messages) to read, checked."""
        ...


def open_sources(
    paths: Source | Sequence[Source], request: Request, *, lazy: bool = False
) -> xr.Dataset:
    """Read every source, order them by first time stamp, check the grids and concatenate.

    The one path of every reader: each source's variables are those ``request.find`` gives,
    read onto canonical names, dtypes and coordinates and checked as the module docstring
    says; the result is the canonical Dataset with attrs ``source`` (``request.source``),
    ``files`` and what was read. With ``lazy`` the data stay on disk (module docstring).
    """
    sources = [paths] if isinstance(paths, str | os.PathLike | xr.Dataset) else list(paths)
    if not sources:
        raise OceanDataError(f"{request.opener}: no files given")
    read: list[tuple[SourceName, xr.Dataset]] = []
    for k, source in enumerate(sources):
        if isinstance(source, xr.Dataset):
            label = DatasetLabel(f"<dataset {k}>")
            read.append((label, _canonical(label, source, request, lazy)))
        else:
            read.append((Path(source), _read_file(Path(source), request, lazy)))
    parts = sorted(read, key=lambda item: item[1]["time"].values[0])
    first_path, first = parts[0]
    kept = [(first_path, first)]
    for path, part in parts[1:]:
        _check_same_grid(first_path, first, path, part)
        if part.attrs != first.attrs:
            raise OceanDataError(
                f"{path}: holds {_describe(part.attrs)}, but {first_path} holds "
                f"{_describe(first.attrs)}; the files of one call must hold the same variables "
                f"at the same depth"
            )
        kept_times = np.concatenate([k["time"].values for _, k in kept])
        times = part["time"].values
        new = times > kept_times[-1]  # a suffix, since each file's time increases strictly
        if not np.all(np.isin(times[~new], kept_times)):
            raise OceanDataError(
                f"{path}: time range overlaps the earlier files with time stamps that are not "
                f"exact duplicates (last earlier time {kept_times[-1]}, first here {times[0]})"
            )
        if not np.all(new):
            _check_duplicates_agree(kept, path, part.isel(time=~new))
        if np.any(new):
            kept.append((path, part.isel(time=new)))
    what = dict(first.attrs)
    datasets = [k for _, k in kept]
    if len(datasets) > 1:
        ds = xr.concat(datasets, dim="time", join="exact", combine_attrs="drop")
    else:
        ds = first
    for name in ("water_u", "water_v"):
        ds[name].attrs = {"units": "m s-1"}
    ds.attrs = {
        "source": request.source,
        "files": ", ".join(path.name for path, _ in parts),
        **what,
    }
    return ds


def _describe(attrs: dict[str, str | float]) -> str:
    """What a source's attrs say was read, for messages."""
    if not attrs:
        return "the product's surface currents"
    return (
        f"{attrs['variables']} ({attrs['method']}) at depth {attrs['depth']:g} m "
        f"({attrs['depth_selection']})"
    )


def _read_file(path: Path, request: Request, lazy: bool = False) -> xr.Dataset:
    """Read the surface (u, v) of one file onto canonical names, dtypes and coordinates.

    With ``lazy`` the file stays open, in xarray's file cache, for the chunks read later.
    """
    if not path.is_file():
        what = "is not a regular file" if path.exists() else "file does not exist"
        raise OceanDataError(f"{path}: {what}")
    try:
        raw = xr.open_dataset(path, engine="netcdf4")
    except _DECODE_ERRORS as err:
        raise OceanDataError(_unreadable(path, err)) from err
    if lazy:
        return _canonical(path, raw, request, lazy)
    with raw:
        return _canonical(path, raw, request)


def _canonical(
    path: SourceName, raw: xr.Dataset, request: Request, lazy: bool = False
) -> xr.Dataset:
    """The (u, v) of one opened source on canonical names, dtypes and coordinates.

    Read or derived from sea surface height; ``path`` (a file, or the label of a Dataset) names it
    in messages. The result's attrs say what was read (empty for the named products). With ``lazy``
    the values are dask arrays in :data:`LAZY_CHUNKS` (a height in whole lon/lat slices, for its
    differences), checked for speed as each chunk is read.
    """
    found = request.find(path, raw)
    names, dims = found.names, found.dims
    ds = raw[list(names)]
    if found.level is not None:
        ds = ds.isel({dims["depth"]: found.level}, drop=True)
    targets = ("water_u", "water_v") if len(names) == 2 else ("eta",)
    rename = dict(zip(names, targets, strict=True))
    rename.update({dims[c]: c for c in ("time", "lat", "lon") if dims[c] != c})
    ds = ds.rename(rename).reset_coords(drop=True).transpose("time", "lat", "lon")
    if lazy:
        whole = found.derive is not None
        ds = ds.chunk({c: -1 if whole and c != "time" else n for c, n in LAZY_CHUNKS.items()})
    else:
        _load(path, ds, targets, names)
    if not np.issubdtype(ds["time"].dtype, np.datetime64):
        raise OceanDataError(f"{path}: time did not decode to datetimes (check its units)")
    times = ds["time"].values.astype("datetime64[ns]")
    if np.any(np.diff(times) <= np.timedelta64(0, "ns")):
        raise OceanDataError(f"{path}: time is not strictly increasing")
    lon = _continuous_longitudes(ds["lon"].values.astype(np.float64))
    ds = ds.assign_coords(time=times, lat=ds["lat"].values.astype(np.float64), lon=lon)
    ds = ds.sortby(["lat", "lon"])
    for axis in ("lat", "lon"):
        if np.any(np.diff(ds[axis].values) <= 0.0):
            raise OceanDataError(f"{path}: {axis} has repeated values (after wrapping lon)")
    ds = ds.astype(np.float64).drop_encoding()
    layer = f"at depth {found.attrs['depth']:g} m" if found.attrs else "in the surface layer"
    for name, original in zip(targets, names, strict=True):
        if not lazy and bool(ds[name].isnull().all()):
            raise OceanDataError(f"{path}: {original} is all NaN {layer}")
        ds[name].attrs = {"file_name": original}  # for messages; replaced in open_sources
    if found.derive is not None:
        ds = found.derive(path, ds, names[0])
    if lazy:
        ds = _speed_checked_lazily(path, ds)
    else:
        _check_speed(path, ds)
    ds["lat"].attrs = {"units": "degrees_north", "standard_name": "latitude"}
    ds["lon"].attrs = {"units": "degrees_east", "standard_name": "longitude"}
    ds.attrs = dict(found.attrs)
    return ds


def _load(
    path: SourceName, ds: xr.Dataset, targets: tuple[str, ...], names: tuple[str, ...]
) -> None:
    """Read the variables ``targets`` (the file's ``names``) of ``ds`` into memory."""
    for name, original in zip(targets, names, strict=True):
        try:
            ds[name].load()
        except _DECODE_ERRORS as err:
            what = (
                f"the file is damaged or truncated ({path.stat().st_size} bytes)"
                if isinstance(path, Path)
                else "the data are damaged or truncated"
            )
            raise OceanDataError(f"{path}: reading {original} failed ({err}): {what}") from err


def _continuous_longitudes(lon: np.ndarray) -> np.ndarray:
    """Longitudes [deg east] on the 360 degree circle, cut where the data are not.

    The values are first wrapped to [-180, 180). If the largest gap between neighbouring
    longitudes around the circle is not the one across 180 and is more than twice every
    other gap, the data cross the 180 degree meridian: the points west of that gap are
    moved up by 360, so that the sorted axis runs continuously through 180 (e.g. 179.9,
    180.0, 180.1 rather than -180.0, -179.9, ..., 179.9 with a 359.8 degree hole).

    Parameters
    ----------
    lon
        Longitudes in any convention ([-180, 180), [0, 360), ...), any order.

    Returns
    -------
    numpy.ndarray
        The same points in the same order, in [-180, 180) or, across 180, in [-180, 540).
    """
    signed = (np.asarray(lon, dtype=np.float64) + 180.0) % 360.0 - 180.0
    s = np.sort(signed)
    if s.size < 2:
        return signed
    gaps = np.append(np.diff(s), s[0] + 360.0 - s[-1])  # the last one crosses 180
    k = int(np.argmax(gaps))
    if k == gaps.size - 1 or gaps[k] <= 2.0 * np.max(np.delete(gaps, k)):
        return signed
    return np.where(signed <= s[k], signed + 360.0, signed)
