"""Where a mission sampler takes its hindcast from, and the boxes a mission's data is read over.

The sampler is :class:`~safeswarm.experiment.sampling.MissionSampler`; the boxes are lon/lat boxes.

- :class:`HindcastSource`: the protocol (the data's extent, a field over a box and a time
  window, where mission points may lie); :class:`GulfHindcast` is the synthetic Gulf as one
  (:func:`hindcast_field`: its block store, read as the file world reads files), the files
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
from safeswarm.ocean.regions import Box, select_region
from safeswarm.ocean.synthetic import GOM_EXTENT, SyntheticGulf, in_gulf_basin
from safeswarm.ocean.synthetic.store import GulfStore

__all__ = ["Box", "GulfHindcast", "HindcastSource", "data_box", "hindcast_field", "mission_box"]

#: Hours of the hindcast that :func:`hindcast_field` reads and regrids at once (one store block).
READ_HOURS = 24


def hindcast_field(
    store: GulfStore,
    frame: LocalFrame,
    bounds: tuple[float, float, float, float],
    start: np.datetime64,
    end: np.datetime64,
    dx: float | None = None,
) -> GridField:
    """The synthetic Gulf's hindcast over ``bounds`` and [start, end] as a metric GridField.

    Read from the world's block store (:class:`~safeswarm.ocean.synthetic.store.GulfStore`:
    the HYCOM encoding's values, evaluated once per day and tile for every process), the
    nodes of :func:`~safeswarm.ocean.regions.select_region` (those the file world's reader
    reads), and regridded onto the metres of ``frame`` (spacing ``dx``, default the data's)
    :data:`READ_HOURS` at a time: the process holds the field and a day of the source, not the
    whole source beside the field (the same values).
    """
    part = select_region(store.hindcast(), bounds, start, end)
    return GridField.from_dataset(part, frame, method="metric", dx=dx, window=READ_HOURS)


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

    :func:`hindcast_field` (the world's block store, ``method="metric"`` regridding) on the
    GOMu0.04 extent; mission points in the Gulf basin
    (:func:`~safeswarm.ocean.synthetic.in_gulf_basin`).
    """

    store: GulfStore
    extent: Box = GOM_EXTENT

    @property
    def world(self) -> SyntheticGulf:
        """The synthetic Gulf."""
        return self.store.gulf

    def field(
        self, frame: LocalFrame, bounds: Box, start: np.datetime64, end: np.datetime64
    ) -> GridField:
        """The synthetic Gulf's hindcast over ``bounds`` (:func:`hindcast_field`)."""
        return hindcast_field(self.store, frame, bounds, start, end)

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
