"""What both fetchers share: the request, its checks, the covering selection and the writes.

What a fetched file holds, whichever the source:

- the *covering* nodes of the request: along lon, lat and time the smallest run of the
  dataset's nodes that contains the box and the window (the last node at or before its
  start to the first at or after its end), so that interpolation anywhere inside it needs
  nothing more; a box or window reaching beyond the dataset is refused;
- one depth level: the shallowest (the surface) unless a depth is asked for, then the
  level nearest to it;
- longitudes in the box's own convention: a box given in -180..180 on a 0..360 grid is
  written in -180..180 and the other way round, and a box across the grid's seam (e.g.
  350..370 on a 0..360 grid) is read as two pieces and written as one increasing axis;
- the time stamps of one span [k span, (k + 1) span) since 1970-01-01 UTC (by default one
  UTC day), named by the span's start; an existing file of that name is replaced.

Each file is written under a temporary name, read back by the package's reader and only
then renamed (:func:`checked_write`), so an interrupted fetch leaves no partial file and
every file left is one the readers accept.
"""

from __future__ import annotations

import datetime
import os
from collections.abc import Callable, Collection, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from safeswarm.errors import FetchError
from safeswarm.ocean.readers import METRES_PER_SECOND, OceanDataError

__all__ = [
    "DAY",
    "FetchError",
    "FetchRequest",
    "Progress",
    "Span",
    "check_velocity",
    "checked_write",
    "covering",
    "depth_level",
    "longitude_runs",
    "parse_time",
    "select_covering",
    "spans",
    "write_spans",
]

#: The default span of one file.
DAY = np.timedelta64(24, "h")
#: Tolerance [deg] when comparing a box edge with a grid node: nodes stored as float32 are
#: off by up to 8e-6 degree at 100 degrees (e.g. GOMu0.04's last lon, -76.4); 1e-4 degree
#: is 11 m.
DEGREE_TOLERANCE = 1e-4
_EPOCH = np.datetime64("1970-01-01T00:00:00", "ns")


def parse_time(text: str, name: str) -> np.datetime64:
    """An ISO 8601 time as datetime64[ns] UTC; one without a zone is taken as UTC.

    Raises :class:`FetchError` naming ``name`` (e.g. "--start") if ``text`` is not one.
    """
    try:
        moment = datetime.datetime.fromisoformat(text)
    except ValueError as err:
        raise FetchError(f"{name}: cannot read {text!r} as an ISO 8601 time") from err
    if moment.tzinfo is not None:
        moment = moment.astimezone(datetime.UTC).replace(tzinfo=None)
    return np.datetime64(moment, "ns")


@dataclass(frozen=True)
class FetchRequest:
    """What to fetch: a lon/lat box, a time window, a depth and the span of one file.

    Parameters
    ----------
    box
        (lon_min, lon_max, lat_min, lat_max) [deg]; longitudes in [-180, 360] with
        lon_min < lon_max and lon_max - lon_min < 360, latitudes in [-90, 90].
    start, end
        The time window (UTC datetime64), start <= end.
    depth
        The depth [m, positive down] whose nearest level is fetched; None: the surface.
    span
        The time span of one file, a positive whole number of hours (files hold the time
        stamps of [k span, (k + 1) span) since 1970-01-01).

    Raises
    ------
    FetchError
        If any of these does not hold.
    """

    box: tuple[float, float, float, float]
    start: np.datetime64
    end: np.datetime64
    depth: float | None = None
    span: np.timedelta64 = DAY

    def __post_init__(self) -> None:
        if len(self.box) != 4 or not all(np.isfinite(self.box)):
            raise FetchError(
                f"box {self.box}: need 4 finite numbers LON_MIN LON_MAX LAT_MIN LAT_MAX"
            )
        lon0, lon1, lat0, lat1 = self.box
        if not (-180.0 <= lon0 < lon1 <= 360.0 and lon1 - lon0 < 360.0):
            raise FetchError(
                f"box {self.box}: need -180 <= lon_min < lon_max <= 360 and less than 360 "
                f"degrees between them (the order is LON_MIN LON_MAX LAT_MIN LAT_MAX)"
            )
        if not -90.0 <= lat0 < lat1 <= 90.0:
            raise FetchError(
                f"box {self.box}: need -90 <= lat_min < lat_max <= 90 (the order is "
                f"LON_MIN LON_MAX LAT_MIN LAT_MAX)"
            )
        if self.end < self.start:
            raise FetchError(f"the window ends ({self.end}) before it starts ({self.start})")
        if self.depth is not None and not 0.0 <= self.depth < np.inf:
            raise FetchError(f"depth {self.depth}: must be a finite depth >= 0 m")
        hours = self.span / np.timedelta64(1, "h")
        if not (hours >= 1 and hours == int(hours)):
            raise FetchError(f"span {self.span}: must be a positive whole number of hours")

    def describe(self) -> str:
        """The request in words, for messages and a file's history attribute."""
        lon0, lon1, lat0, lat1 = self.box
        depth = "the surface" if self.depth is None else f"the level nearest {self.depth:g} m"
        return (
            f"lon [{lon0:g}, {lon1:g}], lat [{lat0:g}, {lat1:g}], time "
            f"[{np.datetime_as_string(self.start, unit='s')}, "
            f"{np.datetime_as_string(self.end, unit='s')}], {depth}"
        )


@dataclass(frozen=True)
class Span:
    """The time stamps of one file: its span's start and their positions in the window."""

    start: np.datetime64
    index: slice


#: Wraps the list of spans a fetch downloads, e.g. in a tqdm progress bar.
Progress = Callable[[Sequence[Span]], Iterable[Span]]


def every(spans: Sequence[Span]) -> Iterable[Span]:
    """The default :data:`Progress`: the spans as they are, silently."""
    return spans


def spans(times: np.ndarray, span: np.timedelta64) -> list[Span]:
    """The increasing ``times`` grouped by span: k = floor((t - 1970-01-01) / span)."""
    times = times.astype("datetime64[ns]")
    span = span.astype("timedelta64[ns]")
    k = (times - _EPOCH) // span
    edges = np.flatnonzero(np.diff(k)) + 1
    starts, stops = np.r_[0, edges], np.r_[edges, times.size]
    return [
        Span(_EPOCH + k[i] * span, slice(int(i), int(j)))
        for i, j in zip(starts, stops, strict=True)
    ]


def covering(
    values: np.ndarray,
    lo: float | np.datetime64,
    hi: float | np.datetime64,
    name: str,
    where: str,
    tolerance: float = 0,
) -> slice:
    """The smallest run of a strictly monotonic 1-D coordinate that contains [lo, hi].

    From the last node <= ``lo`` to the first node >= ``hi`` (nodes within ``tolerance``
    of an edge count as on it; the default integer 0 also serves datetime64 axes), as a
    slice in the coordinate's own order.

    Raises
    ------
    FetchError
        If the coordinate is not strictly monotonic or does not reach [lo, hi].
    """
    n = values.size
    ascending = n < 2 or bool(values[-1] > values[0])
    v = values if ascending else values[::-1]
    if not np.all(v[1:] > v[:-1]):
        raise FetchError(f"{where}: {name} is not strictly monotonic")
    if n == 0 or lo < v[0] - tolerance or hi > v[-1] + tolerance:
        extent = f"[{v[0]}, {v[-1]}]" if n else "nothing"
        raise FetchError(f"{where}: {name} covers {extent}, which does not contain [{lo}, {hi}]")
    # np.add/np.subtract: datetime64 +- the integer 0 as well as float +- float
    i0 = max(int(np.searchsorted(v, np.add(lo, tolerance), side="right")) - 1, 0)
    i1 = min(int(np.searchsorted(v, np.subtract(hi, tolerance), side="left")), n - 1)
    if not ascending:
        i0, i1 = n - 1 - i1, n - 1 - i0
    return slice(i0, i1 + 1)


def longitude_runs(
    lon: np.ndarray, lon0: float, lon1: float, where: str
) -> tuple[list[slice], np.ndarray]:
    """The nodes of an increasing longitude axis that cover [lon0, lon1], in any convention.

    Each node is moved by a multiple of 360 degrees into [c - 180, c + 180), c the box's
    centre, so that the box and the nodes share one convention; the covering nodes
    (:func:`covering`) are then one or, where the box crosses the axis's seam, two
    contiguous runs of the axis.

    Returns
    -------
    runs, values
        The runs as slices of the axis, in increasing order of the moved longitudes, and
        those longitudes (what the file's lon axis holds).
    """
    lon = np.asarray(lon, dtype=np.float64)
    if not np.all(lon[1:] > lon[:-1]):
        raise FetchError(f"{where}: lon is not strictly increasing")
    centre = 0.5 * (lon0 + lon1)
    turns = np.round((centre + (lon - centre + 180.0) % 360.0 - 180.0 - lon) / 360.0)
    moved = lon + 360.0 * turns
    order = np.argsort(moved, kind="stable")
    picked = order[covering(moved[order], lon0, lon1, "lon", where, DEGREE_TOLERANCE)]
    breaks = np.flatnonzero(np.diff(picked) != 1) + 1
    runs = [slice(int(run[0]), int(run[-1]) + 1) for run in np.split(picked, breaks)]
    return runs, moved[picked]


def depth_level(depth: xr.DataArray, wanted: float | None, where: str) -> int:
    """The index of the shallowest level, or of the one nearest ``wanted``.

    Shallowest when ``wanted`` is None, else nearest ``wanted`` [m, positive down]; the axis counts
    down unless its ``positive`` attribute is "up".
    """
    up = str(depth.attrs.get("positive", "down")).lower() == "up"
    below = -depth.values if up else depth.values
    if below.size == 0 or not np.all(np.isfinite(below)):
        raise FetchError(f"{where}: the depth axis is empty or holds missing values")
    return int(np.argmin(below if wanted is None else np.abs(below - wanted)))


def check_velocity(
    var: xr.DataArray,
    where: str,
    dims: tuple[str, ...],
    layout: str,
    optional: Collection[str] = (),
) -> None:
    """Check that a current component has the expected dims and is in metres per second.

    Parameters
    ----------
    var
        The component (e.g. water_u, uo), named.
    where
        Where it comes from, for the messages (a URL, a dataset).
    dims
        The dims it must have, in order, once those in ``optional`` are left out.
    layout
        What the message says is expected, e.g. "the HYCOM layout is (time, depth, lat,
        lon)".
    optional
        Dims it may have or not, anywhere (e.g. "depth").

    Raises
    ------
    FetchError
        If its dims are not ``dims`` or its ``units`` attribute is not one of
        :data:`~safeswarm.ocean.readers.METRES_PER_SECOND`.
    """
    if tuple(d for d in var.dims if d not in optional) != dims:
        raise FetchError(f"{where}: {var.name} has dims {var.dims}; {layout}")
    units = var.attrs.get("units")
    if str(units).strip() not in METRES_PER_SECOND:
        raise FetchError(f"{where}: {var.name} has units {units!r}, not metres per second")


def select_covering(
    ds: xr.Dataset, request: FetchRequest, where: str, lat: str = "lat", lon: str = "lon"
) -> tuple[xr.Dataset, list[slice], np.ndarray]:
    """The covering time and latitude nodes and the one depth level of ``ds``, lazily.

    Time and latitude by :func:`covering`, longitude by :func:`longitude_runs`, the depth
    level by :func:`depth_level` where ``ds`` has a "depth" dim.

    Parameters
    ----------
    ds
        The dataset, with a "time" dim, the latitude and longitude dims ``lat`` and ``lon``
        and perhaps a "depth" dim (then also its coordinate).
    request
        Box, window and depth.
    where
        Where ``ds`` comes from, for the messages.
    lat, lon
        The names of its latitude and longitude dims and coordinates.

    Returns
    -------
    window, runs, values
        ``ds`` cut to the covering times and latitudes and to the depth level (kept as a
        dim of length 1), with every longitude still; the longitude runs to read of it and
        the longitudes the file's axis holds (see :func:`longitude_runs`).

    Raises
    ------
    FetchError
        If ``ds`` does not cover the request, or a depth is asked for and ``ds`` has no
        depth axis.
    """
    lon0, lon1, lat0, lat1 = request.box
    time = covering(ds["time"].values, request.start, request.end, "time", where)
    lats = covering(ds[lat].values, lat0, lat1, lat, where, DEGREE_TOLERANCE)
    runs, values = longitude_runs(ds[lon].values, lon0, lon1, where)
    selection: dict[str, slice] = {"time": time, lat: lats}
    if "depth" in ds.dims:
        level = depth_level(ds["depth"], request.depth, where)
        selection["depth"] = slice(level, level + 1)
    elif request.depth is not None:
        raise FetchError(f"{where}: has no depth axis, so a depth cannot be chosen")
    return ds.isel(selection), runs, values


def file_stamp(t: np.datetime64) -> str:
    """A time as it appears in file names: 2022-04-01T12:00 -> "20220401T1200"."""
    return np.datetime_as_string(t, unit="m").replace("-", "").replace(":", "")


def now_utc() -> str:
    """The current UTC time, ISO 8601 to the second, for history attributes."""
    return datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def cf_coordinate_attrs(role: str) -> dict[str, str]:
    """The CF attributes of a coordinate by its role: time, depth, lat or lon."""
    return {
        "time": {"standard_name": "time", "long_name": "time", "axis": "T"},
        "depth": {"standard_name": "depth", "long_name": "depth", "units": "m",
                  "positive": "down", "axis": "Z"},
        "lat": {"standard_name": "latitude", "long_name": "latitude",
                "units": "degrees_north", "axis": "Y"},
        "lon": {"standard_name": "longitude", "long_name": "longitude",
                "units": "degrees_east", "axis": "X"},
    }[role]  # fmt: skip


def checked_write(
    ds: xr.Dataset,
    path: Path,
    write: Callable[[xr.Dataset, Path], Path],
    read: Callable[[Path], xr.Dataset],
) -> Path:
    """Write ``ds`` to ``path`` through a temporary file that ``read`` must accept first.

    Raises :class:`FetchError` (and leaves no file) if ``read`` refuses it.
    """
    part = path.with_name(path.name + ".part")
    try:
        write(ds, part)
        read(part)
        os.replace(part, path)
    except OceanDataError as err:
        raise FetchError(f"{path.name}: the fetched data do not read back: {err}") from err
    finally:
        part.unlink(missing_ok=True)
    return path


def write_spans(
    window: xr.Dataset,
    runs: Sequence[slice],
    out: str | os.PathLike[str],
    *,
    span: np.timedelta64,
    prefix: str,
    load: Callable[[xr.Dataset], xr.Dataset],
    build: Callable[[xr.Dataset], xr.Dataset],
    write: Callable[[xr.Dataset, Path], Path],
    read: Callable[[Path], xr.Dataset],
    progress: Progress = every,
    lon: str = "lon",
) -> list[Path]:
    """Download ``window`` span by span and write one checked file a span under ``out``.

    For each span (:func:`spans`) the longitude runs are loaded one by one and joined
    along ``lon`` in their order, the file's Dataset is built from what was loaded and
    written as ``<prefix>_<span start>.nc`` (:func:`file_stamp`) by :func:`checked_write`.

    Parameters
    ----------
    window
        The lazy selection (:func:`select_covering`), with a "time" dim.
    runs
        Its longitude runs, as slices along ``lon``, in the order of the file's axis.
    out
        The directory of the files (made when the first one is written).
    span
        The time span of one file.
    prefix
        The start of the files' names, e.g. "hycom".
    load
        Downloads one piece of ``window`` (its failures as :class:`FetchError`).
    build
        The file's Dataset from the loaded piece of one span.
    write, read
        Write a file and read it back, as :func:`checked_write` takes them.
    progress
        The fetch's :data:`Progress`, given the list of spans.
    lon
        The name of the longitude dim.

    Returns
    -------
    list of pathlib.Path
        The files written, one a span, in time order.

    Raises
    ------
    FetchError
        If ``load`` does or a file does not read back.
    """
    directory, paths = Path(out), []
    for each in progress(spans(window["time"].values, span)):
        pieces = [load(window.isel({"time": each.index, lon: run})) for run in runs]
        piece = xr.concat(pieces, dim=lon) if len(pieces) > 1 else pieces[0]
        directory.mkdir(parents=True, exist_ok=True)
        path = directory / f"{prefix}_{file_stamp(each.start)}.nc"
        paths.append(checked_write(build(piece), path, write, read))
    return paths
