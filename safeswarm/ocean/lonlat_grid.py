"""A current field in the metres of a local frame, interpolated on the source's lon/lat grid.

See :class:`LonLatGridField`.

A position q = (x, y) is mapped to (lon, lat), the east/north current is the trilinear
interpolant in (t, lat, lon) of the source there, and the vector is mapped into the frame's
axes with the frame Jacobian J: v(t, q) = J(q) B(t, lat(q), lon(q)). Trajectories are then
those of the source's interpolant, as in OceanParcels or OpenDrift.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from numba import njit

from safeswarm.geo import LocalFrame, deg_to_m
from safeswarm.ocean.grid_base import GridFieldBase
from safeswarm.ocean.interp import (
    OutOfBounds,
    canonical_source,
    cell,
    data_longitude,
    inscribed_box,
    time_cell,
    trilinear,
)

__all__ = ["LonLatGridField"]


@njit(cache=True)
def _bilinear_at(grid, iy, ix, wy, wx, c):
    """grid[y, x, c] bilinear at cell (iy, ix) with weights (wy, wx): one scalar."""
    return (1 - wy) * ((1 - wx) * grid[iy, ix, c] + wx * grid[iy, ix + 1, c]) + wy * (
        (1 - wx) * grid[iy + 1, ix, c] + wx * grid[iy + 1, ix + 1, c]
    )


@njit(cache=True)
def _bilinear_slice(grid, t, iy, ix, wy, wx, c):
    """grid[t, y, x, c] bilinear in slice t at cell (iy, ix) with weights (wy, wx)."""
    return (1 - wy) * ((1 - wx) * grid[t, iy, ix, c] + wx * grid[t, iy, ix + 1, c]) + wy * (
        (1 - wx) * grid[t, iy + 1, ix, c] + wx * grid[t, iy + 1, ix + 1, c]
    )


@njit(cache=True)
def _lonlat_eval(src, lon, lat, chart, cx, cy, it, wt, xy, out):
    """out[k] = v at frame point xy[k] in time cell (it, wt).

    Returns whether a point was clamped to the chart (or is non-finite).

    (lambda, phi, J) = the chart chart[y, x, (lon, lat, J00, J01, J10, J11)] bilinear at the
    clamped point; (e, n) = src[t, lat, lon, (east, north)] trilinear at (t, phi, lambda);
    v = J (e, n). One loop body for all points (a separate per-point function is about
    twice as slow once compiled).
    """
    it1 = it + 1 if wt > 0.0 else it
    outside = False
    for k in range(xy.shape[0]):
        px, py = xy[k, 0], xy[k, 1]
        outside = outside or not (cx[0] <= px <= cx[-1] and cy[0] <= py <= cy[-1])
        ix, wx = cell(cx, min(max(px, cx[0]), cx[-1]))
        iy, wy = cell(cy, min(max(py, cy[0]), cy[-1]))
        jx, ax = cell(lon, _bilinear_at(chart, iy, ix, wy, wx, 0))
        jy, ay = cell(lat, _bilinear_at(chart, iy, ix, wy, wx, 1))
        e = (1 - wt) * _bilinear_slice(src, it, jy, jx, ay, ax, 0) + wt * _bilinear_slice(
            src, it1, jy, jx, ay, ax, 0
        )
        n = (1 - wt) * _bilinear_slice(src, it, jy, jx, ay, ax, 1) + wt * _bilinear_slice(
            src, it1, jy, jx, ay, ax, 1
        )
        j00 = _bilinear_at(chart, iy, ix, wy, wx, 2)
        j01 = _bilinear_at(chart, iy, ix, wy, wx, 3)
        j10 = _bilinear_at(chart, iy, ix, wy, wx, 4)
        j11 = _bilinear_at(chart, iy, ix, wy, wx, 5)
        out[k, 0] = j00 * e + j01 * n
        out[k, 1] = j10 * e + j11 * n
    return outside


@njit(cache=True)
def _chart_lonlat(chart, cx, cy, xy):
    """(N, 2) (lon, lat) of the points xy (N, 2): the chart bilinear at each clamped point."""
    out = np.empty((xy.shape[0], 2))
    for k in range(xy.shape[0]):
        ix, wx = cell(cx, min(max(xy[k, 0], cx[0]), cx[-1]))
        iy, wy = cell(cy, min(max(xy[k, 1], cy[0]), cy[-1]))
        out[k, 0] = _bilinear_at(chart, iy, ix, wy, wx, 0)
        out[k, 1] = _bilinear_at(chart, iy, ix, wy, wx, 1)
    return out


@njit(cache=True)
def _lonlat_rk4(src, lon, lat, chart, cx, cy, time, steady, xy, u, t, h, n_sub):
    """Positions (n_sub, N, 2) after each RK4 sub-step of q' = v(q, t) + u.

    v of :func:`_lonlat_eval`, stage by stage for all vessels; and whether any stage was evaluated
    outside the chart or the time range.
    """
    n = xy.shape[0]
    out = np.empty((n_sub, n, 2))
    q = xy.copy()
    k = np.empty((4, n, 2))
    stage = np.empty((n, 2))
    outside = False
    for s in range(n_sub):
        ts = t + s * h
        for m, (tm, c) in enumerate(((ts, 0.5 * h), (ts + 0.5 * h, 0.5 * h),
                                     (ts + 0.5 * h, h), (ts + h, 0.0))):  # fmt: skip
            it, wt, o = time_cell(time, steady, tm)
            source = q if m == 0 else stage
            o = _lonlat_eval(src, lon, lat, chart, cx, cy, it, wt, source, k[m]) or o
            outside = outside or o
            for p in range(n):  # k_m += u; the next stage at q + c k_m
                for d in range(2):
                    k[m, p, d] += u[p, d]
                    stage[p, d] = q[p, d] + c * k[m, p, d]
        for p in range(n):
            for d in range(2):
                q[p, d] += (h / 6.0) * (
                    k[0, p, d] + 2.0 * k[1, p, d] + 2.0 * k[2, p, d] + k[3, p, d]
                )
        out[s] = q
    return out, outside


class LonLatGridField(GridFieldBase):
    """A :class:`CurrentField` in a frame's metres, interpolated on a lon/lat source grid.

    The current at time t and frame position q = (x, y) is

        v(t, q) = J(q) B(t, lambda(q), phi(q)),

    where (lambda, phi) = ``frame.to_lonlat(q)``, B is the trilinear interpolant in
    (t, lat, lon) of the source's (east, north) components with land cells as zero, and J the
    frame Jacobian d(x, y)/d(s_e, s_n) (:meth:`LocalFrame.jacobian`). Since
    ds_e = N cos(phi) dlambda and ds_n = M dphi, q' = v(t, q) is the change of variables of
    lambda' = B_e / (N cos phi), phi' = B_n / M: the paths are those of the source's
    interpolant integrated in lon/lat, with no second interpolation.

    The map q -> (lambda, phi, J) is tabulated once on a metric chart of spacing <= ``chart_dx``
    and interpolated bilinearly (exact at the chart's nodes ``x``, ``y``). Its error is
    O(chart_dx^2 / R): at 2 km about 0.04 m in position (25 degrees latitude; 0.17 m at 60)
    and 1e-8 in J, far below the source's interpolation error.

    Parameters
    ----------
    ds : xarray.Dataset
        Canonical lon/lat Dataset (see :meth:`GridField.from_dataset`). A single time slice
        gives a steady field defined for all times.
    frame : LocalFrame
        Frame the positions and velocities are in.
    bounds : (xmin, xmax, ymin, ymax), optional
        The field's domain [m]; default: the largest frame-aligned box inside the data, less
        the source's latitude spacing. A box that reaches outside the data raises
        ``ValueError``.
    chart_dx : float
        Largest spacing [m] of the tabulated map (default 2 km).
    out_of_bounds : {"raise", "clamp"}
        As for :class:`GridField`: a query outside the domain or time range raises
        :class:`OutOfDomainError`, or is evaluated at the nearest point of the domain.

    Attributes
    ----------
    lon, lat : numpy.ndarray
        The source's axes [deg] (lon in the data's convention).
    x, y : numpy.ndarray
        The chart's nodes [m], spanning the domain.
    time : numpy.ndarray
        The source's times [POSIX s].
    land : numpy.ndarray
        Source cells (lat, lon) that are land (NaN in any time or component); a point is
        land where the bilinear land fraction at its (lon, lat) is >= 1/2.
    """

    _what = "LonLatGridField query"

    def __init__(
        self,
        ds: xr.Dataset,
        frame: LocalFrame,
        *,
        bounds: tuple[float, float, float, float] | None = None,
        chart_dx: float = 2000.0,
        out_of_bounds: OutOfBounds = "raise",
    ) -> None:
        super().__init__(out_of_bounds)
        if not (np.isfinite(chart_dx) and chart_dx > 0):
            raise ValueError(f"chart_dx: must be finite and positive, got {chart_dx!r}")
        self.lon, self.lat, src, wet = canonical_source(ds)
        if not np.any(wet):
            raise ValueError("LonLatGridField: every cell is land or NaN")
        self._set_time(ds["time"].values)
        if bounds is None:
            margin = deg_to_m(float(np.median(np.diff(self.lat))))
            bounds = inscribed_box(frame, self.lon, self.lat, margin=margin)
        xmin, xmax, ymin, ymax = (float(b) for b in bounds)
        if not (xmin < xmax and ymin < ymax):
            raise ValueError(f"bounds: need xmin < xmax and ymin < ymax, got {bounds}")
        self.x = np.linspace(xmin, xmax, int(np.ceil((xmax - xmin) / chart_dx)) + 1)
        self.y = np.linspace(ymin, ymax, int(np.ceil((ymax - ymin) / chart_dx)) + 1)
        gx, gy = np.meshgrid(self.x, self.y)
        nlon, nlat = frame.to_lonlat(gx, gy)
        jac = frame.jacobian(nlon, nlat)
        nlon = data_longitude(nlon, self.lon, self.lat, nlat)
        chart = np.stack([nlon, nlat, *(jac[..., i, j] for i in (0, 1) for j in (0, 1))], -1)
        self._chart = np.ascontiguousarray(chart)
        self._src = np.ascontiguousarray(src)
        self.land = ~wet
        self._land_f = np.ascontiguousarray(self.land.astype(float)[None, :, :, None])
        self.frame = frame
        self.chart_dx = float(chart_dx)
        self.attrs = {**ds.attrs, "frame_lon0": frame.lon0, "frame_lat0": frame.lat0}
        self._set_domain((xmin, xmax), (ymin, ymax))

    def _interpolate(self, it: int, wt: float, xy: np.ndarray) -> np.ndarray:
        """The current in the frame's axes: J(q) B(t, lambda(q), phi(q))."""
        out = np.empty_like(xy)
        _lonlat_eval(self._src, self.lon, self.lat, self._chart, self.x, self.y, it, wt, xy, out)
        return out

    def _rk4(
        self, xy: np.ndarray, u: np.ndarray, t: float, h: float, n_sub: int
    ) -> tuple[np.ndarray, bool]:
        return _lonlat_rk4(self._src, self.lon, self.lat, self._chart, self.x, self.y,
                           self.time, self.steady, xy, u, t, h, n_sub)  # fmt: skip

    def lonlat(self, xy: np.ndarray) -> np.ndarray:
        """(lon, lat) [deg] (N, 2) of frame positions ``xy`` (N, 2), as the field maps them."""
        return _chart_lonlat(self._chart, self.x, self.y, self._points(xy))

    def is_land(self, xy: np.ndarray) -> np.ndarray:
        """True where the bilinear land fraction of the source at (lon, lat) is >= 1/2."""
        frac = trilinear(self._land_f, 0, 0.0, self.lon, self.lat, self.lonlat(xy))
        return frac[:, 0] >= 0.5
