"""What the two grid fields share: the time axis, the space-time box and the checked queries.

:class:`GridFieldBase` is the base of :class:`~safeswarm.ocean.gridded.GridField` (a metric
grid) and :class:`~safeswarm.ocean.lonlat_grid.LonLatGridField` (a lon/lat grid seen in a
frame's metres). Both interpolate linearly in time between the slices of a strictly
increasing time axis t_0 < ... < t_K (a single slice: a steady field defined for all times),
answer in a box [x_0, x_1] x [y_0, y_1] of metres, and treat a query outside the box or the
time range alike: "raise" raises :class:`~safeswarm.ocean.base.OutOfDomainError`, "clamp"
evaluates at the nearest point of the box and time range
(:func:`~safeswarm.ocean.interp.query_points`, :func:`~safeswarm.ocean.interp.query_time`).
A subclass gives the interpolant at one time cell (``_interpolate``) and the compiled RK4
sub-steps of q' = v(q, t) + u (``_rk4``); the base checks the inputs and the domain.
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from typing import ClassVar

import numpy as np

from safeswarm.ocean.base import Domain, OutOfDomainError
from safeswarm.ocean.interp import (
    OutOfBounds,
    checked_axis,
    query_points,
    query_time,
    to_posix_seconds,
)

__all__ = ["GridFieldBase"]


class GridFieldBase(abc.ABC):
    """The time axis, domain and checked queries of a field interpolated on a grid.

    Parameters
    ----------
    out_of_bounds : {"raise", "clamp"}
        A query outside the domain or time range raises :class:`OutOfDomainError`
        ("raise") or is evaluated at the nearest point of the domain ("clamp").

    Attributes
    ----------
    time : numpy.ndarray
        The times [POSIX s] of the slices.
    steady : bool
        Whether there is a single slice (the field is then defined for all times).
    """

    #: What the errors of a query name, e.g. "GridField query".
    _what: ClassVar[str]

    def __init__(self, out_of_bounds: OutOfBounds) -> None:
        if out_of_bounds not in ("raise", "clamp"):
            raise ValueError(f"out_of_bounds: expected 'raise' or 'clamp', got {out_of_bounds!r}")
        self.out_of_bounds = out_of_bounds

    def _set_time(self, values: np.ndarray) -> None:
        """Set ``time`` (POSIX seconds, strictly increasing unless one slice) and ``steady``."""
        times = to_posix_seconds(values)
        self.steady = times.size == 1
        self.time = times if self.steady else checked_axis(times, "time")

    def _set_domain(self, x: tuple[float, float], y: tuple[float, float]) -> None:
        """Set the domain: the box ``x`` x ``y`` [m] and the time range (all times if steady)."""
        t = (-np.inf, np.inf) if self.steady else (float(self.time[0]), float(self.time[-1]))
        self._domain = Domain(x=x, y=y, t=t)

    @property
    def domain(self) -> Domain:
        """The space-time box the field answers in."""
        return self._domain

    def _points(self, xy: np.ndarray) -> np.ndarray:
        return query_points(xy, self._domain, self.out_of_bounds, self._what)

    @abc.abstractmethod
    def _interpolate(self, it: int, wt: float, xy: np.ndarray) -> np.ndarray:
        """The current (N, 2) at checked positions ``xy`` in time cell (it, wt)."""

    @abc.abstractmethod
    def _rk4(
        self, xy: np.ndarray, u: np.ndarray, t: float, h: float, n_sub: int
    ) -> tuple[np.ndarray, bool]:
        """The RK4 positions (n_sub, N, 2) and whether a stage left the space-time box."""

    def velocity(self, t: float, xy: np.ndarray) -> np.ndarray:
        """Current [m/s] at time ``t`` [s] and positions ``xy`` (N, 2) [m], shape (N, 2)."""
        xy = self._points(xy)
        it, wt = query_time(self.time, self.steady, t, self.out_of_bounds, self._what)
        return self._interpolate(it, wt, xy)

    def at_points(self, xy: np.ndarray) -> Callable[[float], np.ndarray]:
        """``t -> velocity(t, xy)`` for fixed positions, value for value.

        The positions are checked once (an :class:`OutOfDomainError` now, not at each call);
        a subclass may also locate them on its grid once (:class:`GridField` does), which
        is what a caller that samples the same nodes at many times (the HJ solver) saves.
        """
        xy = self._points(xy)
        prepared = self._prepare(xy)

        def at(t: float) -> np.ndarray:
            it, wt = query_time(self.time, self.steady, t, self.out_of_bounds, self._what)
            return prepared(it, wt)

        return at

    def _prepare(self, xy: np.ndarray) -> Callable[[int, float], np.ndarray]:
        """``(it, wt) -> _interpolate(it, wt, xy)`` for checked positions ``xy``."""
        return lambda it, wt: self._interpolate(it, wt, xy)

    def advect(self, t: float, xy: np.ndarray, u: np.ndarray, h: float, n_sub: int) -> np.ndarray:
        """Positions (n_sub, N, 2) after each RK4 sub-step of length ``h`` of q' = v + u.

        One compiled call, equal to RK4 on :meth:`velocity` to rounding; with
        ``out_of_bounds="raise"`` a stage outside the space or time range raises
        :class:`OutOfDomainError`, as :meth:`velocity` would.
        """
        xy = self._points(xy)
        u = np.ascontiguousarray(u, dtype=float)
        path, outside = self._rk4(xy, u, float(t), float(h), int(n_sub))
        if outside and self.out_of_bounds == "raise":
            raise OutOfDomainError(
                f"{self._what}: an RK4 stage in [{t:.6g}, {t + n_sub * h:.6g}] s left the "
                f"field's domain {self._domain}"
            )
        return path
