"""How many store blocks (and node-hours) a study's missions touch, for several tile sizes.

Reads a run directory's ``missions.json`` (default ``paper/run``: the 1000 Table I missions)
and, per (hindcast, forecast) tile size in nodes, counts the distinct blocks the missions read,
modelled from the Gulf world's rules: the sampler's box (+-2 degrees around the target) and the
"fleet" truth box (target and starts, padded by 2 degrees) over the mission's hours, and each
daily forecast issue from the one at or before the start until the end, over the fleet box,
from its issue to the mission's end + 2 h. Widened boxes and the sampler's rejected draws are
left out, so the counts are a little below a real run's (3160 hindcast and 18962 forecast
blocks at 128 / 64 nodes). Node-hours are blocks x tile^2 x 24.

    python benchmarks/store_coverage.py [RUN_DIR]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from safeswarm.experiment.hindcasts import data_box, mission_box
from safeswarm.geo import LocalFrame
from safeswarm.ocean.regions import _covering
from safeswarm.ocean.synthetic.store import _Lattice

ROOT = Path(__file__).resolve().parent.parent
EPOCH = np.datetime64("2000-01-01T00:00")
HOUR, DAY = np.timedelta64(1, "h"), np.timedelta64(1, "D")
SIZES = ((128, 64), (96, 48), (64, 32), (32, 16))


def water_tiles(lattice: _Lattice, box: tuple[float, ...], n: int) -> list[tuple[int, int]]:
    """The (j, i) tiles of ``n`` nodes that ``box`` touches and that are not all land."""
    sx = _covering(lattice.lon, box[0], box[1])
    sy = _covering(lattice.lat, box[2], box[3])
    return [
        (j, i)
        for j in range(sy.start // n, (sy.stop - 1) // n + 1)
        for i in range(sx.start // n, (sx.stop - 1) // n + 1)
        if not lattice.land[j * n : (j + 1) * n, i * n : (i + 1) * n].all()
    ]


def hours(posix: float) -> int:
    """Hours from the world's epoch start to POSIX second ``posix``."""
    return int((np.datetime64(int(posix), "s") - EPOCH) / HOUR)


def blocks(missions: list[dict], nh: int, nf: int) -> tuple[set, set]:
    """The hindcast (day, j, i) and forecast (issue, lead-day, j, i) blocks the missions read."""
    hindcast, forecast = _Lattice.of("hindcast"), _Lattice.of("forecast")
    hb: set = set()
    fb: set = set()
    for m in missions:
        frame = LocalFrame(m["frame"]["lon0"], m["frame"]["lat0"])
        xy = np.vstack([[0.0, 0.0], np.asarray(m["starts"])])
        lon, lat = frame.to_lonlat(xy[:, 0], xy[:, 1])
        fleet = mission_box(lon, lat, 2.0)
        first, last = hours(m["t0"]), hours(m["t0"] + m["duration"] + 3600)
        for box in (data_box(frame.lon0, frame.lat0, 2.0), fleet):
            tiles = water_tiles(hindcast, box, nh)
            hb.update((d, *t) for d in range(first // 24, last // 24 + 1) for t in tiles)
        start = np.datetime64(int(m["t0"]), "s")
        end = start + np.timedelta64(int(m["duration"]), "s")
        issue = (start - 12 * HOUR).astype("datetime64[D]") + 12 * HOUR
        tiles = water_tiles(forecast, fleet, nf)
        while issue < end:
            lead = int((end - issue) / HOUR) + 2
            fb.update((str(issue), d, *t) for d in range(lead // 24 + 1) for t in tiles)
            issue = issue + DAY
    return hb, fb


def main() -> None:
    run = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "paper" / "run"
    missions = json.loads((run / "missions.json").read_text())["missions"]
    print(f"{len(missions)} missions of {run}")
    print("tiles (hindcast / forecast nodes) | hindcast blocks | forecast blocks | G node-hours")
    for nh, nf in SIZES:
        hb, fb = blocks(missions, nh, nf)
        h, f = len(hb) * nh * nh * 24 / 1e9, len(fb) * nf * nf * 24 / 1e9
        print(f"{nh} / {nf} | {len(hb)} | {len(fb)} | hindcast {h:.2f}, forecast {f:.2f}")


if __name__ == "__main__":
    main()
