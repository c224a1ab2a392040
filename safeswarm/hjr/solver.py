"""Multi-time HJ reachability: the value function backward from a target disk.

For a vessel x' = v(x, t) + u, |u| <= u_max, the value function V(x, t) [s] solves, in the
backward time tau = T - t,

    dV/dtau = H(x, grad V, t),   H(x, p, t) = p . v(x, t) - u_max |p|,
    V(x, T) = sd(x) / u_max,

with sd the signed distance to the target disk. Inside the target the values are pinned,
V = sd / max(u_max - v . n, floor u_max) - (T - t) (n the outward normal): the sub-cell
profile matches the local approach speed of a vessel fighting the current, and on the target
boundary V_target(t) = -(T - t). A vessel at x at time t can reach the target by T iff
V(x, t) <= 0, and its time to reach is TTR(x, t) = V(x, t) + (T - t). Land cells are
obstacles holding a value above every initial value, so no optimal path crosses them.

The solver works in float32 on values scaled to cells (phi = V u_max / dx, which leaves the
1-homogeneous Hamiltonian unchanged), samples the field once per ``sample_interval`` and
interpolates it linearly in time, and writes the tube at ``n_out`` equally spaced times.
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np
import xarray as xr

from safeswarm.hjr.grid import Grid
from safeswarm.hjr.kernels import GHOST, finish_stage
from safeswarm.hjr.schemes import SCHEMES
from safeswarm.hjr.sets import Disk
from safeswarm.hjr.settings import HJSettings, check_positive
from safeswarm.hjr.time_integration import advance, cfl_rate, substeps
from safeswarm.hjr.tube import ValueTube
from safeswarm.ocean.analytic import UniformFlow
from safeswarm.ocean.base import CurrentField

__all__ = ["compile_kernels", "solve"]


def _check_coverage(field: CurrentField, grid: Grid, t0: float, t_end: float) -> None:
    dom = field.domain
    if t0 < dom.t[0] or t_end > dom.t[1]:
        raise ValueError(
            f"field does not cover the time window [{t0:.6g}, {t_end:.6g}] s "
            f"(field time range [{dom.t[0]:.6g}, {dom.t[1]:.6g}] s)"
        )
    if (
        grid.x[0] < dom.x[0]
        or grid.x[-1] > dom.x[1]
        or grid.y[0] < dom.y[0]
        or grid.y[-1] > dom.y[1]
    ):
        raise ValueError(
            f"field does not cover the grid: cell centres x [{grid.x[0]:.6g}, {grid.x[-1]:.6g}], "
            f"y [{grid.y[0]:.6g}, {grid.y[-1]:.6g}] m; field domain x {dom.x}, y {dom.y} m"
        )


def _sample(
    field: CurrentField, grid: Grid, times: np.ndarray, land: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Field samples at ``times`` on the cell centres, u / dx and v / dx [cells/s].

    Returns two float32 arrays (K, ny, nx).

    NaN on land cells becomes zero; NaN on a water cell raises ``ValueError``.
    """
    nodes = grid.nodes()
    u = np.empty((times.size, *grid.shape), dtype=np.float32)
    v = np.empty_like(u)
    for k, t in enumerate(times):
        vel = np.asarray(field.velocity(float(t), nodes), dtype=float).reshape(*grid.shape, 2)
        bad = ~np.all(np.isfinite(vel), axis=-1) & ~land
        if np.any(bad):
            j, i = np.argwhere(bad)[0]
            raise ValueError(
                f"field has non-finite currents at {int(bad.sum())} water cell(s) at t = {t:.6g} s "
                f"(first at x = {grid.x[i]:.6g} m, y = {grid.y[j]:.6g} m)"
            )
        vel[land] = 0.0
        u[k] = vel[..., 0] / grid.dx
        v[k] = vel[..., 1] / grid.dx
    return u, v


def _pins(grid: Grid, target: Disk, land: np.ndarray, approach_floor: float):
    """Signed distance [cells] on the grid and the pinned cells for :func:`advance`.

    Returns (sd, pins) with pins = (land_rows, land_cols, land_value, target_rows,
    target_cols, target_sd, target_nx, target_ny, floor). The obstacle value exceeds every
    initial value, so that no optimal path ends on land.
    """
    nodes = grid.nodes()
    sd = (target.signed_distance(nodes) / grid.dx).reshape(grid.shape)
    inside = (sd < 0.0) & ~land
    if not np.any(inside):
        raise ValueError(
            f"target: no water cell centre lies inside the disk of radius {target.radius:.6g} m "
            f"(grid spacing {grid.dx:.6g} m); refine the grid or enlarge the target"
        )
    normal = target.outward_normal(nodes).reshape(*grid.shape, 2)[inside]
    tgt_r, tgt_c = (np.ascontiguousarray(a) for a in np.nonzero(inside))
    land_r, land_c = (np.ascontiguousarray(a) for a in np.nonzero(land))
    land_value = float(np.max(sd)) + 1.0
    pins = (
        land_r,
        land_c,
        land_value,
        tgt_r,
        tgt_c,
        sd[inside],
        np.ascontiguousarray(normal[:, 0]),
        np.ascontiguousarray(normal[:, 1]),
        float(approach_floor),
    )
    return sd, pins


def solve(
    field: CurrentField,
    grid: Grid,
    target: Disk,
    t0: float,
    horizon: float,
    u_max: float,
    scheme: str = "weno5",
    n_out: int | None = None,
    *,
    rk_order: int | None = None,
    cfl: float = 0.75,
    sample_interval: float = 3600.0,
    approach_floor: float = 0.2,
    threads: int = 1,
) -> ValueTube:
    """Solve the multi-time reachability problem on ``grid`` over [t0, t0 + horizon].

    Parameters
    ----------
    field : CurrentField
        Forecast currents; must cover the grid and [t0, t0 + horizon].
    grid : Grid
        Cell-centred grid; its land mask, or-ed with ``field.is_land`` at the cell centres,
        gives the obstacles.
    target : Disk
        Target disk; its centre must lie inside the grid and at least one water cell centre
        inside the disk.
    t0, horizon : float
        Start time and length T - t0 > 0 of the tube [s].
    u_max : float
        Vessel speed through the water [m/s].
    scheme : {"weno5", "eno2", "upwind1"}
        Spatial scheme (see :mod:`safeswarm.hjr.schemes`).
    n_out : int, optional
        Number of output times, equally spaced on [t0, T] (default: hourly, ceil(horizon /
        3600) + 1).
    rk_order : {1, 2, 3}, optional
        TVD Runge–Kutta order (default: 3 for WENO5, 2 for ENO2, 1 for first order).
    cfl : float
        CFL number C in (0, 1] (default 0.75).
    sample_interval : float
        Spacing [s] of the field samples, interpolated linearly in time (default 1 h).
    approach_floor : float
        Floor f of the approach speed max(u_max - v . n, f u_max) in the target profile.
    threads : int
        numba threads for the stage sweeps (rows in parallel). The default is 1: on the
        2-vCPU machine this was built on, a second thread gave no speed-up and, with numba's
        OpenMP layer in active wait, made solves ~12x slower (see benchmarks/bench_hjr.py).

    Returns
    -------
    ValueTube
        V on (time, y, x); ``tube.ds.attrs`` records ``n_steps`` and ``solve_seconds``.
    """
    start = time.perf_counter()
    settings = HJSettings(grid.dx, scheme, rk_order, cfl, sample_interval, approach_floor)
    scheme_id = SCHEMES[scheme][0]
    rk_order, sample_interval = settings.rk_order, settings.sample_interval
    horizon = check_positive(horizon, "horizon")
    u_max = check_positive(u_max, "u_max")
    if not (isinstance(threads, int) and 1 <= threads <= numba.config.NUMBA_NUM_THREADS):
        raise ValueError(
            f"threads: expected an int in [1, {numba.config.NUMBA_NUM_THREADS}], got {threads!r}"
        )
    if not math.isfinite(t0):
        raise ValueError(f"t0: must be finite, got {t0!r}")
    n_out = math.ceil(horizon / 3600.0 - 1e-9) + 1 if n_out is None else int(n_out)
    if n_out < 2:
        raise ValueError(f"n_out: need at least 2 output times, got {n_out}")
    t_end = t0 + horizon
    cx, cy = target.center
    if not (grid.x[0] <= cx <= grid.x[-1] and grid.y[0] <= cy <= grid.y[-1]):
        raise ValueError(
            f"target: centre ({cx:.6g}, {cy:.6g}) m lies outside the grid "
            f"x [{grid.x[0]:.6g}, {grid.x[-1]:.6g}], y [{grid.y[0]:.6g}, {grid.y[-1]:.6g}] m"
        )
    _check_coverage(field, grid, t0, t_end)
    land = grid.land | field.is_land(grid.nodes()).reshape(grid.shape)
    if np.all(land):
        raise ValueError("grid: every cell is land")

    sd, pins = _pins(grid, target, land, approach_floor)
    n_samples = math.ceil(horizon / sample_interval - 1e-9) + 1
    tau_samples = np.linspace(0.0, horizon, n_samples)  # backward time, increasing
    u, v = _sample(field, grid, np.clip(t_end - tau_samples, t0, t_end), land)
    umax_c = u_max / grid.dx
    rate = cfl_rate(u, v, umax_c, ~land)
    sample_seconds = time.perf_counter() - start

    ny, nx = grid.shape
    bufs = np.zeros((3, ny + 2 * GHOST, nx + 2 * GHOST), dtype=np.float32)
    bufs[0, GHOST:-GHOST, GHOST:-GHOST] = sd
    finish_stage(bufs[0], u[0], v[0], u[0], v[0], 0.0, umax_c, *pins, 0.0)
    cur = 0

    tau_out = t_end - np.linspace(t0, t_end, n_out)[::-1]
    values = np.empty((n_out, ny, nx), dtype=np.float32)
    to_seconds = grid.dx / u_max
    values[-1] = bufs[cur, GHOST:-GHOST, GHOST:-GHOST] * to_seconds
    n_steps = 0
    previous_threads = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        for k in range(1, n_out):
            n, dt = substeps(tau_out[k - 1], tau_out[k], tau_samples, rate, cfl)
            cur = advance(
                bufs,
                cur,
                tau_out[k - 1],
                dt,
                n,
                rk_order,
                scheme_id,
                tau_samples,
                u,
                v,
                umax_c,
                pins,
            )
            values[n_out - 1 - k] = bufs[cur, GHOST:-GHOST, GHOST:-GHOST] * to_seconds
            n_steps += n
    finally:
        numba.set_num_threads(previous_threads)

    ds = xr.Dataset(
        {
            "value": (
                ("time", "y", "x"),
                values,
                {"units": "s", "long_name": "multi-time value V"},
            ),
            "land": (("y", "x"), land),
        },
        coords={
            "time": ("time", np.linspace(t0, t_end, n_out), {"units": "s"}),
            "y": ("y", grid.y, {"units": "m"}),
            "x": ("x", grid.x, {"units": "m"}),
        },
        attrs={
            "t_end": t_end,
            "u_max": u_max,
            "target_x": cx,
            "target_y": cy,
            "target_radius": target.radius,
            **settings.to_attrs(),
            "n_steps": n_steps,
            "sample_seconds": sample_seconds,
            "solve_seconds": time.perf_counter() - start,
        },
    )
    return ValueTube(ds)


def compile_kernels() -> float:
    """Compile (or load from the numba cache) every kernel on a tiny problem; returns seconds."""
    start = time.perf_counter()
    grid = Grid.uniform(0.0, 8000.0, 0.0, 8000.0, 1000.0)
    for scheme in SCHEMES:
        solve(UniformFlow(0.01, 0.0), grid, Disk((4000.0, 4000.0), 1500.0), 0.0, 3600.0, 0.1,
              scheme=scheme)  # fmt: skip
    return time.perf_counter() - start
