"""Performance policies: each vessel's own controller, blind to the rest of the fleet.

A :class:`PerformancePolicy` has a ``name`` (recorded in trajectories), ``reset(mission)``
(called by the simulator before the first step) and ``policy(t, xy) -> (N, 2)`` controls
[m/s] with |u_i| <= U_max,i. The time-optimal HJ planner lives in :mod:`safeswarm.hjr`;
this module holds the protocol and the simple policies; :class:`FunctionPolicy` turns a plain
function ``f(t, xy)`` into one.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np

from safeswarm.missions import Mission

__all__ = ["Drift", "FunctionPolicy", "PerformancePolicy", "StraightToTarget"]


@runtime_checkable
class PerformancePolicy(Protocol):
    """A per-vessel performance controller."""

    name: str

    def reset(self, mission: Mission) -> None:
        """Prepare for ``mission`` (its target, its horizon); called before the first step."""
        ...

    def __call__(self, t: float, xy: np.ndarray) -> np.ndarray:
        """Controls (N, 2) [m/s] for positions ``xy`` (N, 2) [m] at time ``t`` [s]."""
        ...


class FunctionPolicy:
    """A stateless policy from a function: u = f(t, xy); ``reset`` does nothing.

    Parameters
    ----------
    fn : callable
        ``fn(t, xy) -> (N, 2)`` controls [m/s].
    name : str, optional
        Recorded name (default: the function's ``__name__``).
    """

    def __init__(self, fn: Callable[[float, np.ndarray], np.ndarray], name: str | None = None):
        if not callable(fn):
            raise TypeError(f"FunctionPolicy: expected a callable f(t, xy), got {fn!r}")
        self.fn = fn
        self.name = name if name is not None else getattr(fn, "__name__", "function")

    def reset(self, mission: Mission) -> None:
        """Nothing to prepare."""

    def __call__(self, t: float, xy: np.ndarray) -> np.ndarray:
        """Thrust (N, 2) [m/s] of the wrapped function at time ``t`` and positions ``xy``."""
        return self.fn(t, xy)


class Drift:
    """No thrust: u_i = 0, the vessels drift with the current (passive drifters)."""

    name = "drift"

    def reset(self, mission: Mission) -> None:
        """Nothing to prepare."""

    def __call__(self, t: float, xy: np.ndarray) -> np.ndarray:
        """Zero thrust (N, 2) at positions ``xy`` (N, 2)."""
        return np.zeros_like(np.asarray(xy, dtype=float))


class StraightToTarget:
    """Full thrust towards the target centre, ignoring the currents.

    u_i = U_max,i (x_T - q_i) / |x_T - q_i|, and u_i = 0 exactly at the centre.

    Parameters
    ----------
    u_max : float or array (N,)
        Thrust [m/s].
    target : (x, y), optional
        Target centre [m]; :meth:`reset` sets it from the mission.
    """

    name = "straight"

    def __init__(self, u_max: float | np.ndarray, target: tuple[float, float] | None = None):
        self.u_max = np.asarray(u_max, dtype=float)
        if not np.all(np.isfinite(self.u_max) & (self.u_max > 0)):
            raise ValueError(f"u_max: must be finite and positive, got {u_max!r}")
        self.target = None if target is None else np.asarray(target, dtype=float)

    def reset(self, mission: Mission) -> None:
        """Aim at ``mission.target``."""
        self.target = mission.target_xy

    def __call__(self, t: float, xy: np.ndarray) -> np.ndarray:
        """Thrust (N, 2) [m/s] of full speed towards the target at positions ``xy`` (N, 2)."""
        if self.target is None:
            raise RuntimeError("StraightToTarget: no target; pass one or call reset(mission)")
        d = self.target - np.asarray(xy, dtype=float)
        dist = np.hypot(d[:, 0], d[:, 1])
        scale = np.divide(self.u_max, dist, out=np.zeros_like(dist), where=dist > 0)
        return d * scale[:, None]
