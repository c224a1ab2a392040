"""The coast of the synthetic Gulf: a taper T and a plateau P that bring currents to rest.

The open-sea stream function psi_o (Loop Current, eddies, waves) is blended with the coast as

    psi = P + T (psi_o - P),
    grad psi = (1 - T) grad P + T grad psi_o + (psi_o - P) grad T,

with T = h(d / D) rising from 0 on land to 1 at the distance D from the coast and P constant
near each coast. Any smooth psi is a stream function, so the blend stays divergence-free, and
at the coast T = 0, grad T = 0 and grad P = 0 give zero velocity.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import RectBivariateSpline, RegularGridInterpolator

from safeswarm.ocean.land import signed_distance
from safeswarm.ocean.synthetic._streams import R, Streams, smoothstep

__all__ = ["CoastFields", "blend_with_coast"]


class CoastFields:
    """Coastal taper T and coastal plateau P of the stream function, from a land raster.

    With d the signed distance to land [m], D the taper width and w = d_0 / (d_0 + d_1) the
    relative distance to land on the left (label 0) and right (label 1) of the Loop Current
    path,

        T = h(d / D),      P = psi0 h(w),      h = :func:`smoothstep`,

    interpolated with bicubic splines so that their gradients are exact derivatives of the
    interpolants. :func:`blend_with_coast` uses them as psi = P + T (psi_open - P): the open-sea
    stream function is kept where T = 1 and the constant plateau of the nearest coast is
    reached on land, so the velocity vanishes at the coast while the Loop Current still
    passes through the straits (P carries its transport where the straits are narrow).

    Parameters
    ----------
    lon, lat
        Uniform raster axes [deg] covering every grid the fields are evaluated on.
    distance
        Signed distance to land on the raster [m], shape (lat.size, lon.size).
    right_of_path
        Boolean raster: True on land right of the jet path (Cuba, the Bahamas).
    taper, psi0
        D [m] and the stream-function jump across the jet [m^2/s].
    """

    def __init__(
        self,
        lon: np.ndarray,
        lat: np.ndarray,
        distance: np.ndarray,
        right_of_path: np.ndarray,
        taper: float,
        psi0: float,
    ) -> None:
        land = distance < 0.0
        to_left = np.maximum(signed_distance(lon, lat, land & ~right_of_path), 0.0)
        to_right = np.maximum(signed_distance(lon, lat, land & right_of_path), 0.0)
        total = to_left + to_right
        with np.errstate(invalid="ignore"):
            w = np.where(total > 0.0, to_left / total, 0.5)
        w = np.where(np.isposinf(to_right), 0.0, np.where(np.isposinf(to_left), 1.0, w))
        self.lon = lon
        self.lat = lat
        self.distance = distance
        self._taper = RectBivariateSpline(lat, lon, smoothstep(distance / taper), kx=3, ky=3)
        self._plateau = RectBivariateSpline(lat, lon, psi0 * smoothstep(w), kx=3, ky=3)
        self._distance = RegularGridInterpolator((lat, lon), distance, method="linear")

    @staticmethod
    def _streams(spline: RectBivariateSpline, lon: np.ndarray, lat: np.ndarray) -> Streams:
        per_deg = np.rad2deg(1.0) / R
        value = spline(lat, lon)
        d_lat = spline(lat, lon, dx=1) * per_deg
        d_lon = spline(lat, lon, dy=1) * per_deg / np.cos(np.deg2rad(lat))[:, None]
        return Streams(value, d_lon, d_lat)

    def taper(self, lon: np.ndarray, lat: np.ndarray) -> Streams:
        """(T, T_x, T_y) on the grid (ny, nx)."""
        return self._streams(self._taper, lon, lat)

    def plateau(self, lon: np.ndarray, lat: np.ndarray) -> Streams:
        """(P, P_x, P_y) on the grid (ny, nx) [m^2/s, m/s]."""
        return self._streams(self._plateau, lon, lat)

    def distance_at(self, lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
        """Signed distance to land [m] at points, bilinear, points clipped into the raster."""
        pts = np.stack(
            [
                np.clip(lat, self.lat[0], self.lat[-1]),
                np.clip(lon, self.lon[0], self.lon[-1]),
            ],
            axis=-1,
        )
        return self._distance(pts)


def blend_with_coast(open_sea: Streams, taper: Streams, plateau: Streams) -> Streams:
    """Blend psi = P + T (psi_o - P), grad psi = (1 - T) grad P + T grad psi_o + (psi_o - P) grad T.

    Overwrites and returns the arrays of ``open_sea`` (nt, ny, nx); taper and plateau are
    (ny, nx).
    """
    psi, psi_x, psi_y = open_sea
    t, p = taper.psi, plateau.psi
    psi -= p  # psi_o - P
    for grad, t_grad, p_grad in (
        (psi_x, taper.psi_x, plateau.psi_x),
        (psi_y, taper.psi_y, plateau.psi_y),
    ):
        grad *= t
        grad += (1.0 - t) * p_grad
        grad += psi * t_grad
    psi *= t
    psi += p
    return open_sea
