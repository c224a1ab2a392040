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
1-homogeneous Hamiltonian unchanged), samples the field once per ``sample_interval`` (on a
worker thread, ahead of the stepping that uses the samples) and interpolates it linearly in
time, and writes the tube at ``n_out`` equally spaced times.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from typing import Any, get_args

import numba
import numpy as np
import xarray as xr

from safeswarm.hjr._solve_args import check_coverage, solve_settings
from safeswarm.hjr._stage import GHOST, Pins, finish_stage, store_sample
from safeswarm.hjr.grid import Grid
from safeswarm.hjr.schemes import SCHEMES
from safeswarm.hjr.settings import HJSettings, Scheme, check_positive
from safeswarm.hjr.target import Disk
from safeswarm.hjr.time_integration import advance, substeps
from safeswarm.hjr.tube import TIME_ATTRS, ValueTube
from safeswarm.ocean.analytic import UniformFlow
from safeswarm.ocean.base import CurrentField

__all__ = ["compile_kernels", "near_obstacles", "solve"]

#: CF attributes of a tube's grid axes and land mask (its time axis is in "s" on the clock
#: of the field: POSIX seconds for geographic data).
_AXIS_ATTRS = {
    "x": {"units": "m", "standard_name": "projection_x_coordinate", "axis": "X",
          "long_name": "x (east) of the cell centre"},
    "y": {"units": "m", "standard_name": "projection_y_coordinate", "axis": "Y",
          "long_name": "y (north) of the cell centre"},
}  # fmt: skip
_LAND_ATTRS = {
    "long_name": "land cell",
    "flag_values": np.array([0, 1], np.int8),
    "flag_meanings": "water land",
}


class _Samples:
    """The field sampled once per ``sample_interval`` on the cell centres, by a worker thread.

    Sample k is the current at ``times[k]`` as u / dx, v / dx [cells/s] in float32 arrays
    (K, ny, nx) (zero on land), with the CFL rate r_k = max_water (|u_k| + |v_k|) + 2 u_max
    [1/s] (velocities and u_max in cells/s). Linear interpolation between two samples never
    exceeds the larger endpoint rate, so max(r_k, r_{k+1}) bounds the rate on the whole
    sample interval.

    With ``overlap``, a worker thread stores the samples in order while the caller integrates
    with those already stored (the numba stepping releases the GIL), so that sampling overlaps
    the solve; :meth:`wait` blocks until a sample is stored and re-raises the worker's error
    (a non-finite current on a water cell is a ``ValueError``), after which nothing more is
    sampled. Without, :meth:`wait` samples in the calling thread. Use as a context manager:
    leaving it stops the worker after its current sample.
    """

    def __init__(
        self,
        field: CurrentField,
        grid: Grid,
        times: np.ndarray,
        land: np.ndarray,
        umax: float,
        overlap: bool,
    ) -> None:
        self.u = np.empty((times.size, *grid.shape), dtype=np.float32)
        self.v = np.empty_like(self.u)
        self.rate = np.empty(times.size, dtype=np.float32)
        self.seconds = 0.0
        self._field, self._grid, self._times, self._land = field, grid, times, land
        self._umax2 = 2.0 * umax
        self._stored = 0
        self._error: Exception | None = None
        self._stop = self._done = False
        nodes = grid.nodes()
        # a gridded field locates the nodes once for all samples (the same values)
        prepare = getattr(field, "at_points", None)
        self._at = prepare(nodes) if prepare is not None else lambda t: field.velocity(t, nodes)
        self._ready = threading.Condition()
        self._worker = None
        if overlap:
            self._worker = threading.Thread(target=self._run, name="hjr-sample", daemon=True)
            self._worker.start()

    def __enter__(self) -> _Samples:
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop = True
        if self._worker is not None:
            self._worker.join()

    def _run(self) -> None:
        try:
            for k in range(self._times.size):
                if self._stop:
                    return
                self._store(k)
                with self._ready:
                    self._stored = k + 1
                    self._ready.notify_all()
        except Exception as err:  # noqa: BLE001 - handed to the caller by wait()
            self._error = err
        finally:
            with self._ready:
                self._done = True
                self._ready.notify_all()

    def _store(self, k: int) -> None:
        start = time.perf_counter()
        grid, t = self._grid, float(self._times[k])
        vel = np.asarray(self._at(t), dtype=float)
        vel = vel.reshape(*grid.shape, 2)
        bad, top = store_sample(vel, self._land, grid.dx, self.u[k], self.v[k])
        if bad:
            j, i = np.argwhere(~np.all(np.isfinite(vel), axis=-1) & ~self._land)[0]
            raise ValueError(
                f"field has non-finite currents at {bad} water cell(s) at t = {t:.6g} s "
                f"(first at x = {grid.x[i]:.6g} m, y = {grid.y[j]:.6g} m)"
            )
        self.rate[k] = np.float32(top) + self._umax2
        self.seconds += time.perf_counter() - start

    @property
    def stored(self) -> int:
        """How many samples are stored (0..stored-1)."""
        return self._stored

    def wait(self, k: int) -> None:
        """Block until samples 0..k are stored (k is clipped to the last sample)."""
        k = min(k, self._times.size - 1)
        if self._worker is None:
            for j in range(self._stored, k + 1):
                self._store(j)
                self._stored = j + 1
            return
        with self._ready:
            self._ready.wait_for(lambda: self._stored > k or self._done)
            if self._stored <= k:
                raise self._error or RuntimeError("field sampling stopped early")


def _check_finite(
    values: np.ndarray, land: np.ndarray, t: float, n: int, dt: float, samples: _Samples
) -> None:
    """``FloatingPointError`` if a water cell of the value slice at time ``t`` is not finite."""
    bad = ~np.isfinite(values) & ~land
    if np.any(bad):
        raise FloatingPointError(
            f"HJ solve: the value function is not finite at {int(bad.sum())} water cell(s) at "
            f"t = {t:.6g} s, after {n} step(s) of dt = {dt:.6g} s (largest CFL rate of the "
            f"samples so far {float(np.max(samples.rate[: samples.stored])):.6g} cells/s)"
        )


def near_obstacles(pinned: np.ndarray, walls: bool, reach: int = GHOST) -> np.ndarray:
    """Free cells (ny, nx) whose stencil touches a ``pinned`` cell or, with ``walls``, the edge.

    The stencil is axis-aligned, ``reach`` cells each way in x and in y; pinned cells are
    land.

    High-order reconstructions (ENO2, WENO5) across the jump to the obstacle value are not
    monotone: on a Gulf forecast with coastal pockets they drove values to V = -2.7e5 h,
    where no value can lie below -(T - t) (tests/test_hjr_api.py shows thousands of hours
    on scattered land). These cells take first-order upwind differences, which keep the
    scheme monotone there. (The target is left out: first order next to it cost 5 % of the
    time to reach 10 km from a 3 km disk in still water.)
    """
    ny, nx = pinned.shape
    near = np.zeros((ny, nx), dtype=bool)
    for k in range(1, reach + 1):
        near[:, k:] |= pinned[:, :-k]
        near[:, :-k] |= pinned[:, k:]
        near[k:, :] |= pinned[:-k, :]
        near[:-k, :] |= pinned[k:, :]
    if walls:
        near[:reach, :] = near[-reach:, :] = True
        near[:, :reach] = near[:, -reach:] = True
    return near & ~pinned


def _pins(
    grid: Grid, target: Disk, land: np.ndarray, approach_floor: float, interior: str,
    boundary: str, near: str,
) -> tuple[np.ndarray, Pins]:  # fmt: skip
    """Signed distance [cells] on the grid and the pinned cells for :func:`advance`.

    Returns (sd, pins) with pins = (land_rows, land_cols, land_value, target_rows,
    target_cols, target_sd, target_nx, target_ny, floor, walls, low). The obstacle value
    exceeds every initial value, so that no optimal path ends on land. With ``interior``
    "flat" the target cells are pinned with sd = 0, i.e. to the target level -u_max tau;
    with ``boundary`` "obstacle" the ghost cells hold the obstacle value (walls); with
    ``near`` "upwind1" the cells next to obstacles are marked first order
    (:func:`near_obstacles`).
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
        np.zeros(tgt_r.size) if interior == "flat" else sd[inside],
        np.ascontiguousarray(normal[:, 0]),
        np.ascontiguousarray(normal[:, 1]),
        float(approach_floor),
        boundary == "obstacle",
        (near_obstacles(land, boundary == "obstacle") if near == "upwind1"
         else np.zeros(land.shape, dtype=bool)).astype(np.uint8),
    )  # fmt: skip
    return sd, pins


def solve(
    field: CurrentField,
    grid: Grid,
    target: Disk,
    t0: float,
    horizon: float,
    u_max: float,
    settings: HJSettings | None = None,
    n_out: int | None = None,
    *,
    threads: int = 1,
    **deprecated: Any,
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
    settings : HJSettings, optional
        How the tube is solved (default ``HJSettings()``): the spatial scheme, the TVD-RK
        order, the CFL number, the field's sample interval, the target's interior and its
        approach floor, the grid's edge and the differences next to obstacles. Its ``dx`` is
        not used (the grid is given); the tube records the settings with the grid's.
    n_out : int, optional
        Number of output times, equally spaced on [t0, T] (default: hourly, ceil(horizon /
        3600) + 1).
    threads : int
        numba threads for the stage sweeps (rows in parallel). The default is 1: on the
        2-vCPU machine this was built on, a second thread gave no speed-up and, with numba's
        OpenMP layer in active wait, made solves ~12x slower (see benchmarks/bench_hjr.py).
        One worker thread samples the field ahead of the stepping (it overlaps only partly:
        numba's parallel regions take the GIL at every launch).

    Returns
    -------
    ValueTube
        V on (time, y, x) with CF-1.8 attributes (:meth:`ValueTube.to_netcdf` writes a CF file);
        ``tube.ds.attrs`` records ``n_steps``, ``solve_seconds`` and ``sample_seconds`` (time
        spent sampling the field, overlapped with the stepping).

    Raises
    ------
    FloatingPointError
        If a value on a water cell is not finite after a step (checked at every output
        time); the message names the time, the number of cells and the CFL state.

    Examples
    --------
    A 2 km target disk in the middle of a 20 km square (1 km cells) with a uniform 0.5 m/s
    eastward current and vessels of 1 m/s. From the target itself it takes no time; from
    6 km upstream (4 km to the disk at 1 + 0.5 m/s) it takes 4000 / 1.5 = 2667 s, which the
    tube gives within 2 %; from 6 km downstream (4 km at 1 - 0.5 m/s, 8000 s) the target
    cannot be reached within the 1 h horizon. The optimal heading upstream is straight east.

    >>> import numpy as np
    >>> from safeswarm import hjr
    >>> from safeswarm.ocean import UniformFlow
    >>> grid = hjr.Grid.uniform(0.0, 20e3, 0.0, 20e3, dx=1000.0)
    >>> grid.shape
    (20, 20)
    >>> tube = hjr.solve(UniformFlow(u=0.5), grid, hjr.Disk(center=(10e3, 10e3), radius=2e3),
    ...                  t0=0.0, horizon=3600.0, u_max=1.0)
    >>> at = np.array([[10e3, 10e3], [4e3, 10e3], [16e3, 10e3]])  # centre, upstream, down
    >>> ttr = tube.time_to_reach(0.0, at)
    >>> float(ttr[0]), bool(abs(ttr[1] / (4000 / 1.5) - 1) < 0.02), bool(np.isinf(ttr[2]))
    (0.0, True, True)
    >>> tube.reachable(0.0, at).tolist()
    [True, True, False]
    >>> (np.round(tube.control(0.0, at[1:2]), 6) + 0.0).tolist()  # + 0.0: no -0.0
    [[1.0, 0.0]]
    """
    start = time.perf_counter()
    settings = dataclasses.replace(solve_settings(settings, deprecated), dx=grid.dx)
    scheme_id = SCHEMES[settings.scheme][0]
    rk_order, sample_interval, cfl = settings.rk_order, settings.sample_interval, settings.cfl
    if rk_order is None:  # HJSettings sets the scheme's order when given None
        raise RuntimeError(f"HJSettings: rk_order unset for the scheme {settings.scheme!r}")
    horizon = check_positive(horizon, "horizon")
    u_max = check_positive(u_max, "u_max")
    max_threads = numba.config.NUMBA_NUM_THREADS  # type: ignore[attr-defined]  # set at run time
    if not (isinstance(threads, int) and 1 <= threads <= max_threads):
        raise ValueError(f"threads: expected an int in [1, {max_threads}], got {threads!r}")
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
    check_coverage(field, grid, t0, t_end)
    land = grid.land | field.is_land(grid.nodes()).reshape(grid.shape)
    if np.all(land):
        raise ValueError("grid: every cell is land")

    sd, pins = _pins(grid, target, land, settings.approach_floor, settings.target_interior,
                     settings.boundary, settings.near_obstacles)  # fmt: skip
    n_samples = math.ceil(horizon / sample_interval - 1e-9) + 1
    tau_samples = np.linspace(0.0, horizon, n_samples)  # backward time, increasing
    umax_c = u_max / grid.dx
    ny, nx = grid.shape
    tau_out = t_end - np.linspace(t0, t_end, n_out)[::-1]
    values = np.empty((n_out, ny, nx), dtype=np.float32)
    to_seconds = grid.dx / u_max
    n_steps = 0
    previous_threads = numba.get_num_threads()
    numba.set_num_threads(threads)
    sample_times = np.clip(t_end - tau_samples, t0, t_end)
    try:
        # numba's workqueue layer cannot run parallel regions from two threads at once (a
        # field may sample with parallel kernels): then sample in this thread
        overlap = numba.threading_layer() != "workqueue"
        with _Samples(field, grid, sample_times, land, umax_c, overlap) as samples:
            u, v = samples.u, samples.v
            samples.wait(0)
            bufs = np.zeros((3, ny + 2 * GHOST, nx + 2 * GHOST), dtype=np.float32)
            bufs[0, GHOST:-GHOST, GHOST:-GHOST] = sd
            finish_stage(bufs[0], u[0], v[0], u[0], v[0], 0.0, umax_c, *pins[:-1], 0.0)
            cur = 0
            values[-1] = bufs[cur, GHOST:-GHOST, GHOST:-GHOST] * to_seconds
            for k in range(1, n_out):
                # every sample the steps of [tau_out[k-1], tau_out[k]] may read, one spare
                samples.wait(int(np.searchsorted(tau_samples, tau_out[k], side="right")) + 1)
                n, dt = substeps(tau_out[k - 1], tau_out[k], tau_samples, samples.rate, cfl)
                cur = advance(bufs, cur, tau_out[k - 1], dt, n, rk_order, scheme_id, tau_samples,
                              u, v, umax_c, pins)  # fmt: skip
                values[n_out - 1 - k] = bufs[cur, GHOST:-GHOST, GHOST:-GHOST] * to_seconds
                n_steps += n
                _check_finite(values[n_out - 1 - k], land, t_end - tau_out[k], n, dt, samples)
    finally:
        numba.set_num_threads(previous_threads)

    ds = xr.Dataset(
        {
            "value": (
                ("time", "y", "x"),
                values,
                {"units": "s", "long_name": "multi-time value V"},
            ),
            "land": (("y", "x"), land, _LAND_ATTRS),
        },
        coords={
            # no coordinate gets a _FillValue in a file (CF 2.5.1)
            "time": (
                "time",
                np.linspace(t0, t_end, n_out),
                dict(TIME_ATTRS),
                {"_FillValue": None},
            ),
            "y": ("y", grid.y, _AXIS_ATTRS["y"], {"_FillValue": None}),
            "x": ("x", grid.x, _AXIS_ATTRS["x"], {"_FillValue": None}),
        },
        attrs={
            "Conventions": "CF-1.8",
            "title": "multi-time HJ value function: time to reach the target",
            "history": f"solved by safeswarm.hjr.solve (scheme {settings.scheme})",
            "t_end": t_end,
            "u_max": u_max,
            "target_x": cx,
            "target_y": cy,
            "target_radius": target.radius,
            **settings.to_attrs(),
            "n_steps": n_steps,
            "sample_seconds": samples.seconds,
            "solve_seconds": time.perf_counter() - start,
        },
    )
    return ValueTube(ds)


def compile_kernels() -> float:
    """Compile (or load from the numba cache) every kernel on a tiny problem; returns seconds."""
    start = time.perf_counter()
    grid = Grid.uniform(0.0, 8000.0, 0.0, 8000.0, 1000.0)
    for scheme in get_args(Scheme):
        solve(UniformFlow(0.01, 0.0), grid, Disk((4000.0, 4000.0), 1500.0), 0.0, 3600.0, 0.1,
              settings=HJSettings(scheme=scheme))  # fmt: skip
    return time.perf_counter() - start
