"""TVD Runge–Kutta time stepping in backward time tau = T - t, with adaptive CFL steps.

The semi-discrete equation is dphi/dtau = L(phi, tau) = H^LF(phi, tau). With phi^n at tau_n
and step dt, the total-variation-diminishing schemes of Shu & Osher (1988) are

* RK1:  phi^{n+1} = phi^n + dt L(phi^n, tau_n);
* RK2:  phi^(1) = phi^n + dt L(phi^n, tau_n),
        phi^{n+1} = 1/2 phi^n + 1/2 (phi^(1) + dt L(phi^(1), tau_n + dt));
* RK3:  phi^(1) = phi^n + dt L(phi^n, tau_n),
        phi^(2) = 3/4 phi^n + 1/4 (phi^(1) + dt L(phi^(1), tau_n + dt)),
        phi^{n+1} = 1/3 phi^n + 2/3 (phi^(2) + dt L(phi^(2), tau_n + dt/2)).

After every stage the obstacle and target cells are reset (to the stage's time) and the
ghost cells refilled. The step obeys the CFL condition

    dt <= C / max_x ( (|v_x| + u_max) / dx + (|v_y| + u_max) / dx ),

(C = 0.75 by default), with the maximum taken over the field samples that bracket the
output interval; each output interval is split into equal steps so that the integration
lands exactly on the output times.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from safeswarm.hjr._stage import GHOST, Pins, cell_update, finish_stage
from safeswarm.hjr.schemes import ENO2, UPWIND1, WENO5, WENO5_SHARED, lax_friedrichs, weno5_window

__all__ = ["advance", "substeps"]


def substeps(
    tau_a: float, tau_b: float, tau_samples: np.ndarray, rate: np.ndarray, cfl: float
) -> tuple[int, float]:
    """Number of equal steps and step size that cover [tau_a, tau_b] within the CFL limit.

    Returns (n, dt) with n = ceil((tau_b - tau_a) / (cfl / r)) and dt = (tau_b - tau_a) / n,
    where r is the largest sample rate on the sample intervals that overlap [tau_a, tau_b]
    (``rate[k]`` = max_water (|u_k| + |v_k|) + 2 u_max of sample k, velocities in cells/s,
    see :func:`~safeswarm.hjr._stage.store_sample`).
    """
    lo = max(int(np.searchsorted(tau_samples, tau_a, side="right")) - 1, 0)
    hi = min(int(np.searchsorted(tau_samples, tau_b, side="left")), tau_samples.size - 1)
    r = float(np.max(rate[lo : hi + 1]))
    span = tau_b - tau_a
    n = max(1, math.ceil(span * r / cfl - 1e-9))
    return n, span / n


@njit(cache=True)
def _bracket(tau_samples: np.ndarray, tau: float) -> tuple[int, float]:
    """Sample interval k and weight w with tau = (1 - w) tau_k + w tau_{k+1} (clamped)."""
    k = int(np.searchsorted(tau_samples, tau, side="right")) - 1
    k = min(max(k, 0), tau_samples.size - 2)
    w = (tau - tau_samples[k]) / (tau_samples[k + 1] - tau_samples[k])
    return k, min(max(w, 0.0), 1.0)


@njit(cache=True)
def _stage_plan(rk_order: int, stage: int, dt: float) -> tuple[float, float, float]:
    """(c, tau offset of the evaluation, tau offset of the result) of one TVD-RK stage."""
    if stage == 0:
        return 0.0, 0.0, dt
    if rk_order == 2:
        return 0.5, dt, dt
    if stage == 1:
        return 0.75, dt, 0.5 * dt
    return 1.0 / 3.0, 0.5 * dt, dt


@njit(cache=True, inline="always")
def _windows(phi: np.ndarray, work: np.ndarray) -> None:
    """The one-sided WENO5 differences of ``"weno5-shared"``, each window evaluated once.

    With the window centred on d_m (:func:`~safeswarm.hjr.schemes.weno5_window`) giving p^-
    at m + 1 and p^+ at m, ``work`` (4, ny + 1, nx + 1) receives, for the interior cell
    (j, i), p_x^- at ``[0, j, i]``, p_x^+ at ``[1, j, i + 1]``, p_y^- at ``[2, j, i]`` and p_y^+
    at ``[3, j + 1, i]``. Inlined into :func:`advance`, whose parallel loops these are.
    """
    g = GHOST
    ny, nx = phi.shape[0] - 2 * g, phi.shape[1] - 2 * g
    for j in prange(ny):
        r = phi[j + g]
        for i in range(nx + 1):  # window centred on d between padded columns g+i-1, g+i
            k = g + i - 1
            minus, plus = weno5_window(
                r[k - 1] - r[k - 2], r[k] - r[k - 1], r[k + 1] - r[k], r[k + 2] - r[k + 1],
                r[k + 3] - r[k + 2]
            )  # fmt: skip
            work[0, j, i] = minus
            work[1, j, i] = plus
    for m in prange(ny + 1):  # window centred on d between padded rows g+m-1, g+m
        k = g + m - 1
        r0, r1, r2, r3, r4, r5 = phi[k - 2], phi[k - 1], phi[k], phi[k + 1], phi[k + 2], phi[k + 3]
        for i in range(nx):
            ii = i + g
            minus, plus = weno5_window(
                r1[ii] - r0[ii], r2[ii] - r1[ii], r3[ii] - r2[ii], r4[ii] - r3[ii], r5[ii] - r4[ii]
            )
            work[2, m, i] = minus
            work[3, m, i] = plus


@njit(cache=True, inline="always")
def _sweep(phi, phi0, out, ua, va, ub, vb, w, c, keep, dt, umax, scheme, low):
    """One stage, out = c phi0 + keep (phi + dt H^LF(phi)), on every interior cell.

    The current is v = v_a + w (v_b - v_a) [cells/s]; a cell takes ``scheme``, or UPWIND1
    where ``low`` (ny, nx) is set (:func:`~safeswarm.hjr._stage.cell_update`). The row loop
    vectorises, so the per-cell choice is evaluated as a select between the two schemes'
    differences in every lane: with ``scheme`` a literal (WENO5 or ENO2) only those two are
    computed, where a run-time id evaluates all three schemes at every cell (faster, bit for
    bit the same; README, "HJ against hj_reachability"). :func:`advance` runs UPWIND1 as this
    sweep with ENO2 and every cell marked ``low``, so that one compiled sweep serves both.
    No fastmath: every operation rounds as written, whatever instructions the CPU has
    (README, "Reproducible results"). Inlined into :func:`advance`, whose parallel loop
    this is.
    """
    g = GHOST
    ny, nx = phi.shape[0] - 2 * g, phi.shape[1] - 2 * g
    for j in prange(ny):
        for i in range(nx):
            vx = ua[j, i] + w * (ub[j, i] - ua[j, i])
            vy = va[j, i] + w * (vb[j, i] - va[j, i])
            out[j + g, i + g] = cell_update(phi, phi0, j + g, i + g, c, keep, dt, vx, vy, umax,
                                            UPWIND1 if low[j, i] else scheme)  # fmt: skip


@njit(cache=True, parallel=True, nogil=True)
def advance(
    bufs: np.ndarray,
    cur: int,
    tau0: float,
    dt: float,
    n_steps: int,
    rk_order: int,
    scheme: int,
    tau_samples: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    umax: float,
    pins: Pins,
) -> int:
    """Integrate the padded values ``bufs[cur]`` from tau0 over ``n_steps`` TVD-RK steps.

    Parameters
    ----------
    bufs : float32 array (3, ny + 2G, nx + 2G)
        Three value buffers; ``bufs[cur]`` holds phi at tau0 (ghosts filled, cells pinned).
    cur : int
        Slot of the current values.
    tau0, dt : float
        Start and step of the backward time [s].
    n_steps, rk_order, scheme : int
        Number of steps, TVD-RK order (1, 2, 3) and spatial scheme id.
    tau_samples : array (K,)
        Increasing backward times [s] of the field samples.
    u, v : float32 arrays (K, ny, nx)
        Sampled current / dx [cells/s].
    umax : float
        u_max / dx [cells/s].
    pins : tuple
        (land_rows, land_cols, land_value, target_rows, target_cols, target_sd [cells],
        target_nx, target_ny, floor, walls, low), see :func:`~safeswarm.hjr._stage.finish_stage`;
        ``low`` (ny, nx) uint8 marks the cells updated with first-order upwind differences
        whatever the scheme (next to obstacles, :func:`~safeswarm.hjr.solver.solve`).

    Returns
    -------
    int
        Slot of ``bufs`` holding phi at tau0 + n_steps dt.
    """
    ny, nx = u.shape[1], u.shape[2]
    g = GHOST
    land_r, land_c, land_value, tgt_r, tgt_c, sd, nx_, ny_, floor, walls, low = pins
    if scheme == UPWIND1:  # first order everywhere, see _sweep
        low = np.ones_like(low)
    f32 = np.float32
    umax32 = f32(umax)
    shared = scheme == WENO5_SHARED
    work = np.empty((4, ny + 1, nx + 1) if shared else (4, 1, 1), dtype=np.float32)
    low_j, low_i = np.nonzero(low)  # the cells "weno5-shared" updates to first order
    base = cur
    tau = tau0
    for _ in range(n_steps):
        src = base
        for stage in range(rk_order):
            c, off_eval, off_out = _stage_plan(rk_order, stage, dt)
            dst = (src + 1) % 3 if (src + 1) % 3 != base else (src + 2) % 3
            k, w = _bracket(tau_samples, tau + off_eval)
            ua, va, ub, vb = u[k], v[k], u[k + 1], v[k + 1]
            phi, phi0, out = bufs[src], bufs[base], bufs[dst]
            c32, keep32, dt32, w32 = f32(c), f32(1.0 - c), f32(dt), f32(w)
            if shared:  # every cell from the windows, then the low ones again (branch-free)
                _windows(phi, work)
                for j in prange(ny):
                    row, row0, res = phi[j + g], phi0[j + g], out[j + g]
                    for i in range(nx):
                        vx = ua[j, i] + w32 * (ub[j, i] - ua[j, i])
                        vy = va[j, i] + w32 * (vb[j, i] - va[j, i])
                        ham = lax_friedrichs(work[0, j, i], work[1, j, i + 1], work[2, j, i],
                                             work[3, j + 1, i], vx, vy, umax32)  # fmt: skip
                        res[i + g] = c32 * row0[i + g] + keep32 * (row[i + g] + dt32 * ham)
                for q in prange(low_j.size):  # first order next to an obstacle (the solver)
                    j, i = low_j[q], low_i[q]
                    vx = ua[j, i] + w32 * (ub[j, i] - ua[j, i])
                    vy = va[j, i] + w32 * (vb[j, i] - va[j, i])
                    out[j + g, i + g] = cell_update(phi, phi0, j + g, i + g, c32, keep32, dt32,
                                                    vx, vy, umax32, UPWIND1)  # fmt: skip
            elif scheme == WENO5:
                _sweep(phi, phi0, out, ua, va, ub, vb, w32, c32, keep32, dt32, umax32, WENO5, low)
            else:  # ENO2, or UPWIND1: ENO2 with every cell low (see _sweep)
                _sweep(phi, phi0, out, ua, va, ub, vb, w32, c32, keep32, dt32, umax32, ENO2, low)
            k, w = _bracket(tau_samples, tau + off_out)
            finish_stage(out, u[k], v[k], u[k + 1], v[k + 1], w, umax, land_r, land_c,
                         land_value, tgt_r, tgt_c, sd, nx_, ny_, floor, walls,
                         tau + off_out)  # fmt: skip
            src = dst
        base = src
        tau += dt
    return base
