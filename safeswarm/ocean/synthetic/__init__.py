"""The embedded synthetic Gulf of Mexico: currents in the HYCOM and Copernicus layouts, offline.

Modules: ``world`` (:class:`SyntheticGulf`, its hindcasts and forecasts, the NetCDF
encoders), ``features`` (the Loop Current, rings, eddies, waves: constants and random
schedule), ``state`` (the features at given times, as truth or as a forecast sees them),
``_streams`` (the compiled stream-function kernels), ``_paths`` (the signed distance to
the Loop Current's path), ``coast`` (the taper that brings currents to rest at the coast),
``products`` (the products' grids, layouts and encodings), ``basin`` (the Gulf basin polygon
that closes the Florida Straits and the Yucatan Channel), ``store`` (:class:`GulfStore`: both
products evaluated once per day and tile into a directory every process memory-maps, read as
lazy canonical Datasets).
"""

from safeswarm.ocean.synthetic.basin import GULF_BASIN, in_gulf_basin
from safeswarm.ocean.synthetic.products import stored_copernicus, stored_hycom
from safeswarm.ocean.synthetic.store import GulfStore
from safeswarm.ocean.synthetic.world import (
    GOM_EXTENT,
    SyntheticGulf,
    to_copernicus_netcdf,
    to_hycom_netcdf,
)

__all__ = [
    "GOM_EXTENT",
    "GULF_BASIN",
    "GulfStore",
    "SyntheticGulf",
    "in_gulf_basin",
    "stored_copernicus",
    "stored_hycom",
    "to_copernicus_netcdf",
    "to_hycom_netcdf",
]
