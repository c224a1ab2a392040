"""Land and sea from GSHHG: point queries, rasters and signed distance to land.

The land polygons are GSHHG's, queried through ``roaring_landmask.RoaringLandmask``. Building
that object costs about 15 s and 1.3 GB, so :func:`gshhg_landmask` builds it once per process
on first use and returns the same read-only object afterwards (a module-level factory cached
with :func:`functools.lru_cache`; call ``gshhg_landmask.cache_clear()`` to release it). That
cache is the only state kept here; everything else is a pure function of its arguments.

Signed distance to land on a regular lon/lat raster. The raster of nodes (lambda_i, phi_j)
[deg] with spacings (d lambda, d phi) is padded by ``margin`` metres on every side and
classified node by node; :func:`scipy.ndimage.distance_transform_edt` then finds, for each sea
node, the nearest land node in the metric spacing of the raster's mean latitude phi_m,

    dy = R d phi pi/180,   dx = R cos(phi_m) d lambda pi/180,

and the distance to that node is recomputed exactly for the pair (equirectangular at the
pair's mean latitude phi_bar, R the mean Earth radius),

    d = R sqrt((cos(phi_bar) (lambda_1 - lambda_0))^2 + (phi_1 - phi_0)^2)   (radians),

so a tall raster does not inherit the error of a single cos(phi_m). Land nodes get minus the
distance to the nearest sea node. The zero crossing therefore lies between the last sea and
the first land node: distances are exact to within one raster cell.
"""

from __future__ import annotations

import functools

import numpy as np
from roaring_landmask import LandmaskProvider, RoaringLandmask
from scipy import ndimage

from safeswarm.geo import EARTH_RADIUS

__all__ = ["distance_to_land", "gshhg_landmask", "is_land", "land_mask", "signed_distance"]

#: Default padding [m] of the raster behind :func:`distance_to_land`.
DEFAULT_MARGIN = 150_000.0


@functools.lru_cache(maxsize=1)
def gshhg_landmask() -> RoaringLandmask:
    """The process-wide GSHHG land mask (built on the first call, ~15 s and ~1.3 GB)."""
    return RoaringLandmask.new_with_provider(LandmaskProvider.Gshhg)


def _wrap_lon(lon: np.ndarray) -> np.ndarray:
    return (lon + 180.0) % 360.0 - 180.0


def is_land(lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
    """True where (lon, lat) [deg] lies on GSHHG land; arrays broadcast, result has their shape.

    Longitudes are wrapped to [-180, 180); latitudes must lie in [-90, 90].
    """
    lon, lat = np.broadcast_arrays(np.asarray(lon, dtype=np.float64), np.asarray(lat, float))
    if not (np.all(np.isfinite(lon)) and np.all(np.isfinite(lat))):
        raise ValueError("is_land: lon and lat must be finite")
    if np.any(np.abs(lat) > 90.0):
        raise ValueError(
            f"is_land: latitudes must lie in [-90, 90], got max |lat| {np.abs(lat).max()}"
        )
    flat_lon = np.ascontiguousarray(_wrap_lon(lon).ravel(), dtype=np.float64)
    flat_lat = np.ascontiguousarray(lat.ravel(), dtype=np.float64)
    return np.asarray(gshhg_landmask().contains_many(flat_lon, flat_lat)).reshape(lon.shape)


def _check_axis(values: np.ndarray, name: str) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 1 or values.size < 1 or not np.all(np.isfinite(values)):
        raise ValueError(f"{name}: need a finite 1-D axis with at least one value")
    if values.size > 1 and np.any(np.diff(values) <= 0.0):
        raise ValueError(f"{name}: axis must be strictly increasing")
    return values


def land_mask(lon_axis: np.ndarray, lat_axis: np.ndarray) -> np.ndarray:
    """Land at the nodes of a lon/lat raster: bool array of shape (lat_axis.size, lon_axis.size)."""
    lon = _check_axis(lon_axis, "lon_axis")
    lat = _check_axis(lat_axis, "lat_axis")
    glon, glat = np.meshgrid(lon, lat)
    return is_land(glon, glat)


def _uniform_step(axis: np.ndarray, name: str) -> float:
    """The spacing of a uniform axis (relative tolerance 1e-6), needed by the raster EDT."""
    if axis.size < 2:
        raise ValueError(f"{name}: need at least two values to define the raster spacing")
    steps = np.diff(axis)
    step = float(steps.mean())
    if np.any(np.abs(steps - step) > 1e-6 * step):
        raise ValueError(f"{name}: axis must be uniformly spaced for the distance transform")
    return step


def _nearest_distance(
    lon: np.ndarray, lat: np.ndarray, targets: np.ndarray, sampling: tuple[float, float]
) -> np.ndarray:
    """Distance [m] from every node to the nearest node where ``targets`` is True."""
    if not targets.any():
        return np.full(targets.shape, np.inf)
    _, (iy, ix) = ndimage.distance_transform_edt(~targets, sampling=sampling, return_indices=True)
    lam0, phi0 = np.deg2rad(lon)[None, :], np.deg2rad(lat)[:, None]
    lam1, phi1 = np.deg2rad(lon)[ix], np.deg2rad(lat)[iy]
    east = np.cos(0.5 * (phi0 + phi1)) * (lam1 - lam0)
    return EARTH_RADIUS * np.hypot(east, phi1 - phi0)


def signed_distance(lon: np.ndarray, lat: np.ndarray, land: np.ndarray) -> np.ndarray:
    """Signed distance [m] on a uniform raster with a given land mask (see module docstring).

    ``land`` has shape (lat.size, lon.size); no padding is added, so only land inside the
    raster counts.

    Positive at sea (distance to the nearest land node), negative on land (minus the distance
    to the nearest sea node); +inf / -inf where the raster has no land / no sea at all.
    """
    lon = _check_axis(lon, "lon")
    lat = _check_axis(lat, "lat")
    land = np.asarray(land, dtype=bool)
    if land.shape != (lat.size, lon.size):
        raise ValueError(f"land: expected shape {(lat.size, lon.size)}, got {land.shape}")
    dlon = _uniform_step(lon, "lon")
    dlat = _uniform_step(lat, "lat")
    phi_m = np.deg2rad(0.5 * (lat[0] + lat[-1]))
    sampling = (EARTH_RADIUS * np.deg2rad(dlat), EARTH_RADIUS * np.cos(phi_m) * np.deg2rad(dlon))
    to_land = _nearest_distance(lon, lat, land, sampling)
    to_sea = _nearest_distance(lon, lat, ~land, sampling)
    return np.where(land, -to_sea, to_land)


def distance_to_land(
    lon_axis: np.ndarray, lat_axis: np.ndarray, *, margin: float = DEFAULT_MARGIN
) -> np.ndarray:
    """Signed distance to GSHHG land [m] at the nodes of a uniform lon/lat raster.

    Parameters
    ----------
    lon_axis, lat_axis
        Uniformly spaced, strictly increasing axes [deg] (at least two values each).
    margin
        Land is looked for up to ``margin`` metres beyond the raster: the raster is padded
        with nodes of the same spacing on each side before the distance transform.

    Returns
    -------
    numpy.ndarray
        Shape (lat_axis.size, lon_axis.size): positive at sea (distance to land), negative
        on land (minus the distance to the sea). Values up to ``margin`` are exact to one
        raster cell; a value above ``margin`` means "at least ``margin``", and +inf means no
        land within the padded raster.
    """
    lon = _check_axis(lon_axis, "lon_axis")
    lat = _check_axis(lat_axis, "lat_axis")
    if not (np.isfinite(margin) and margin >= 0.0):
        raise ValueError(f"margin: must be finite and non-negative, got {margin!r}")
    dlon = _uniform_step(lon, "lon_axis")
    dlat = _uniform_step(lat, "lat_axis")
    pad_deg = np.rad2deg(margin / EARTH_RADIUS)
    coslat = np.cos(np.deg2rad(min(89.0, max(abs(lat[0]), abs(lat[-1])) + pad_deg)))
    pad_lon = int(np.ceil(pad_deg / coslat / dlon))
    pad_lat = int(np.ceil(pad_deg / dlat))
    south = min(pad_lat, int(np.floor((lat[0] + 90.0) / dlat)))
    north = min(pad_lat, int(np.floor((90.0 - lat[-1]) / dlat)))
    plon = lon[0] + dlon * np.arange(-pad_lon, lon.size + pad_lon)
    plat = lat[0] + dlat * np.arange(-south, lat.size + north)
    dist = signed_distance(plon, plat, land_mask(plon, plat))
    return dist[south : south + lat.size, pad_lon : pad_lon + lon.size]
