"""A regular metric grid of cell centres, with an optional land (obstacle) mask.

The grid covers the box [xmin, xmax] x [ymin, ymax] [m] with square cells of side dx; values
live at the cell centres

    x_i = xmin + (i + 1/2) dx,  i = 0..nx-1,     y_j = ymin + (j + 1/2) dx,  j = 0..ny-1,

so a 200 km square with dx = 1 km has exactly 200 x 200 cells. Arrays on the grid have shape
(ny, nx) (row j is y_j), the layout of an xarray ``(y, x)`` field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from safeswarm.ocean.base import CurrentField

__all__ = ["Grid"]


@dataclass(frozen=True, eq=False)
class Grid:
    """Cell-centred regular grid in a metric frame.

    Attributes
    ----------
    x : array (nx,)
        Cell-centre abscissae [m], spacing ``dx``.
    y : array (ny,)
        Cell-centre ordinates [m], spacing ``dx``.
    dx : float
        Cell side [m] (the same along x and y).
    land : array (ny, nx) of bool
        Obstacle cells: the value function does not propagate through them.
    """

    x: np.ndarray
    y: np.ndarray
    dx: float
    land: np.ndarray

    def __post_init__(self) -> None:
        for name in ("x", "y"):
            axis = np.asarray(getattr(self, name), dtype=float)
            if axis.ndim != 1 or axis.size < 7:
                raise ValueError(f"Grid.{name}: need a 1-D axis with at least 7 cells")
            if not np.allclose(np.diff(axis), self.dx, rtol=1e-9, atol=0.0):
                raise ValueError(f"Grid.{name}: cell centres must be spaced by dx = {self.dx}")
            axis.setflags(write=False)
            object.__setattr__(self, name, axis)
        land = np.asarray(self.land, dtype=bool)
        if land.shape != self.shape:
            raise ValueError(f"Grid.land: expected shape {self.shape}, got {land.shape}")
        if np.all(land):
            raise ValueError("Grid.land: every cell is land")
        land = land.copy()
        land.setflags(write=False)
        object.__setattr__(self, "land", land)

    @classmethod
    def uniform(
        cls,
        xmin: float,
        xmax: float,
        ymin: float,
        ymax: float,
        dx: float,
        land: np.ndarray | None = None,
    ) -> Grid:
        """Grid of square cells of side ``dx`` covering [xmin, xmax] x [ymin, ymax] [m].

        The number of cells along x is n = ceil((xmax - xmin) / dx) (up to rounding), so the
        covered box ends at xmin + n dx >= xmax; likewise along y.

        Parameters
        ----------
        xmin, xmax, ymin, ymax : float
            Box [m]; requires xmin < xmax and ymin < ymax.
        dx : float
            Cell side [m], finite and positive.
        land : array (ny, nx) of bool, optional
            Obstacle mask (default: no land).
        """
        values = (xmin, xmax, ymin, ymax, dx)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"Grid.uniform: non-finite bounds or spacing {values}")
        if dx <= 0:
            raise ValueError(f"Grid.uniform: dx must be positive, got {dx}")
        if xmax <= xmin or ymax <= ymin:
            raise ValueError(f"Grid.uniform: empty box x [{xmin}, {xmax}], y [{ymin}, {ymax}]")
        nx = math.ceil((xmax - xmin) / dx - 1e-9)
        ny = math.ceil((ymax - ymin) / dx - 1e-9)
        x = xmin + (np.arange(nx) + 0.5) * dx
        y = ymin + (np.arange(ny) + 0.5) * dx
        mask = np.zeros((ny, nx), dtype=bool) if land is None else land
        return cls(x=x, y=y, dx=float(dx), land=mask)

    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx)."""
        return (self.y.size, self.x.size)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Covered box (xmin, xmax, ymin, ymax) [m], cell edges included."""
        h = 0.5 * self.dx
        return (self.x[0] - h, self.x[-1] + h, self.y[0] - h, self.y[-1] + h)

    def nodes(self) -> np.ndarray:
        """Cell centres as positions (ny * nx, 2) [m], row-major (x fastest)."""
        gx, gy = np.meshgrid(self.x, self.y)
        return np.column_stack([gx.ravel(), gy.ravel()])

    def with_land(self, land: np.ndarray) -> Grid:
        """Copy of this grid with the obstacle mask ``land | self.land``."""
        return Grid(x=self.x, y=self.y, dx=self.dx, land=self.land | np.asarray(land, bool))

    def with_land_of(self, field: CurrentField) -> Grid:
        """Copy of this grid whose cells are land where ``field.is_land`` says so at the centre."""
        return self.with_land(field.is_land(self.nodes()).reshape(self.shape))
