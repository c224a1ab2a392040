"""Peak memory of the file world against the size of its hindcast: data stay on disk.

Writes a season of hourly 1/25 degree hindcast files of the whole Gulf of Mexico (the
synthetic Gulf in the HYCOM layout, one int16 file per day; 30 days by default), then, in a
fresh process, samples one mission on them and runs it (HC-HC, passthrough) through the
``files`` world (lazy reading: each mission reads its box and window). It prints the files'
size, their size decoded as float64 (what an eager reader would hold), and the peak resident
set of the measuring process (``resource.getrusage``) above its level after the imports and
the land masks were loaded, with the peak of Python-allocated memory (``tracemalloc``,
numpy arrays included).

    python benchmarks/bench_file_world.py [--days 30] [--dir DIR] [--hours 24] [--n-agents 10]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

DAY0 = np.datetime64("2020-06-01T00:00", "s")
PAPER_TARGET_BOX = (-96.0, -78.0, 20.0, 29.0)  # the paper's targets [deg] (NOTES.md)


def write_season(directory: Path, days: int) -> list[Path]:
    """``days`` daily files (hourly, 00:00 .. 23:00) of the whole Gulf, HYCOM layout."""
    from safeswarm.ocean.synthetic import GOM_EXTENT, SyntheticGulf, to_hycom_netcdf

    directory.mkdir(parents=True, exist_ok=True)
    gulf = SyntheticGulf(seed=0)
    paths = []
    for day in range(days):
        path = directory / f"hycom_gom_{day:02d}.nc"
        if not path.exists():
            start = DAY0 + np.timedelta64(day, "D")
            ds = gulf.hindcast(GOM_EXTENT, start, start + np.timedelta64(23, "h"))
            to_hycom_netcdf(ds, path.with_suffix(".part"))
            path.with_suffix(".part").rename(path)
        paths.append(path)
    return paths


def _rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def measure(directory: Path, hours: float, n_agents: int) -> dict:
    """Sample and run one mission on the files of ``directory``; memory and times."""
    from safeswarm.experiment import FilterSpec, PlannerSpec, StudySpec, WorldSpec
    from safeswarm.experiment.mission_run import MissionTask, run_mission
    from safeswarm.ocean.land import is_land

    is_land(np.array([-90.0, -89.0]), np.array([25.0, 30.5]))  # load the masks first
    world = WorldSpec("files", (("hindcast", (str(directory / "hycom_gom_*.nc"),)),
                                ("sampling_box", PAPER_TARGET_BOX)))  # fmt: skip
    spec = StudySpec(world=world, filters=(FilterSpec("passthrough"),), settings=("hc-hc",),
                     n_missions=1, n_agents=n_agents, hours=hours, seed=0,
                     planner=PlannerSpec(dx=8000.0))  # fmt: skip
    base = _rss_mib()
    tracemalloc.start()
    start = time.perf_counter()
    result = run_mission(MissionTask(spec, 0, None))
    seconds = time.perf_counter() - start
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    errors = [row["error"] for row in result.rows if row.get("error")]
    return {"rss_before_mib": base, "rss_peak_mib": _rss_mib(), "traced_peak_mib": peak / 2**20,
            "seconds": seconds, "errors": errors}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--days", type=int, default=30, help="days of hourly files (default 30)")
    parser.add_argument("--dir", help="directory of the files (default: a temporary one)")
    parser.add_argument("--hours", type=float, default=24.0, help="mission length (default 24)")
    parser.add_argument("--n-agents", type=int, default=10, help="fleet size (default 10)")
    parser.add_argument("--measure", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    directory = Path(args.dir or tempfile.mkdtemp(prefix="safeswarm-bench-files-"))
    if args.measure:
        print(json.dumps(measure(directory, args.hours, args.n_agents)))
        return
    start = time.perf_counter()
    paths = write_season(directory, args.days)
    written = time.perf_counter() - start
    size = sum(p.stat().st_size for p in paths) / 2**20
    import xarray as xr

    with xr.open_dataset(paths[0]) as ds:
        per_day = ds["water_u"].size * 2 * 8 / 2**20  # decoded float64, u and v
    command = [sys.executable, __file__, "--measure", "--dir", str(directory),
               "--hours", str(args.hours), "--n-agents", str(args.n_agents)]  # fmt: skip
    out = subprocess.run(command, capture_output=True, text=True, check=True)
    m = json.loads(out.stdout.strip().splitlines()[-1])
    print(f"hindcast: {args.days} days, hourly, 1/25 degree, whole Gulf, {len(paths)} files in "
          f"{directory} (written in {written:.0f} s)")  # fmt: skip
    print(f"  on disk (int16)        {size:9.1f} MiB")
    print(f"  decoded (float64 u, v) {per_day * args.days:9.1f} MiB")
    print(f"one mission ({args.n_agents} vessels, {args.hours:g} h): sampled and run in "
          f"{m['seconds']:.1f} s, errors: {m['errors'] or 'none'}")  # fmt: skip
    print(f"  resident set before    {m['rss_before_mib']:9.1f} MiB (imports, land masks)")
    print(f"  resident set peak      {m['rss_peak_mib']:9.1f} MiB "
          f"(+{m['rss_peak_mib'] - m['rss_before_mib']:.1f} MiB for the mission)")  # fmt: skip
    print(f"  tracemalloc peak       {m['traced_peak_mib']:9.1f} MiB (Python and numpy)")


if __name__ == "__main__":
    main()
