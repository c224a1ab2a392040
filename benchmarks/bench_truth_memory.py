"""A mission's truth field read whole against a day at a time: peak memory and CPU time.

Builds the truth of one committed mission of ``paper/run`` (the synthetic Gulf's hindcast over
the mission's box, optionally widened as a mission whose vessel leaves the data is) twice in
fresh processes that keep freed memory as study workers do: once as before, the box read
whole (``read_region``) and then regridded, once as :func:`~safeswarm.experiment.hindcasts.
hindcast_field` does it, read and regridded ``READ_HOURS`` at a time. Prints each process's
resident set before and after (``ru_maxrss``), the wall and CPU time of the build (after a
warm-up build of two hours that compiles the kernels) and whether the two fields are the same
bit for bit. The ocean store is the machine's (``$SAFESWARM_CACHE``); run it warm.

    python benchmarks/bench_truth_memory.py [--mission 44] [--widen 1] [--repeat 2]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

_CHILD = """
import hashlib, resource, sys, time
import numpy as np
from safeswarm.experiment import Run, build_world, load_spec
from safeswarm.experiment.allocator import keep_freed_memory
from safeswarm.experiment.hindcasts import hindcast_field
from safeswarm.experiment.worlds.gulf import geographic_frame, posix_to_datetime
from safeswarm.ocean.gridded import GridField
from safeswarm.ocean.regions import read_region

keep_freed_memory()
mode, index, widen, root = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
spec = load_spec(root + "/paper/study.toml")
mission = Run(root + "/paper/run", spec).missions[index]
world = build_world(spec)
for _ in range(widen):
    world = world.widened()
t0 = posix_to_datetime(mission.t0)
t1 = t0 + np.timedelta64(round(mission.duration) + 3600, "s")
frame, box, store = geographic_frame(mission), world._bounds(mission), world.store


def whole(end):
    part = read_region(store.hindcast(), box, t0, end)
    return GridField.from_dataset(part, frame, method="metric", dx=world.dx)


build = whole if mode == "whole" else (lambda end: hindcast_field(store, frame, box, t0, end,
                                                                  dx=world.dx))
build(t0 + np.timedelta64(2, "h"))  # compiles the kernels, opens the store
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
wall, cpu = time.perf_counter(), time.process_time()
field = build(t1)
wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
digest = hashlib.sha256(field._uv.tobytes() + field.land.tobytes()).hexdigest()[:16]
size = field._uv.nbytes / 2**20
print(f"{mode} {wall:.2f} {cpu:.2f} {before:.0f} {after:.0f} {size:.0f} {digest}")
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mission", type=int, default=44, help="a mission of paper/run")
    ap.add_argument("--widen", type=int, default=1, help="times the data box is widened")
    ap.add_argument("--repeat", type=int, default=2, help="rounds of both builds")
    args = ap.parse_args()
    print(f"mission {args.mission} of paper/run, data box widened {args.widen} time(s)")
    print("build     wall [s]  CPU [s]  max RSS before -> after [MB]  field [MB]  values")
    digests = set()
    for _ in range(args.repeat):
        for mode in ("whole", "windowed"):
            out = subprocess.run(
                [sys.executable, "-c", _CHILD, mode, str(args.mission), str(args.widen), str(ROOT)],
                check=True, capture_output=True, text=True,
            ).stdout.split()  # fmt: skip
            _, wall, cpu, before, after, size, digest = out[-7:]
            digests.add(digest)
            print(f"{mode:9s} {wall:>8s} {cpu:>8s}  {before:>6s} -> {after:<6s}"
                  f"             {size:>6s}  {digest}")  # fmt: skip
    print("the same values bit for bit:", len(digests) == 1)


if __name__ == "__main__":
    main()
