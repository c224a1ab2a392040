"""What a process keeps of the synthetic Gulf between evaluations: pure functions, memoised.

The block store (:mod:`~safeswarm.ocean.synthetic.store`) evaluates the same tiles day after
day and every lead-day of an issue: the grid's static fields (the jet path's signed distance,
the coastal taper and plateau), a product lattice's land mask and an issue's error draws are
the same each time, so each is computed once per process (a small LRU of the last few) and
handed out read-only.
"""

from __future__ import annotations

import functools
from typing import Protocol

import numpy as np

from safeswarm.ocean.land import land_mask
from safeswarm.ocean.synthetic._streams import Streams
from safeswarm.ocean.synthetic.coast import CoastFields
from safeswarm.ocean.synthetic.features import IssueErrors
from safeswarm.ocean.synthetic.products import GOM_EXTENT, grid_axis

__all__ = ["AxisKey", "issue_draws", "lattice_land", "product_land", "static_fields"]


class _World(Protocol):
    """What :func:`static_fields` needs of a world (a hashable ``SyntheticGulf``)."""

    @property
    def _coast(self) -> CoastFields: ...

    def _path_distance(self, lon: np.ndarray, lat: np.ndarray) -> Streams: ...


class AxisKey:
    """A grid axis as an LRU cache key: hashed and compared by its values."""

    def __init__(self, values: np.ndarray) -> None:
        self.values = values
        self._bytes = np.ascontiguousarray(values, dtype=float).tobytes()

    def __hash__(self) -> int:
        return hash(self._bytes)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, AxisKey) and self._bytes == other._bytes


@functools.lru_cache(maxsize=32)
def static_fields(gulf: _World, lon: AxisKey, lat: AxisKey) -> tuple[Streams, ...]:
    """The jet path's signed distance, the coastal taper and plateau on a grid (read-only).

    A function of the world and the axes alone, kept for the last few grids: the block store
    evaluates the same tiles day after day (``store``), and these cost a tenth of a tile-day.
    """
    out = (gulf._path_distance(lon.values, lat.values), gulf._coast.taper(lon.values, lat.values),
           gulf._coast.plateau(lon.values, lat.values))  # fmt: skip
    for streams in out:
        for array in streams:
            array.flags.writeable = False
    return out


@functools.lru_cache(maxsize=2)
def lattice_land(grid: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lon, lat, land) of a product's lattice over the GOMu0.04 extent, read-only.

    ``grid`` is the product's (lon origin, lat origin, spacing) [deg]; the mask is
    :func:`~safeswarm.ocean.land.land_mask`'s (a raster of the disk cache), kept in the process.
    """
    lon = grid_axis(grid[0], grid[2], *GOM_EXTENT[:2], GOM_EXTENT[:2])
    lat = grid_axis(grid[1], grid[2], *GOM_EXTENT[2:], GOM_EXTENT[2:])
    out = (lon, lat, np.array(land_mask(lon, lat)))
    for array in out:
        array.flags.writeable = False
    return out


@functools.lru_cache(maxsize=4)
def issue_draws(seed: int, day: int, sizes: tuple[tuple[str, int], ...]) -> IssueErrors:
    """The error draws of the forecast issued on ``day`` of a world's epoch (read-only).

    Drawn from the generator seeded (seed, 1000, day); kept for the last few issues, as each of
    an issue's blocks (``store``) needs them all.
    """
    draws = IssueErrors.draw(np.random.default_rng([seed, 1000, day]), dict(sizes))
    for perturbation in draws:
        for array in perturbation:
            array.flags.writeable = False
    return draws


def product_land(grid: tuple[float, float, float], lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
    """The land mask of a product's box (axes from :func:`grid_axis` on ``grid``).

    A slice of the mask of the product's whole GOMu0.04-extent lattice (:func:`lattice_land`).
    Every box axis is a run of the lattice's nodes, computed by the same formula, so the slice
    is :func:`~safeswarm.ocean.land.land_mask` of the box, value for value; the lattice's mask
    is one raster in the disk cache, so a process never needs GSHHG's polygons (13 s, 0.9 GB)
    for a product's land, whatever its box.
    """
    full_lon, full_lat, full_land = lattice_land(grid)
    i = int(np.searchsorted(full_lon, lon[0]))
    j = int(np.searchsorted(full_lat, lat[0]))
    if not (
        np.array_equal(full_lon[i : i + lon.size], lon)
        and np.array_equal(full_lat[j : j + lat.size], lat)
    ):
        raise ValueError("product_land: the axes are not a run of the product's lattice")
    return full_land[j : j + lat.size, i : i + lon.size]
