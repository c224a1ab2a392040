"""The data of the file world: file patterns, forecast issue times, lazy regions of a season.

- :func:`expand`: the files a list of glob patterns names (each pattern must match);
- :func:`issue_times`: the issue time of each forecast file, from its metadata (a coordinate or
  variable with CF ``standard_name = "forecast_reference_time"``, or the global attribute
  ``forecast_reference_time`` in ISO 8601) or from the spec's table ``file -> issue time``;
- :func:`open_lazily`: the files as one lazy canonical Dataset
  (:func:`~safeswarm.ocean.open_currents` with ``lazy=True``), opened once per process;
- the regions of such a Dataset are read with :func:`~safeswarm.ocean.regions.read_region` (the
  reader the synthetic Gulf's store shares);
- :class:`FileHindcast`: a season of hindcast files as a
  :class:`~safeswarm.experiment.hindcasts.HindcastSource` (exact lon/lat interpolation,
  :meth:`GridField.from_dataset`'s default; mission points in the sampling box, on water).
"""

from __future__ import annotations

import datetime
import functools
import glob
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from safeswarm.errors import StudyError
from safeswarm.geo import LocalFrame
from safeswarm.ocean.base import CurrentField
from safeswarm.ocean.cf_currents import open_currents
from safeswarm.ocean.gridded import GridField
from safeswarm.ocean.readers import OceanDataError
from safeswarm.ocean.regions import extent_of, read_region
from safeswarm.ocean.sources import _DECODE_ERRORS

__all__ = ["FileHindcast", "expand", "issue_times", "open_lazily"]

Box = tuple[float, float, float, float]
#: CF standard name (and attribute name) of a forecast's issue time.
FORECAST_REFERENCE_TIME = "forecast_reference_time"


def expand(patterns: Sequence[str], key: str) -> tuple[Path, ...]:
    """The files matched by the glob ``patterns`` (``**`` recursive), sorted, each once.

    Raises :class:`StudyError` naming ``key`` (the spec option) for an empty list or a
    pattern that matches no file.
    """
    if not patterns:
        raise StudyError(f"{key}: give at least one file or glob pattern")
    found: set[Path] = set()
    for pattern in patterns:
        matches = [Path(p) for p in glob.glob(str(Path(pattern).expanduser()), recursive=True)]
        files = [p for p in matches if p.is_file()]
        if not files:
            raise StudyError(f"{key}: {pattern!r} matches no file")
        found.update(p.resolve() for p in files)
    return tuple(sorted(found))


def _utc(text: str, where: str) -> np.datetime64:
    """An ISO 8601 time (a zone offset or "Z" is converted to UTC; none means UTC)."""
    try:
        when = datetime.datetime.fromisoformat(str(text).strip())
    except ValueError as err:
        raise StudyError(f"{where}: {text!r} is not an ISO 8601 time") from err
    if when.tzinfo is not None:
        when = when.astimezone(datetime.UTC).replace(tzinfo=None)
    return np.datetime64(when, "s")


def _metadata_issue_time(path: Path) -> np.datetime64 | None:
    """The issue time a forecast file states, or None if it states none."""
    try:
        with xr.open_dataset(path, engine="netcdf4") as ds:
            marked = {
                str(name): np.unique(np.asarray(ds[name].values).ravel())
                for name in ds.variables
                if ds[name].attrs.get("standard_name") == FORECAST_REFERENCE_TIME
            }
            attribute = ds.attrs.get(FORECAST_REFERENCE_TIME)
    except _DECODE_ERRORS as err:
        raise OceanDataError(f"{path}: cannot be read for its issue time: {err}") from err
    if len(marked) > 1:
        raise StudyError(
            f"{path}: several variables ({', '.join(marked)}) are {FORECAST_REFERENCE_TIME}"
        )
    for name, values in marked.items():
        if values.size != 1 or not np.issubdtype(values.dtype, np.datetime64):
            raise StudyError(
                f"{path}: {name} ({FORECAST_REFERENCE_TIME}) must hold one time, got {values!r}"
            )
        return values[0].astype("datetime64[s]")
    if attribute is not None:
        return _utc(attribute, f"{path}: global attribute {FORECAST_REFERENCE_TIME}")
    return None


def _matches(key: str, path: Path) -> bool:
    """Whether a spec's file ``key`` (a file name, or a path) names ``path``."""
    if Path(key).name == key:
        return path.name == key
    return Path(key).expanduser().resolve() == path


def issue_times(
    paths: Sequence[Path], given: Mapping[str, str], key: str
) -> dict[np.datetime64, tuple[Path, ...]]:
    """Issue time (datetime64[s], UTC) -> the forecast files issued then.

    A file's issue time is the one its metadata state (module docstring), else the one
    ``given`` (the spec's table ``key``: a file name or path -> ISO 8601 time) gives it; a
    file with both must agree. :class:`StudyError` for a file with neither, a table entry
    that names no file, or a file that two entries name.
    """
    used: set[str] = set()
    issues: dict[np.datetime64, list[Path]] = {}
    for path in paths:
        entries = [name for name in given if _matches(name, path)]
        if len(entries) > 1:
            raise StudyError(f"{key}: {path} is named by several entries {entries}")
        stated = _metadata_issue_time(path)
        table = _utc(given[entries[0]], f"{key}[{entries[0]!r}]") if entries else None
        used.update(entries)
        if stated is not None and table is not None and stated != table:
            raise StudyError(
                f"{path}: states forecast_reference_time {stated}, but {key} gives {table}"
            )
        issue = stated if stated is not None else table
        if issue is None:
            raise StudyError(
                f"{path}: no issue time: the file has no forecast_reference_time (a coordinate "
                f"or variable with that standard_name, or a global attribute) and {key} does "
                f"not name it"
            )
        issues.setdefault(issue, []).append(path)
    unknown = sorted(set(given) - used)
    if unknown:
        raise StudyError(f"{key}: {unknown} name none of the forecast files")
    return {t: tuple(issues[t]) for t in sorted(issues)}


@functools.lru_cache(maxsize=64)
def open_lazily(paths: tuple[Path, ...]) -> xr.Dataset:
    """The files as one lazy canonical Dataset (``open_currents(..., lazy=True)``).

    Opened once per process and set of files (reading stays lazy: nothing is held but metadata).
    """
    return open_currents(list(paths), lazy=True)


@dataclass(frozen=True)
class FileHindcast:
    """A season of hindcast files as a :class:`~safeswarm.experiment.hindcasts.HindcastSource`.

    Attributes
    ----------
    data : xarray.Dataset
        The lazy canonical Dataset of the files (:func:`open_lazily`).
    box : (lon_min, lon_max, lat_min, lat_max)
        The sampling box [deg]: targets and vessels lie in it, on water.
    """

    data: xr.Dataset
    box: Box

    @property
    def extent(self) -> Box:
        """The data's (lon_min, lon_max, lat_min, lat_max) [deg]."""
        return extent_of(self.data)

    def field(
        self, frame: LocalFrame, bounds: Box, start: np.datetime64, end: np.datetime64
    ) -> CurrentField:
        """The hindcast over ``bounds`` and [start, end] (:func:`read_region`).

        Interpolated on its own lon/lat nodes (:meth:`GridField.from_dataset`'s default, exact).
        """
        return GridField.from_dataset(read_region(self.data, bounds, start, end), frame)

    @functools.cached_property
    def _water(self) -> xr.DataArray:
        """Water (True) at the nodes covering the box, from the first time step."""
        t0 = self.data["time"].values[0]
        u = read_region(self.data, self.box, t0, t0)["water_u"].isel(time=0)
        return u.notnull()

    def admits(self, lon: np.ndarray | float, lat: np.ndarray | float) -> np.ndarray:
        """Inside the sampling box and on a water node (the nearest node of the data)."""
        lon, lat = np.broadcast_arrays(np.asarray(lon, float), np.asarray(lat, float))
        lon0, lon1, lat0, lat1 = self.box
        inside = (lon >= lon0) & (lon <= lon1) & (lat >= lat0) & (lat <= lat1)
        water = self._water
        wet = water.sel(lon=xr.DataArray(lon.ravel()), lat=xr.DataArray(lat.ravel()),
                        method="nearest").values.reshape(lon.shape)  # fmt: skip
        return inside & wet
