"""Analytic current fields in metres and seconds, shared by tests, examples and benchmarks.

Each flow is a frozen dataclass whose constants are its fields. All are divergence-free
(they derive from a stream function psi with u = -d psi/dy, v = d psi/dx). Flows with a
closed-form flow map expose ``flow_map(t0, xy, t1)`` so that integrators can be checked
against the exact solution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from safeswarm import _libm as libm
from safeswarm.ocean.base import Domain

__all__ = ["AnalyticFlow", "DoubleGyre", "Highway", "MovingEddy", "SteadyVortex", "UniformFlow"]


class AnalyticFlow:
    """Base of the analytic flows: defined everywhere unless a subclass narrows it, no land."""

    @property
    def domain(self) -> Domain:
        """The unbounded plane, for all time."""
        return Domain()

    def is_land(self, xy: np.ndarray) -> np.ndarray:
        """No land anywhere."""
        return np.zeros(np.asarray(xy).shape[0], dtype=bool)

    def velocity(self, t: float, xy: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        """The current (N, 2) [m/s] at positions ``xy`` (N, 2) and time ``t``."""
        raise NotImplementedError


@dataclass(frozen=True)
class UniformFlow(AnalyticFlow):
    """Spatially and temporally constant current (u, v) [m/s]; stream function psi = v x - u y."""

    u: float = 0.0
    v: float = 0.0

    def velocity(self, t: float, xy: np.ndarray) -> np.ndarray:
        """The constant current (u, v) at every position."""
        out = np.empty((np.asarray(xy).shape[0], 2))
        out[:, 0] = self.u
        out[:, 1] = self.v
        return out

    def flow_map(self, t0: float, xy: np.ndarray, t1: float) -> np.ndarray:
        """Exact positions at ``t1`` of particles at ``xy`` at ``t0``: xy + (u, v)(t1 - t0)."""
        return np.asarray(xy, float) + np.array([self.u, self.v]) * (t1 - t0)


def _gaussian_swirl(rel: np.ndarray, omega: float, radius: float) -> np.ndarray:
    """Azimuthal velocity of a Gaussian vortex at offsets ``rel`` (N, 2) from its centre.

    Angular velocity Omega(r) = omega exp(-r^2 / radius^2), so
    (u, v) = Omega(r) (-dy, dx); stream function psi = -omega radius^2 / 2 exp(-r^2/radius^2).
    """
    ang = omega * libm.exp(-(rel[:, 0] ** 2 + rel[:, 1] ** 2) / radius**2)
    return np.column_stack([-ang * rel[:, 1], ang * rel[:, 0]])


def _rotate(rel: np.ndarray, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.column_stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]])


@dataclass(frozen=True)
class SteadyVortex(AnalyticFlow):
    """Steady Gaussian vortex centred on (x0, y0).

    Angular velocity Omega(r) = omega exp(-r^2 / radius^2) [rad/s] (omega > 0: counter-
    clockwise); the peak speed omega radius e^{-1/2} / sqrt(2) is reached at r = radius/sqrt 2.
    Particles move on circles, so the flow map is a rotation by Omega(r) (t1 - t0).
    """

    x0: float = 0.0
    y0: float = 0.0
    omega: float = 5e-5
    radius: float = 20_000.0

    def velocity(self, t: float, xy: np.ndarray) -> np.ndarray:
        """The Gaussian swirl about (x0, y0)."""
        rel = np.asarray(xy, float) - (self.x0, self.y0)
        return _gaussian_swirl(rel, self.omega, self.radius)

    def flow_map(self, t0: float, xy: np.ndarray, t1: float) -> np.ndarray:
        """Positions at ``t1`` of vessels at ``xy`` at ``t0``: the exact rotation about (x0, y0)."""
        rel = np.asarray(xy, float) - (self.x0, self.y0)
        ang = self.omega * libm.exp(-(rel**2).sum(axis=1) / self.radius**2) * (t1 - t0)
        return _rotate(rel, ang) + (self.x0, self.y0)


@dataclass(frozen=True)
class MovingEddy(AnalyticFlow):
    """A Gaussian vortex carried by a uniform background drift c = (drift_u, drift_v).

    v(x, t) = c + w(x - x0 - c t), with w the swirl of :class:`SteadyVortex`; the eddy centre
    is at (x0, y0) at t = 0. In the frame moving with c particles rotate on circles, which
    gives the exact flow map.
    """

    x0: float = 0.0
    y0: float = 0.0
    drift_u: float = 0.1
    drift_v: float = 0.0
    omega: float = 5e-5
    radius: float = 20_000.0

    def _centre(self, t: float) -> np.ndarray:
        return np.array([self.x0 + self.drift_u * t, self.y0 + self.drift_v * t])

    def velocity(self, t: float, xy: np.ndarray) -> np.ndarray:
        """The Gaussian swirl about the drifting centre, plus the drift."""
        rel = np.asarray(xy, float) - self._centre(t)
        return _gaussian_swirl(rel, self.omega, self.radius) + (self.drift_u, self.drift_v)

    def flow_map(self, t0: float, xy: np.ndarray, t1: float) -> np.ndarray:
        """Positions at ``t1`` of vessels at ``xy`` at ``t0`` (exact flow map)."""
        rel = np.asarray(xy, float) - self._centre(t0)
        ang = self.omega * libm.exp(-(rel**2).sum(axis=1) / self.radius**2) * (t1 - t0)
        return _rotate(rel, ang) + self._centre(t1)


@njit(cache=True)
def _double_gyre(xy: np.ndarray, width: float, u0: float, s: float) -> np.ndarray:
    """The double-gyre velocity of :class:`DoubleGyre` at xy (N, 2) for s = s(t) (numba)."""
    out = np.empty_like(xy)
    for k in range(xy.shape[0]):
        xn = 2.0 * xy[k, 0] / width
        yn = xy[k, 1] / width
        f = s * xn * xn + (1.0 - 2.0 * s) * xn
        dfdx = 2.0 * s * xn + 1.0 - 2.0 * s
        out[k, 0] = -u0 * np.sin(np.pi * f) * np.cos(np.pi * yn)
        out[k, 1] = 2.0 * u0 * np.cos(np.pi * f) * np.sin(np.pi * yn) * dfdx
    return out


@njit(cache=True)
def _double_gyre_point(x, y, t, width, u0, eps, period):
    s = eps * np.sin(2.0 * np.pi * t / period)
    xn = 2.0 * x / width
    yn = y / width
    f = s * xn * xn + (1.0 - 2.0 * s) * xn
    dfdx = 2.0 * s * xn + 1.0 - 2.0 * s
    return (-u0 * np.sin(np.pi * f) * np.cos(np.pi * yn),
            2.0 * u0 * np.cos(np.pi * f) * np.sin(np.pi * yn) * dfdx)  # fmt: skip


@njit(cache=True)
def _double_gyre_rk4(xy, u, t, h, n_sub, width, u0, eps, period):
    """Positions (n_sub, N, 2) after each RK4 sub-step of q' = v(q, t) + u (numba)."""
    out = np.empty((n_sub, xy.shape[0], 2))
    for p in range(xy.shape[0]):
        x, y, ux, uy = xy[p, 0], xy[p, 1], u[p, 0], u[p, 1]
        for s in range(n_sub):
            ts = t + s * h
            a = _double_gyre_point(x, y, ts, width, u0, eps, period)
            k1x, k1y = a[0] + ux, a[1] + uy
            a = _double_gyre_point(x + 0.5 * h * k1x, y + 0.5 * h * k1y, ts + 0.5 * h,
                                   width, u0, eps, period)  # fmt: skip
            k2x, k2y = a[0] + ux, a[1] + uy
            a = _double_gyre_point(x + 0.5 * h * k2x, y + 0.5 * h * k2y, ts + 0.5 * h,
                                   width, u0, eps, period)  # fmt: skip
            k3x, k3y = a[0] + ux, a[1] + uy
            a = _double_gyre_point(x + h * k3x, y + h * k3y, ts + h, width, u0, eps, period)
            k4x, k4y = a[0] + ux, a[1] + uy
            x += (h / 6.0) * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
            y += (h / 6.0) * (k1y + 2.0 * k2y + 2.0 * k3y + k4y)
            out[s, p, 0] = x
            out[s, p, 1] = y
    return out


@dataclass(frozen=True)
class DoubleGyre(AnalyticFlow):
    """Time-periodic double gyre on the square [0, W] x [0, W] [m].

    With xn = 2x/W, yn = y/W, s(t) = epsilon sin(2 pi t / period) and
    f(xn, t) = s xn^2 + (1 - 2 s) xn, the stream function psi = (U0 W / pi) sin(pi f) sin(pi yn)
    gives

        u = -U0 sin(pi f) cos(pi yn),   v = 2 U0 cos(pi f) sin(pi yn) df/dxn,

    with df/dxn = 2 s xn + 1 - 2 s. Speeds reach 2 U0 (1 + 2 epsilon) (1.5 m/s for the
    defaults). The boundary of the square is a streamline, so the domain is the square.
    """

    width: float = 200_000.0
    u0: float = 0.5
    epsilon: float = 0.25
    period: float = 24 * 3600.0

    @property
    def domain(self) -> Domain:
        """The square [0, width]^2."""
        return Domain(x=(0.0, self.width), y=(0.0, self.width))

    def velocity(self, t: float, xy: np.ndarray) -> np.ndarray:
        """The double gyre's velocity at time ``t``."""
        s = self.epsilon * np.sin(2.0 * np.pi * t / self.period)
        return _double_gyre(np.ascontiguousarray(xy, dtype=float), self.width, self.u0, s)

    def advect(self, t: float, xy: np.ndarray, u: np.ndarray, h: float, n_sub: int) -> np.ndarray:
        """Positions (n_sub, N, 2) after each RK4 sub-step of length ``h`` of q' = v + u."""
        return _double_gyre_rk4(np.ascontiguousarray(xy, dtype=float),
                                np.ascontiguousarray(u, dtype=float), float(t), float(h),
                                int(n_sub), self.width, self.u0, self.epsilon,
                                self.period)  # fmt: skip


@dataclass(frozen=True)
class Highway(AnalyticFlow):
    """A steady eastward jet ("highway") along y = y0 with a sech^2 profile.

    u(y) = speed sech^2((y - y0) / width), v = 0 (psi = -speed width tanh((y - y0)/width)).
    Particles move along straight lines at their own speed, so the flow map is exact.
    """

    y0: float = 0.0
    width: float = 5_000.0
    speed: float = 1.0

    def velocity(self, t: float, xy: np.ndarray) -> np.ndarray:
        """The jet u = speed / cosh^2((y - y0) / width), v = 0."""
        xy = np.asarray(xy, float)
        u = self.speed / libm.cosh((xy[:, 1] - self.y0) / self.width) ** 2
        return np.column_stack([u, np.zeros_like(u)])

    def flow_map(self, t0: float, xy: np.ndarray, t1: float) -> np.ndarray:
        """Positions at ``t1`` of vessels at ``xy`` at ``t0`` (exact: the jet is steady along x)."""
        xy = np.asarray(xy, float)
        return xy + self.velocity(t0, xy) * (t1 - t0)
