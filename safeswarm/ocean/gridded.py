"""Gridded currents: linear interpolation in time and space, on a metric or a lon/lat grid.

:class:`GridField` wraps a metric Dataset (``u``, ``v`` in m/s on coords ``time`` [s],
``y`` [m], ``x`` [m]) and interpolates it trilinearly:

    v(t, x, y) = sum_{a,b,c in {0,1}} w_t^a w_x^b w_y^c  v[i_t + a, i_y + c, i_x + b],

with w^1 = (s - s_i) / (s_{i+1} - s_i), w^0 = 1 - w^1 along each axis. This is exact for
fields that are linear in (t, x, y). NaN (land) cells get zero velocity and form the land
mask; a point is land when the bilinear land fraction at it is at least 1/2.

:class:`LonLatGridField` answers in the metres of a :class:`~safeswarm.geo.LocalFrame` but
interpolates a canonical lon/lat Dataset (``water_u``, ``water_v`` on time, lat, lon) on its
own nodes: a position is mapped to (lon, lat), the east/north current is the trilinear
interpolant in (t, lat, lon) there, and the vector is mapped into the frame's axes with the
frame Jacobian. Trajectories are then those of the source's interpolant, as in OceanParcels
or OpenDrift.

:meth:`GridField.from_dataset` builds a :class:`LonLatGridField` by default, or regrids the
lon/lat Dataset onto a metric grid of the frame (``dx``, ``method="metric"``), which
interpolates every value twice (bilinear in lon/lat onto the metric nodes, then in x/y).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Literal, TypedDict, Unpack, overload

import numpy as np
import xarray as xr
from numba import njit

from safeswarm.geo import LocalFrame, deg_to_m
from safeswarm.ocean.base import CurrentField
from safeswarm.ocean.grid_base import GridFieldBase
from safeswarm.ocean.interp import (
    OutOfBounds,
    canonical_components,
    cell,
    checked_axis,
    data_longitude,
    inscribed_box,
    locate,
    point_cells,
    stack_components,
    time_cell,
    to_posix_seconds,
    trilinear,
    trilinear_at_cells,
)
from safeswarm.ocean.lonlat_grid import LonLatGridField

__all__ = ["GridField", "LonLatGridField", "sample_on_grid", "to_posix_seconds"]

Regrid = Literal["lonlat", "metric"]


@njit(cache=True)
def _grid_point(grid, it, wt, x, y, px, py):
    """(u, v, outside) at one point in time cell (it, wt).

    The trilinear value of :func:`trilinear`; ``outside`` flags a clamped (or non-finite) position.
    """
    outside = not (x[0] <= px <= x[-1] and y[0] <= py <= y[-1])
    it1 = it + 1 if wt > 0.0 else it
    ix, wx = cell(x, min(max(px, x[0]), x[-1]))
    iy, wy = cell(y, min(max(py, y[0]), y[-1]))
    vu, vv = 0.0, 0.0  # scalars: no array allocated per stage
    for jt, w_t in ((it, 1.0 - wt), (it1, wt)):
        if w_t == 0.0:
            continue
        for c in range(2):
            value = w_t * (
                (1 - wy) * ((1 - wx) * grid[jt, iy, ix, c] + wx * grid[jt, iy, ix + 1, c])
                + wy * ((1 - wx) * grid[jt, iy + 1, ix, c] + wx * grid[jt, iy + 1, ix + 1, c])
            )
            if c == 0:
                vu += value
            else:
                vv += value
    return vu, vv, outside


@njit(cache=True)
def _grid_rk4(grid, time, steady, x, y, xy, u, t, h, n_sub):
    """Positions (n_sub, N, 2) after each RK4 sub-step of q' = v(q, t) + u.

    And whether any stage was evaluated outside the grid's space-time box.

    The time cells of the stage times t + s h, t + (s + 1/2) h, t + (s + 1) h are looked
    up once for all vessels.
    """
    cells_i = np.empty((n_sub, 3), dtype=np.int64)
    cells_w = np.empty((n_sub, 3))
    outside = False
    for s in range(n_sub):
        ts = t + s * h
        for m, tm in enumerate((ts, ts + 0.5 * h, ts + h)):
            it, wt, o = time_cell(time, steady, tm)
            cells_i[s, m], cells_w[s, m] = it, wt
            outside = outside or o
    out = np.empty((n_sub, xy.shape[0], 2))
    for p in range(xy.shape[0]):
        qx, qy, ux, uy = xy[p, 0], xy[p, 1], u[p, 0], u[p, 1]
        for s in range(n_sub):
            i0, w0 = cells_i[s, 0], cells_w[s, 0]
            im, wm = cells_i[s, 1], cells_w[s, 1]
            i1, w1 = cells_i[s, 2], cells_w[s, 2]
            a, b, o1 = _grid_point(grid, i0, w0, x, y, qx, qy)
            k1x, k1y = a + ux, b + uy
            a, b, o2 = _grid_point(grid, im, wm, x, y, qx + 0.5 * h * k1x, qy + 0.5 * h * k1y)
            k2x, k2y = a + ux, b + uy
            a, b, o3 = _grid_point(grid, im, wm, x, y, qx + 0.5 * h * k2x, qy + 0.5 * h * k2y)
            k3x, k3y = a + ux, b + uy
            a, b, o4 = _grid_point(grid, i1, w1, x, y, qx + h * k3x, qy + h * k3y)
            k4x, k4y = a + ux, b + uy
            outside = outside or o1 or o2 or o3 or o4
            qx += (h / 6.0) * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
            qy += (h / 6.0) * (k1y + 2.0 * k2y + 2.0 * k3y + k4y)
            out[s, p, 0] = qx
            out[s, p, 1] = qy
    return out, outside


@njit(cache=True, inline="always")
def _dry_bilinear(c, t, i, j, a, b, d00, d01, d10, d11):  # pragma: no cover - compiled
    """Bilinear value of c[t] in cell (i, j), weights (a, b), corners not ``d..`` (dry) as 0."""
    return (1 - a) * (
        (1 - b) * (np.float64(c[t, i, j]) if d00 else 0.0)
        + b * (np.float64(c[t, i, j + 1]) if d01 else 0.0)
    ) + a * (
        (1 - b) * (np.float64(c[t, i + 1, j]) if d10 else 0.0)
        + b * (np.float64(c[t, i + 1, j + 1]) if d11 else 0.0)
    )


@njit(cache=True)
def _regrid(u, v, wet, iy, wy, ix, wx, jac, land, out, t0, nan):  # pragma: no cover - compiled
    """out[t0 + t, y, x, i] = sum_j jac[y, x, i, j] b_j(t, y, x), 0 at ``land`` nodes, in place.

    The bilinear value b of src[t, lat, lon, j] = (u, v)[t, lat, lon] as float64 where ``wet``
    (lat, lon), else 0, at cell (iy, ix) with weights (wy, wx) of every node (y, x) (the formula of
    :func:`_bilinear`), mapped by the node's 2 x 2 Jacobian. One pass over the nodes, reading the
    components where they lie (no stacked copy of the source). ``nan`` (y, x) is set at the water
    nodes where a value came out NaN (only from infinite source values).
    """
    nt = u.shape[0]
    ny, nx = iy.shape
    for y in range(ny):
        for x in range(nx):
            if land[y, x]:
                continue
            i, j, a, b = iy[y, x], ix[y, x], wy[y, x], wx[y, x]
            j00, j01, j10, j11 = jac[y, x, 0, 0], jac[y, x, 0, 1], jac[y, x, 1, 0], jac[y, x, 1, 1]
            d00, d01, d10, d11 = wet[i, j], wet[i, j + 1], wet[i + 1, j], wet[i + 1, j + 1]
            for t in range(nt):
                e = _dry_bilinear(u, t, i, j, a, b, d00, d01, d10, d11)
                n = _dry_bilinear(v, t, i, j, a, b, d00, d01, d10, d11)
                out[t0 + t, y, x, 0] = j00 * e + j01 * n
                out[t0 + t, y, x, 1] = j10 * e + j11 * n
                if np.isnan(out[t0 + t, y, x, 0]) or np.isnan(out[t0 + t, y, x, 1]):
                    nan[y, x] = True


def _bilinear(grid: np.ndarray, iy, wy, ix, wx) -> np.ndarray:
    """Bilinear interpolation of grid[y, x] at cell indices/weights (vectorised numpy)."""
    g00 = grid[iy, ix]
    g01 = grid[iy, ix + 1]
    g10 = grid[iy + 1, ix]
    g11 = grid[iy + 1, ix + 1]
    return (1 - wy) * ((1 - wx) * g00 + wx * g01) + wy * ((1 - wx) * g10 + wx * g11)


class _DatasetOptions(TypedDict, total=False):
    """The keywords of :meth:`GridField.from_dataset` its two overloads share."""

    bounds: tuple[float, float, float, float] | None
    out_of_bounds: OutOfBounds


class GridField(GridFieldBase):
    """A :class:`CurrentField` from a metric Dataset, interpolated linearly in t, x, y.

    Parameters
    ----------
    ds : xarray.Dataset
        Variables ``u``, ``v`` [m/s] with dims (time, y, x); coords ``time`` [s] (float
        seconds or datetime64, converted to POSIX seconds), ``y`` and ``x`` [m], each strictly
        increasing. A single time slice gives a steady field defined for all times. An
        optional boolean variable ``land`` (y, x) adds land cells; NaN velocities are land.
    out_of_bounds : {"raise", "clamp"}
        A query outside the domain or time range raises :class:`OutOfDomainError`
        ("raise", default) or is evaluated at the nearest point of the domain ("clamp").
    """

    _what = "GridField query"

    def __init__(self, ds: xr.Dataset, *, out_of_bounds: OutOfBounds = "raise") -> None:
        super().__init__(out_of_bounds)
        for name in ("u", "v"):
            if name not in ds:
                raise ValueError(
                    f"GridField: dataset has no variable {name!r} ({list(ds.data_vars)})"
                )
            if ds[name].dims != ("time", "y", "x"):
                raise ValueError(
                    f"GridField: {name} must have dims (time, y, x), got {ds[name].dims}"
                )
        uv, wet = stack_components(ds["u"].values, ds["v"].values)
        land = ~wet
        if "land" in ds:
            land |= ds["land"].values.astype(bool)
            uv[:, land, :] = 0.0
        self._set_arrays(ds["x"].values, ds["y"].values, ds["time"].values, uv, land, ds.attrs)

    def _set_arrays(self, x, y, time, uv: np.ndarray, land: np.ndarray, attrs) -> None:
        """Set the axes, the values uv (time, y, x, 2) (0 on land) and the land mask (y, x)."""
        self.x = checked_axis(x, "x")
        self.y = checked_axis(y, "y")
        self._set_time(time)
        if np.all(land):
            raise ValueError("GridField: every cell is land or NaN")
        self._uv = np.ascontiguousarray(uv)
        self.land = land
        self._land_f = np.ascontiguousarray(land.astype(float)[None, :, :, None])
        self.attrs = dict(attrs)
        self._set_domain(
            (float(self.x[0]), float(self.x[-1])), (float(self.y[0]), float(self.y[-1]))
        )

    def _interpolate(self, it: int, wt: float, xy: np.ndarray) -> np.ndarray:
        return trilinear(self._uv, it, wt, self.x, self.y, xy)

    def _prepare(self, xy: np.ndarray) -> Callable[[int, float], np.ndarray]:
        """The points located once (:func:`point_cells`), then :func:`trilinear_at_cells`."""
        cells = point_cells(self.x, self.y, xy)
        return lambda it, wt: trilinear_at_cells(self._uv, it, wt, *cells)

    def _rk4(
        self, xy: np.ndarray, u: np.ndarray, t: float, h: float, n_sub: int
    ) -> tuple[np.ndarray, bool]:
        return _grid_rk4(self._uv, self.time, self.steady, self.x, self.y, xy, u, t, h, n_sub)

    def is_land(self, xy: np.ndarray) -> np.ndarray:
        """True where the bilinear land fraction at ``xy`` is >= 1/2."""
        return trilinear(self._land_f, 0, 0.0, self.x, self.y, self._points(xy))[:, 0] >= 0.5

    @overload
    @classmethod
    def from_dataset(
        cls, ds: xr.Dataset, frame: LocalFrame, *, method: Literal["lonlat"] | None = None,
        dx: None = None, **options: Unpack[_DatasetOptions],
    ) -> LonLatGridField: ...  # fmt: skip
    @overload
    @classmethod
    def from_dataset(
        cls, ds: xr.Dataset, frame: LocalFrame, *, method: Literal["metric"] | None = None,
        dx: float | None = None, window: int | None = None, **options: Unpack[_DatasetOptions],
    ) -> GridField: ...  # fmt: skip
    @classmethod
    def from_dataset(
        cls,
        ds: xr.Dataset,
        frame: LocalFrame,
        *,
        method: Regrid | None = None,
        dx: float | None = None,
        window: int | None = None,
        bounds: tuple[float, float, float, float] | None = None,
        out_of_bounds: OutOfBounds = "raise",
    ) -> GridField | LonLatGridField:
        """A field in the metres of ``frame`` from a canonical lon/lat Dataset.

        Parameters
        ----------
        ds : xarray.Dataset
            ``water_u``, ``water_v`` [m/s, east/north] on (time, lat, lon), NaN on land, time
            datetime64 (UTC), as returned by ``open_hycom`` / ``open_copernicus``. Data that
            cross the 180 degree meridian have lon increasing through 180 (values up to 540);
            the frame's longitudes (in [-180, 180]) are shifted by 360 to match.
        frame : LocalFrame
            Frame the field answers in.
        method : {"lonlat", "metric"}, optional
            "lonlat": a :class:`LonLatGridField`, interpolated on the source's own nodes
            (exact to the source's interpolation order). "metric": a :class:`GridField`
            regridded onto a metric grid of spacing ``dx`` (see Notes), the behaviour of
            the committed Gulf studies. Default: "metric" when ``dx`` is given, else "lonlat".
        dx : float, optional
            Metric grid spacing [m] (method "metric" only); default: the source's latitude
            spacing in metres.
        window : int, optional
            Method "metric" only: read and regrid ``window`` instants at a time, so that a lazy
            ``ds`` (a selection of the ocean store, or of files) is never in memory whole, only
            the field and one window of the source. The values are those of the whole
            regridding, bit for bit; a source whose land (NaN) grows after its first window
            raises ``ValueError`` (its wet mask is then only known at the end: regrid it
            whole). Default: the whole source at once.
        bounds : (xmin, xmax, ymin, ymax), optional
            Metric box [m]; default: the largest frame-aligned box inside the data, less one
            cell (``dx``, or the source's latitude spacing for "lonlat"). A box that reaches
            outside the data raises ``ValueError``.
        out_of_bounds : {"raise", "clamp"}
            As for :class:`GridField`.

        Notes
        -----
        With "metric", each metric node takes the bilinear lon/lat interpolant of the source
        with land cells as zero velocity; nodes whose land fraction is >= 1/2 are land (NaN).
        Vectors are mapped with the frame Jacobian (:meth:`LocalFrame.vectors_to_frame`).
        The field then interpolates these node values bilinearly in x/y: every value is
        interpolated twice, which at the source's spacing moves 48 h drifter paths by
        hundreds of metres (``benchmarks/bench_regrid.py``).
        """
        if method is None:
            method = "metric" if dx is not None else "lonlat"
        if method == "lonlat":
            if dx is not None:
                raise ValueError("dx: a metric grid spacing; method 'lonlat' has no metric grid")
            return LonLatGridField(ds, frame, bounds=bounds, out_of_bounds=out_of_bounds)
        if method != "metric":
            raise ValueError(f"method: expected 'lonlat' or 'metric', got {method!r}")
        nt = ds.sizes["time"]
        if window is not None and not (isinstance(window, int) and window >= 1):
            raise ValueError(f"window: a number of instants >= 1, got {window!r}")
        step = nt if window is None else window
        lon, lat, u, v, wet = canonical_components(ds.isel(time=slice(0, step)))
        if dx is None:
            dx = deg_to_m(float(np.median(np.diff(lat))))
        if not (np.isfinite(dx) and dx > 0):
            raise ValueError(f"dx: must be finite and positive, got {dx!r}")
        if bounds is None:
            bounds = inscribed_box(frame, lon, lat, margin=dx)
        xs, ys, nlon, nlat, jacobian = _metric_nodes(frame, tuple(map(float, bounds)), float(dx))
        nlon = data_longitude(nlon, lon, lat, nlat)
        ix, wx = locate(lon, nlon)
        iy, wy = locate(lat, nlat)
        land = _bilinear((~wet).astype(float), iy, wy, ix, wx) >= 0.5
        # bilinear in lon/lat, then east/north -> x/y with the frame's Jacobian; the nodes
        # where that is NaN (non-finite data) are land too, as GridField makes NaN nodes
        vel = np.zeros((nt, *iy.shape, 2))
        nan = np.zeros(iy.shape, dtype=bool)
        for t0 in range(0, nt, step):
            if t0 > 0:  # the next window: its land must be the first's (or less)
                u, v, later = canonical_components(ds.isel(time=slice(t0, t0 + step)))[2:]
                if np.any(wet & ~later):
                    raise ValueError(
                        f"from_dataset: land (NaN) grows at instant {t0} and later; the wet "
                        "mask of every instant is needed first (regrid with window=None)"
                    )
            _regrid(u, v, wet, iy, wy, ix, wx, jacobian, land, vel, t0, nan)
            del u, v  # the source's values: not needed past the regridding
        land = land | nan
        vel[:, nan, :] = 0.0
        field = cls.__new__(cls)
        GridFieldBase.__init__(field, out_of_bounds)
        attrs = {**ds.attrs, "frame_lon0": frame.lon0, "frame_lat0": frame.lat0}
        field._set_arrays(xs, ys, to_posix_seconds(ds["time"].values), vel, land, attrs)
        return field


@functools.lru_cache(maxsize=16)
def _metric_nodes(
    frame: LocalFrame, bounds: tuple[float, ...], dx: float
) -> tuple[np.ndarray, ...]:
    """The metric grid of spacing ``dx`` over ``bounds``, its nodes' lon/lat and Jacobian.

    (xs, ys, lon, lat, J): x = xmin + k dx up to xmax (y likewise), (lon, lat) =
    ``frame.to_lonlat`` of every node (ny, nx) and J = ``frame.jacobian`` there (ny, nx, 2, 2),
    read-only. A function of its arguments alone, kept for the last few grids: the daily
    forecasts of one mission share one grid, and its projection costs more than their regridding.
    """
    xmin, xmax, ymin, ymax = bounds
    xs = np.arange(xmin, xmax + 0.5 * dx, dx)
    ys = np.arange(ymin, ymax + 0.5 * dx, dx)
    gx, gy = np.meshgrid(xs, ys)
    nlon, nlat = frame.to_lonlat(gx, gy)
    out = (xs, ys, nlon, nlat, frame.jacobian(nlon, nlat))
    for array in out:
        array.flags.writeable = False
    return out


def sample_on_grid(
    field: CurrentField, x: np.ndarray, y: np.ndarray, times: np.ndarray
) -> xr.Dataset:
    """Evaluate ``field`` on the grid nodes (x, y) at ``times`` -> metric Dataset for GridField.

    Land nodes (``field.is_land``) are NaN.
    """
    gx, gy = np.meshgrid(np.asarray(x, float), np.asarray(y, float))
    nodes = np.column_stack([gx.ravel(), gy.ravel()])
    land = field.is_land(nodes).reshape(gx.shape)
    times = np.asarray(times, dtype=float)
    vel = np.stack([field.velocity(float(t), nodes).reshape(*gx.shape, 2) for t in times])
    vel[:, land, :] = np.nan
    return xr.Dataset(
        {
            "u": (("time", "y", "x"), vel[..., 0], {"units": "m s-1"}),
            "v": (("time", "y", "x"), vel[..., 1], {"units": "m s-1"}),
        },
        coords={"time": times, "y": np.asarray(y, float), "x": np.asarray(x, float)},
    )
