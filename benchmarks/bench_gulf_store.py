"""The synthetic Gulf's block store against evaluating each mission's box, in the same run.

Prints (best of ``--repeat``):
- the cost per node-hour of evaluating the Gulf on the whole lattice (one store block: a day
  of hindcast, a lead-day of forecast) and on a 5 degree tile, the choice behind the store's
  one-tile blocks;
- one mission's data (a 6 x 6 degree box, 146 h of hindcast and the forecast issued before
  its start): evaluated for the box as the code before the store did
  (``open_hycom(stored_hycom(gulf.hindcast(box, ...)))``), against read from a warm store
  (:func:`~safeswarm.ocean.regions.read_region` of :class:`GulfStore`), and the store's cost
  to make the blocks that mission needs when none exists yet.

    python benchmarks/bench_gulf_store.py [--repeat 3]

The store is written to a temporary directory and removed.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from safeswarm.ocean.readers import open_copernicus, open_hycom
from safeswarm.ocean.regions import read_region
from safeswarm.ocean.synthetic import GOM_EXTENT, SyntheticGulf, stored_copernicus, stored_hycom
from safeswarm.ocean.synthetic.store import GulfStore

HOUR = np.timedelta64(1, "h")
BOX = (-92.0, -86.0, 23.0, 29.0)
START = np.datetime64("2022-06-03T07:00")
HOURS = 146
ISSUE = np.datetime64("2022-06-02T12:00")
LEAD_DAY = np.timedelta64(23, "h")  # a store block: 24 hourly steps


def best(f: Callable[[], object], repeat: int) -> float:
    out = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        out = min(out, time.perf_counter() - t)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    gulf = SyntheticGulf(seed=0)
    gulf.hindcast(BOX, START, START)  # the feature schedule, built once

    print("evaluation cost per node-hour [us]:")
    tile = (-92.0, -92.0 + 5.12, 22.0, 22.0 + 5.12)
    day_end = START + 23 * HOUR
    for name, bounds in (("whole lattice", GOM_EXTENT), ("5.12 degree tile", tile)):
        t_h = best(lambda b=bounds: gulf.hindcast(b, START, day_end), args.repeat)
        n_h = gulf.hindcast(bounds, START, START)["water_u"].size * 24
        t_f = best(lambda b=bounds: gulf.forecast(ISSUE, b, LEAD_DAY), args.repeat)
        n_f = gulf.forecast(ISSUE, bounds, LEAD_DAY)["uo"].size
        print(f"  {name:<18s} hindcast {t_h / n_h * 1e6:.3f}  forecast {t_f / n_f * 1e6:.3f}"
              f"  ({t_h:.3f} s a hindcast day, {t_f:.3f} s a forecast lead-day)")  # fmt: skip

    end = START + HOURS * HOUR
    lead = end - ISSUE

    def direct() -> None:
        open_hycom(stored_hycom(gulf.hindcast(BOX, START, end)))
        open_copernicus(stored_copernicus(gulf.forecast(ISSUE, BOX, lead)))

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        store = GulfStore(gulf, Path(tmp))

        def from_store() -> None:
            read_region(store.hindcast(), BOX, START, end)
            read_region(store.forecast(ISSUE), BOX, ISSUE, ISSUE + lead)

        from_store()
        cold = time.perf_counter() - t0
        warm = best(from_store, args.repeat)
        size = sum(p.stat().st_size for p in Path(tmp).rglob("*.npy"))
    t_direct = best(direct, args.repeat)
    print(f"one mission's data (box {BOX}, {HOURS} h of hindcast and the {lead} forecast "
          f"issued {ISSUE}):")  # fmt: skip
    print(f"  evaluated for the box (the code before the store): {t_direct:.3f} s")
    print(f"  read from a warm store:                           {warm:.3f} s "
          f"({t_direct / warm:.1f}x faster)")  # fmt: skip
    print(f"  making its blocks in an empty store:              {cold:.3f} s "
          f"({size / 1e6:.0f} MB of blocks)")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
