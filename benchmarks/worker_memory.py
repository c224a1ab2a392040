"""Resident memory of a study's worker processes, sampled while the study runs.

Runs the first ``--missions`` missions of a spec (default ``paper/study.toml``) with
``--workers`` process workers into a fresh temporary run directory, in a child process, and
samples the resident set (psutil's ``rss``: what GNU time's ``-v`` reports as the maximum
resident set size) of the child and its workers every ``--every`` seconds. Prints each
process's peak, a dozen samples over the run, and the wall time. The ocean store is the
machine's (``$SAFESWARM_CACHE``): a cold one makes its blocks in the workers, which costs them
memory and time; say which it was when quoting a number.

    python benchmarks/worker_memory.py [--spec paper/study.toml] [--missions 8] [--workers 2]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(ROOT / "paper" / "study.toml"))
    ap.add_argument("--missions", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--every", type=float, default=0.5, help="seconds between samples")
    args = ap.parse_args()
    out = tempfile.mkdtemp(prefix="safeswarm-memory-")
    code = (
        "from dataclasses import replace\n"
        "from safeswarm.experiment import load_spec, make_executor, run_study\n"
        f"spec = replace(load_spec({args.spec!r}), n_missions={args.missions})\n"
        f"run_study(spec, {out!r}, executor=make_executor({args.workers}), progress=False)\n"
    )
    print(f"load average before: {os.getloadavg()}")
    start = time.perf_counter()
    child = subprocess.Popen([sys.executable, "-c", code])
    peak: dict[int, float] = {}
    samples: list[tuple[float, list[int]]] = []
    while child.poll() is None:
        try:
            procs = [psutil.Process(child.pid), *psutil.Process(child.pid).children(recursive=True)]
            rss = [q.memory_info().rss / 2**20 for q in procs]
        except psutil.Error:  # a worker ended between the listing and the reading
            procs, rss = [], []
        for q, r in zip(procs, rss, strict=True):
            peak[q.pid] = max(peak.get(q.pid, 0.0), r)
        if rss:
            samples.append((time.perf_counter() - start, [round(r) for r in rss]))
        time.sleep(args.every)
    if child.returncode != 0:
        raise SystemExit(f"the study failed (exit {child.returncode})")
    print(f"{args.missions} missions, {args.workers} workers: {time.perf_counter() - start:.1f} s")
    print("peak resident set [MB] per process (the study's process first, then the pool's):")
    print("  " + ", ".join(f"{r:.0f}" for r in peak.values()))
    print("samples (s since start: MB per process):")
    for t, rss in samples[:: max(1, len(samples) // 12)]:
        print(f"  {t:6.1f}: {rss}")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
