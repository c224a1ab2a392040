"""GSHHG land mask: known places, rasters, and the metric of the signed distance to land.

The GSHHG mask object is built once per process (about 15 s), so the tests that need it share
it through :func:`gshhg_landmask`'s cache; the distance tests on hand-made rasters do not.
"""

from __future__ import annotations

import numpy as np
import pytest

from safeswarm.geo import EARTH_RADIUS
from safeswarm.ocean.land import (
    distance_to_land,
    gshhg_landmask,
    is_land,
    land_mask,
    signed_distance,
)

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
    assert gshhg_landmask() is gshhg_landmask()  # built once per process


def test_land_mask_is_is_land_on_the_grid():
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


def test_distance_to_land_signs_and_margin():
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
