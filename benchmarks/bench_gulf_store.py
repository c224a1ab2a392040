"""The synthetic Gulf's block store against evaluating each mission's box, in the same run.

Prints (best of ``--repeat``):
- on five days of 2022, the cost of a day of hindcast and a lead-day of forecast evaluated on
  the whole lattice at once against the same nodes as the store's 5 x 3 tiles one by one (the
  choice behind the store's tiles);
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
from safeswarm.ocean.synthetic.store import FORECAST_TILE, HINDCAST_TILE, GulfStore, _Lattice

HOUR = np.timedelta64(1, "h")
BOX = (-92.0, -86.0, 23.0, 29.0)
START = np.datetime64("2022-06-03T07:00")
HOURS = 146
ISSUE = np.datetime64("2022-06-02T12:00")
LEAD_DAY = np.timedelta64(23, "h")  # a store block: 24 hourly steps
DAYS = ("2022-04-20", "2022-06-03", "2022-08-15", "2022-10-01", "2022-12-10")


def _tile_bounds(lattice: _Lattice, n: int) -> list[tuple[float, float, float, float]]:
    """The lon/lat box of every n-node tile of ``lattice``."""
    out = []
    for j in range(-(-lattice.lat.size // n)):
        for i in range(-(-lattice.lon.size // n)):
            lon, lat = lattice.lon[i * n : (i + 1) * n], lattice.lat[j * n : (j + 1) * n]
            out.append((float(lon[0]), float(lon[-1]), float(lat[0]), float(lat[-1])))
    return out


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

    print("a day of hindcast and a lead-day of forecast, the whole lattice at once against its "
          "5 x 3 store tiles one by one [s]:")  # fmt: skip
    for day in DAYS:
        t0, issue = np.datetime64(f"{day}T00:00"), np.datetime64(f"{day}T12:00")
        row = []
        for product, tile in (("hindcast", HINDCAST_TILE), ("forecast", FORECAST_TILE)):
            lattice = _Lattice.of(product)

            def evaluate(bounds, product=product, t0=t0, issue=issue):
                if product == "hindcast":
                    return gulf.hindcast(bounds, t0, t0 + 23 * HOUR)
                return gulf.forecast(issue, bounds, 2 * LEAD_DAY + HOUR, since=LEAD_DAY + HOUR)

            boxes = _tile_bounds(lattice, tile)
            whole = best(lambda evaluate=evaluate: evaluate(GOM_EXTENT), args.repeat)
            tiles = best(lambda e=evaluate, b=boxes: [e(box) for box in b], args.repeat)
            row.append(f"{product} {whole:.3f} / {tiles:.3f}")
        print(f"  {day}: " + ",  ".join(row))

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
