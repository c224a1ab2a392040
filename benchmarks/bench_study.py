"""Study throughput: missions per minute of the paper's comparison on this machine.

Runs the paper's three filters (passthrough, reactive, lisic) x both settings (hc-hc,
fc-hc) at N = 30 vessels, 144 h missions on the double-gyre world (or the synthetic Gulf,
where each mission is also sampled and its daily forecasts built), on a local process pool
of all cores, and projects the wall time of the paper-scale study (1000 missions x 3
filters x 2 settings). Prints the per-mission cost split (HJ solves, simulations, metrics
and overhead) so that the part to speed up is visible.

    python benchmarks/bench_study.py [--missions 4] [--workers N] [--substep 60]
                                     [--world double-gyre|gulf] [--spec STUDY.toml]

``--spec`` times a committed study instead (e.g. ``paper/study.toml``, the Table I set-up):
its world, filters, planner and settings, on its first ``--missions`` missions.

On a shared machine other jobs slow the wall rate; the projection from CPU time (CPU seconds
per mission x missions / workers) is what the same number of free cores would take. The
largest worker's peak resident memory is printed too (``ru_maxrss`` of the children).

A study of a thousand missions pays each worker's start-up (imports, compiled kernels, land
tiles: its first mission takes several times the others) once, a benchmark of a few dozen
pays it in every projection from its average rate. The steady projection adds the time to
the workers' first results to the remaining missions at the rate after them (the arrival
time of each mission's result is recorded).

``--substep`` is the simulator's RK4 sub-step (default 60 s, i.e. 10 sub-steps per 600 s
control period); the simulations' current evaluations scale with dt / substep.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from dataclasses import replace

from safeswarm.config import SimSettings
from safeswarm.experiment import (
    FilterSpec,
    ProcessExecutor,
    StudySpec,
    WorldSpec,
    load_spec,
    run_study,
)
from safeswarm.experiment.builders import build_world, hj_settings

PAPER_MISSIONS = 1000
TARGET_HOURS = 1.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--missions", type=int, default=4, help="missions to run (default 4)")
    parser.add_argument("--workers", type=int, default=os.cpu_count(), help="processes")
    parser.add_argument("--substep", type=float, default=SimSettings().substep, help="RK4 step [s]")
    parser.add_argument("--world", default="double-gyre", choices=("double-gyre", "gulf"))
    parser.add_argument("--spec", help="time this study spec (TOML) instead of --world")
    parser.add_argument("--allocator", choices=("keep", "default"), default="keep",
                        help="workers keep freed memory (the default) or return it as the C "
                             "library's defaults do (safeswarm.experiment.allocator)")  # fmt: skip
    args = parser.parse_args()
    if args.missions <= args.workers:
        parser.error("--missions must exceed --workers (the steady rate needs later missions)")
    if args.spec is not None:
        base = load_spec(args.spec)
        spec = replace(base, n_missions=args.missions, sim=replace(base.sim, substep=args.substep))
        source = f"--spec {args.spec}"
    else:
        spec = StudySpec(
            world=WorldSpec(args.world),
            n_missions=args.missions,
            n_agents=30,
            hours=144.0,
            filters=(FilterSpec("passthrough"), FilterSpec("reactive"), FilterSpec("lisic")),
            settings=("hc-hc", "fc-hc"),
            sim=SimSettings(substep=args.substep),
        )
        source = f"--world {args.world}"
    filters = ", ".join(f.key for f in spec.filters)
    settings = ", ".join(spec.settings)
    executor = _StampedExecutor(args.workers, keep_freed_memory=args.allocator == "keep")
    load_before = os.getloadavg()[0]
    cpu_before, faults_before = _cpu_seconds(), _page_faults()
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        df = run_study(spec, out, executor=executor, progress=False)
        wall = time.perf_counter() - start
    cpu = _cpu_seconds() - cpu_before  # this process and its (finished) workers
    faults = _page_faults() - faults_before
    rate = args.missions / wall * 60.0
    hj = df.groupby(["mission", "setting"])["hj_seconds"].first().groupby("mission").sum()
    sim = df.groupby("mission")["sim_seconds"].sum()
    busy = wall * args.workers / args.missions  # worker-seconds per mission, start-up included
    projected_h = PAPER_MISSIONS / rate / 60.0
    steady_h = PAPER_MISSIONS * (hj.mean() + sim.mean()) / args.workers / 3600.0
    first = executor.arrivals[args.workers - 1] - start  # each worker's first mission, roughly
    later = executor.arrivals[-1] - executor.arrivals[args.workers - 1]
    after = (args.missions - args.workers) / later  # missions per second after those
    settled_h = (first + (PAPER_MISSIONS - args.workers) / after) / 3600.0
    print(f"command: python benchmarks/bench_study.py --missions {args.missions} "
          f"--workers {args.workers} --substep {args.substep:g} {source} "
          f"--allocator {args.allocator}")  # fmt: skip
    print(f"machine: {os.cpu_count()} cores; 1-min load average {load_before:.2f} before the "
          f"run (other jobs share the cores)")  # fmt: skip
    print(f"world {spec.world.to_dict()}, N = {spec.n_agents}, {spec.hours:g} h, dt "
          f"{spec.sim.dt:g} s; filters {filters} x settings {settings}; RK4 sub-step "
          f"{args.substep:g} s; HJ grid dx = {hj_settings(spec, build_world(spec)).dx:g} m, "
          f"{spec.planner.scheme}")  # fmt: skip
    print(f"{args.missions} missions on {args.workers} worker processes: {wall:.1f} s wall "
          f"-> {rate:.2f} missions/min")  # fmt: skip
    runs = len(spec.filters) * len(spec.settings)
    print(f"per mission: {busy:.1f} worker-s = HJ solves {hj.mean():.2f} s (2 settings) + "
          f"{runs} simulations {sim.mean():.1f} s ({sim.mean() / runs:.2f} s each) + metrics, "
          f"start-up and overhead {busy - hj.mean() - sim.mean():.1f} s")  # fmt: skip
    print("filter ms/step: " + ", ".join(
        f"{name} {ms:.3f}" for name, ms in df.groupby("filter", sort=False)["filter_ms_per_step"]
        .mean().items()
    ))  # fmt: skip
    cpu_h = PAPER_MISSIONS * cpu / args.missions / args.workers / 3600.0
    print(f"CPU time: {cpu:.1f} s for {args.missions} missions ({cpu / args.missions:.2f} "
          f"CPU-s per mission, worker start-up included)")  # fmt: skip
    print(f"page faults (minor): {faults / args.missions:.0f} per mission, worker start-up "
          f"included (--allocator {args.allocator})")  # fmt: skip
    peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    print(f"peak memory of the largest worker process: {peak_mb:.0f} MB (ru_maxrss)")
    print(f"projected paper-scale study ({PAPER_MISSIONS} missions x these filters and settings): "
          f"{projected_h:.2f} h at the measured wall rate, {steady_h:.2f} h from solve + "
          f"simulation time alone, {cpu_h:.2f} h from CPU time on {args.workers} free cores "
          f"(target < {TARGET_HOURS:g} h on 2 cores)")  # fmt: skip
    print(f"projected from the steady rate: {settled_h:.2f} h ({first:.1f} s to the first "
          f"{args.workers} results, then {after * 60.0:.2f} missions/min)")  # fmt: skip
    return 0


class _StampedExecutor(ProcessExecutor):
    """A process pool that records when each result arrives (``time.perf_counter``)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.arrivals: list[float] = []

    def run(self, fn, tasks):
        for result in super().run(fn, tasks):
            self.arrivals.append(time.perf_counter())
            yield result


def _page_faults() -> int:
    """Minor page faults of this process and its waited-for children."""
    own, children = (
        resource.getrusage(resource.RUSAGE_SELF),
        resource.getrusage(resource.RUSAGE_CHILDREN),
    )
    return own.ru_minflt + children.ru_minflt


def _cpu_seconds() -> float:
    """User + system CPU time of this process and its waited-for children [s]."""
    own, children = (
        resource.getrusage(resource.RUSAGE_SELF),
        resource.getrusage(resource.RUSAGE_CHILDREN),
    )
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


if __name__ == "__main__":
    sys.exit(main())
