"""The one door from degrees to metres: a local azimuthal-equidistant frame.

A :class:`LocalFrame` centred on (lon0, lat0) maps geographic coordinates on the WGS84
ellipsoid to a Cartesian plane (x east, y north, metres) with pyproj's ``aeqd``
projection. Distances from the centre are exact; over a few hundred kilometres pairwise
Euclidean distances in the frame stay within a fraction of a percent of the geodesic.

East/north vectors (currents in m/s) are mapped into the frame with the Jacobian of the
projection, so that integrating a frame velocity moves a point along the same path on the
Earth as integrating the geographic velocity:

    [v_x, v_y]^T = J [v_e, v_n]^T,   J = d(x, y) / d(s_e, s_n),

where s_e, s_n are metres travelled east and north (ds_e = N cos(phi) dlambda,
ds_n = M dphi, with M, N the meridional and prime-vertical radii of curvature).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import pyproj

__all__ = ["EARTH_RADIUS", "LocalFrame", "deg_to_m", "m_to_deg", "times_matrix_t"]

EARTH_RADIUS = 6_371_008.8  # mean Earth radius [m]
_WGS84 = pyproj.Geod(ellps="WGS84")
_A = _WGS84.a
_E2 = _WGS84.es


def deg_to_m(degrees: float) -> float:
    """Arc length [m] of ``degrees`` of a great circle on the mean sphere (1 deg ~ 111.2 km)."""
    return float(np.deg2rad(degrees) * EARTH_RADIUS)


def m_to_deg(metres: float) -> float:
    """Inverse of :func:`deg_to_m`."""
    return float(np.rad2deg(metres / EARTH_RADIUS))


def times_matrix_t(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """Points @ matrix.T for points (..., 2) and a matrix (M, 2): (..., M).

    out[..., m] = p_0 A[m, 0] + p_1 A[m, 1], two products and one sum rounded the same on
    every CPU. ``@`` goes to BLAS, whose kernels (chosen per CPU) may fuse the multiply-add
    and so round differently (README, "Reproducible results").
    """
    points, matrix = np.asarray(points, dtype=float), np.asarray(matrix, dtype=float)
    return points[..., :1] * matrix[:, 0] + points[..., 1:2] * matrix[:, 1]


def _radii_of_curvature(lat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Meridional M and prime-vertical N radii of curvature of WGS84 at ``lat`` [deg]."""
    s2 = np.sin(np.deg2rad(lat)) ** 2
    w = np.sqrt(1.0 - _E2 * s2)
    return _A * (1.0 - _E2) / (w * w * w), _A / w  # not w**3: numpy's pow differs by CPU


def _aeqd_crs(lon0: float, lat0: float) -> pyproj.CRS:
    """The azimuthal-equidistant projection on the WGS84 ellipsoid centred on (lon0, lat0)."""
    return pyproj.CRS.from_proj4(f"+proj=aeqd +lat_0={lat0} +lon_0={lon0} +ellps=WGS84 +units=m")


@functools.lru_cache(maxsize=64)
def _aeqd_transformer(lon0: float, lat0: float) -> pyproj.Transformer:
    """WGS84 lon/lat -> the aeqd plane centred on (lon0, lat0), built once per centre.

    Building a Transformer costs about 10 ms (a study decodes the same mission's frame many
    times); a Transformer's results depend only on its centre, so frames with the same
    centre share one.
    """
    return pyproj.Transformer.from_crs("EPSG:4326", _aeqd_crs(lon0, lat0), always_xy=True)


@dataclass(frozen=True)
class LocalFrame:
    """Local azimuthal-equidistant frame centred on (lon0, lat0) [deg].

    Parameters
    ----------
    lon0, lat0 : float
        Centre of the frame in degrees; the centre maps to (0, 0).
    """

    lon0: float
    lat0: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.lon0) and -180.0 <= self.lon0 <= 360.0):
            raise ValueError(f"lon0: must be a longitude in degrees, got {self.lon0!r}")
        if not (np.isfinite(self.lat0) and -90.0 < self.lat0 < 90.0):
            raise ValueError(f"lat0: must be a latitude in (-90, 90) degrees, got {self.lat0!r}")

    @property
    def _fwd(self) -> pyproj.Transformer:
        """The frame's transformer, built on first use (:func:`_aeqd_transformer`).

        Not at construction: reading a missions file builds one frame per mission, most of
        which a study never projects with (its checks read only the fleets' sizes).
        """
        return _aeqd_transformer(float(self.lon0), float(self.lat0))

    @property
    def crs(self) -> pyproj.CRS:
        """The frame's projection: azimuthal equidistant on WGS84, centred on (lon0, lat0).

        On the WGS84 ellipsoid, with x east and y north in metres (what :meth:`to_xy` computes).
        """
        return _aeqd_crs(float(self.lon0), float(self.lat0))

    def to_xy(self, lon: np.ndarray, lat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project geographic coordinates [deg] to frame coordinates (x east, y north) [m]."""
        x, y = self._fwd.transform(np.asarray(lon, float), np.asarray(lat, float))
        return np.asarray(x), np.asarray(y)

    def to_lonlat(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Inverse of :meth:`to_xy`: frame coordinates [m] to (lon, lat) [deg]."""
        lon, lat = self._fwd.transform(
            np.asarray(x, float),
            np.asarray(y, float),
            direction=pyproj.enums.TransformDirection.INVERSE,
        )
        return np.asarray(lon), np.asarray(lat)

    def jacobian(self, lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
        """Jacobian d(x, y)/d(s_e, s_n) of the projection at (lon, lat), shape (..., 2, 2).

        Computed by central differences in degrees (step 1e-5 deg, relative error ~1e-10)
        and divided by the metres per radian east (N cos phi) and north (M).
        """
        lon = np.asarray(lon, float)
        lat = np.asarray(lat, float)
        h = 1e-5
        xe1, ye1 = self.to_xy(lon + h, lat)
        xe0, ye0 = self.to_xy(lon - h, lat)
        xn1, yn1 = self.to_xy(lon, lat + h)
        xn0, yn0 = self.to_xy(lon, lat - h)
        m_rad, n_rad = _radii_of_curvature(lat)
        east = n_rad * np.cos(np.deg2rad(lat)) * np.deg2rad(2 * h)
        north = m_rad * np.deg2rad(2 * h)
        jac = np.empty((*lon.shape, 2, 2))
        jac[..., 0, 0] = (xe1 - xe0) / east
        jac[..., 1, 0] = (ye1 - ye0) / east
        jac[..., 0, 1] = (xn1 - xn0) / north
        jac[..., 1, 1] = (yn1 - yn0) / north
        return jac

    def vectors_to_frame(
        self, lon: np.ndarray, lat: np.ndarray, east: np.ndarray, north: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Map east/north vector components at (lon, lat) to frame components (x, y).

        ``[v_x, v_y] = J [v_e, v_n]`` with J from :meth:`jacobian`; NaN stays NaN.
        """
        jac = self.jacobian(lon, lat)
        east = np.asarray(east, float)
        north = np.asarray(north, float)
        vx = jac[..., 0, 0] * east + jac[..., 0, 1] * north
        vy = jac[..., 1, 0] * east + jac[..., 1, 1] * north
        return vx, vy

    def vectors_to_geo(
        self, x: np.ndarray, y: np.ndarray, vx: np.ndarray, vy: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Inverse of :meth:`vectors_to_frame` at frame positions (x, y): returns (east, north)."""
        lon, lat = self.to_lonlat(x, y)
        jac = self.jacobian(lon, lat)
        a, b, c, d = jac[..., 0, 0], jac[..., 0, 1], jac[..., 1, 0], jac[..., 1, 1]
        det = a * d - b * c  # J^-1 = [[d, -b], [-c, a]] / det, in closed form (not LAPACK)
        vx = np.asarray(vx, float)
        vy = np.asarray(vy, float)
        return (d * vx - b * vy) / det, (a * vy - c * vx) / det

    def to_dict(self) -> dict[str, float]:
        """The frame as a dict ``{"lon0": ..., "lat0": ...}`` (degrees)."""
        return {"lon0": float(self.lon0), "lat0": float(self.lat0)}
