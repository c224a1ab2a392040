"""GSHHG land mask: known places, rasters, the metric of the signed distance to land, and the
raster cache on disk.

The GSHHG objects are built once per process (seconds), so the tests that need them share them
through the factories' caches; the distance tests on hand-made rasters do not.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from roaring_landmask import LandmaskProvider, Shapes

from safeswarm.geo import EARTH_RADIUS
from safeswarm.ocean import land as land_module
from safeswarm.ocean.land import (
    CACHE_ENV,
    cache_dir,
    cached_raster,
    distance_to_land,
    gshhg_landmask,
    is_land,
    land_mask,
    land_tile,
    signed_distance,
)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A fresh raster cache directory for one test."""
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    return tmp_path / "cache"


KNOWN = [  # (lon, lat, land?)
    (-90.07, 29.95, True),  # New Orleans
    (-89.0, 20.0, True),  # Yucatan peninsula
    (-79.5, 22.0, True),  # Cuba
    (-81.5, 28.0, True),  # Florida
    (-99.0, 19.4, True),  # Mexico City
    (-90.0, 25.0, False),  # open Gulf
    (-85.5, 21.8, False),  # Yucatan Channel
    (-80.0, 24.0, False),  # Florida Straits
    (-94.0, 27.0, False),  # off Texas
]


def test_known_land_and_sea_points():
    lon, lat, land = (np.array(c) for c in zip(*KNOWN, strict=True))
    np.testing.assert_array_equal(is_land(lon, lat), land)


def test_is_land_broadcasts_keeps_shape_and_wraps_longitude():
    lon = np.array([[-90.07, -90.0], [-79.5, -81.5]])
    lat = np.array([[29.95, 25.0], [22.0, 28.0]])
    expected = np.array([[True, False], [True, True]])
    np.testing.assert_array_equal(is_land(lon, lat), expected)
    np.testing.assert_array_equal(is_land(lon + 360.0, lat), expected)
    assert is_land(-90.0, np.array([25.0, 29.95])).shape == (2,)
    assert land_tile(9, 11) is land_tile(9, 11)  # read once per process


def test_tiled_is_land_is_roaring_landmask_bit_for_bit():
    """The tiles give roaring-landmask's polygon test's answers (``Shapes.contains_many``)
    point for point: in tiles around the globe, in the Gulf, and on the tiles' own edges and
    corners (a point on the border of two tiles' squares must lie inside the cut it is tested
    on). ``RoaringLandmask`` (its bitmap, then the polygons) agrees too, except where its
    bitmap misses land: one point at 179.998 E, Fiji, in this sample."""
    rng = np.random.default_rng(1)
    # a few tiles elsewhere (a missing tile costs its cut from the whole set, once per
    # machine): Norway's fjords, the antimeridian (Fiji), Antarctica's coast, the Alps
    # (no sea), the open Pacific (no land), and the Gulf itself
    boxes = [(0, 10, 60, 70), (-180, -170, -20, -10), (170, 180, -20, -10), (160, 170, -80, -70),
             (0, 10, 40, 50), (-150, -140, 0, 10), (-99, -76, 17, 31)]  # fmt: skip
    lon = np.concatenate([rng.uniform(b[0], b[1], 30_000) for b in boxes])
    lat = np.concatenate([rng.uniform(b[2], b[3], 30_000) for b in boxes])
    along = np.linspace(0.0, 1.0, 20_001)
    edges = [  # (lon, lat) on tile edges through land: -90 E, 30 N, 20 N, and a corner
        (np.full_like(along, -90.0), 14.0 + 18.0 * along),
        (-100.0 + 20.0 * along, np.full_like(along, 30.0)),
        (-100.0 + 15.0 * along, np.full_like(along, 20.0)),
        (np.array([-90.0, -80.0]), np.array([30.0, 30.0])),
    ]
    lon = np.concatenate([lon, *(e[0] for e in edges)])
    lat = np.concatenate([lat, *(e[1] for e in edges)])
    polygons = np.asarray(Shapes.new(LandmaskProvider.Gshhg).contains_many(lon, lat))
    try:
        combined = np.asarray(gshhg_landmask().contains_many(lon, lat))
    finally:
        gshhg_landmask.cache_clear()  # 1.3 GB: not kept for the other tests
    ours = is_land(lon, lat)
    assert ours.dtype == bool and 0.1 < ours.mean() < 0.5
    np.testing.assert_array_equal(ours, polygons)
    differ = np.flatnonzero(ours != combined)
    assert differ.size <= 1 and np.all(np.abs(lon[differ]) > 179.99)


def test_land_mask_of_a_large_raster_is_cached(cache):
    lon = np.linspace(-91.0, -89.0, 201)
    lat = np.linspace(28.5, 30.5, 101)
    first = land_mask(lon, lat)
    files = sorted(p.name for p in cache.glob("land_mask-*.npy"))
    assert len(files) == 1
    again = land_mask(lon, lat)
    assert again.flags.writeable and not np.shares_memory(first, again)
    glon, glat = np.meshgrid(lon, lat)
    np.testing.assert_array_equal(again, is_land(glon, glat))
    land_mask(lon[:-1], lat)  # other axes, other file
    assert len(list(cache.glob("land_mask-*.npy"))) == 2


def _counting(value):
    calls = []

    def build():
        calls.append(1)
        return value.copy()

    return build, calls


def test_cached_raster_builds_once_and_maps_the_file_read_only(cache):
    value = np.random.default_rng(0).normal(size=(30, 40))
    build, calls = _counting(value)
    first = cached_raster("demo", {"n": 1}, build)
    second = cached_raster("demo", {"n": 1}, build)
    assert len(calls) == 1
    assert isinstance(second.base, np.memmap) and not second.flags.writeable
    np.testing.assert_array_equal(first, value)
    np.testing.assert_array_equal(second, value)
    cached_raster("demo", {"n": 2}, build)  # another key: another entry
    assert len(calls) == 2 and len(list(cache.glob("demo-*.npy"))) == 2


def test_a_second_process_reuses_the_cache_file(cache):
    value = np.arange(12.0).reshape(3, 4)
    cached_raster("demo", {"n": 1}, lambda: value)
    (path,) = cache.glob("demo-*.npy")
    mtime = path.stat().st_mtime_ns
    script = textwrap.dedent(
        """
        import numpy as np
        from safeswarm.ocean.land import cached_raster
        def build():
            raise SystemExit("rebuilt")
        print(cached_raster("demo", {"n": 1}, build).sum())
        """
    )
    out = subprocess.run([sys.executable, "-c", script], env=dict(os.environ),
                         capture_output=True, text=True, check=True)  # fmt: skip
    assert float(out.stdout) == value.sum()
    assert path.stat().st_mtime_ns == mtime


@pytest.mark.parametrize("damage", ["truncate", "flip", "meta", "garbage"])
def test_a_damaged_cache_file_is_rebuilt_with_a_warning(cache, damage):
    value = np.random.default_rng(2).normal(size=(50, 20))
    build, calls = _counting(value)
    cached_raster("demo", {"n": 1}, build)
    (path,) = cache.glob("demo-*.npy")
    data = path.read_bytes()
    if damage == "truncate":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "flip":
        path.write_bytes(data[:-8] + bytes(b ^ 0xFF for b in data[-8:]))
    elif damage == "meta":
        path.with_suffix(".json").write_text("{")
    else:
        path.write_bytes(b"not a numpy file at all")
    with pytest.warns(UserWarning, match="damaged"):
        rebuilt = cached_raster("demo", {"n": 1}, build)
    assert len(calls) == 2
    np.testing.assert_array_equal(rebuilt, value)
    np.testing.assert_array_equal(cached_raster("demo", {"n": 1}, build), value)
    assert len(calls) == 2  # repaired on disk


def test_the_environment_variable_moves_the_cache(tmp_path, monkeypatch):
    monkeypatch.delenv(CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "safeswarm"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dir() == tmp_path / "home" / ".cache" / "safeswarm"
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "elsewhere"))
    assert cache_dir() == tmp_path / "elsewhere"
    cached_raster("demo", {"n": 1}, lambda: np.zeros(3))
    assert len(list((tmp_path / "elsewhere").glob("demo-*.npy"))) == 1
    assert not (tmp_path / "xdg").exists() and not (tmp_path / "home").exists()


def test_an_unwritable_cache_still_returns_the_raster(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv(CACHE_ENV, str(blocker / "cache"))  # a directory below a file
    with pytest.warns(UserWarning, match="not written"):
        out = cached_raster("demo", {"n": 1}, lambda: np.ones(4))
    np.testing.assert_array_equal(out, np.ones(4))


def test_the_cache_key_holds_the_landmask_version(cache, monkeypatch):
    cached_raster("demo", {"n": 1}, lambda: np.zeros(2))
    monkeypatch.setattr(land_module, "_source", lambda: "roaring-landmask 99 GSHHG")
    cached_raster("demo", {"n": 1}, lambda: np.ones(2))
    assert len(list(cache.glob("demo-*.npy"))) == 2


def test_land_mask_is_is_land_on_the_grid(cache):
    lon = np.linspace(-91.0, -89.0, 21)
    lat = np.linspace(28.5, 30.5, 11)
    mask = land_mask(lon, lat)
    glon, glat = np.meshgrid(lon, lat)
    assert mask.shape == (11, 21)
    np.testing.assert_array_equal(mask, is_land(glon, glat))
    assert mask.any() and not mask.all()  # the Louisiana coast crosses the box


@pytest.mark.parametrize(
    ("lon", "lat"), [([-90.0, np.nan], [25.0, 25.0]), ([-90.0], [95.0])], ids=["nan", "lat"]
)
def test_is_land_rejects_bad_coordinates(lon, lat):
    with pytest.raises(ValueError, match="is_land"):
        is_land(np.array(lon), np.array(lat))


def test_signed_distance_uses_metric_spacing_of_the_latitude():
    """One land node at 60 N: a node k cells east is R cos(60) k dlon away, north R k dlat."""
    step = 0.1
    lon = 10.0 + step * np.arange(41)
    lat = 55.0 + step * np.arange(101)
    land = np.zeros((lat.size, lon.size), bool)
    j0, i0 = 50, 0  # (lon 10, lat 60)
    land[j0, i0] = True
    d = signed_distance(lon, lat, land)
    k = np.arange(1, 41)
    east = EARTH_RADIUS * np.cos(np.deg2rad(60.0)) * np.deg2rad(step * k)
    np.testing.assert_allclose(d[j0, i0 + k], east, rtol=1e-12)
    north = EARTH_RADIUS * np.deg2rad(step * np.arange(1, 51))
    np.testing.assert_allclose(d[j0 + np.arange(1, 51), i0], north, rtol=1e-12)
    assert d[j0, i0] < 0.0  # on land: minus the distance to the sea


def test_signed_distance_matches_brute_force_nearest_land():
    rng = np.random.default_rng(3)
    lon = -95.0 + 0.05 * np.arange(60)
    lat = 20.0 + 0.05 * np.arange(80)
    land = rng.uniform(size=(lat.size, lon.size)) < 0.02
    d = signed_distance(lon, lat, land)
    jl, il = np.nonzero(land)
    for j, i in zip(*np.nonzero(~land[::7, ::5]), strict=True):
        j, i = 7 * j, 5 * i
        phi0, phi1 = np.deg2rad(lat[j]), np.deg2rad(lat[jl])
        east = np.cos(0.5 * (phi0 + phi1)) * np.deg2rad(lon[il] - lon[i])
        brute = EARTH_RADIUS * np.hypot(east, phi1 - phi0).min()
        assert d[j, i] == pytest.approx(brute, rel=2e-3)  # EDT nearest in the mid-lat metric


def test_distance_to_land_signs_and_margin(cache):
    """Positive at sea, negative on land; the padding finds land outside the requested box."""
    lon = -92.5 + 0.04 * np.arange(26)  # open Gulf south of Louisiana
    lat = 27.9 + 0.04 * np.arange(26)  # up to 28.9 N; the coast lies near 29.6 N
    d = distance_to_land(lon, lat)
    assert np.all(d > 0.0)
    assert 40_000.0 < d[-1].min() < 100_000.0  # the coast is tens of km north of the box
    assert np.all(distance_to_land(lon, lat, margin=0.0) == np.inf)  # no land inside
    florida = distance_to_land(-81.6 + 0.04 * np.arange(6), 28.0 + 0.04 * np.arange(6))
    assert np.all(florida < -30_000.0)  # deep inland


def test_distance_to_land_rejects_non_uniform_axes():
    with pytest.raises(ValueError, match="uniformly spaced"):
        distance_to_land(np.array([-90.0, -89.9, -89.7]), np.array([25.0, 25.1, 25.2]))
    with pytest.raises(ValueError, match="margin"):
        distance_to_land(np.array([-90.0, -89.9]), np.array([25.0, 25.1]), margin=-1.0)


def test_missing_tiles_are_cut_from_one_parse_and_read_from_disk_after(cache, monkeypatch):
    """Points in two uncached tiles parse GSHHG once; a new process (the per-process tile
    cache cleared) reads the tiles from disk without parsing."""
    parses = []
    real = land_module.Shapes.wkb

    def counting(provider):
        parses.append(1)
        return real(provider)

    monkeypatch.setattr(land_module.Shapes, "wkb", staticmethod(counting))
    land_tile.cache_clear()
    lon, lat = np.array([-90.07, -81.5]), np.array([29.95, 28.0])  # tiles (8, 11), (9, 11)
    try:
        np.testing.assert_array_equal(is_land(lon, lat), [True, True])
        assert len(parses) == 1 and len(list(cache.glob("gshhg_tile-*.npy"))) == 2
        land_tile.cache_clear()
        np.testing.assert_array_equal(is_land(lon, lat), [True, True])
        assert len(parses) == 1
    finally:
        land_tile.cache_clear()  # the tiles of this test's cache directory


def test_land_tile_refuses_tiles_outside_the_globe():
    with pytest.raises(ValueError, match="no tile"):
        land_tile(36, 0)
    with pytest.raises(ValueError, match="no tile"):
        land_tile(0, -1)
