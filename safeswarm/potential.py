"""The paper's pair potential psi, its gradient, and the fleet's tension gradient g_i.

For a pair at distance d with edge indicator sigma (paper Eq. 7, 8), in units of the length
scale L (distances d = |q_ij| / L, R = R_com / L, e = eps / L):

    psi(d) = sigma kappa R / (d (R - d)) + (1 - sigma) sqrt(d - R + e),

    psi'(d) = sigma kappa R (2 d - R) / (d^2 (R - d)^2) + (1 - sigma) / (2 sqrt(d - R + e)).

The connected term repels below R/2 and attracts above it; the disconnected one attracts
weakly. The tension gradient of vessel i sums over ALL other vessels (as the original code):

    g_i = sum_{j != i} psi'(d_ij) e_ij,   e_ij = (q_i - q_j) / |q_i - q_j|,

a dimensionless vector (the gradient with respect to q_i / L). The length scale matters: the
softmax weight exp|g| / (exp|g| + exp rho) is not scale-invariant, and the original evaluates
psi in kilometres (L = 1 km), where |g| ~ 200 at 100 m and ~ 2 at 8 km.

Conventions at the singular points, so that g stays finite: a pair exactly on top of each
other (d = 0) contributes nothing (its direction is undefined); the connected term's
derivative is evaluated at d >= 1e-9 L (1 micrometre for L = 1 km); the disconnected term's
argument is floored at 1e-12 so that psi' stays finite at d = R - eps.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from safeswarm.config import SwarmParams

__all__ = [
    "DEFAULT_LENGTH_SCALE",
    "potential",
    "potential_derivative",
    "tension_gradient",
    "update_edges_and_gradient",
]

#: Length scale L of the potential [m] (the original evaluates psi in kilometres).
DEFAULT_LENGTH_SCALE = 1000.0
_FLOOR = 1e-12
_D_MIN = 1e-9  # smallest distance (in units of L) at which the connected psi' is evaluated


def potential(
    d: np.ndarray,
    connected: np.ndarray,
    params: SwarmParams,
    length_scale: float = DEFAULT_LENGTH_SCALE,
) -> np.ndarray:
    """psi(|q_ij|) [-] for distances ``d`` [m] and edge indicators ``connected`` (broadcast)."""
    d = np.asarray(d, dtype=float) / length_scale
    r = params.r_com / length_scale
    e = params.epsilon / length_scale
    with np.errstate(divide="ignore", invalid="ignore"):
        conn = params.kappa * r / (d * (r - d))
        disc = np.sqrt(np.maximum(d - r + e, 0.0))
    return np.where(connected, conn, disc)


def potential_derivative(
    d: np.ndarray,
    connected: np.ndarray,
    params: SwarmParams,
    length_scale: float = DEFAULT_LENGTH_SCALE,
    clip_distance: float | None = None,
) -> np.ndarray:
    """psi'(d) = d psi / d(d / L) [-] for distances ``d`` [m] (see the module docstring).

    With ``clip_distance`` c [m], a connected pair's derivative is evaluated at
    min(max(d, c), R - c), which bounds it near d -> 0 and d -> R (the original's clipping).
    """
    d = np.asarray(d, dtype=float) / length_scale
    r = params.r_com / length_scale
    e = params.epsilon / length_scale
    if clip_distance is None:
        dc = np.maximum(d, _D_MIN)
    else:
        dc = np.clip(d, clip_distance / length_scale, r - clip_distance / length_scale)
    with np.errstate(divide="ignore", invalid="ignore"):
        conn = params.kappa * r * (2.0 * dc - r) / (dc**2 * (r - dc) ** 2)
        disc = 0.5 / np.sqrt(np.maximum(d - r + e, _FLOOR))
    return np.where(connected, conn, disc)


@njit(cache=True)
def _pair_kernel(q, sigma, r_m, e_m, kappa, length_scale, clip, update):
    n = q.shape[0]
    r = r_m / length_scale
    e = e_m / length_scale
    g = np.zeros((n, 2))
    for i in range(n):
        for j in range(i + 1, n):
            dx = q[i, 0] - q[j, 0]
            dy = q[i, 1] - q[j, 1]
            dist = np.sqrt(dx * dx + dy * dy)
            d = dist / length_scale
            if update:
                # compared in metres, so that switching happens exactly at R and R - eps
                linked = dist < r_m if sigma[i, j] else dist < r_m - e_m
                sigma[i, j] = linked
                sigma[j, i] = linked
            if sigma[i, j]:
                if dist == 0.0:
                    continue
                dc = min(max(d, clip), r - clip) if clip > 0.0 else max(d, 1e-9)
                dpsi = kappa * r * (2.0 * dc - r) / (dc * dc * (r - dc) ** 2)
            else:
                dpsi = 0.5 / np.sqrt(max(d - r + e, 1e-12))
            gx = dpsi * (dx / dist)
            gy = dpsi * (dy / dist)
            g[i, 0] += gx
            g[i, 1] += gy
            g[j, 0] -= gx
            g[j, 1] -= gy
    return g


def tension_gradient(
    q: np.ndarray,
    sigma: np.ndarray,
    params: SwarmParams,
    length_scale: float = DEFAULT_LENGTH_SCALE,
    clip_distance: float | None = None,
) -> np.ndarray:
    """g_i = sum_{j != i} psi'(|q_ij|) e_ij for positions (N, 2) [m] and edges (N, N) -> (N, 2).

    ``sigma`` is read, not modified. Numba kernel over the N (N - 1) / 2 pairs.
    """
    return _run_kernel(
        q, np.array(sigma, dtype=np.bool_), params, length_scale, clip_distance, update=False
    )


def update_edges_and_gradient(
    q: np.ndarray,
    sigma: np.ndarray,
    params: SwarmParams,
    length_scale: float = DEFAULT_LENGTH_SCALE,
    clip_distance: float | None = None,
) -> np.ndarray:
    """Apply the hysteresis update (paper Eq. 8) to ``sigma`` IN PLACE, then return g (N, 2).

    One fused pass over the pairs: sigma_ij <- [d < R] if sigma_ij else [d < R - eps], then
    g as in :func:`tension_gradient`. ``sigma`` must be a C-contiguous bool array.
    """
    if sigma.dtype != np.bool_ or not sigma.flags.c_contiguous:
        raise ValueError("sigma: must be a C-contiguous bool array (it is updated in place)")
    return _run_kernel(q, sigma, params, length_scale, clip_distance, update=True)


def _run_kernel(q, sigma, params, length_scale, clip_distance, update: bool) -> np.ndarray:
    return _pair_kernel(
        np.ascontiguousarray(q, dtype=float),
        sigma,
        params.r_com,
        params.epsilon,
        params.kappa,
        length_scale,
        _clip(clip_distance, length_scale),
        update,
    )


def _clip(clip_distance: float | None, length_scale: float) -> float:
    if clip_distance is None:
        return 0.0
    if not clip_distance > 0:
        raise ValueError(f"clip_distance: must be positive or None, got {clip_distance!r}")
    return clip_distance / length_scale
