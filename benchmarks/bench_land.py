"""Start-up of a Gulf study worker: GSHHG land mask and coast raster, built vs cached on disk.

A worker process builds what a Gulf study needs before its first mission: the sampler's
1/100 degree distance-to-land raster of the paper's target box, the synthetic Gulf's coastal
raster, the land mask of one mission's data box (one hour of hindcast) and one ``is_land``
query. The benchmark runs it in fresh subprocesses and reports wall time and peak RSS
(``resource.getrusage(RUSAGE_SELF).ru_maxrss``), for

- ``HEAD``: the committed ``safeswarm`` (``git archive HEAD``, put first on ``PYTHONPATH``),
  which has no disk cache: every start builds everything;
- ``tree``: the working tree with an empty cache directory (first start: builds and writes
  the cache) and then the same directory again (a later start: cache hit).

Run: ``python benchmarks/bench_land.py [--repeat N]`` from the repository root.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

WORKER = """
import json, resource, time
t = time.perf_counter()
import numpy as np
from safeswarm.experiment.sampling import MissionSampler, data_box
from safeswarm.ocean.land import is_land
from safeswarm.ocean.synthetic import SyntheticGulf
gulf = SyntheticGulf(seed=0)
sampler = MissionSampler(gulf)
d = float(sampler.land_distance(-90.0, 25.0))
gulf._coast
t0 = np.datetime64("2022-06-01T00:00:00")
gulf.hindcast(data_box(-90.0, 25.0, 2.0), t0, t0 + np.timedelta64(1, "h"))
sea = bool(is_land(np.array([-90.0]), np.array([25.0]))[0])
print(json.dumps({"wall": time.perf_counter() - t, "d": d, "sea": sea,
                  "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def run_worker(pythonpath: str | None, cache: Path) -> dict:
    env = dict(os.environ, SAFESWARM_CACHE=str(cache))
    if pythonpath is not None:
        env["PYTHONPATH"] = pythonpath + os.pathsep + env.get("PYTHONPATH", "")
    load = os.getloadavg()[0]
    out = subprocess.run([sys.executable, "-c", WORKER], env=env, cwd=tempfile.gettempdir(),
                         capture_output=True, text=True, check=True)  # fmt: skip
    result = json.loads(out.stdout.strip().splitlines()[-1])
    result["load"] = load
    return result


def head_checkout(dest: Path) -> Path:
    dest.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", "HEAD", "safeswarm"],
                             capture_output=True, check=True).stdout  # fmt: skip
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1, help="later starts to time")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        head = head_checkout(tmp / "head")
        for label, path in (("HEAD", str(head)), ("tree", str(ROOT))):
            cache = tmp / f"cache-{label}"
            rows.append((label, "first", run_worker(path, cache)))
            for _ in range(args.repeat):
                rows.append((label, "later", run_worker(path, cache)))
    ref = {(r[0], r[1]): r[2] for r in rows}
    assert all(r[2]["d"] == ref["HEAD", "first"]["d"] and not r[2]["sea"] for r in rows)
    print(f"{'code':<6}{'start':<7}{'wall [s]':>10}{'peak RSS [MB]':>15}{'load (1 min)':>14}")
    for label, start, r in rows:
        print(f"{label:<6}{start:<7}{r['wall']:>10.2f}{r['rss_mb']:>15.0f}{r['load']:>14.2f}")
    print(f"cpus: {os.cpu_count()}, load now: {os.getloadavg()}")


if __name__ == "__main__":
    main()
