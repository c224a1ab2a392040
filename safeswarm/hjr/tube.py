"""ValueTube: the multi-time value function on (time, y, x) and what a vessel reads from it.

With V(x, t) [s] the multi-time value function for a target reached by T = ``t_end``:

* time to reach  TTR(x, t) = max(V(x, t) + (T - t), 0), infinite where V(x, t) > 0;
* reachable      V(x, t) <= 0 (the target can be reached by T);
* control        u*(x, t) = -u_max grad V / |grad V| (time-optimal heading).

V is interpolated linearly in time and bilinearly between cell centres; grad V is the central
difference at the cell centres (one-sided at the grid edges), interpolated the same way.

:meth:`ValueTube.to_netcdf` writes a tube as a CF-1.8 file (its time axis a CF time
coordinate) and :meth:`ValueTube.from_netcdf` reads it back, time in float seconds.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import xarray as xr
from numba import njit

from safeswarm.hjr.grid import Grid
from safeswarm.hjr.settings import HJSettings

__all__ = ["ValueTube"]

_TIME_TOL = 1e-6  # s

#: Attributes of a tube's time axis in memory: float seconds (POSIX seconds for geographic
#: data, the field's own clock for analytic fields).
TIME_ATTRS = {"units": "s", "long_name": "time"}
#: Attributes of the time axis in a tube file: the same seconds as a CF time coordinate.
_FILE_TIME_ATTRS = {
    "units": "seconds since 1970-01-01 00:00:00",
    "calendar": "standard",
    "standard_name": "time",
    "long_name": "time",
    "axis": "T",
}


@njit(cache=True)
def _gradient_kernel(slab0, slab1, w, x0, y0, dx, xy):
    """(1 - w) grad slab0 + w grad slab1 at xy, bilinear in the cell-centre gradients.

    Central differences at the four cell centres around each point (one-sided at the
    edges), bilinear weights, positions clamped.
    """
    ny, nx = slab0.shape
    out = np.zeros((xy.shape[0], 2))
    for p in range(xy.shape[0]):
        fx = min(max((xy[p, 0] - x0) / dx, 0.0), nx - 1.0)
        fy = min(max((xy[p, 1] - y0) / dx, 0.0), ny - 1.0)
        i = min(int(fx), nx - 2)
        j = min(int(fy), ny - 2)
        wx = fx - i
        wy = fy - j
        for dj in range(2):
            for di in range(2):
                wc = (wx if di else 1.0 - wx) * (wy if dj else 1.0 - wy)
                jj, ii = j + dj, i + di
                il, ir = max(ii - 1, 0), min(ii + 1, nx - 1)
                jl, jr = max(jj - 1, 0), min(jj + 1, ny - 1)
                for slab, wt in ((slab0, 1.0 - w), (slab1, w)):
                    if wt == 0.0:
                        continue
                    gx = (np.float64(slab[jj, ir]) - np.float64(slab[jj, il])) / ((ir - il) * dx)
                    gy = (np.float64(slab[jr, ii]) - np.float64(slab[jl, ii])) / ((jr - jl) * dx)
                    out[p, 0] += wt * wc * gx
                    out[p, 1] += wt * wc * gy
    return out


@njit(cache=True)
def _control_kernel(slab0, slab1, w, x0, y0, dx, xy, u_max):
    """-u_max g / |g| with g = :func:`_gradient_kernel` at xy (0 where g = 0).

    The normalisation of :meth:`ValueTube.control` in the same operations, one call.
    """
    g = _gradient_kernel(slab0, slab1, w, x0, y0, dx, xy)
    for p in range(g.shape[0]):
        norm = np.hypot(g[p, 0], g[p, 1])
        scale = -u_max / norm if norm > 0 else 0.0
        g[p, 0] *= scale
        g[p, 1] *= scale
    return g


class ValueTube:
    """A solved value function; built by :func:`safeswarm.hjr.solve`.

    Parameters
    ----------
    ds : xarray.Dataset
        ``value`` (time, y, x) [s] and ``land`` (y, x) on coords ``time`` [s], ``y``, ``x``
        [m] (cell centres); attrs ``t_end`` [s], ``u_max`` [m/s], ``dx`` [m], target centre and
        radius, solver settings and timings.

    Raises
    ------
    TypeError
        If ``time`` is datetime64 (a tube file opened with time decoding on, which
        :meth:`from_netcdf` avoids).
    """

    def __init__(self, ds: xr.Dataset) -> None:
        if np.issubdtype(ds["time"].dtype, np.datetime64):
            raise TypeError(
                "ds: time is datetime64, expected float seconds; open tube files with "
                "ValueTube.from_netcdf (it reads the CF time axis without decoding it)"
            )
        self.ds = ds
        self._v = ds["value"].values
        self._t = ds["time"].values.astype(float)
        self._x = ds["x"].values.astype(float)
        self._y = ds["y"].values.astype(float)
        self._dx = float(ds.attrs["dx"])
        self.t_end = float(ds.attrs["t_end"])
        self.u_max = float(ds.attrs["u_max"])

    @classmethod
    def from_netcdf(cls, path: str | os.PathLike[str]) -> ValueTube:
        """The tube stored by :meth:`to_netcdf` in ``path``.

        The file is read with ``decode_times=False``, so time stays the float seconds that
        were written, and the time axis gets its in-memory attributes (units "s") back: the
        Dataset equals the one written (``xarray.testing.assert_identical`` holds).
        """
        ds = xr.load_dataset(path, decode_times=False)
        ds["time"].attrs = dict(TIME_ATTRS)
        return cls(ds)

    def to_netcdf(self, path: str | os.PathLike[str]) -> Path:
        """Write the tube as a CF-1.8 file; :meth:`from_netcdf` reads it back.

        The file holds ``ds`` with the time axis as a CF time coordinate: the same float
        seconds in "seconds since 1970-01-01 00:00:00" (``standard_name`` time), i.e. POSIX
        seconds for geographic data, an analytic field's clock read on that axis.

        Returns
        -------
        Path
            ``path``.
        """
        path = Path(path)
        ds = self.ds.copy()
        ds["time"].attrs = dict(_FILE_TIME_ATTRS)
        ds.to_netcdf(path)
        return path

    @property
    def settings(self) -> HJSettings:
        """How the tube was solved (grid spacing, scheme, RK order, CFL, sampling, floor)."""
        return HJSettings.from_attrs(self.ds.attrs)

    @property
    def t0(self) -> float:
        """First time of the tube [s]."""
        return float(self._t[0])

    @property
    def times(self) -> np.ndarray:
        """Output times [s]."""
        return self._t

    @property
    def grid(self) -> Grid:
        """The grid the tube lives on (with its land mask)."""
        return Grid(x=self._x, y=self._y, dx=self._dx, land=self.ds["land"].values)

    @property
    def nbytes(self) -> int:
        """Memory held by the tube's dataset [bytes]."""
        return int(self.ds.nbytes)

    def _time_weights(self, t: float) -> tuple[int, float]:
        if not (self._t[0] - _TIME_TOL <= t <= self._t[-1] + _TIME_TOL):
            raise ValueError(
                f"t = {t:.6g} s is outside the tube's time range [{self._t[0]:.6g}, "
                f"{self._t[-1]:.6g}] s"
            )
        k = min(max(int(np.searchsorted(self._t, t, side="right")) - 1, 0), self._t.size - 2)
        w = min(max(float((t - self._t[k]) / (self._t[k + 1] - self._t[k])), 0.0), 1.0)
        return k, w

    def _cells(self, xy: np.ndarray):
        """Lower-left cell indices and bilinear weights of (clamped) positions."""
        fx = np.clip((xy[:, 0] - self._x[0]) / self._dx, 0.0, self._x.size - 1.0)
        fy = np.clip((xy[:, 1] - self._y[0]) / self._dx, 0.0, self._y.size - 1.0)
        i = np.minimum(fx.astype(np.intp), self._x.size - 2)
        j = np.minimum(fy.astype(np.intp), self._y.size - 2)
        return i, j, fx - i, fy - j

    @staticmethod
    def _points(xy: np.ndarray) -> np.ndarray:
        xy = np.asarray(xy, dtype=float)
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise ValueError(f"xy: expected shape (N, 2), got {xy.shape}")
        if not np.all(np.isfinite(xy)):
            raise ValueError("xy: non-finite positions")
        return xy

    def _inside(self, xy: np.ndarray) -> np.ndarray:
        return (
            (xy[:, 0] >= self._x[0])
            & (xy[:, 0] <= self._x[-1])
            & (xy[:, 1] >= self._y[0])
            & (xy[:, 1] <= self._y[-1])
        )

    def value(self, t: float, xy: np.ndarray) -> np.ndarray:
        """V(x, t) [s] at positions (N, 2), linear in t and bilinear in x (clamped to the grid)."""
        xy = self._points(xy)
        k, w = self._time_weights(t)
        i, j, wx, wy = self._cells(xy)
        out = np.zeros(xy.shape[0])
        for slab, wt in ((self._v[k], 1.0 - w), (self._v[k + 1], w)):
            if wt == 0.0:
                continue
            out += wt * (
                (1 - wy) * ((1 - wx) * slab[j, i] + wx * slab[j, i + 1])
                + wy * ((1 - wx) * slab[j + 1, i] + wx * slab[j + 1, i + 1])
            )
        return out

    def time_to_reach(self, t: float, xy: np.ndarray) -> np.ndarray:
        """TTR(x, t) = max(V + (T - t), 0) [s]; inf where V > 0 or outside the grid."""
        xy = self._points(xy)
        val = self.value(t, xy)
        ttr = np.maximum(val + (self.t_end - t), 0.0)
        return np.where((val <= 0.0) & self._inside(xy), ttr, np.inf)

    def reachable(self, t: float, xy: np.ndarray) -> np.ndarray:
        """Mask (N,): V(x, t) <= 0 and x inside the grid."""
        xy = self._points(xy)
        return (self.value(t, xy) <= 0.0) & self._inside(xy)

    def gradient(self, t: float, xy: np.ndarray) -> np.ndarray:
        """Grad V(x, t) [s/m] (N, 2): central differences at the centres, interpolated.

        With (i, j) the cell centres around x and (wx, wy) its bilinear weights,
        grad V = sum_corners w_c [(1 - w) D V_k + w D V_{k+1}] where D is the central
        difference (V[j, i+1] - V[j, i-1]) / (2 dx) (one-sided at the grid edges). A numba
        kernel; the slow reference is in the tests.
        """
        xy = self._points(xy)
        k, w = self._time_weights(t)
        return _gradient_kernel(self._v[k], self._v[k + 1], w, self._x[0], self._y[0],
                                self._dx, np.ascontiguousarray(xy))  # fmt: skip

    def control(self, t: float, xy: np.ndarray) -> np.ndarray:
        """u*(x, t) = -u_max grad V / |grad V| [m/s] (N, 2); zero where grad V vanishes.

        Positions outside the grid use the gradient at the nearest grid point.
        """
        xy = self._points(xy)
        k, w = self._time_weights(t)
        return _control_kernel(self._v[k], self._v[k + 1], w, self._x[0], self._y[0], self._dx,
                               np.ascontiguousarray(xy), self.u_max)  # fmt: skip
