"""Stream functions of the synthetic Gulf's features, evaluated on lon/lat grid axes.

Every function here returns a :class:`Streams` triple (psi, psi_x, psi_y) on a grid of
longitudes lambda_i and latitudes phi_j (degrees in, radians in the formulas), with the
metric derivatives on the sphere of radius R,

    psi_x = (1 / (R cos phi)) d psi / d lambda,     psi_y = (1 / R) d psi / d phi,

so that the velocity u = -psi_y, v = psi_x has zero spherical divergence exactly:
div = (1/(R cos phi)) [du/d lambda + d(v cos phi)/d phi] = 0 for any smooth psi.
Features are written in local metric offsets (dx, dy) = (R cos phi_0 (lambda - lambda_0),
R (phi - phi_0)) around a reference latitude phi_0 of the feature, so
psi_x = (cos phi_0 / cos phi) d psi / d dx and psi_y = d psi / d dy.

Gaussian eddies, inertial patches and Fourier modes are separable in
(lambda, phi); they are summed with batched matrix products. Every product here is a numba
loop that adds its terms in one fixed order (:func:`_matmul_fixed_order`), never a BLAS call,
whose kernels and blocking OpenBLAS chooses per CPU and per shape, so that the field's bits do
not depend on the machine. The Loop Current (a jet along a fixed path united with moving
capsules) is evaluated node by node, from the signed distance to the jet's path
(:mod:`~safeswarm.ocean.synthetic._paths`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from safeswarm import _libm as libm
from safeswarm.geo import EARTH_RADIUS

__all__ = [
    "LAT_REF",
    "R",
    "Streams",
    "fourier_modes",
    "gaussian_eddies",
    "inertial_events",
    "loop_current",
    "smoothstep",
]

R = EARTH_RADIUS
#: Reference latitude [deg] of the fixed equirectangular map used by the jet path and the modes.
LAT_REF = 25.0


class Streams(NamedTuple):
    """A scalar field (a stream function [m^2/s], or a distance [m]) and its metric gradient."""

    psi: np.ndarray
    psi_x: np.ndarray
    psi_y: np.ndarray

    def accumulate(self, other: Streams) -> Streams:
        """Add ``other`` into these arrays in place and return self."""
        for mine, theirs in zip(self, other, strict=True):
            mine += theirs
        return self


def smoothstep(s: np.ndarray) -> np.ndarray:
    """h(s) = 3 c^2 - 2 c^3 with c = clip(s, 0, 1): 0 below 0, 1 above 1, C^1."""
    c = np.clip(s, 0.0, 1.0)
    return c * c * (3.0 - 2.0 * c)


def _gauss(q: np.ndarray) -> np.ndarray:
    """exp(-q), set to 0 where q > 40 (exp(-40) < 1e-17, nothing next to 1).

    Keeping the factors of the separable products well inside the normal range matters:
    subnormal numbers slow matrix products down by orders of magnitude.
    """
    out = libm.exp(-q)
    out[q > 40.0] = 0.0
    return out


def _significant(a: np.ndarray, floor: float) -> np.ndarray:
    """``a`` with the entries below ``floor`` in magnitude set to 0 (see :func:`_gauss`)."""
    a = np.array(a, copy=True)
    a[np.abs(a) < floor] = 0.0
    return a


def _offsets(lon, lat, lon_c, lat_c):
    """Offsets dx (..., nx), dy (..., ny) [m] of the grid from centres (...,) at their latitude."""
    lon_c, lat_c = np.asarray(lon_c, float)[..., None], np.asarray(lat_c, float)[..., None]
    dx = R * np.cos(np.deg2rad(lat_c)) * np.deg2rad(lon - lon_c)
    return dx, R * np.deg2rad(lat - lat_c)


def _cos_ratio(lat, lat_c) -> np.ndarray:
    """cos(phi_c) / cos(phi), shape (..., ny) for centres (...,)."""
    return np.cos(np.deg2rad(np.asarray(lat_c, float)))[..., None] / np.cos(np.deg2rad(lat))


@njit(parallel=True, cache=True)
def _matmul_fixed_order(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # pragma: no cover
    """The product out = a @ b for a (n, k) and b (k, m), each sum taken over k in increasing order.

    out[i, j] = (...((a[i, 0] b[0, j] + a[i, 1] b[1, j]) + a[i, 2] b[2, j]) ...), the same
    rounding on every CPU: no fastmath (no FMA contraction, no reassociation), and the rows
    are independent, so how they are split over threads does not matter. Zero terms of ``a``
    are skipped (adding +0 changes nothing). Rows go four at a time, so that each row of
    ``b`` is read once for four rows of ``out`` (a block of rows of ``a`` with a zero at p
    adds term p row by row): the same additions in the same order.
    """
    n, k = a.shape
    m = b.shape[1]
    out = np.zeros((n, m))
    for block in prange((n + 3) // 4):
        i0 = 4 * block
        rows = min(4, n - i0)
        for p in range(k):
            bp = b[p]
            # a short last block reads in-bounds repeats; it goes row by row below anyway
            r0, r1 = a[i0, p], a[min(i0 + 1, n - 1), p]
            r2, r3 = a[min(i0 + 2, n - 1), p], a[min(i0 + 3, n - 1), p]
            if rows == 4 and r0 != 0.0 and r1 != 0.0 and r2 != 0.0 and r3 != 0.0:
                o0, o1, o2, o3 = out[i0], out[i0 + 1], out[i0 + 2], out[i0 + 3]
                for j in range(m):
                    bj = bp[j]
                    o0[j] += r0 * bj
                    o1[j] += r1 * bj
                    o2[j] += r2 * bj
                    o3[j] += r3 * bj
                continue
            for i in range(i0, i0 + rows):
                r = a[i, p]
                if r != 0.0:
                    oi = out[i]
                    for j in range(m):
                        oi[j] += r * bp[j]
    return out


@njit(parallel=True, cache=True)
def _rows_times_columns(rows: np.ndarray, columns: np.ndarray) -> np.ndarray:  # pragma: no cover
    """out[t, y, x] = sum_e rows[t, e, y] columns[t, e, x], skipping zero rows.

    A batch of small products: looping here keeps the work on numba's threads, while many
    small BLAS calls make OpenBLAS's threads and numba's contend for the cores.
    """
    nt, ne, ny = rows.shape
    nx = columns.shape[2]
    out = np.zeros((nt, ny, nx))
    for t in prange(nt):
        for e in range(ne):
            for j in range(ny):
                r = rows[t, e, j]
                if r != 0.0:
                    for i in range(nx):
                        out[t, j, i] += r * columns[t, e, i]
    return out


def gaussian_eddies(
    lon: np.ndarray,
    lat: np.ndarray,
    lon_c: np.ndarray,
    lat_c: np.ndarray,
    sigma: np.ndarray,
    amp: np.ndarray,
) -> Streams:
    """Sum of Gaussian eddies psi = sum_e A_e exp(-(dx_e^2 + dy_e^2) / (2 sigma_e^2)).

    Parameters are arrays of shape (nt, ne): centres [deg], radii sigma [m] (the swirl peaks
    at r = sigma with speed |A| e^{-1/2} / sigma) and amplitudes A [m^2/s] (> 0 anticyclone).
    Offsets use the eddy's own latitude, dx = R cos(phi_c) (lambda - lambda_c). The Gaussian
    factorises, g = gx(dx) gy(dy), so psi = sum_e (A gy) (gx),
    psi_x = (cos phi_c / cos phi) sum_e (A gy) (-dx / sigma^2 gx) and
    psi_y = sum_e (-dy / sigma^2 A gy) (gx): batched products over e for every time.
    """
    dx, dy = _offsets(lon, lat, lon_c, lat_c)
    s2 = np.asarray(sigma, float)[..., None] ** 2
    gx = _gauss(0.5 * dx**2 / s2)
    gy = _significant(amp, 1e-6)[..., None] * _gauss(0.5 * dy**2 / s2)  # 1e-6 m^2/s: nothing
    return Streams(
        _rows_times_columns(gy, gx),
        _rows_times_columns(gy * _cos_ratio(lat, lat_c), -dx / s2 * gx),
        _rows_times_columns(-dy / s2 * gy, gx),
    )


def inertial_events(
    lon: np.ndarray,
    lat: np.ndarray,
    patches: tuple[np.ndarray, ...],
    sin_coef: np.ndarray,
    cos_coef: np.ndarray,
) -> Streams:
    """Inertial currents psi = sum_e (s_e(t) Re Phi_e + k_e(t) Im Phi_e) of wind events e.

    ``patches`` = (lon_c, lat_c, sigma, weight, event): each patch carries a current that is
    uniform at its centre and fades as g = exp(-r^2 / (2 sigma^2)); its complex weight
    q = gain e^{i phase} and its event index e in [0, E). The static complex field of event e
    is Phi_e = sum_{p in e} q_p (dx + i dy) g_p, and with s_e = -A sin(theta), k_e = -A cos(theta)
    (``sin_coef``, ``cos_coef`` of shape (nt, E)),

        psi_e = -A Im(e^{i theta} Phi_e),   u + i v = A e^{-i theta} conj(q)   at a lone centre,

    so every patch's current rotates clockwise as theta = f t + theta_0 grows. Phi_e and its
    gradient are separable sums over patches, accumulated per event; the time dependence is
    one (nt, 2E) @ (2E, ny nx) product per component.
    """
    lon_c, lat_c, sigma, weight, event = patches
    n_events = sin_coef.shape[1]
    nt, ny, nx = sin_coef.shape[0], lat.size, lon.size
    if n_events == 0:
        return Streams(*(np.zeros((nt, ny, nx)) for _ in range(3)))
    dx, dy = _offsets(lon, lat, lon_c, lat_c)  # (P, nx), (P, ny)
    s2 = np.asarray(sigma, float)[:, None] ** 2
    gx, gy = _gauss(0.5 * dx**2 / s2), _gauss(0.5 * dy**2 / s2)
    q = _significant(np.asarray(weight, complex), 1e-9)[:, None]
    ratio = _cos_ratio(lat, lat_c)
    # (dx + i dy) g and its derivatives as sums of rows (P, ny) times columns (P, nx)
    terms = {
        "psi": [(q * gy, dx * gx), (1j * q * dy * gy, gx)],
        "x": [(q * gy * ratio, (1 - dx**2 / s2) * gx), (1j * q * dy * gy * ratio, -dx / s2 * gx)],
        "y": [(q * -dy / s2 * gy, dx * gx), (1j * q * (1 - dy**2 / s2) * gy, gx)],
    }
    coef = _significant(np.concatenate([sin_coef, cos_coef], axis=1), 1e-9)  # (nt, 2E) [m/s]
    event = np.asarray(event, np.int64)
    out = []
    for name in ("psi", "x", "y"):
        basis = np.zeros((2, n_events, ny, nx))  # Re Phi_e, Im Phi_e
        for rows, cols in terms[name]:
            _add_event_fields(basis, np.ascontiguousarray(rows.real),
                              np.ascontiguousarray(rows.imag), cols, event)  # fmt: skip
        flat = basis.reshape(2 * n_events, ny * nx)
        out.append(_matmul_fixed_order(coef, flat).reshape(nt, ny, nx))
    return Streams(*out)


@njit(parallel=True, cache=True)
def _add_event_fields(basis, rows_re, rows_im, cols, event):  # pragma: no cover - compiled
    """The basis sum basis[:, e, y, x] += sum_{p in e} (Re, Im)(rows[p, y]) cols[p, x].

    Rows of a row in parallel (each thread owns its y), skipping zero rows.
    """
    n_patch, ny = rows_re.shape
    nx = cols.shape[1]
    for j in prange(ny):
        for p in range(n_patch):
            a, b, e = rows_re[p, j], rows_im[p, j], event[p]
            if a == 0.0 and b == 0.0:
                continue
            for i in range(nx):
                basis[0, e, j, i] += a * cols[p, i]
                basis[1, e, j, i] += b * cols[p, i]


def fourier_modes(
    lon: np.ndarray, lat: np.ndarray, kx: np.ndarray, ky: np.ndarray, coef: np.ndarray
) -> Streams:
    """Sum of plane waves psi = Re sum_m c_m(t) exp(i (k_x,m X + k_y,m Y)).

    X = R cos(phi_ref) lambda and Y = R phi are the fixed equirectangular coordinates at
    ``LAT_REF``; kx, ky (M,) are wavenumbers [rad/m], coef (nt, M) complex amplitudes
    [m^2/s]. With c = |c| e^{i alpha}, chi = k_y Y + alpha and xi = k_x X,

        psi   = sum |c| (cos xi cos chi - sin xi sin chi),
        psi_X = -sum |c| k_x (sin xi cos chi + cos xi sin chi),
        psi_Y = -sum |c| k_y (sin xi cos chi + cos xi sin chi),

    psi_x = (cos phi_ref / cos phi) psi_X and psi_y = psi_Y: one real matrix product
    [|c| cos chi, |c| sin chi] (nt ny, 2M) @ (2M, 3 nx).
    """
    kx, ky = np.asarray(kx, float), np.asarray(ky, float)
    coef = np.asarray(coef, complex)
    nt, ny, nx = coef.shape[0], lat.size, lon.size
    xi = np.outer(kx, R * np.cos(np.deg2rad(LAT_REF)) * np.deg2rad(lon))  # (M, nx)
    phase = libm.arctan2(coef.imag, coef.real)  # np.angle, the same bits on every CPU
    chi = phase[:, None, :] + np.outer(R * np.deg2rad(lat), ky)[None]  # (nt, ny, M)
    size = np.abs(coef)[:, None, :]
    left = np.concatenate([size * np.cos(chi), size * np.sin(chi)], axis=2)
    cx, sx = np.cos(xi), np.sin(xi)
    right = np.block([[cx, -kx[:, None] * sx, -ky[:, None] * sx],
                      [-sx, -kx[:, None] * cx, -ky[:, None] * cx]])  # fmt: skip
    out = _matmul_fixed_order(left.reshape(nt * ny, -1), right).reshape(nt, ny, 3, nx)
    ratio = (np.cos(np.deg2rad(LAT_REF)) / np.cos(np.deg2rad(lat)))[None, :, None]
    return Streams(out[:, :, 0], out[:, :, 1] * ratio, np.ascontiguousarray(out[:, :, 2]))


@njit(parallel=True, cache=True)
def _union_kernel(lon, lat, dist, dist_x, dist_y, caps, width, psi0):  # pragma: no cover
    """Stream psi = psi0 E[S(smax(d_path, d_tongue, {d_c : ring c present}))] node by node."""
    nt, nc = caps.shape[0], caps.shape[1]
    ny, nx = lat.size, lon.size
    psi = np.empty((nt, ny, nx))
    psi_x = np.empty((nt, ny, nx))
    psi_y = np.empty((nt, ny, nx))
    reach = 20.0 * width  # a ring 20 W below the maximum changes it by < W e^-20
    for t in prange(nt):
        lam0 = np.deg2rad(caps[t, :, 0])
        phi0 = np.deg2rad(caps[t, :, 1])
        east = R * np.cos(phi0)
        ct = np.cos(caps[t, :, 2])
        st = np.sin(caps[t, :, 2])
        d = np.empty(nc + 1)  # signed distances: path, tongue, then the rings in reach
        gx = np.empty(nc + 1)
        gy = np.empty(nc + 1)
        amp = np.empty(nc + 1)
        for j in range(ny):
            phi = np.deg2rad(lat[j])
            inv_cos = 1.0 / np.cos(phi)
            for i in range(nx):
                lam = np.deg2rad(lon[i])
                d[0], gx[0], gy[0] = dist[j, i], dist_x[j, i], dist_y[j, i]
                m = 1
                for c in range(nc):
                    if caps[t, c, 5] == 0.0:
                        continue
                    dx = east[c] * (lam - lam0[c])
                    dy = R * (phi - phi0[c])
                    s = min(max(dx * ct[c] + dy * st[c], 0.0), caps[t, c, 3])
                    rx = dx - s * ct[c]
                    ry = dy - s * st[c]
                    r = np.sqrt(rx * rx + ry * ry + 1.0)  # +1 m^2 keeps it smooth on the axis
                    if c > 0 and caps[t, c, 4] - r < max(d[0], d[1]) - reach:
                        continue
                    d[m] = caps[t, c, 4] - r
                    gx[m] = -rx * east[c] * inv_cos / (R * r)
                    gy[m] = -ry / r
                    amp[m] = caps[t, c, 5]
                    m += 1
                acc, acc_x, acc_y = 0.0, 0.0, 0.0
                rings = m - 2
                for mask in range(1 << rings):  # which rings are present
                    weight = 1.0
                    top = max(d[0], d[1])
                    for k in range(rings):
                        if (mask >> k) & 1:
                            weight *= amp[2 + k]
                            top = max(top, d[2 + k])
                        else:
                            weight *= 1.0 - amp[2 + k]
                    if weight == 0.0:
                        continue
                    total, sx, sy = 0.0, 0.0, 0.0
                    for k in range(m):
                        if k >= 2 and not (mask >> (k - 2)) & 1:
                            continue
                        e = np.exp((d[k] - top) / width)
                        total += e
                        sx += e * gx[k]
                        sy += e * gy[k]
                    th = np.tanh((top + width * np.log(total)) / width)
                    slope = 0.5 * (1.0 - th * th) / width / total
                    acc += weight * 0.5 * (1.0 + th)
                    acc_x += weight * slope * sx
                    acc_y += weight * slope * sy
                psi[t, j, i] = psi0 * acc
                psi_x[t, j, i] = psi0 * acc_x
                psi_y[t, j, i] = psi0 * acc_y
    return psi, psi_x, psi_y


def loop_current(
    lon: np.ndarray, lat: np.ndarray, path: Streams, caps: np.ndarray, width: float, psi0: float
) -> Streams:
    """The Loop Current, its tongue and its rings as one stream function on a grid.

    ``path`` is :func:`~safeswarm.ocean.synthetic._paths.path_distance` on the grid;
    ``caps`` (nt, nc, 6) holds for each capsule its root (lon0, lat0) [deg], heading theta
    [rad from east], length l [m], radius b [m] and amplitude a in [0, 1]. A capsule is the
    set of points within b of the segment from the root along theta of length l, with signed
    distance d_c = b - r (r the distance to the segment); a ring is a capsule of length 0;
    capsule 0 is the tongue (a = 1). The union of the jet's right-hand side, the tongue and
    the rings is the smooth maximum of their signed distances,

        smax(d_1, ..., d_n) = W log sum_k exp(d_k / W),   S(d) = (1 + tanh(d / W)) / 2,

    and a ring of amplitude a counts as present with probability a:

        psi = psi0 E[S(smax(d_path, d_tongue, {d_c : c present}))]
            = psi0 sum_{subsets A} prod_{c in A} a_c prod_{c not in A} (1 - a_c) S(smax(...)).

    Each term's gradient is a convex combination of unit vectors times S' <= 1/(2W), so the
    speed never exceeds the core speed psi0 / (2W), also where rings and tongue touch.
    """
    caps = np.ascontiguousarray(caps, dtype=float)
    psi, psi_x, psi_y = _union_kernel(
        np.asarray(lon, float), np.asarray(lat, float), *path, caps, float(width), float(psi0)
    )
    return Streams(psi, psi_x, psi_y)
