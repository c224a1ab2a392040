"""HJ reachability anchor: safeswarm.hjr against hj_reachability on the same problem and machine.

Problem (reference/NOTES.md, "HJ reachability anchors"): the 200 km square, 200 x 200 cells of
1 km, the time-varying double gyre (``DoubleGyre()`` defaults: U0 0.5 m/s, epsilon 0.25, 24 h
period, |v| up to 1.5 m/s), a target of radius 5 km at the centre, u_max 0.1 m/s, 144 h,
hourly outputs (145). Matching schemes: WENO5 + TVD-RK3 against hj ``very_high`` (both
safeswarm's default "weno5" and "weno5-shared", the same scheme with each stencil window
evaluated once, equal up to float32 rounding), first-order upwind + RK1 against hj ``low``.

The peer gets the multi-time formulation it can express, "pinned cells": V(x, T) =
max(sd, 0) / u_max, the Hamiltonian replaced by -1 inside the target and the target cells reset
to V = -(T - t) after every step (a value postprocessor), the analytic gyre in jnp (JIT-fused
into every stage), and cell centres identical to safeswarm's. (This set-up reproduces the
NOTES anchors: +3.6 h mean still-water TTR error at ``low``, 51 % reachable at ``low``.)

Each side runs in its own worker subprocess: safeswarm with a fresh numba cache, so that its
compile time is a cold one, hj in the interpreter where jax and hj_reachability are installed.
After both have compiled, the driver runs ``--repeat`` rounds, each round one solve of every
case on safeswarm and then on hj, so that both sides meet the same load on a shared machine;
wall times exclude the numba and XLA compiles and are the best over the rounds, and the
speed-up is the ratio of those bests. The cold numba compile, hj's first call (XLA compile
plus one run) and the load average before and after the rounds are reported separately.

    /work/bench-venv/bin/python benchmarks/bench_hjr.py [--repeat 3] [--peer-python PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

WIDTH = 200_000.0
CELLS = 200
DX = WIDTH / CELLS
RADIUS = 5_000.0
U_MAX = 0.1
HORIZON = 144 * 3600.0
N_OUT = 145
PAIRS = (("weno5", "very_high"), ("weno5-shared", "very_high"), ("upwind1", "low"))
DEFAULT_PEER = Path("/work/bench-venv/bin/python")


def _safeswarm_worker(threads: tuple[int, ...]) -> None:
    import numba

    from safeswarm.hjr import Disk, Grid, HJSettings, compile_kernels, solve
    from safeswarm.ocean import DoubleGyre

    compile_s = compile_kernels()
    grid = Grid.uniform(0.0, WIDTH, 0.0, WIDTH, DX)
    target = Disk((WIDTH / 2, WIDTH / 2), RADIUS)

    def one_round() -> dict:
        runs = {}
        for n_threads in threads:
            for scheme, _ in PAIRS:
                start = time.perf_counter()
                tube = solve(DoubleGyre(), grid, target, 0.0, HORIZON, U_MAX,
                             HJSettings(scheme=scheme), n_out=N_OUT, threads=n_threads)  # fmt: skip
                runs[f"{scheme}/{n_threads}"] = {
                    "seconds": time.perf_counter() - start,
                    "sample_seconds": tube.ds.attrs["sample_seconds"],
                    "n_steps": tube.ds.attrs["n_steps"],
                    "reachable": float(np.mean(tube.ds["value"].values[0] <= 0.0)),
                    "nbytes": tube.nbytes,
                }
        return runs

    _serve({"compile_s": compile_s, "layer": numba.threading_layer()}, one_round)


def _hj_worker() -> None:
    import hj_reachability as hj
    import jax
    import jax.numpy as jnp

    from safeswarm.ocean import DoubleGyre

    gyre = DoubleGyre()
    centre = jnp.array([WIDTH / 2, WIDTH / 2])

    def current(state, t):
        """The double gyre of safeswarm.ocean.DoubleGyre, in jnp (t: physical seconds)."""
        xn, yn = 2.0 * state[0] / gyre.width, state[1] / gyre.width
        s = gyre.epsilon * jnp.sin(2.0 * jnp.pi * t / gyre.period)
        f = s * xn**2 + (1.0 - 2.0 * s) * xn
        dfdx = 2.0 * s * xn + 1.0 - 2.0 * s
        u = -gyre.u0 * jnp.sin(jnp.pi * f) * jnp.cos(jnp.pi * yn)
        v = 2.0 * gyre.u0 * jnp.cos(jnp.pi * f) * jnp.sin(jnp.pi * yn) * dfdx
        return jnp.array([u, v])

    class Vessel(hj.ControlAndDisturbanceAffineDynamics):
        """x' = v(x, t) + u, |u| <= u_max; H = -1 inside the target (multi-time)."""

        def __init__(self):
            super().__init__(
                control_mode="min",
                disturbance_mode="max",
                control_space=hj.sets.Ball(jnp.zeros(2), U_MAX),
                disturbance_space=hj.sets.Box(jnp.zeros(1), jnp.zeros(1)),
            )

        def open_loop_dynamics(self, state, time):
            return current(state, HORIZON + time)  # hj time runs 0 -> -HORIZON

        def control_jacobian(self, state, time):
            return jnp.eye(2)

        def disturbance_jacobian(self, state, time):
            return jnp.zeros((2, 1))

        def hamiltonian(self, state, time, value, grad_value):
            inside = jnp.linalg.norm(state - centre) <= RADIUS
            return jnp.where(inside, -1.0, super().hamiltonian(state, time, value, grad_value))

    half = DX / 2
    grid = hj.Grid.from_lattice_parameters_and_boundary_conditions(
        hj.sets.Box(np.array([half, half]), np.array([WIDTH - half, WIDTH - half])),
        (CELLS, CELLS),
    )
    sd = jnp.linalg.norm(grid.states - centre, axis=-1) - RADIUS
    values0 = jnp.maximum(sd, 0.0) / U_MAX
    times = jnp.linspace(0.0, -HORIZON, N_OUT)
    dynamics = Vessel()
    inside = sd <= 0.0

    def pin_target(t, v):
        """Target cells hold V = -(T - t); hj's time t runs from 0 down to -HORIZON."""
        return jnp.where(inside, t, v)

    settings = {
        accuracy: hj.SolverSettings.with_accuracy(accuracy, value_postprocessor=pin_target)
        for _, accuracy in PAIRS
    }
    first = {}
    for accuracy, setting in settings.items():
        start = time.perf_counter()
        hj.solve(setting, dynamics, grid, times, values0, progress_bar=False).block_until_ready()
        first[accuracy] = time.perf_counter() - start

    def one_round() -> dict:
        runs = {}
        for accuracy, setting in settings.items():
            start = time.perf_counter()
            values = hj.solve(setting, dynamics, grid, times, values0, progress_bar=False)
            values.block_until_ready()
            runs[accuracy] = {
                "seconds": time.perf_counter() - start,
                "reachable": float(jnp.mean(values[-1] <= 0.0)),
            }
        return runs

    _serve({"versions": f"jax {jax.__version__}, hj_reachability {hj.__version__}",
            "first_s": first}, one_round)  # fmt: skip


def _serve(ready: dict, one_round) -> None:
    """Worker loop: print ``ready`` as JSON, then one JSON line of runs per "run" on stdin."""
    print(json.dumps(ready), flush=True)
    for line in sys.stdin:
        if line.strip() != "run":
            break
        print(json.dumps(one_round()), flush=True)


class _Worker:
    """One side of the benchmark in its own interpreter, driven line by line."""

    def __init__(self, python: str, part: str, threads: str, env: dict) -> None:
        self.name = f"{part} ({python})"
        self._log = tempfile.TemporaryFile(mode="w+")
        cmd = [python, __file__, "--part", part, "--threads", threads]
        pipe = subprocess.PIPE
        self._proc = subprocess.Popen(
            cmd, env=env, stdin=pipe, stdout=pipe, stderr=self._log, text=True
        )
        self.ready = self._reply()

    def _reply(self) -> dict:
        line = self._proc.stdout.readline()
        if not line:
            self._proc.wait()
            self._log.seek(0)
            raise RuntimeError(f"{self.name} failed:\n{self._log.read()[-3000:]}")
        return json.loads(line)

    def run(self) -> dict:
        self._proc.stdin.write("run\n")
        self._proc.stdin.flush()
        return self._reply()

    def close(self) -> None:
        if self._proc.poll() is None:
            self._proc.stdin.close()
            self._proc.wait()
        self._log.close()


def _best(rounds: list[dict]) -> dict:
    """Per case, the run of the fastest round (its other fields are those of that run)."""
    return {case: min((r[case] for r in rounds), key=lambda run: run["seconds"])
            for case in rounds[0]}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="rounds (best of)")
    parser.add_argument("--threads", default="1,2", help="numba thread counts for safeswarm")
    parser.add_argument("--peer-python", default=None, help="interpreter with hj_reachability")
    parser.add_argument("--part", choices=("all", "safeswarm", "hj"), default="all")
    args = parser.parse_args()
    threads = tuple(int(n) for n in args.threads.split(","))
    if args.part == "safeswarm":
        _safeswarm_worker(threads)
        return
    if args.part == "hj":
        _hj_worker()
        return

    env = dict(os.environ)
    # numba's OpenMP layer spins in active wait by default; on a machine whose vCPUs are
    # oversubscribed that made multi-threaded runs ~12x slower, so threads wait passively.
    env.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    peer_python = args.peer_python
    if peer_python is None:
        has_hj = subprocess.run([sys.executable, "-c", "import hj_reachability"],
                                capture_output=True, check=False).returncode == 0  # fmt: skip
        peer_python = sys.executable if has_hj else str(DEFAULT_PEER)
    with tempfile.TemporaryDirectory() as cache:
        ours = _Worker(sys.executable, "safeswarm", args.threads,
                       {**env, "NUMBA_CACHE_DIR": cache})  # fmt: skip
        try:
            peer = _Worker(peer_python, "hj", args.threads, env)
        except (RuntimeError, FileNotFoundError) as err:
            peer = None
            print(f"hj_reachability peer unavailable: {err}")
        load_before = os.getloadavg()
        our_rounds, peer_rounds = [], []
        try:
            for _ in range(args.repeat):
                our_rounds.append(ours.run())
                if peer is not None:
                    peer_rounds.append(peer.run())
        finally:
            ours.close()
            if peer is not None:
                peer.close()
        load_after = os.getloadavg()
    runs = _best(our_rounds)
    peer_runs = _best(peer_rounds) if peer is not None else None

    print(
        "HJ anchor: 200 km square, 200 x 200 cells (1 km), double gyre (U0 0.5 m/s, eps 0.25, "
        "24 h), target r = 5 km at the centre, u_max 0.1 m/s, 144 h, 145 hourly outputs"
    )
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} CPUs; numba threading layer "
        f"{ours.ready['layer']}, OMP_WAIT_POLICY={env['OMP_WAIT_POLICY']}"
    )
    print(f"safeswarm numba compile (cold cache, all schemes): {ours.ready['compile_s']:.1f} s")
    if peer is not None:
        firsts = ", ".join(f"{a} {t:.1f} s" for a, t in peer.ready["first_s"].items())
        print(f"hj_reachability ({peer.ready['versions']}) first call (XLA compile + one run): "
              f"{firsts}")  # fmt: skip
    print(
        f"wall times: best of {args.repeat} interleaved rounds, compile excluded; load average "
        f"(1/5/15 min) {'/'.join(f'{x:.2f}' for x in load_before)} before, "
        f"{'/'.join(f'{x:.2f}' for x in load_after)} after"
    )
    head = f"{'safeswarm':<14}{'thr':>4}{'steps':>7}{'time [s]':>10}{'(sampling)':>12}"
    head += f"{'reach':>9} | {'hj':<10}{'time [s]':>10}{'reach':>9} | {'speed-up':>9}{'d reach':>9}"
    print(head)
    for n_threads in threads:
        for scheme, accuracy in PAIRS:
            r = runs[f"{scheme}/{n_threads}"]
            line = (
                f"{scheme:<14}{n_threads:>4}{r['n_steps']:>7}{r['seconds']:>10.2f}"
                f"{r['sample_seconds']:>12.2f}{r['reachable']:>9.2%}"
            )
            if peer_runs is not None:
                p = peer_runs[accuracy]
                line += (
                    f" | {accuracy:<10}{p['seconds']:>10.2f}{p['reachable']:>9.2%} | "
                    f"{p['seconds'] / r['seconds']:>8.1f}x{r['reachable'] - p['reachable']:>+9.2%}"
                )
            print(line)
    tube = runs[f"weno5/{threads[0]}"]["nbytes"]
    print(f"ValueTube memory (145 x 200 x 200): {tube / 2**20:.1f} MiB")


if __name__ == "__main__":
    main()
