"""Cost of ``metrics.evaluate`` beside the simulation it measures, N = 30 ... 1000 vessels.

Trajectories of ``--hours`` (default 144 h, 865 instants at dt = 600 s):

- N <= 300: a lattice (6 km spacing: each vessel linked to its 8 neighbours) simulated with
  ``safeswarm.simulate`` in the analytic double gyre, StraightToTarget + Passthrough; the
  simulation's own wall and CPU time are printed beside the metrics'.
- N > 300: the same lattice moved by a Gaussian random walk (100 m per instant), no
  simulation (``sim`` columns empty).

Each ``evaluate`` runs in a fresh subprocess that loads the pickled trajectory, so its peak
resident memory (``resource.getrusage`` max RSS) is its own; ``base MB`` is the RSS after
loading, ``peak MB`` the maximum during ``evaluate``. ``--metrics FILE`` times another
implementation of the module (e.g. the code before issue 14:
``git show HEAD:safeswarm/evaluation/metrics.py > /tmp/metrics_head.py``).

    python benchmarks/bench_metrics.py [--sizes 30 100 300 1000] [--hours 144]
                                       [--metrics /tmp/metrics_head.py] [--timeout 900]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import pickle
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SPACING = 6000.0


def _lattice(n: int, origin: tuple[float, float]) -> np.ndarray:
    cols = int(np.ceil(np.sqrt(n)))
    k = np.arange(n)
    return np.array(origin) + SPACING * np.stack([k % cols, k // cols], axis=1).astype(float)


def _trajectory(n: int, hours: float) -> tuple[object, float | None, float | None]:
    """(trajectory, simulation wall s, simulation CPU s)."""
    from safeswarm.config import SwarmParams
    from safeswarm.filters import Passthrough
    from safeswarm.missions import Mission
    from safeswarm.ocean import DoubleGyre
    from safeswarm.policies import StraightToTarget
    from safeswarm.sim import simulate
    from safeswarm.trajectory import trajectory_dataset

    params = SwarmParams()
    duration = hours * 3600.0
    if n <= 300:
        starts = _lattice(n, (20e3, 20e3))
        mission = Mission(
            t0=0.0, starts=starts, target=(180e3, 150e3), target_radius=10e3, duration=duration
        )
        wall, cpu = time.perf_counter(), time.process_time()
        traj = simulate(
            mission, DoubleGyre(), StraightToTarget(params.u_max), Passthrough(), params
        )
        return traj, time.perf_counter() - wall, time.process_time() - cpu
    rng = np.random.default_rng(0)
    times = np.arange(0.0, duration + 1.0, 600.0)
    starts = _lattice(n, (0.0, 0.0))
    steps = rng.normal(scale=100.0, size=(len(times), n, 2))
    steps[0] = 0.0
    position = starts + np.cumsum(steps, axis=0)
    mission = Mission(
        t0=0.0, starts=starts, target=(400e3, 400e3), target_radius=10e3, duration=duration
    )
    return trajectory_dataset(times, position, params=params, mission=mission), None, None


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def _child(traj_path: str, metrics_path: str) -> None:
    """Subprocess: load the trajectory, run evaluate once, print wall cpu base peak."""
    if metrics_path:
        spec = importlib.util.spec_from_file_location("metrics_under_test", metrics_path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # (dataclasses look their module up)
        spec.loader.exec_module(module)
        evaluate = module.evaluate
    else:
        from safeswarm.evaluation.metrics import evaluate
    with open(traj_path, "rb") as f:
        traj = pickle.load(f)
    traj.load()
    base = _rss_mb()
    wall, cpu = time.perf_counter(), time.process_time()
    row = evaluate(traj)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB on Linux
    print(wall, cpu, base, peak, row["lambda2_min"], row["min_pair_distance"], row["ipm"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[30, 100, 300, 1000])
    parser.add_argument("--hours", type=float, default=144.0)
    parser.add_argument("--metrics", default="", help="file of another metrics module")
    parser.add_argument("--timeout", type=float, default=900.0)
    parser.add_argument("--child", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        _child(*args.child)
        return
    impl = args.metrics or "safeswarm.evaluation.metrics (this tree)"
    print(f"metrics.evaluate: {impl}; {args.hours:g} h trajectories, dt 600 s")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} "
          f"({os.cpu_count()} cores)")  # fmt: skip
    head = (
        f"{'N':>6}{'instants':>9}{'edges/inst':>11}{'sim wall s':>11}{'sim cpu s':>10}"
        f"{'eval wall s':>12}{'eval cpu s':>11}{'base MB':>9}{'peak MB':>9}"
        f"{'lambda2_min':>14}{'d_min m':>12}"
    )
    print(head)
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            traj, sim_wall, sim_cpu = _trajectory(n, args.hours)
            q = traj["position"].values
            from safeswarm.graph import threshold_pairs

            edges = np.mean([threshold_pairs(q[k], 9000.0)[0].size for k in range(0, len(q), 50)])
            path = Path(tmp) / f"traj_{n}.pkl"
            with open(path, "wb") as f:
                pickle.dump(traj, f)
            cmd = [sys.executable, __file__, "--child", str(path), args.metrics]
            try:
                out = subprocess.run(
                    cmd, capture_output=True, text=True, timeout=args.timeout, check=True
                ).stdout.split()
                wall, cpu, base, peak, lam, dmin, _ = (float(x) for x in out)
                res = f"{wall:>12.2f}{cpu:>11.2f}{base:>9.0f}{peak:>9.0f}{lam:>14.9g}{dmin:>12.2f}"
            except subprocess.TimeoutExpired:
                res = f"{'> ' + format(args.timeout, 'g'):>12}  (timed out)"
            except subprocess.CalledProcessError as err:
                res = f"  failed: {err.stderr.strip().splitlines()[-1][:60]}"
            sim = (
                f"{sim_wall:>11.2f}{sim_cpu:>10.2f}"
                if sim_wall is not None
                else f"{'-':>11}{'-':>10}"
            )
            print(f"{n:>6}{len(q):>9}{edges:>11.0f}{sim}{res}", flush=True)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
