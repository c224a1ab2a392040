"""Per-cell stage update, ghost cells and pinned cells (numba).

Values live on a padded array phi of shape (ny + 2G, nx + 2G) with G = 3 ghost cells per side,
so that every stencil in the interior is branch-free. Velocities are stored divided by dx
(cells per second) as two bracketing samples (a, b) of the field, linearly interpolated with
weight w in [0, 1]:

    v(x, t) = (1 - w) v_a(x) + w v_b(x).

One Runge–Kutta stage computes, for every interior cell,

    out = c phi0 + (1 - c) (phi + dt H^LF(phi)),

the building block of the TVD Runge–Kutta schemes (Shu & Osher 1988): c = 0 is a forward
Euler step, c = 3/4 and c = 1/3 are the second and third stages of TVD-RK3, c = 1/2 the second
stage of TVD-RK2. :func:`cell_update` does it cell by cell (the ``"weno5-shared"`` scheme
sweeps windows first, see :func:`safeswarm.hjr.time_integration.advance`).
"""

from __future__ import annotations

from typing import TypeAlias

import numpy as np
from numba import njit

from safeswarm.hjr.schemes import (
    ENO2,
    WENO5,
    eno2_pair,
    lax_friedrichs,
    upwind1_pair,
    weno5_pair,
)

__all__ = [
    "GHOST",
    "cell_update",
    "fill_ghosts",
    "fill_walls",
    "finish_stage",
    "store_sample",
]

GHOST = 3

#: The cells :func:`finish_stage` pins and the first-order mask ``low``, as
#: :func:`~safeswarm.hjr.time_integration.advance` takes them:
#: (land_r, land_c, land_value, tgt_r, tgt_c, sd, nx_, ny_, floor, walls, low).
Pins: TypeAlias = tuple[
    np.ndarray, np.ndarray, float, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
    float, bool, np.ndarray,
]  # fmt: skip


@njit(cache=True, inline="always")
def cell_update(
    phi: np.ndarray,
    phi0: np.ndarray,
    jj: int,
    ii: int,
    c: np.float32,
    keep: np.float32,
    dt: np.float32,
    vx: np.float32,
    vy: np.float32,
    umax: np.float32,
    scheme: int,
) -> np.float32:
    """C phi0 + keep (phi + dt H^LF(phi)) at the padded cell (jj, ii).

    ``keep`` = 1 - c; v = (vx, vy) and ``umax`` in cells/s; ``scheme`` is ``UPWIND1``,
    ``ENO2`` or ``WENO5`` (:mod:`safeswarm.hjr.schemes`). Branch-free apart from the scheme
    switch, which a vectorised sweep turns into selects (see
    :func:`safeswarm.hjr.time_integration.advance`).
    """
    if scheme == WENO5:
        pxm, pxp = weno5_pair(
            phi[jj, ii - 3],
            phi[jj, ii - 2],
            phi[jj, ii - 1],
            phi[jj, ii],
            phi[jj, ii + 1],
            phi[jj, ii + 2],
            phi[jj, ii + 3],
        )
        pym, pyp = weno5_pair(
            phi[jj - 3, ii],
            phi[jj - 2, ii],
            phi[jj - 1, ii],
            phi[jj, ii],
            phi[jj + 1, ii],
            phi[jj + 2, ii],
            phi[jj + 3, ii],
        )
    elif scheme == ENO2:
        pxm, pxp = eno2_pair(
            phi[jj, ii - 2], phi[jj, ii - 1], phi[jj, ii], phi[jj, ii + 1], phi[jj, ii + 2]
        )
        pym, pyp = eno2_pair(
            phi[jj - 2, ii], phi[jj - 1, ii], phi[jj, ii], phi[jj + 1, ii], phi[jj + 2, ii]
        )
    else:
        pxm, pxp = upwind1_pair(phi[jj, ii - 1], phi[jj, ii], phi[jj, ii + 1])
        pym, pyp = upwind1_pair(phi[jj - 1, ii], phi[jj, ii], phi[jj + 1, ii])
    ham = lax_friedrichs(pxm, pxp, pym, pyp, vx, vy, umax)
    return c * phi0[jj, ii] + keep * (phi[jj, ii] + dt * ham)


@njit(cache=True)
def fill_ghosts(phi: np.ndarray) -> None:
    """Linear extrapolation into the G ghost layers: phi_{-k} = phi_0 - k (phi_1 - phi_0).

    Applied along x on the interior rows, then along y on full rows (corners are never read
    by the axis-aligned stencils, but are filled consistently).
    """
    g = GHOST
    nyp, nxp = phi.shape
    for j in range(g, nyp - g):
        lo = phi[j, g + 1] - phi[j, g]
        hi = phi[j, nxp - g - 1] - phi[j, nxp - g - 2]
        for k in range(1, g + 1):
            phi[j, g - k] = phi[j, g] - k * lo
            phi[j, nxp - g - 1 + k] = phi[j, nxp - g - 1] + k * hi
    for i in range(nxp):
        lo = phi[g + 1, i] - phi[g, i]
        hi = phi[nyp - g - 1, i] - phi[nyp - g - 2, i]
        for k in range(1, g + 1):
            phi[g - k, i] = phi[g, i] - k * lo
            phi[nyp - g - 1 + k, i] = phi[nyp - g - 1, i] + k * hi


@njit(cache=True)
def fill_walls(phi: np.ndarray, value: float) -> None:
    """Every ghost cell set to ``value`` (the obstacle value): the grid's edge is a wall.

    The box is all the planner knows, so a path that leaves it is no path: an outside held
    above every initial value makes the edge a state constraint, as land is, instead of
    letting extrapolated values flow in where the current enters the box.
    """
    g = GHOST
    nyp, nxp = phi.shape
    for j in range(nyp):
        for k in range(g):
            phi[j, k] = value
            phi[j, nxp - 1 - k] = value
    for i in range(g, nxp - g):
        for k in range(g):
            phi[k, i] = value
            phi[nyp - 1 - k, i] = value


@njit(cache=True)
def finish_stage(
    phi: np.ndarray,
    ua: np.ndarray,
    va: np.ndarray,
    ub: np.ndarray,
    vb: np.ndarray,
    w: float,
    umax: float,
    land_r: np.ndarray,
    land_c: np.ndarray,
    land_value: float,
    tgt_r: np.ndarray,
    tgt_c: np.ndarray,
    sd: np.ndarray,
    nx_: np.ndarray,
    ny_: np.ndarray,
    floor: float,
    walls: bool,
    tau: float,
) -> None:
    """Pin the target and obstacle cells of ``phi`` as of backward time tau; fill the ghosts.

    Target cells (``tgt_r``, ``tgt_c``) get

        phi = sd / max(u_max - v . n, floor u_max) u_max - u_max tau     [cells],

    with ``sd`` the signed distance [cells] (negative inside), n = (``nx_``, ``ny_``) the
    outward normal and v the interpolated current [cells/s]; so phi = -u_max tau on the
    target boundary (V_target(t) = -(T - t)). Obstacle cells then get ``land_value``, and the
    ghost layers are refilled: with ``land_value`` where ``walls`` (:func:`fill_walls`: the
    edge is an obstacle), else by linear extrapolation (:func:`fill_ghosts`).
    """
    g = GHOST
    for k in range(tgt_r.size):
        j = tgt_r[k]
        i = tgt_c[k]
        vx = ua[j, i] + w * (ub[j, i] - ua[j, i])
        vy = va[j, i] + w * (vb[j, i] - va[j, i])
        speed = max(umax - (vx * nx_[k] + vy * ny_[k]), floor * umax)
        phi[j + g, i + g] = sd[k] * umax / speed - umax * tau
    for k in range(land_r.size):
        phi[land_r[k] + g, land_c[k] + g] = land_value
    if walls:
        fill_walls(phi, land_value)
    else:
        fill_ghosts(phi)


@njit(cache=True)
def store_sample(
    vel: np.ndarray, land: np.ndarray, dx: float, u: np.ndarray, v: np.ndarray
) -> tuple[int, np.float32]:
    """Store one field sample in cells/s and return its bad-cell count and top speed.

    With ``vel`` (ny, nx, 2) [m/s] the current at the cell centres, water cells get
    u = float32(vel_x / dx), v = float32(vel_y / dx) and land cells u = v = 0, in one pass.

    Returns
    -------
    (int, float32)
        The number of water cells with a non-finite component (the stored sample is then
        meaningless), and max_water (|u| + |v|) [cells/s] in float32, the speed part of the CFL
        rate (:func:`~safeswarm.hjr.time_integration.substeps`).
    """
    ny, nx = land.shape
    bad = 0
    top = np.float32(0.0)
    for j in range(ny):
        for i in range(nx):
            if land[j, i]:
                u[j, i] = 0.0
                v[j, i] = 0.0
                continue
            a = vel[j, i, 0]
            b = vel[j, i, 1]
            if not (np.isfinite(a) and np.isfinite(b)):
                bad += 1
            u[j, i] = a / dx
            v[j, i] = b / dx
            top = max(top, abs(u[j, i]) + abs(v[j, i]))
    return bad, top
