"""Surface geostrophic currents from sea surface height on a lon/lat grid.

Away from the equator the surface flow of scales above a few tens of kilometres is close to
geostrophic balance: the Coriolis force balances the pressure gradient of the tilted sea
surface. With eta the sea surface height [m] on the sphere of radius R,

    u = -(g / f) d(eta)/dy,   v = (g / f) d(eta)/dx,   f = 2 Omega sin(phi),
    dy = R dphi,              dx = R cos(phi) dlambda,

for latitude phi and longitude lambda in radians. Heights above the geoid (absolute dynamic
topography, ``adt``; a model's ``zos``) give the absolute current; heights above the mean
sea level (``sla``) give the current anomaly.

Discretisation: second-order centred differences on the source grid (the three-point
formula, second order also where the spacing varies). A point gets a current only where its
four neighbours (north, south, east, west) and itself hold heights: on the edges of the grid
and next to land (NaN) the current is NaN, not a one-sided estimate; the wet domain loses one
cell along its boundary. A longitude axis that closes the circle is differenced periodically.

Near the equator f vanishes and the balance no longer determines the current (altimetry
products use special equatorial schemes there), so latitudes with |phi| < ``MIN_ABS_LATITUDE``
are refused, as are the poles.
"""

from __future__ import annotations

import numpy as np

from safeswarm.errors import GeostrophyError
from safeswarm.geo import EARTH_RADIUS

__all__ = [
    "GRAVITY",
    "MIN_ABS_LATITUDE",
    "OMEGA",
    "GeostrophyError",
    "coriolis_parameter",
    "geostrophic_velocity",
]

#: Standard gravity g [m s-2] (CGPM 1901; its variation with latitude, 0.5 % from equator to
#: pole, is below the accuracy of the balance).
GRAVITY = 9.80665
#: Earth's rotation rate Omega [rad s-1] (one turn per sidereal day, 86 164.1 s).
OMEGA = 7.292115e-5
#: Smallest |latitude| [degrees] at which currents are derived from sea surface height. At 5
#: degrees f = 1.27e-5 s-1, a seventh of its mid-latitude value, and a 1 cm height error over
#: 25 km already makes 0.3 m/s; closer to the equator the balance is not usable.
MIN_ABS_LATITUDE = 5.0


def coriolis_parameter(lat: np.ndarray) -> np.ndarray:
    """Coriolis parameter f = 2 Omega sin(phi) [s-1] at latitudes ``lat`` [degrees north]."""
    return 2.0 * OMEGA * np.sin(np.deg2rad(lat))


def geostrophic_velocity(
    eta: np.ndarray, lat: np.ndarray, lon: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Surface geostrophic current (u east, v north) [m/s] from sea surface height.

    u = -g / (f R) d(eta)/dphi and v = g / (f R cos(phi)) d(eta)/dlambda, each derivative by
    the second-order three-point formula on the grid's own spacing.

    Parameters
    ----------
    eta
        Sea surface height [m] on (..., lat, lon); NaN on land.
    lat
        Latitudes [degrees north], strictly increasing, at least 3, all with
        ``MIN_ABS_LATITUDE <= |lat| < 90``.
    lon
        Longitudes [degrees east], strictly increasing (continuous, any origin), at least 3.
        If the gap from the last to the first plus 360 equals the first and last spacings
        (to 1e-6 degree), the axis closes the circle and is differenced periodically.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        u, v [m/s] with the shape of ``eta``; NaN where the point or one of its four
        neighbours is NaN, and on the grid's edges (the first and last latitude, and the
        first and last longitude unless the axis is periodic).

    Raises
    ------
    GeostrophyError
        If an axis is not strictly increasing or has fewer than 3 points, the shapes do not
        match, or a latitude is within ``MIN_ABS_LATITUDE`` of the equator or at a pole (the
        first such latitude is named).
    """
    eta = np.asarray(eta, dtype=np.float64)
    lat = np.asarray(lat, dtype=np.float64)
    lon = np.asarray(lon, dtype=np.float64)
    for name, axis in (("lat", lat), ("lon", lon)):
        if axis.ndim != 1 or axis.size < 3 or np.any(np.diff(axis) <= 0.0):
            raise GeostrophyError(
                f"{name} must be a strictly increasing axis of at least 3 points for centred "
                f"differences (got {axis.size} values)"
            )
    if eta.shape[-2:] != (lat.size, lon.size):
        raise GeostrophyError(f"eta has shape {eta.shape}, expected (..., {lat.size}, {lon.size})")
    bad = (np.abs(lat) < MIN_ABS_LATITUDE) | (np.abs(lat) >= 90.0)
    if np.any(bad):
        first = lat[np.flatnonzero(bad)[0]]
        raise GeostrophyError(
            f"latitude {first:g} deg is within MIN_ABS_LATITUDE = {MIN_ABS_LATITUDE:g} deg of "
            f"the equator or at a pole: f = 2 Omega sin(lat) vanishes near the equator and "
            f"geostrophic balance does not determine the current there ({int(bad.sum())} of "
            f"{lat.size} latitudes; subset the data to {MIN_ABS_LATITUDE:g} <= |lat| < 90)"
        )
    phi = np.deg2rad(lat)
    lam = np.deg2rad(lon)
    periodic = _closes_circle(lon)
    if periodic:  # one wrapped column on each side, then differenced like interior points
        eta = np.concatenate([eta[..., -1:], eta, eta[..., :1]], axis=-1)
        lam = np.concatenate([lam[-1:] - 2.0 * np.pi, lam, lam[:1] + 2.0 * np.pi])
    deta_dphi = _centred_difference(eta, phi, axis=-2)
    deta_dlam = _centred_difference(eta, lam, axis=-1)
    if periodic:
        eta, deta_dphi, deta_dlam = (a[..., 1:-1] for a in (eta, deta_dphi, deta_dlam))
    f = coriolis_parameter(lat)[:, None]
    u = -GRAVITY / (f * EARTH_RADIUS) * deta_dphi
    v = GRAVITY / (f * EARTH_RADIUS * np.cos(phi)[:, None]) * deta_dlam
    missing = np.isnan(u) | np.isnan(v) | np.isnan(eta)
    u[missing] = np.nan
    v[missing] = np.nan
    return u, v


def _centred_difference(values: np.ndarray, coord: np.ndarray, axis: int) -> np.ndarray:
    """d(values)/d(coord) along ``axis`` by the three-point formula; NaN at both ends.

    With h- = c_i - c_(i-1) and h+ = c_(i+1) - c_i,

        f'_i = (h-^2 f_(i+1) - h+^2 f_(i-1) + (h+^2 - h-^2) f_i) / (h+ h- (h+ + h-)),

    exact for quadratics (second order); for equal spacing it is (f_(i+1) - f_(i-1)) / (2h).
    """
    values = np.moveaxis(values, axis, -1)
    h_minus = np.diff(coord)[:-1]
    h_plus = np.diff(coord)[1:]
    weight = h_plus * h_minus * (h_plus + h_minus)
    inner = (
        h_minus**2 * values[..., 2:]
        - h_plus**2 * values[..., :-2]
        + (h_plus**2 - h_minus**2) * values[..., 1:-1]
    ) / weight
    out = np.full(values.shape, np.nan)
    out[..., 1:-1] = inner
    return np.moveaxis(out, -1, axis)


def _closes_circle(lon: np.ndarray) -> bool:
    """Whether longitudes [deg] spaced evenly across the wrap cover the whole circle."""
    gap = lon[0] + 360.0 - lon[-1]
    return bool(abs(gap - (lon[1] - lon[0])) < 1e-6 and abs(gap - (lon[-1] - lon[-2])) < 1e-6)
