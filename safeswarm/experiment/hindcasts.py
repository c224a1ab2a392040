"""Where a mission sampler takes its hindcast from, and the boxes a mission's data is read over.

The sampler is :class:`~safeswarm.experiment.sampling.MissionSampler`; the boxes are lon/lat boxes.

- :class:`HindcastSource`: the protocol (the data's extent, a field over a box and a time
  window, where mission points may lie); :class:`GulfHindcast` is the synthetic Gulf as one
  (:func:`hindcast_field`: through the HYCOM encoding and reader, as a real file), the files
  of a file world another (:class:`~safeswarm.experiment.worlds.file_data.FileHindcast`);
- :func:`data_box`: +-half-width degrees around a target; :func:`mission_box`: the bounding
  box of the target and every start, padded. Both are clipped to the data's extent.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from safeswarm.geo import LocalFrame
from safeswarm.ocean.base import CurrentField
from safeswarm.ocean.gridded import GridField
from safeswarm.ocean.readers import open_hycom
from safeswarm.ocean.synthetic import GOM_EXTENT, SyntheticGulf, in_gulf_basin, stored_hycom

__all__ = ["Box", "GulfHindcast", "HindcastSource", "data_box", "hindcast_field", "mission_box"]

#: A lon/lat box [deg]: (lon_min, lon_max, lat_min, lat_max).
Box = tuple[float, float, float, float]


def hindcast_field(
    world: SyntheticGulf,
    frame: LocalFrame,
    bounds: tuple[float, float, float, float],
    start: np.datetime64,
    end: np.datetime64,
    dx: float | None = None,
) -> GridField:
    """The world's hindcast over ``bounds`` as a metric GridField of ``frame``.

    The Dataset goes through the HYCOM encoding (int16 packing) in memory and is read with
    :func:`open_hycom`, so the synthetic world takes the code path of real HYCOM files with
    the values a file would hold (:func:`~safeswarm.ocean.synthetic.stored_hycom`).
    """
    canonical = open_hycom(stored_hycom(world.hindcast(bounds, start, end)))
    return GridField.from_dataset(canonical, frame, method="metric", dx=dx)


@runtime_checkable
class HindcastSource(Protocol):
    """Where a :class:`~safeswarm.experiment.sampling.MissionSampler` takes its hindcast from.

    ``extent`` is the data's (lon_min, lon_max, lat_min, lat_max) [deg]; data boxes are
    clipped to it.
    """

    @property
    def extent(self) -> Box:
        """The data's (lon_min, lon_max, lat_min, lat_max) [deg]."""
        ...

    def field(
        self, frame: LocalFrame, bounds: Box, start: np.datetime64, end: np.datetime64
    ) -> CurrentField:
        """The hindcast over ``bounds`` [deg] and [start, end] (UTC) in the metres of ``frame``."""
        ...

    def admits(self, lon: np.ndarray | float, lat: np.ndarray | float) -> np.ndarray:
        """Where targets and vessels may lie (bool, the shape of ``lon``, ``lat`` [deg])."""
        ...


@dataclass(frozen=True)
class GulfHindcast:
    """The synthetic Gulf as a :class:`HindcastSource`.

    :func:`hindcast_field` (HYCOM encoding, ``method="metric"`` regridding) on the GOMu0.04 extent;
    mission points in the Gulf basin (:func:`~safeswarm.ocean.synthetic.in_gulf_basin`).
    """

    world: SyntheticGulf
    extent: Box = GOM_EXTENT

    def field(
        self, frame: LocalFrame, bounds: Box, start: np.datetime64, end: np.datetime64
    ) -> GridField:
        """The synthetic Gulf's hindcast over ``bounds`` (:func:`hindcast_field`)."""
        return hindcast_field(self.world, frame, bounds, start, end)

    def admits(self, lon: np.ndarray | float, lat: np.ndarray | float) -> np.ndarray:
        """Inside the Gulf basin (:func:`~safeswarm.ocean.synthetic.in_gulf_basin`)."""
        return in_gulf_basin(lon, lat)


def mission_box(lon: np.ndarray, lat: np.ndarray, margin: float, extent: Box = GOM_EXTENT) -> Box:
    """The data box of a mission whose target and starts lie at (``lon``, ``lat``) [deg].

    Their bounding box padded by ``margin`` degrees on every side, clipped to ``extent`` (default:
    the synthetic Gulf's), as (lon_min, lon_max, lat_min, lat_max).
    """
    e = extent
    lon, lat = np.asarray(lon, dtype=float), np.asarray(lat, dtype=float)
    return (max(float(lon.min()) - margin, e[0]), min(float(lon.max()) + margin, e[1]),
            max(float(lat.min()) - margin, e[2]), min(float(lat.max()) + margin, e[3]))  # fmt: skip


def data_box(lon: float, lat: float, half_width: float, extent: Box = GOM_EXTENT) -> Box:
    """A mission's data box: +-``half_width`` degrees around its target (lon, lat).

    Clipped to ``extent`` (default: the synthetic Gulf's, GOMu0.04), as (lon_min, lon_max, lat_min,
    lat_max).
    """
    e = extent
    return (max(lon - half_width, e[0]), min(lon + half_width, e[1]),
            max(lat - half_width, e[2]), min(lat + half_width, e[3]))  # fmt: skip
