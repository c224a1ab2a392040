"""Shared numerics of the gridded fields.

For :mod:`safeswarm.ocean.gridded` and :mod:`safeswarm.ocean.lonlat_grid`: axes, cell location, the
trilinear kernel, query checks and the unpacking of a canonical lon/lat Dataset.

Along one axis a (strictly increasing), a coordinate s lies in cell i (the last i with
a_i <= s, clipped to [0, n-2]) with weight w = (s - a_i) / (a_{i+1} - a_i); linear
interpolation is (1 - w) v_i + w v_{i+1}, and the trilinear interpolant is the product of
three such weights over the 8 corners of the (t, y, x) cell.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import xarray as xr
from numba import njit

from safeswarm.errors import OutOfDomainError
from safeswarm.geo import LocalFrame
from safeswarm.ocean.base import Domain

__all__ = [
    "OutOfBounds",
    "all_inside",
    "canonical_components",
    "canonical_source",
    "cell",
    "checked_axis",
    "data_longitude",
    "inscribed_box",
    "locate",
    "point_cells",
    "query_points",
    "query_time",
    "stack_components",
    "time_cell",
    "to_posix_seconds",
    "trilinear",
    "trilinear_at_cells",
    "wet_mask",
]

OutOfBounds = Literal["raise", "clamp"]


def to_posix_seconds(time: np.ndarray) -> np.ndarray:
    """datetime64 values (UTC) to float POSIX seconds; float input is returned as float."""
    time = np.asarray(time)
    if np.issubdtype(time.dtype, np.datetime64):
        return (time - np.datetime64("1970-01-01T00:00:00")) / np.timedelta64(1, "s")
    return time.astype(float)


def checked_axis(values: np.ndarray, name: str) -> np.ndarray:
    """``values`` as a 1-D float axis; ValueError unless finite and strictly increasing."""
    values = np.asarray(values, dtype=float)
    if values.ndim != 1 or values.size < 2:
        raise ValueError(f"{name}: need a 1-D coordinate with at least 2 points")
    if not np.all(np.isfinite(values)) or np.any(np.diff(values) <= 0):
        raise ValueError(f"{name}: coordinate must be finite and strictly increasing")
    return values


def locate(axis: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cell index i (clipped to [0, n-2]) and weight w = (s - a_i)/(a_{i+1} - a_i)."""
    i = np.clip(np.searchsorted(axis, s, side="right") - 1, 0, axis.size - 2)
    return i, (s - axis[i]) / (axis[i + 1] - axis[i])


@njit(cache=True)
def cell(axis: np.ndarray, s: float) -> tuple[int, float]:
    """Numba twin of :func:`locate` for one coordinate.

    The index is searchsorted's (the last i with axis[i] <= s, clipped to [0, n-2]), found
    by walking from the uniform-spacing guess: O(1) on the near-uniform axes of gridded
    data, still exact on any increasing axis.
    """
    n = axis.size
    if s < axis[0]:
        i = 0
    elif not s < axis[n - 1]:  # at or beyond the last node, or NaN (searchsorted: last)
        i = n - 2
    else:
        i = int((s - axis[0]) / (axis[n - 1] - axis[0]) * (n - 1))
        while i < n - 1 and axis[i + 1] <= s:
            i += 1
        while i > 0 and axis[i] > s:
            i -= 1
        i = min(i, n - 2)
    return i, (s - axis[i]) / (axis[i + 1] - axis[i])


@njit(cache=True)
def trilinear(
    grid: np.ndarray, it: int, wt: float, x: np.ndarray, y: np.ndarray, xy: np.ndarray
) -> np.ndarray:
    """Trilinear interpolation of grid[t, y, x, c] at time cell (it, wt) and points xy (N, 2).

    Points are clamped to the grid; with a single time slice ``wt`` must be 0.
    """
    ix, wx, iy, wy = point_cells(x, y, xy)
    return trilinear_at_cells(grid, it, wt, ix, wx, iy, wy)


@njit(cache=True)
def point_cells(
    x: np.ndarray, y: np.ndarray, xy: np.ndarray
) -> tuple[np.ndarray, ...]:  # pragma: no cover
    """(ix, wx, iy, wy) of points xy (N, 2) clamped to the grid: :func:`trilinear`'s cells."""
    n = xy.shape[0]
    ix, iy = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    wx, wy = np.empty(n), np.empty(n)
    for k in range(n):
        ix[k], wx[k] = cell(x, min(max(xy[k, 0], x[0]), x[-1]))
        iy[k], wy[k] = cell(y, min(max(xy[k, 1], y[0]), y[-1]))
    return ix, wx, iy, wy


@njit(cache=True)
def trilinear_at_cells(grid, it, wt, ix, wx, iy, wy):  # pragma: no cover - compiled
    """:func:`trilinear` at points already located (:func:`point_cells`), value for value."""
    n, nc = ix.size, grid.shape[3]
    out = np.empty((n, nc))
    it1 = it + 1 if wt > 0.0 else it
    for k in range(n):
        i, a, j, b = ix[k], wx[k], iy[k], wy[k]
        for c in range(nc):
            acc = 0.0
            for jt, w_t in ((it, 1.0 - wt), (it1, wt)):
                if w_t == 0.0:
                    continue
                g00 = grid[jt, j, i, c]
                g01 = grid[jt, j, i + 1, c]
                g10 = grid[jt, j + 1, i, c]
                g11 = grid[jt, j + 1, i + 1, c]
                acc += w_t * ((1 - b) * ((1 - a) * g00 + a * g01) + b * ((1 - a) * g10 + a * g11))
            out[k, c] = acc
    return out


@njit(cache=True)
def all_inside(xy, x0, x1, y0, y1):
    """Whether every point of xy (N, 2) lies in [x0, x1] x [y0, y1] (False for NaN)."""
    for k in range(xy.shape[0]):
        if not (x0 <= xy[k, 0] <= x1 and y0 <= xy[k, 1] <= y1):
            return False
    return True


@njit(cache=True)
def time_cell(time, steady, t):
    """(it, wt, outside) of :meth:`GridField.velocity`'s clamped time look-up at ``t``."""
    if steady:
        return 0, 0.0, False
    outside = not (time[0] <= t <= time[-1])
    tc = min(max(t, time[0]), time[-1])
    it = min(max(np.searchsorted(time, tc, side="right") - 1, 0), time.size - 2)
    return it, (tc - time[it]) / (time[it + 1] - time[it]), outside


def query_time(
    time: np.ndarray, steady: bool, t: float, out_of_bounds: OutOfBounds, what: str
) -> tuple[int, float]:
    """(it, wt) of :func:`time_cell` at ``t``; ``OutOfDomainError`` outside when "raise"."""
    it, wt, outside = time_cell(time, steady, float(t))
    if outside and out_of_bounds == "raise":
        raise OutOfDomainError(
            f"{what}: t = {t:.6g} s is outside the time range [{time[0]:.6g}, {time[-1]:.6g}] s"
        )
    return int(it), float(wt)


def query_points(
    xy: np.ndarray, domain: Domain, out_of_bounds: OutOfBounds, what: str
) -> np.ndarray:
    """``xy`` as a contiguous float (N, 2) array, checked against ``domain`` when "raise"."""
    xy = np.ascontiguousarray(xy, dtype=float)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"xy: expected shape (N, 2), got {xy.shape}")
    # one compiled test for the common case (inside, finite)
    if not all_inside(xy, domain.x[0], domain.x[1], domain.y[0], domain.y[1]):
        if not np.all(np.isfinite(xy)):
            raise ValueError("xy: non-finite positions")
        if out_of_bounds == "raise":
            domain.check_positions(xy, what=what)
    return xy


def _canonical(ds: xr.Dataset) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(lon, lat, u, v): the checked axes and ``water_u``, ``water_v`` (time, lat, lon)."""
    for name in ("water_u", "water_v"):
        if name not in ds or ds[name].dims != ("time", "lat", "lon"):
            raise ValueError(f"from_dataset: need {name} on (time, lat, lon) (canonical layout)")
    lon = checked_axis(ds["lon"].values, "lon")
    lat = checked_axis(ds["lat"].values, "lat")
    return lon, lat, np.asarray(ds["water_u"].values), np.asarray(ds["water_v"].values)


def canonical_components(ds: xr.Dataset) -> tuple[np.ndarray, ...]:
    """(lon, lat, u, v, wet) of a canonical Dataset.

    Its checked axes, its ``water_u``, ``water_v`` (time, lat, lon) [m/s] as stored (NaN on
    land, no copy) and the wet mask (lat, lon) of :func:`wet_mask`.
    """
    lon, lat, u, v = _canonical(ds)
    return lon, lat, u, v, wet_mask(u, v)


def canonical_source(ds: xr.Dataset) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(lon, lat, src, wet) of a canonical Dataset.

    Its axes, src[t, lat, lon, (east, north)] [m/s] with land as 0, and the wet mask (lat, lon) (NaN
    in any time or component: land), from :func:`stack_components`.
    """
    lon, lat, u, v = _canonical(ds)
    src, wet = stack_components(u, v)
    return lon, lat, src, wet


def wet_mask(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(y, x) True where neither (time, y, x) component is NaN at any time (one compiled pass)."""
    u, v = np.asarray(u), np.asarray(v)
    if u.ndim != 3 or u.shape != v.shape:
        raise ValueError(f"wet_mask: need two (time, y, x) arrays, got {u.shape}, {v.shape}")
    return _wet_mask(u, v)


def stack_components(u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(uv, wet) of two (time, y, x) components: uv[t, y, x, (u, v)] float64, land as 0.

    A node is wet when neither component is NaN at any time; a dry node's values are set to 0
    at every time. ``np.stack([u, v], -1).astype(float)`` with ``~np.any(np.isnan(uv),
    axis=(0, 3))`` as its wet mask, value for value, in one compiled pass over the data.
    """
    u, v = np.asarray(u), np.asarray(v)
    if u.ndim != 3 or u.shape != v.shape:
        raise ValueError(
            f"stack_components: need two (time, y, x) arrays, got {u.shape}, {v.shape}"
        )
    return _stack_components(u, v)


@njit(cache=True)
def _stack_components(u, v):  # pragma: no cover - compiled
    nt, ny, nx = u.shape
    uv = np.empty((nt, ny, nx, 2))
    wet = np.ones((ny, nx), dtype=np.bool_)
    for t in range(nt):
        for y in range(ny):
            for x in range(nx):
                a, b = u[t, y, x], v[t, y, x]
                uv[t, y, x, 0] = a
                uv[t, y, x, 1] = b
                if np.isnan(a) or np.isnan(b):
                    wet[y, x] = False
    for t in range(nt):
        for y in range(ny):
            for x in range(nx):
                if not wet[y, x]:
                    uv[t, y, x, 0] = 0.0
                    uv[t, y, x, 1] = 0.0
    return uv, wet


@njit(cache=True)
def _wet_mask(u, v):  # pragma: no cover - compiled
    nt, ny, nx = u.shape
    wet = np.ones((ny, nx), dtype=np.bool_)
    for t in range(nt):
        for y in range(ny):
            for x in range(nx):
                if np.isnan(u[t, y, x]) or np.isnan(v[t, y, x]):
                    wet[y, x] = False
    return wet


def data_longitude(
    nlon: np.ndarray, lon: np.ndarray, lat: np.ndarray, nlat: np.ndarray
) -> np.ndarray:
    """Frame longitudes ``nlon`` in the data's convention.

    ``ValueError`` if a node (nlon, nlat) falls outside the data's lon/lat box.

    Data across the 180 degree meridian have lon running on through 180, so a frame
    longitude west of the data's first one is shifted by 360.
    """
    if lon[-1] > 180.0:
        nlon = np.where(nlon < lon[0], nlon + 360.0, nlon)
    outside = (nlon < lon[0]) | (nlon > lon[-1]) | (nlat < lat[0]) | (nlat > lat[-1])
    if np.any(outside):
        raise ValueError(
            f"bounds: {int(outside.sum())} grid nodes fall outside the data "
            f"(lon {lon[0]}..{lon[-1]}, lat {lat[0]}..{lat[-1]})"
        )
    return nlon


def inscribed_box(
    frame: LocalFrame, lon: np.ndarray, lat: np.ndarray, margin: float
) -> tuple[float, float, float, float]:
    """Largest frame-aligned box inside the projected lon/lat rectangle, shrunk by ``margin``."""
    lons = np.linspace(lon[0], lon[-1], 201)
    lats = np.linspace(lat[0], lat[-1], 201)
    xw, _ = frame.to_xy(np.full_like(lats, lon[0]), lats)
    xe, _ = frame.to_xy(np.full_like(lats, lon[-1]), lats)
    _, ys = frame.to_xy(lons, np.full_like(lons, lat[0]))
    _, yn = frame.to_xy(lons, np.full_like(lons, lat[-1]))
    box = (xw.max() + margin, xe.min() - margin, ys.max() + margin, yn.min() - margin)
    if box[0] >= box[1] or box[2] >= box[3]:
        raise ValueError("from_dataset: the data's lon/lat box is too small for the frame")
    x0, x1, y0, y1 = (float(b) for b in box)
    return x0, x1, y0, y1
