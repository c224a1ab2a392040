"""Any CF-conforming surface-current file, read by standard_name into the canonical Dataset.

:func:`open_currents` finds the variables of a file by their CF ``standard_name`` (through
cf_xarray) and its axes by their CF attributes: model currents, the sea-level L4 products'
geostrophic currents ``ugos``/``vgos``, or, for files that carry only sea surface height,
currents derived by geostrophy (:mod:`safeswarm.ocean.geostrophy`). Reading, checking and
concatenating the sources is shared with the named products' readers
(:mod:`safeswarm.ocean.readers`, whose docstring describes the canonical lon/lat Dataset and
the errors); this module adds what only a CF discovery needs to check: several candidate
variables for one role, a current component without its partner, only anomalies where
absolute currents were asked for, sea surface height within
:data:`~safeswarm.ocean.geostrophy.MIN_ABS_LATITUDE` of the equator, lon/lat not in degrees,
a vertical axis not in metres or of unknown direction.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import xarray as xr

from safeswarm.ocean.geostrophy import GeostrophyError, geostrophic_velocity
from safeswarm.ocean.readers import (
    DIM_NAMES,
    METRES,
    Found,
    OceanDataError,
    Source,
    check_source,
    open_sources,
)
from safeswarm.ocean.source_checks import SourceName

__all__ = ["open_currents"]

#: Spellings of degrees accepted on the lat and lon axes.
_DEGREES_NORTH = frozenset(
    {"degrees_north", "degree_north", "degrees_N", "degree_N", "degreesN", "degreeN", "degrees"}
)
_DEGREES_EAST = frozenset(
    {"degrees_east", "degree_east", "degrees_E", "degree_E", "degreesE", "degreeE", "degrees"}
)
#: The cf_xarray keys (``Dataset.cf.axes`` and ``Dataset.cf.coordinates``) that mark each
#: canonical dimension in a CF file (from axis, standard_name, units or positive).
_CF_KEYS = {
    "time": ("T", "time"),
    "depth": ("Z", "vertical"),
    "lat": ("Y", "latitude"),
    "lon": ("X", "longitude"),
}
#: CF standard names of (eastward, northward) absolute surface currents, read as stored: a
#: model's currents (uo/vo, water_u/water_v) and the sea-level L4 products' geostrophic
#: currents (ugos/vgos).
_CURRENTS = (
    ("eastward_sea_water_velocity", "northward_sea_water_velocity"),
    (
        "surface_geostrophic_eastward_sea_water_velocity",
        "surface_geostrophic_northward_sea_water_velocity",
    ),
)
#: CF standard names of geostrophic current anomalies, the current less that of the mean
#: dynamic topography (ugosa/vgosa): the CF name and its older alias, which DUACS files use.
_ANOMALY_CURRENTS = (
    (
        "surface_geostrophic_eastward_sea_water_velocity_assuming_mean_sea_level_for_geoid",
        "surface_geostrophic_northward_sea_water_velocity_assuming_mean_sea_level_for_geoid",
    ),
    (
        "surface_geostrophic_eastward_sea_water_velocity_assuming_sea_level_for_geoid",
        "surface_geostrophic_northward_sea_water_velocity_assuming_sea_level_for_geoid",
    ),
)
#: CF standard names of sea surface height that give absolute currents by geostrophy (adt,
#: zos), and those that give anomalies (sla: the CF name and its alias).
_HEIGHTS = ("sea_surface_height_above_geoid",)
_ANOMALY_HEIGHTS = ("sea_surface_height_above_mean_sea_level", "sea_surface_height_above_sea_level")
#: The standard names that the products define for their variables, for files that lost
#: the standard_name attribute (a variable that has one is known by it alone).
_STANDARD_NAME_OF = {
    "water_u": "eastward_sea_water_velocity",
    "water_v": "northward_sea_water_velocity",
    "uo": "eastward_sea_water_velocity",
    "vo": "northward_sea_water_velocity",
    "ugos": "surface_geostrophic_eastward_sea_water_velocity",
    "vgos": "surface_geostrophic_northward_sea_water_velocity",
    "ugosa": _ANOMALY_CURRENTS[1][0],
    "vgosa": _ANOMALY_CURRENTS[1][1],
    "adt": "sea_surface_height_above_geoid",
    "zos": "sea_surface_height_above_geoid",
    "sla": "sea_surface_height_above_sea_level",
}


@dataclass(frozen=True)
class _CFRequest:
    """What :func:`open_currents` reads: absolute currents or anomalies, at which depth."""

    depth: float | None
    anomaly: bool
    source: str = "cf"
    opener: str = "open_currents"

    def find(self, path: SourceName, raw: xr.Dataset) -> Found:
        """The current pair or sea surface height asked for in ``raw``, its axes and level."""
        names, attrs = _cf_variables(path, raw, self.anomaly)
        dims = _cf_dim_map(path, raw, names)
        check_source(path, raw, names, dims)
        for axis, units in (("lat", _DEGREES_NORTH), ("lon", _DEGREES_EAST)):
            found = raw[dims[axis]].attrs.get("units")
            if found is not None and str(found).strip() not in units:
                raise OceanDataError(
                    f"{path}: coordinate {dims[axis]} ({axis} of {names[0]}) has units {found!r}; "
                    f"expected degrees, one of {sorted(units)}: only lon/lat grids are read"
                )
        level, depth_attrs = _cf_level(path, raw, names[0], dims, self.depth)
        derive = _geostrophic_currents if len(names) == 1 else None
        return Found(names, dims, level, {**attrs, **depth_attrs}, derive)


def open_currents(
    paths: Source | Sequence[Source],
    *,
    depth: float | None = None,
    anomaly: bool = False,
    lazy: bool = False,
) -> xr.Dataset:
    """Open CF-conforming surface-current files of any product as the canonical Dataset.

    The variables are found by their CF ``standard_name`` (through cf_xarray), the axes by
    their CF ``axis``, ``standard_name``, ``units`` or ``positive`` attributes:

    1. a current pair read as stored: ``eastward_sea_water_velocity`` /
       ``northward_sea_water_velocity`` (model currents: uo/vo, water_u/water_v) or
       ``surface_geostrophic_eastward_sea_water_velocity`` / ``..._northward_...`` (the
       sea-level L4 products' ugos/vgos, SEALEVEL_GLO_PHY_L4_*);
    2. only if the file holds no such pair: sea surface height ``sea_surface_height_above_geoid``
       (adt, zos), from which the geostrophic current is derived,
       u = -(g/f) d(eta)/dy, v = (g/f) d(eta)/dx
       (:func:`~safeswarm.ocean.geostrophy.geostrophic_velocity`: centred differences, NaN on
       the grid's edges and next to land, refused within 5 degrees of the equator).

    With ``anomaly=True`` the same is done with the anomalies instead (relative to the mean
    dynamic topography): ``surface_geostrophic_*_sea_water_velocity_assuming_(mean_)sea_level
    _for_geoid`` (ugosa/vgosa), else ``sea_surface_height_above_(mean_)sea_level`` (sla).
    Anomalies are never read in place of currents, nor currents in place of anomalies.

    A variable without a ``standard_name`` attribute counts as having the one its product
    defines for its name (water_u, water_v, uo, vo, ugos, vgos, ugosa, vgosa, adt, zos, sla);
    an axis without CF attributes is known by its name (time, depth, lat/latitude,
    lon/longitude).

    Parameters
    ----------
    paths
        One NetCDF file or opened Dataset, or a sequence of them (concatenated along time;
        overlaps are merged or refused as by :func:`open_hycom`). All must hold the same
        variables and give the same depth.
    depth
        Depth [m, positive down] of the level to read: the level nearest to it (the
        shallower of two equally near). None (default): the shallowest level. A file
        without a depth axis holds surface fields and takes only None or 0.
    anomaly
        Read geostrophic current anomalies (or derive them from sea level anomaly) instead
        of absolute currents.
    lazy
        Read no data at open (:func:`~safeswarm.ocean.open_hycom`): dask arrays, read and
        checked chunk by chunk when a selection is loaded; currents derived from sea surface
        height are derived per chunk of whole lon/lat slices (the first time step is derived
        at open, for the errors of geostrophy).

    Returns
    -------
    xarray.Dataset
        The canonical Dataset (``water_u``, ``water_v`` [m/s] on (time, lat, lon)), with
        attrs ``source="cf"``, ``files``, ``variables`` (the file's names, e.g. "ugos, vgos",
        or "adt" when derived), ``standard_names``, ``method`` ("read" or the geostrophy
        used), ``depth`` [m, positive down; 0 for surface fields] and ``depth_selection``
        (how the level was chosen).

    Raises
    ------
    OceanDataError
        The errors of :func:`open_hycom`, and: no current and no sea surface height (the
        message says if anomalies are there), several variables for one role or several
        kinds of current, a component without its partner, sea surface height not in metres,
        latitudes within 5 degrees of the equator for derived currents, lat/lon not in
        degrees, a vertical axis not in metres or without a direction (``positive``), a
        depth requested of surface fields, files that hold different things.
    ValueError
        If ``depth`` is negative or not finite.
    """
    import cf_xarray  # noqa: F401  (registers the Dataset.cf accessor the request reads)

    if depth is not None and not (np.isfinite(depth) and depth >= 0.0):
        raise ValueError(f"open_currents: depth must be >= 0 m (positive down), got {depth!r}")
    request = _CFRequest(None if depth is None else float(depth), bool(anomaly))
    return open_sources(paths, request, lazy=lazy)


def _standard_names(raw: xr.Dataset) -> dict[str, list[str]]:
    """CF standard name -> the data variables that have it (``Dataset.cf.standard_names``).

    Variables lacking the attribute are placed by their product's name.
    """
    roles = {
        str(std): [str(n) for n in names if n in raw.data_vars]
        for std, names in raw.cf.standard_names.items()
    }
    for name in raw.data_vars:
        if "standard_name" not in raw[name].attrs and name in _STANDARD_NAME_OF:
            roles.setdefault(_STANDARD_NAME_OF[str(name)], []).append(str(name))
    return {std: names for std, names in roles.items() if names}


def _cf_variables(
    path: SourceName, raw: xr.Dataset, anomaly: bool
) -> tuple[tuple[str, ...], dict[str, str]]:
    """The one current pair, or else the one sea surface height, of the kind asked for.

    Returns the variables' names, (u, v) or (eta,), and the attrs saying what they are.
    """
    roles = _standard_names(raw)
    pairs, heights = (_ANOMALY_CURRENTS, _ANOMALY_HEIGHTS) if anomaly else (_CURRENTS, _HEIGHTS)
    present = []
    for east, north in pairs:
        u, v = roles.get(east, []), roles.get(north, [])
        for std, names in ((east, u), (north, v)):
            if len(names) > 1:
                raise OceanDataError(
                    f"{path}: ambiguous standard names: {', '.join(names)} all have "
                    f"standard_name {std}; pass a Dataset holding only one of them"
                )
        if bool(u) != bool(v):
            have, std, partner = (u[0], east, north) if u else (v[0], north, east)
            raise OceanDataError(
                f"{path}: {have} has standard_name {std}, but no variable has its partner's "
                f"standard_name {partner}"
            )
        if u:
            present.append(((u[0], v[0]), (east, north)))
    if len(present) > 1:
        found = "; ".join(f"{a}/{b} ({sa}, {sb})" for (a, b), (sa, sb) in present)
        raise OceanDataError(
            f"{path}: ambiguous standard names: several current pairs ({found}); pass a Dataset "
            f"holding only one of them"
        )
    if present:
        (pair, stds) = present[0]
        attrs = {"variables": ", ".join(pair), "standard_names": ", ".join(stds)}
        return pair, {**attrs, "method": "read"}
    candidates = [(name, std) for std in heights for name in roles.get(std, [])]
    if len(candidates) > 1:
        found = ", ".join(f"{name} ({std})" for name, std in candidates)
        raise OceanDataError(
            f"{path}: ambiguous standard names: several sea surface heights ({found}) and no "
            f"current; pass a Dataset holding only one of them"
        )
    if candidates:
        name, std = candidates[0]
        method = (
            "geostrophy: u = -(g/f) d(eta)/dy, v = (g/f) d(eta)/dx, centred differences on the "
            "source grid (safeswarm.ocean.geostrophy)"
        )
        return (name,), {"variables": name, "standard_names": std, "method": method}
    raise OceanDataError(_nothing_to_read(path, raw, roles, anomaly))


def _nothing_to_read(
    path: SourceName, raw: xr.Dataset, roles: dict[str, list[str]], anomaly: bool
) -> str:
    """Why a file holds neither current nor sea surface height of the kind asked for."""
    pairs, heights = (_ANOMALY_CURRENTS, _ANOMALY_HEIGHTS) if anomaly else (_CURRENTS, _HEIGHTS)
    wanted = [std for pair in pairs for std in pair] + list(heights)
    other_pairs, other_heights = (
        (_CURRENTS, _HEIGHTS) if anomaly else (_ANOMALY_CURRENTS, _ANOMALY_HEIGHTS)
    )
    other_stds = [std for pair in other_pairs for std in pair] + list(other_heights)
    other = sorted({name for std in other_stds for name in roles.get(std, [])})
    has = ", ".join(
        f"{name} ({raw[name].attrs.get('standard_name', 'no standard_name')})"
        for name in map(str, raw.data_vars)
    )
    message = (
        f"{path}: no {'current anomaly' if anomaly else 'current'} and no sea surface height "
        f"to derive one from: looked for variables with standard_name {', '.join(wanted)}; "
        f"the file has {has or 'no data variables'}"
    )
    if other:
        kind = "absolute currents or heights" if anomaly else "only anomalies"
        flag = "anomaly=False" if anomaly else "anomaly=True"
        message += f". It holds {kind} ({', '.join(other)}): pass {flag} to read those"
    return message


def _cf_dim_map(path: SourceName, raw: xr.Dataset, names: tuple[str, ...]) -> dict[str, str]:
    """Map canonical dimension names to those of ``names``, by CF attributes.

    A dimension is time, depth, lat or lon by its coordinate's CF attributes
    (``Dataset.cf.axes`` and ``Dataset.cf.coordinates``: axis, standard_name, units,
    positive), or, when it has none of them, by its name. A sea surface height takes no
    depth axis.
    """
    file_dims = raw[names[0]].dims
    for other in names[1:]:
        if raw[other].dims != file_dims:
            raise OceanDataError(
                f"{path}: {names[0]} has dims {file_dims}, {other} {raw[other].dims}"
            )
    allowed = ("time", "depth", "lat", "lon") if len(names) == 2 else ("time", "lat", "lon")
    marked = {**raw.cf.axes, **raw.cf.coordinates}
    found: dict[str, str] = {}
    for dim in file_dims:
        by_attrs = {
            c for c, keys in _CF_KEYS.items() if any(dim in marked.get(k, []) for k in keys)
        }
        axes = by_attrs or {c for c, known in DIM_NAMES.items() if dim in known}
        if dim not in raw.coords:
            problem = f"dimension {dim} has no coordinate variable"
        elif len(axes) != 1:
            problem = (
                f"the attributes of {dim} mark it as {' and '.join(sorted(axes))}"
                if axes
                else f"{dim} has no CF axis, standard_name, units or positive attribute "
                f"and an unknown name"
            )
        elif (axis := next(iter(axes))) in found:
            problem = f"{found[axis]} and {dim} are both {axis} axes"
        elif axis not in allowed:
            problem = f"{dim} is a {axis} axis, which a sea surface height has no use for"
        else:
            found[axis] = str(dim)
            continue
        raise OceanDataError(_layout_error(path, names[0], file_dims, problem, allowed))
    missing = [c for c in ("time", "lat", "lon") if c not in found]
    if missing:
        problem = f"no {' and no '.join(missing)} axis"
        raise OceanDataError(_layout_error(path, names[0], file_dims, problem, allowed))
    return found


def _layout_error(path: SourceName, name: str, dims: tuple, problem: str, allowed: tuple) -> str:
    depth = "optional depth, " if "depth" in allowed else "no depth, "
    return (
        f"{path}: unknown dimension layout {dims} of {name} ({problem}); expected time, "
        f"{depth}latitude and longitude axes, each a coordinate variable"
    )


def _cf_level(
    path: SourceName, raw: xr.Dataset, name: str, dims: dict[str, str], requested: float | None
) -> tuple[int | None, dict[str, str | float]]:
    """The index of the level to read along the depth axis, and attrs saying which.

    Depths below the surface [m] are the coordinate's values (``positive="down"``, or no
    ``positive`` on a coordinate that is a depth by standard_name or name) or their negatives
    (``positive="up"``). The level is the shallowest, or the nearest to ``requested`` (ties
    to the shallower).
    """
    if "depth" not in dims:
        if requested not in (None, 0.0):
            raise OceanDataError(
                f"{path}: depth={requested:g} m requested, but {name} has no depth axis (a "
                f"surface field)"
            )
        return None, {"depth": 0.0, "depth_selection": "surface field (no depth axis)"}
    coord = raw[dims["depth"]]
    units = coord.attrs.get("units")
    if units is None or str(units).strip() not in METRES:
        raise OceanDataError(
            f"{path}: vertical coordinate {dims['depth']} has units {units!r}; expected metres, "
            f"one of {sorted(METRES)}"
        )
    positive = coord.attrs.get("positive")
    if positive is None:
        if "depth" not in (coord.attrs.get("standard_name"), dims["depth"]):
            raise OceanDataError(
                f"{path}: vertical coordinate {dims['depth']} has no positive attribute and is "
                f"no depth by standard_name or name: whether it counts up or down is unknown"
            )
        positive = "down"
    direction = str(positive).strip().lower()
    if direction not in ("up", "down"):
        raise OceanDataError(
            f"{path}: vertical coordinate {dims['depth']} has positive={positive!r}; expected "
            f"'up' or 'down'"
        )
    values = coord.values.astype(np.float64)
    below = -values if direction == "up" else values
    if requested is None:
        level = int(np.argmin(below))
        how = "shallowest level"
    else:
        level = int(np.lexsort((below, np.abs(below - requested)))[0])
        how = f"level nearest to the requested {requested:g} m"
    return level, {"depth": float(below[level]), "depth_selection": how}


def _geostrophic_currents(path: SourceName, ds: xr.Dataset, original: str) -> xr.Dataset:
    """``water_u``, ``water_v`` [m/s] derived by geostrophy from the height ``eta`` of ``ds``.

    Canonical coordinates: lat and lon increasing, lon continuous. A lazy ``eta`` (dask, in whole
    lon/lat slices) gives lazy currents, derived per chunk; its first time step is derived here, so
    that the errors below are raised at open.
    """
    lat, lon = ds["lat"].values, ds["lon"].values
    eta = ds["eta"].data
    da = sys.modules.get("dask.array")  # a dask array exists only once dask is imported
    if da is not None and isinstance(eta, da.Array):
        _derived(path, np.asarray(eta[:1]), lat, lon, original)
        u, v = (eta.map_blocks(_derived_component, k, path=path, lat=lat, lon=lon,
                               original=original, dtype=np.float64) for k in (0, 1))  # fmt: skip
    else:
        u, v = _derived(path, eta, lat, lon, original)
    dims = ("time", "lat", "lon")
    return xr.Dataset(
        {
            "water_u": (dims, u, {"file_name": f"u derived from {original}"}),
            "water_v": (dims, v, {"file_name": f"v derived from {original}"}),
        },
        coords={c: ds[c] for c in dims},
    )


def _derived(
    path: SourceName, eta: np.ndarray, lat: np.ndarray, lon: np.ndarray, original: str
) -> tuple[np.ndarray, np.ndarray]:
    """(u, v) [m/s] by geostrophy from the height ``eta`` (time, lat, lon), errors named."""
    try:
        u, v = geostrophic_velocity(eta, lat, lon)
    except GeostrophyError as err:
        raise OceanDataError(f"{path}: {original}: {err}") from err
    if np.all(np.isnan(u)):
        raise OceanDataError(
            f"{path}: no geostrophic current can be derived from {original}: no point holds a "
            f"height with heights at its four neighbours (land or grid edges everywhere)"
        )
    return u, v


def _derived_component(eta: np.ndarray, which: int, *, path: SourceName, lat: np.ndarray,
                       lon: np.ndarray, original: str) -> np.ndarray:  # fmt: skip
    """Component ``which`` (0: u, 1: v) of :func:`_derived` on one chunk of whole slices."""
    return _derived(path, eta, lat, lon, original)[which]
