"""Readers for HYCOM and Copernicus Marine surface currents into one canonical Dataset.

:func:`open_hycom` and :func:`open_copernicus` read those products by their variable names;
:func:`~safeswarm.ocean.cf_currents.open_currents` reads any CF-conforming file by the
variables' ``standard_name`` through the same :func:`~safeswarm.ocean.sources.open_sources`
(:mod:`safeswarm.ocean.sources`) and checks (:mod:`safeswarm.ocean.source_checks`). All
return the *canonical lon/lat Dataset*, the only form in which gridded ocean data enters the
package (``GridField.from_dataset`` projects it onto metres):

- data variables ``water_u``, ``water_v``: float64 [m/s] (attrs ``units="m s-1"``) on dims
  exactly ``("time", "lat", "lon")``; one layer, the surface unless ``open_currents`` is
  asked for a depth; land and missing values are NaN;
- coords ``time`` (datetime64[ns], UTC, strictly increasing), ``lat`` (degrees north,
  increasing) and ``lon`` (degrees east, increasing, without a gap: in [-180, 180) unless the
  data cross the 180 degree meridian, then the points west of it are moved up by 360 so that
  lon runs continuously through 180, e.g. 179.5 .. 180.5);
- attrs ``source`` (``"hycom"``, ``"copernicus"`` or ``"cf"``) and ``files`` (file names,
  ", "-joined, in time order); ``open_currents`` adds what it read (``variables``,
  ``standard_names``, ``method``) and at which depth (``depth`` [m, positive down] and
  ``depth_selection``).

With ``lazy=True`` the data are not read at open: ``water_u``, ``water_v`` are dask arrays in
chunks of :data:`LAZY_CHUNKS` (sea surface height: whole lon/lat slices), and a selection
(``ds.sel(...)``, ``ds.isel(...)``) followed by ``.load()`` reads only the chunks it touches.
The checks that need the values then apply to what is read: the speed limit on every chunk
as it is read (the error names the file and the place), the all-NaN check not at all (a box
may be all land; the caller decides). Everything else (metadata, units, packing, coordinates,
grids, time order) is checked at open, as in the eager path.

Each source is a file or an ``xarray.Dataset`` opened already (CF-decoded, as
``xarray.open_dataset`` or the Copernicus Marine toolbox's ``open_dataset`` return it: lazily
loaded data are read here); a Dataset goes through the same checks as a file, named
``<dataset k>`` (its position in the list) in messages and in ``files``.

Files are decoded with xarray's CF decoding (scale_factor, add_offset, _FillValue, time
units). Anything unexpected raises :class:`OceanDataError` naming the file (and, where there
is one, the variable and the place); nothing is converted or guessed silently:

- a missing, empty, truncated, damaged or non-NetCDF file (truncated classic-format files,
  which the netCDF library would read with zeros in place of the missing bytes, are found
  from their header: :mod:`safeswarm.ocean.classic_format`);
- missing variables, units other than metres per second (sea surface height: metres),
  values packed as integers without ``scale_factor``, an unknown layout, an all-NaN field;
- (``open_currents``) several candidate variables for one role, a current component
  without its partner, only anomalies where absolute currents were asked for, sea surface
  height within :data:`~safeswarm.ocean.geostrophy.MIN_ABS_LATITUDE` of the equator, a
  vertical axis not in metres or of unknown direction;
- a surface speed above :data:`MAX_SURFACE_SPEED` (damaged bytes or wrong packing);
- NaN in a coordinate, time that does not increase, repeated lat or lon values;
- grids that differ between files, time ranges that interleave, and a time stamp present in
  two files with different values.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import xarray as xr

from safeswarm.ocean.source_checks import (
    MAX_SURFACE_SPEED,
    OceanDataError,
    SourceName,
    check_source,
)
from safeswarm.ocean.source_checks import METRES as METRES
from safeswarm.ocean.source_checks import METRES_PER_SECOND as METRES_PER_SECOND
from safeswarm.ocean.sources import LAZY_CHUNKS, Found, Source, open_sources

__all__ = [
    "LAZY_CHUNKS",
    "MAX_SURFACE_SPEED",
    "OceanDataError",
    "open_copernicus",
    "open_hycom",
]

#: Recognised names of each canonical dimension; depth is optional (``open_currents`` knows
#: an axis without CF attributes by these names too).
DIM_NAMES = {
    "time": ("time",),
    "depth": ("depth",),
    "lat": ("lat", "latitude"),
    "lon": ("lon", "longitude"),
}


@dataclass(frozen=True)
class _Product:
    """A data product: its name and the (u, v) variable pairs it may store."""

    source: str
    velocity_pairs: tuple[tuple[str, str], ...]

    @property
    def opener(self) -> str:
        return f"open_{self.source}"

    def find(self, path: SourceName, raw: xr.Dataset) -> Found:
        """The product's (u, v) by their variable names, and its shallowest level.

        The depth axis counts down unless its ``positive`` attribute is "up".
        """
        u_name, v_name = _velocity_names(path, raw, self)
        dims = _dim_map(path, raw, u_name, v_name)
        check_source(path, raw, (u_name, v_name), dims)
        level = None
        if "depth" in dims:
            depth = raw[dims["depth"]]
            up = str(depth.attrs.get("positive", "down")).lower() == "up"
            level = int(np.argmax(depth.values) if up else np.argmin(depth.values))
        return Found((u_name, v_name), dims, level, {})


_HYCOM = _Product("hycom", (("water_u", "water_v"),))
_COPERNICUS = _Product("copernicus", (("uo", "vo"), ("utotal", "vtotal")))


def open_hycom(paths: Source | Sequence[Source], *, lazy: bool = False) -> xr.Dataset:
    """Open HYCOM (GOMu0.04 expt_90.1m000) files as the canonical lon/lat Dataset.

    Parameters
    ----------
    paths
        One NetCDF file or opened Dataset, or a sequence of them (concatenated along time).
        Each holds ``water_u``, ``water_v`` on (time, depth, lat, lon), stored as short with
        scale_factor 0.001 and _FillValue -30000; lon may be in [0, 360).
    lazy
        Read no data at open: dask arrays, read (and checked) chunk by chunk when a
        selection of them is loaded (see the module docstring).

    Returns
    -------
    xarray.Dataset
        ``water_u``, ``water_v`` [m/s] of the shallowest layer on (time, lat, lon).

    Raises
    ------
    OceanDataError
        If a file is missing, unreadable, malformed or implausible (a surface speed above
        :data:`MAX_SURFACE_SPEED`), or the files do not fit together.

    Notes
    -----
    Files may overlap in time only by whole time stamps that both hold with identical
    values (e.g. the same hour downloaded twice): those are merged silently. The same time
    stamp with different values in two files raises, naming both files and the first such
    time: which one is right cannot be decided here.
    """
    return open_sources(paths, _HYCOM, lazy=lazy)


def open_copernicus(paths: Source | Sequence[Source], *, lazy: bool = False) -> xr.Dataset:
    """Open Copernicus Marine GLOBAL_ANALYSISFORECAST_PHY_001_024 files as the canonical Dataset.

    Parameters
    ----------
    paths
        One NetCDF file or opened Dataset, or a sequence of them (concatenated along
        time). Each holds ``uo``, ``vo`` (or, for the merged-uv product, ``utotal``,
        ``vtotal``) on (time, depth, latitude, longitude), float32 with NaN on land.
    lazy
        As for :func:`open_hycom`.

    Returns the same canonical Dataset, merges or refuses overlapping files in the same way
    and raises the same errors as :func:`open_hycom`.
    """
    return open_sources(paths, _COPERNICUS, lazy=lazy)


def _velocity_names(path: SourceName, raw: xr.Dataset, product: _Product) -> tuple[str, str]:
    """The one (u, v) pair of ``product`` present in ``raw``."""
    present = [pair for pair in product.velocity_pairs if all(n in raw.data_vars for n in pair)]
    expected = " or ".join("/".join(pair) for pair in product.velocity_pairs)
    if len(present) != 1:
        problem = "missing" if not present else "ambiguous (several pairs present)"
        raise OceanDataError(
            f"{path}: velocity variables {problem}: expected {expected}; the file has "
            f"variables {', '.join(map(str, raw.variables)) or 'none'}"
        )
    return present[0]


def _dim_map(path: SourceName, raw: xr.Dataset, u_name: str, v_name: str) -> dict[str, str]:
    """Map canonical dimension names to the file's, checking the velocity layout."""
    file_dims = raw[u_name].dims
    if raw[v_name].dims != file_dims:
        raise OceanDataError(f"{path}: {u_name} has dims {file_dims}, {v_name} {raw[v_name].dims}")
    layout_error = OceanDataError(
        f"{path}: unknown dimension layout {file_dims} of {u_name}; expected time, optional "
        f"depth, lat/latitude and lon/longitude, each with a coordinate variable"
    )
    found: dict[str, str] = {}
    for dim in file_dims:
        canonical = next((c for c, names in DIM_NAMES.items() if dim in names), None)
        if canonical is None or canonical in found or dim not in raw.coords:
            raise layout_error
        found[canonical] = str(dim)
    if not {"time", "lat", "lon"} <= found.keys():
        raise layout_error
    return found
