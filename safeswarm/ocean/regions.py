"""Reading a box and a time window of a lazy canonical Dataset: the one reader of gridded data.

The file world's season of files (:func:`~safeswarm.experiment.worlds.file_data.open_lazily`) and
the synthetic Gulf's block store (:class:`~safeswarm.ocean.synthetic.store.GulfStore`) are both
lazy canonical Datasets (``water_u``, ``water_v`` on (time, lat, lon)); :func:`read_region` reads
the nodes that cover a mission's box and window from either, and nothing else.
:func:`select_region` is the same selection left lazy, for a reader that takes it a time window
at a time (:meth:`~safeswarm.ocean.gridded.GridField.from_dataset` with ``window``).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from safeswarm.ocean.readers import OceanDataError
from safeswarm.ocean.sources import _DECODE_ERRORS

__all__ = ["Box", "extent_of", "read_region", "select_region"]

#: A lon/lat box [deg]: (lon_min, lon_max, lat_min, lat_max).
Box = tuple[float, float, float, float]


def _covering(axis: np.ndarray, lo: float | np.datetime64, hi: float | np.datetime64) -> slice:
    """The index range of the shortest run of ``axis`` (increasing) that covers [lo, hi].

    From the last node <= lo to the first node >= hi, clipped to the axis.
    """
    i0 = max(int(np.searchsorted(axis, lo, side="right")) - 1, 0)
    i1 = min(int(np.searchsorted(axis, hi, side="left")), axis.size - 1)
    return slice(i0, i1 + 1)


def select_region(
    ds: xr.Dataset, bounds: Box, start: np.datetime64, end: np.datetime64
) -> xr.Dataset:
    """The nodes of the lazy canonical ``ds`` covering ``bounds`` and [start, end], still lazy.

    ``bounds``: (lon_min, lon_max, lat_min, lat_max) [deg]; start and end: datetime64. From
    the last node <= each lower bound to the first node >= each upper bound, along time, lat
    and lon.
    """
    lon0, lon1, lat0, lat1 = bounds
    return ds.isel(
        time=_covering(
            ds["time"].values, start.astype("datetime64[ns]"), end.astype("datetime64[ns]")
        ),
        lat=_covering(ds["lat"].values, lat0, lat1),
        lon=_covering(ds["lon"].values, lon0, lon1),
    )


def read_region(
    ds: xr.Dataset, bounds: Box, start: np.datetime64, end: np.datetime64
) -> xr.Dataset:
    """The nodes of the lazy canonical ``ds`` covering ``bounds`` and [start, end], in memory.

    ``bounds``: (lon_min, lon_max, lat_min, lat_max) [deg]; start and end: datetime64; the
    nodes of :func:`select_region`.

    Only the chunks the selection touches are read, each checked as it is read (the speed
    limit, :mod:`safeswarm.ocean.readers`). :class:`OceanDataError` names the files if
    reading fails or every node read is land.
    """
    lon0, lon1, lat0, lat1 = bounds
    part = select_region(ds, bounds, start, end)
    try:
        part = part.load(scheduler="synchronous")
    except OceanDataError:
        raise
    except _DECODE_ERRORS as err:
        raise OceanDataError(
            f"{ds.attrs['files']}: reading {bounds} over [{start}, {end}] failed: {err}"
        ) from err
    if bool(part["water_u"].isnull().all()):
        raise OceanDataError(
            f"{ds.attrs['files']}: every node of lon [{lon0:g}, {lon1:g}], lat [{lat0:g}, "
            f"{lat1:g}] over [{start}, {end}] is land or missing"
        )
    return part


def extent_of(ds: xr.Dataset) -> Box:
    """(lon_min, lon_max, lat_min, lat_max) [deg] of a canonical Dataset's nodes."""
    lon, lat = ds["lon"].values, ds["lat"].values
    return float(lon[0]), float(lon[-1]), float(lat[0]), float(lat[-1])
