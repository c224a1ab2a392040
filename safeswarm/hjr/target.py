"""Target sets for reachability: a disk with its signed distance and outward normal."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Disk"]


@dataclass(frozen=True)
class Disk:
    """The closed disk |x - center| <= radius [m].

    Parameters
    ----------
    center : (x, y)
        Centre [m].
    radius : float
        Radius [m], finite and positive.
    """

    center: tuple[float, float]
    radius: float

    def __post_init__(self) -> None:
        c = np.asarray(self.center, dtype=float)
        if c.shape != (2,) or not np.all(np.isfinite(c)):
            raise ValueError(f"Disk.center: expected two finite coordinates, got {self.center!r}")
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"Disk.radius: must be finite and positive, got {self.radius!r}")
        object.__setattr__(self, "center", (float(c[0]), float(c[1])))
        object.__setattr__(self, "radius", float(self.radius))

    def signed_distance(self, xy: np.ndarray) -> np.ndarray:
        """sd(x) = |x - c| - r [m] for positions (N, 2): negative inside, zero on the circle."""
        rel = np.asarray(xy, dtype=float) - self.center
        return np.hypot(rel[:, 0], rel[:, 1]) - self.radius

    def outward_normal(self, xy: np.ndarray) -> np.ndarray:
        """n(x) = (x - c) / |x - c| (N, 2); zero at the centre, where it is undefined."""
        rel = np.asarray(xy, dtype=float) - self.center
        norm = np.hypot(rel[:, 0], rel[:, 1])[:, None]
        return np.divide(rel, norm, out=np.zeros_like(rel), where=norm > 0)

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """Mask (N,) of positions in the closed disk."""
        return self.signed_distance(xy) <= 0.0
