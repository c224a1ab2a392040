"""Signed distance to a polyline (the Loop Current's path) and its gradient (numba).

A path is a polyline of vertices (lon, lat) [deg], measured in the fixed equirectangular
coordinates X = R cos(phi_ref) lambda, Y = R phi at ``LAT_REF``. The signed distance d of a
point is the distance to the nearest segment, positive to the right of the direction of
travel, and its gradient is the unit vector from that nearest point (times the sign); the
metric gradient on the sphere is d_x = (cos phi_ref / cos phi) dd/dX, d_y = dd/dY. The
nearest segment is searched group by group of ``_GROUP`` segments, skipping the groups whose
bounding box is farther than the best distance so far.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from safeswarm.ocean.synthetic._streams import LAT_REF, R, Streams

__all__ = ["path_distance", "path_distance_at"]


_GROUP = 16  # segments per bounding box in the polyline search


@njit(cache=True)
def _segment(px, py, ax, ay, bx, by):  # pragma: no cover - compiled
    """Squared distance from (px, py) to segment a-b, offset p - q, and side (+1 right)."""
    ex = bx - ax
    ey = by - ay
    s = min(max(((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey), 0.0), 1.0)
    rx = px - (ax + s * ex)
    ry = py - (ay + s * ey)
    return rx * rx + ry * ry, rx, ry, -1.0 if ex * ry - ey * rx > 0.0 else 1.0


@njit(cache=True)
def _polyline_distance(px, py, vx, vy):  # pragma: no cover - compiled
    """Signed distance from points (px, py) to the polyline (vx, vy) and its gradient.

    Positive to the right of the direction of travel; coordinates in metres. Segments are
    searched group by group (bounding boxes of ``_GROUP`` segments), skipping groups whose
    box is farther than the best distance so far; the search starts from the previous
    point's group, which is near for points in raster order.
    """
    n, m = px.size, vx.size - 1
    ng = (m + _GROUP - 1) // _GROUP
    box = np.empty((ng, 4))
    for g in range(ng):
        k0, k1 = g * _GROUP, min(m, (g + 1) * _GROUP)
        box[g, 0], box[g, 1] = vx[k0 : k1 + 1].min(), vx[k0 : k1 + 1].max()
        box[g, 2], box[g, 3] = vy[k0 : k1 + 1].min(), vy[k0 : k1 + 1].max()
    dist = np.empty(n)
    gx = np.zeros(n)
    gy = np.zeros(n)
    start = 0
    for i in range(n):
        best, brx, bry, side, best_group = np.inf, 0.0, 0.0, 1.0, start
        for step in range(ng):
            g = (start + step) % ng
            lx = max(box[g, 0] - px[i], px[i] - box[g, 1], 0.0)
            ly = max(box[g, 2] - py[i], py[i] - box[g, 3], 0.0)
            if lx * lx + ly * ly >= best:
                continue
            for k in range(g * _GROUP, min(m, (g + 1) * _GROUP)):
                r2, rx, ry, sd = _segment(px[i], py[i], vx[k], vy[k], vx[k + 1], vy[k + 1])
                if r2 < best:
                    best, brx, bry, side, best_group = r2, rx, ry, sd, g
        start = best_group
        r = np.sqrt(best)
        dist[i] = side * r
        if r > 0.0:
            gx[i] = side * brx / r
            gy[i] = side * bry / r
    return dist, gx, gy


def _path_metres(lon, lat, path_lon, path_lat):
    """Points and path vertices in the fixed equirectangular coordinates (X, Y) [m]."""
    scale = R * np.cos(np.deg2rad(LAT_REF))
    return (
        np.ascontiguousarray(scale * np.deg2rad(np.ravel(lon))),
        np.ascontiguousarray(R * np.deg2rad(np.ravel(lat))),
        scale * np.deg2rad(np.asarray(path_lon, float)),
        R * np.deg2rad(np.asarray(path_lat, float)),
    )


def path_distance(
    lon: np.ndarray, lat: np.ndarray, path_lon: np.ndarray, path_lat: np.ndarray
) -> Streams:
    """Signed distance d [m] to a path and its metric gradient, on a grid (ny, nx).

    d is the distance to the polyline (path_lon, path_lat) in the fixed equirectangular
    coordinates (X, Y), positive to the right of the direction of travel; d_x is
    (cos phi_ref / cos phi) dd/dX and d_y = dd/dY.
    """
    glon, glat = np.meshgrid(lon, lat)
    d, ddx, ddy = _polyline_distance(*_path_metres(glon, glat, path_lon, path_lat))
    ratio = (np.cos(np.deg2rad(LAT_REF)) / np.cos(np.deg2rad(lat)))[:, None]
    shape = glon.shape
    return Streams(d.reshape(shape), ddx.reshape(shape) * ratio, ddy.reshape(shape))


def path_distance_at(
    lon: np.ndarray, lat: np.ndarray, path_lon: np.ndarray, path_lat: np.ndarray
) -> np.ndarray:
    """Signed distance [m] to a path at scattered points (any shape), as :func:`path_distance`."""
    d, _, _ = _polyline_distance(*_path_metres(lon, lat, path_lon, path_lat))
    return d.reshape(np.shape(lon))
