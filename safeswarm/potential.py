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

from dataclasses import dataclass

import numpy as np
from numba import njit

from safeswarm.config import SwarmParams

__all__ = ["DEFAULT_LENGTH_SCALE", "PairPotential"]

#: Length scale L of the potential [m] (the original evaluates psi in kilometres).
DEFAULT_LENGTH_SCALE = 1000.0
_FLOOR = 1e-12
_D_MIN = 1e-9  # smallest distance (in units of L) at which the connected psi' is evaluated


@dataclass(frozen=True)
class PairPotential:
    """The pair potential of a fleet: psi, psi' and the tension gradient (module docstring).

    Parameters
    ----------
    params : SwarmParams
        R_com, eps (hysteresis band) and kappa (shape).
    length_scale : float
        L [m]: distances enter as d / L (default 1 km, the original's kilometres).
    clip_distance : float or None
        If set, c [m] in (0, R_com / 2): a connected pair's psi' is evaluated at
        min(max(d, c), R - c), which bounds it near d -> 0 and d -> R (the original's
        clipping; off by default, as in the paper). :meth:`value` ignores it.
    """

    params: SwarmParams
    length_scale: float = DEFAULT_LENGTH_SCALE
    clip_distance: float | None = None

    def __post_init__(self) -> None:
        scale = self.length_scale
        if not (isinstance(scale, int | float) and np.isfinite(scale) and scale > 0):
            raise ValueError(f"length_scale: must be finite and positive, got {scale!r}")
        c = self.clip_distance
        if c is not None and not 0 < c < self.params.r_com / 2:
            raise ValueError(f"clip_distance: must be in (0, r_com/2), got {c!r}")
        object.__setattr__(self, "length_scale", float(scale))

    def value(self, d: np.ndarray, connected: np.ndarray | bool) -> np.ndarray:
        """psi(|q_ij|) [-] for distances ``d`` [m] and edge indicators ``connected`` (broadcast)."""
        scale = self.length_scale
        d = np.asarray(d, dtype=float) / scale
        r, e = self.params.r_com / scale, self.params.epsilon / scale
        with np.errstate(divide="ignore", invalid="ignore"):
            conn = self.params.kappa * r / (d * (r - d))
            disc = np.sqrt(np.maximum(d - r + e, 0.0))
        return np.where(connected, conn, disc)

    def derivative(self, d: np.ndarray, connected: np.ndarray | bool) -> np.ndarray:
        """psi'(d) = d psi / d(d / L) [-] for distances ``d`` [m] (clipped if set)."""
        scale = self.length_scale
        d = np.asarray(d, dtype=float) / scale
        r, e = self.params.r_com / scale, self.params.epsilon / scale
        if self.clip_distance is None:
            dc = np.maximum(d, _D_MIN)
        else:
            dc = np.clip(d, self.clip_distance / scale, r - self.clip_distance / scale)
        with np.errstate(divide="ignore", invalid="ignore"):
            conn = self.params.kappa * r * (2.0 * dc - r) / (dc**2 * (r - dc) ** 2)
            disc = 0.5 / np.sqrt(np.maximum(d - r + e, _FLOOR))
        return np.where(connected, conn, disc)

    def tension_gradient(self, q: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        """g_i = sum_{j != i} psi'(|q_ij|) e_ij for positions (N, 2) [m] and edges (N, N).

        ``sigma`` is read, not modified. Numba kernel over the N (N - 1) / 2 pairs.
        """
        return self._kernel(q, np.array(sigma, dtype=np.bool_), update=False)

    def update_edges_and_gradient(self, q: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        """Apply the hysteresis update (paper Eq. 8) to ``sigma`` IN PLACE, then return g.

        One fused pass over the pairs: sigma_ij <- [d < R] if sigma_ij else [d < R - eps],
        then g as in :meth:`tension_gradient`. ``sigma`` must be a C-contiguous bool array.
        """
        if sigma.dtype != np.bool_ or not sigma.flags.c_contiguous:
            raise ValueError("sigma: must be a C-contiguous bool array (it is updated in place)")
        return self._kernel(q, sigma, update=True)

    def seen_gradient(
        self,
        own: np.ndarray,
        views: np.ndarray,
        seen: np.ndarray,
        sigma: np.ndarray,
        update: bool = True,
    ) -> np.ndarray:
        """Each vessel's tension gradient over the pairs it sees, at the positions it believes.

        With q_i = ``own[i]`` and v_ij = ``views[i, j]`` (where i believes j is):

            g_i = sum_{j : seen_ij} psi'(|q_i - v_ij|; sigma_ij) (q_i - v_ij) / |q_i - v_ij|

        (a pair at distance 0 contributes nothing, as in :meth:`tension_gradient`). With
        ``update`` the hysteresis (paper Eq. 8) first moves vessel i's edges IN PLACE on what
        it sees, sigma_ij <- [d_ij < R] if sigma_ij else [d_ij < R - eps] with
        d_ij = |q_i - v_ij|, for the seen pairs only: an unseen pair keeps its edge. Row i
        of ``sigma`` is vessel i's own record, so with views that differ per vessel
        (d_ij != d_ji) the edges may become asymmetric. With views equal to ``own`` for all
        and every pair seen this is :meth:`update_edges_and_gradient` (up to the order of
        summation). Vectorised over the N^2 pairs (numpy).

        Parameters
        ----------
        own : array (N, 2)
            Each vessel's own position [m].
        views : array (N, N, 2)
            Believed positions [m]; the diagonal is not read.
        seen : array (N, N) of bool
            The pairs i sees (the diagonal is ignored).
        sigma : array (N, N) of bool
            The edges; updated in place when ``update``.
        """
        n = own.shape[0]
        diff = own[:, None, :] - views  # (N, N, 2)
        dist = np.hypot(diff[..., 0], diff[..., 1])
        mask = np.array(seen, dtype=bool)
        np.fill_diagonal(mask, False)
        if update:
            r_m, e_m = self.params.r_com, self.params.epsilon
            linked = np.where(sigma, dist < r_m, dist < r_m - e_m)
            sigma[mask] = linked[mask]
        mask &= dist > 0.0
        dpsi = np.where(mask, self.derivative(dist, sigma), 0.0)
        scale = np.divide(dpsi, dist, out=np.zeros((n, n)), where=mask)
        return np.einsum("ij,ijk->ik", scale, diff)

    def _kernel(self, q: np.ndarray, sigma: np.ndarray, update: bool) -> np.ndarray:
        clip = 0.0 if self.clip_distance is None else self.clip_distance / self.length_scale
        return _pair_kernel(
            np.ascontiguousarray(q, dtype=float),
            sigma,
            self.params.r_com,
            self.params.epsilon,
            self.params.kappa,
            self.length_scale,
            clip,
            update,
        )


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
