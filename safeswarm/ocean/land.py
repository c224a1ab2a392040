"""Land and sea from GSHHG: point queries, rasters and signed distance to land.

:func:`is_land` tests points against GSHHG's full-resolution land polygons (the WKB that
roaring-landmask ships, ``Shapes.wkb``) cut into tiles of ``TILE_DEG`` degrees
(:func:`land_tile`): each tile holds the polygons clipped to its square grown by
``TILE_PAD``, so that a point on a tile's edge lies strictly inside the cut, and a point is
tested (``shapely.contains_xy`` on the prepared tile) against the tile that holds it. The
tiles are cached on disk like the rasters below (a tile of the Gulf is 0.1 to 2 MB); a
missing tile is cut from the whole GSHHG set (about 6 s and 0.6 GB, once per machine, freed
afterwards), so a process that finds its tiles on disk never holds the global polygons:
about 10 MB for the Gulf's nine tiles instead of roaring-landmask's 1.3 GB. The answers are
those of ``RoaringLandmask.contains`` (bitmap, then the same polygons; the tests compare
them point for point); :func:`gshhg_landmask` stays as that reference.

Rasters are cached on disk (:func:`cached_raster`): ``.npy`` files under :func:`cache_dir`
(``$SAFESWARM_CACHE``, else ``$XDG_CACHE_HOME/safeswarm``, else ``~/.cache/safeswarm``),
named by a hash of what they are (kind, axes or extent, resolution, the roaring-landmask
version), written atomically (temporary file, then :func:`os.replace`) and opened
memory-mapped read-only, so that the workers of a study share the pages. A sidecar ``.json``
holds shape, dtype and the SHA-256 of the data; a file that fails the check is rebuilt with
a warning. :func:`land_mask` of rasters with at least ``MIN_CACHED_NODES`` nodes is cached.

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
import json
import os
import warnings
from collections.abc import Callable, Mapping
from importlib import metadata
from pathlib import Path

import numpy as np
import shapely
from roaring_landmask import LandmaskProvider, RoaringLandmask, Shapes
from scipy import ndimage

from safeswarm._files import atomic_write, save_npy, sha256
from safeswarm.geo import EARTH_RADIUS

__all__ = [
    "CACHE_ENV",
    "TILE_DEG",
    "TILE_PAD",
    "cache_dir",
    "cached_raster",
    "distance_to_land",
    "gshhg_landmask",
    "is_land",
    "land_mask",
    "land_tile",
    "signed_distance",
]

#: Default padding [m] of the raster behind :func:`distance_to_land`.
DEFAULT_MARGIN = 150_000.0
#: Environment variable naming the raster cache directory.
CACHE_ENV = "SAFESWARM_CACHE"
#: Rasters of :func:`land_mask` with at least this many nodes are cached on disk.
MIN_CACHED_NODES = 10_000
_CACHE_FORMAT = 1
#: Side [deg] of the tiles of GSHHG polygons behind :func:`is_land`.
TILE_DEG = 10.0
#: Each tile's polygons are clipped to its square grown by this [deg].
TILE_PAD = 0.01
_N_TILE_LON = round(360.0 / TILE_DEG)
_N_TILE_LAT = round(180.0 / TILE_DEG)


@functools.lru_cache(maxsize=1)
def gshhg_landmask() -> RoaringLandmask:
    """Roaring-landmask's combined GSHHG mask (~15 s, ~1.3 GB).

    The reference that :func:`is_land` agrees with; :func:`is_land` does not use it.
    """
    return RoaringLandmask.new_with_provider(LandmaskProvider.Gshhg)


def cache_dir() -> Path:
    """Directory of the raster cache.

    ``$SAFESWARM_CACHE``, else ``$XDG_CACHE_HOME/safeswarm``, else ``~/.cache/safeswarm``.
    """
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base).expanduser() / "safeswarm"


@functools.lru_cache(maxsize=1)
def _source() -> str:
    """The land data behind every raster: the installed roaring-landmask's GSHHG."""
    return f"roaring-landmask {metadata.version('roaring-landmask')} GSHHG"


def _open_cached(path: Path, key: str) -> tuple[np.ndarray | None, str | None]:
    """(array, None) on a valid cache entry, (None, reason) otherwise (reason None: absent)."""
    meta_path = path.with_suffix(".json")
    if not path.exists():
        return None, None
    try:
        meta = json.loads(meta_path.read_text())
        array = np.load(path, mmap_mode="r", allow_pickle=False)
    except (OSError, ValueError) as err:
        return None, f"unreadable ({err})"
    if not isinstance(meta, dict) or meta.get("key") != key:
        return None, "its key does not match"
    if list(array.shape) != meta.get("shape") or array.dtype.str != meta.get("dtype"):
        return None, f"shape/dtype {array.shape} {array.dtype.str} differ from {meta}"
    if sha256(array.tobytes()) != meta.get("sha256"):
        return None, "checksum mismatch"
    return array.view(np.ndarray), None


def _cache_entry(kind: str, key: Mapping) -> tuple[Path, str]:
    """The cache file of (``kind``, ``key``) and the JSON text that identifies it."""
    text = json.dumps(
        {"kind": kind, "format": _CACHE_FORMAT, "source": _source(), **key}, sort_keys=True
    )
    return cache_dir() / f"{kind}-{sha256(text.encode())[:24]}.npy", text


def cached_raster(kind: str, key: Mapping, build: Callable[[], np.ndarray]) -> np.ndarray:
    """``build()``, cached on disk under :func:`cache_dir` as ``<kind>-<hash of key>.npy``.

    Returns a read-only ndarray view of the cache file, memory-mapped (``mmap_mode="r"``).
    ``key`` (JSON-serialisable; the roaring-landmask version is added) must determine the
    array. A damaged entry
    (unreadable, wrong shape, dtype or checksum) is rebuilt with a warning; when the cache
    cannot be written, the built array is returned with a warning.
    """
    path, text = _cache_entry(kind, key)
    array, reason = _open_cached(path, text)
    if array is not None:
        return array
    if reason is not None:
        warnings.warn(f"raster cache {path} is damaged ({reason}); rebuilding it", stacklevel=2)
    built = np.ascontiguousarray(build())
    meta = {"key": text, "shape": list(built.shape), "dtype": built.dtype.str,
            "sha256": sha256(built.tobytes())}  # fmt: skip

    def write_meta(tmp: Path) -> None:
        tmp.write_text(json.dumps(meta))

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path.with_suffix(".json"), write_meta)
        atomic_write(path, lambda tmp: save_npy(tmp, built))
    except OSError as err:
        warnings.warn(f"raster cache {path} not written ({err})", stacklevel=2)
        built.flags.writeable = False
        return built
    return np.load(path, mmap_mode="r", allow_pickle=False).view(np.ndarray)


def _wrap_lon(lon: np.ndarray) -> np.ndarray:
    return (lon + 180.0) % 360.0 - 180.0


def is_land(lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
    """True where (lon, lat) [deg] lies on GSHHG land; arrays broadcast, result has their shape.

    Longitudes are wrapped to [-180, 180); latitudes must lie in [-90, 90]. Each point is
    tested against the polygons of its tile (:func:`land_tile`): tile (i, j) covers
    [-180 + i T, -180 + (i + 1) T) x [-90 + j T, -90 + (j + 1) T), T = ``TILE_DEG`` (the
    northernmost row closed at 90).
    """
    lon, lat = np.broadcast_arrays(np.asarray(lon, dtype=np.float64), np.asarray(lat, float))
    if not (np.all(np.isfinite(lon)) and np.all(np.isfinite(lat))):
        raise ValueError("is_land: lon and lat must be finite")
    if np.any(np.abs(lat) > 90.0):
        raise ValueError(
            f"is_land: latitudes must lie in [-90, 90], got max |lat| {np.abs(lat).max()}"
        )
    flat_lon = _wrap_lon(lon).ravel()
    flat_lat = lat.ravel()
    i = np.minimum((flat_lon + 180.0) // TILE_DEG, _N_TILE_LON - 1).astype(np.int64)
    j = np.minimum((flat_lat + 90.0) // TILE_DEG, _N_TILE_LAT - 1).astype(np.int64)
    tile = i * _N_TILE_LAT + j
    land = np.zeros(flat_lon.shape, dtype=bool)
    tiles = np.unique(tile)
    _cut_missing_tiles([(int(t) // _N_TILE_LAT, int(t) % _N_TILE_LAT) for t in tiles])
    for t in tiles:
        sel = np.flatnonzero(tile == t)
        polygons = land_tile(int(t) // _N_TILE_LAT, int(t) % _N_TILE_LAT)
        land[sel] = shapely.contains_xy(polygons, flat_lon[sel], flat_lat[sel])
    return land.reshape(lon.shape)


def _tile_key(i: int, j: int) -> dict:
    return {"tile": [i, j], "tile_deg": TILE_DEG, "pad_deg": TILE_PAD}


def _tile_box(i: int, j: int) -> shapely.Geometry:
    lon0, lat0 = -180.0 + i * TILE_DEG, -90.0 + j * TILE_DEG
    return shapely.box(
        lon0 - TILE_PAD, lat0 - TILE_PAD, lon0 + TILE_DEG + TILE_PAD, lat0 + TILE_DEG + TILE_PAD
    )


class _GshhgPolygons:
    """GSHHG's land polygons with a spatial index.

    Parsed from roaring-landmask's WKB when first needed (about 6 s, 0.6 GB; dropped with this
    object).
    """

    def __init__(self) -> None:
        self._parts: np.ndarray | None = None
        self._tree: shapely.STRtree | None = None

    def cut(self, i: int, j: int) -> np.ndarray:
        """The land of tile (i, j) as WKB bytes (uint8).

        The polygons whose box meets the grown tile square, clipped to it; pieces without area
        (touching lines, points) dropped.
        """
        if self._parts is None or self._tree is None:
            self._parts = shapely.get_parts(shapely.from_wkb(Shapes.wkb(LandmaskProvider.Gshhg)))
            self._tree = shapely.STRtree(self._parts)
        box = _tile_box(i, j)
        clipped = shapely.get_parts(shapely.intersection(self._parts[self._tree.query(box)], box))
        polygons = shapely.multipolygons(clipped[shapely.get_type_id(clipped) == 3])
        return np.frombuffer(shapely.to_wkb(polygons), dtype=np.uint8)


def _cut_missing_tiles(tiles: list[tuple[int, int]]) -> None:
    """Put every tile of ``tiles`` that has no cache file yet in the disk cache.

    Parsing GSHHG at most once (a damaged file is rebuilt by :func:`land_tile` on its own).
    """
    polygons = _GshhgPolygons()
    for i, j in tiles:
        if not _cache_entry("gshhg_tile", _tile_key(i, j))[0].exists():
            cached_raster("gshhg_tile", _tile_key(i, j), functools.partial(polygons.cut, i, j))


@functools.lru_cache(maxsize=64)
def land_tile(i: int, j: int) -> shapely.Geometry:
    """GSHHG land in tile (i, j) (see :func:`is_land`), a prepared shapely MultiPolygon.

    Read from the disk cache (:func:`cached_raster`, kind ``gshhg_tile``), cut from the whole
    GSHHG set when absent; kept per process (64 tiles at most).
    """
    if not (0 <= i < _N_TILE_LON and 0 <= j < _N_TILE_LAT):
        raise ValueError(f"land_tile: no tile ({i}, {j}); i < {_N_TILE_LON}, j < {_N_TILE_LAT}")
    wkb = cached_raster("gshhg_tile", _tile_key(i, j), lambda: _GshhgPolygons().cut(i, j))
    polygons = shapely.from_wkb(wkb.tobytes())
    shapely.prepare(polygons)
    return polygons


def _check_axis(values: np.ndarray, name: str) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 1 or values.size < 1 or not np.all(np.isfinite(values)):
        raise ValueError(f"{name}: need a finite 1-D axis with at least one value")
    if values.size > 1 and np.any(np.diff(values) <= 0.0):
        raise ValueError(f"{name}: axis must be strictly increasing")
    return values


def land_mask(lon_axis: np.ndarray, lat_axis: np.ndarray) -> np.ndarray:
    """Land at the nodes of a lon/lat raster: bool array of shape (lat_axis.size, lon_axis.size).

    :func:`is_land` on the mesh; rasters of at least ``MIN_CACHED_NODES`` nodes come from the
    disk cache (keyed by the exact bytes of both axes).
    """
    lon = _check_axis(lon_axis, "lon_axis")
    lat = _check_axis(lat_axis, "lat_axis")

    def build() -> np.ndarray:
        glon, glat = np.meshgrid(lon, lat)
        return is_land(glon, glat)

    if lon.size * lat.size < MIN_CACHED_NODES:
        return build()
    axes = sha256(lon.tobytes() + b"|" + lat.tobytes())
    key = {"axes_sha256": axes, "shape": [lat.size, lon.size]}
    return np.array(cached_raster("land_mask", key, build))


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
