"""The CurrentField protocol and the domain every field declares.

A current field answers one question, vectorised over the fleet:

    velocity(t, xy) -> (N, 2) array of (u, v) [m/s] at positions xy (N, 2) [m] and time t [s].

It also declares the space-time box where it is defined (:class:`Domain`) and which points
are land (``is_land``), so that the simulator and the planners can reject a mission that
leaves the data before any work is done.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from safeswarm.errors import OutOfDomainError

__all__ = ["CurrentField", "Domain", "OutOfDomainError"]


@dataclass(frozen=True)
class Domain:
    """Closed space-time box [x0, x1] x [y0, y1] x [t0, t1] (metres, seconds).

    Infinite bounds mean "defined everywhere" (analytic flows).
    """

    x: tuple[float, float] = (-math.inf, math.inf)
    y: tuple[float, float] = (-math.inf, math.inf)
    t: tuple[float, float] = (-math.inf, math.inf)

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Boolean mask (N,) of positions inside the spatial box."""
        xy = np.asarray(xy, dtype=float)
        return (
            (xy[:, 0] >= self.x[0])
            & (xy[:, 0] <= self.x[1])
            & (xy[:, 1] >= self.y[0])
            & (xy[:, 1] <= self.y[1])
        )

    def check(self, t_start: float, t_end: float, xy: np.ndarray, what: str = "query") -> None:
        """Raise :class:`OutOfDomainError` unless [t_start, t_end] and all ``xy`` are inside."""
        if t_start < self.t[0] or t_end > self.t[1]:
            raise OutOfDomainError(
                f"{what}: time window [{t_start:.6g}, {t_end:.6g}] s is outside the field's "
                f"time range [{self.t[0]:.6g}, {self.t[1]:.6g}] s"
            )
        self.check_positions(xy, what)

    def check_positions(self, xy: np.ndarray, what: str = "query") -> None:
        """Raise :class:`OutOfDomainError` naming the rows of ``xy`` outside the spatial box."""
        inside = self.contains(xy)
        if not np.all(inside):
            bad = np.flatnonzero(~inside)
            raise OutOfDomainError(
                f"{what}: {bad.size} position(s) outside the field's domain "
                f"x in [{self.x[0]:.6g}, {self.x[1]:.6g}] m, y in [{self.y[0]:.6g}, "
                f"{self.y[1]:.6g}] m (first rows {bad[:5].tolist()}: "
                f"{np.asarray(xy)[bad[:5]].tolist()})"
            )


@runtime_checkable
class CurrentField(Protocol):
    """Anything that gives surface currents in a metric frame.

    A field may also offer ``advect(t, xy, u, h, n_sub) -> (n_sub, N, 2)``: the positions
    after each of ``n_sub`` classical RK4 steps of length ``h`` of q' = v(q, t) + u (u held
    fixed), computed in one compiled call. The simulator uses it when present; it must
    agree with RK4 on :meth:`velocity` to rounding (the fields' tests check this).
    """

    @property
    def domain(self) -> Domain:
        """Where (and when) the field is defined."""
        ...

    def velocity(self, t: float, xy: np.ndarray) -> np.ndarray:
        """Current (u east, v north) [m/s] at time ``t`` [s], shape (N, 2) for ``xy`` (N, 2)."""
        ...

    def is_land(self, xy: np.ndarray) -> np.ndarray:
        """Boolean mask (N,) of positions on land."""
        ...
