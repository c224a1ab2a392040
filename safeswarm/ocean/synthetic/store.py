"""The synthetic Gulf on disk: each product evaluated once per day and tile, for every process.

A study of a thousand missions reads the same Gulf hours over and over: every mission's box
overlaps dozens of others, and the sampler's box lies inside its truth box. :class:`GulfStore`
evaluates :class:`~safeswarm.ocean.synthetic.SyntheticGulf` once per *block* and keeps it in a
directory of ``.npy`` files that every process memory-maps:

- hindcast block (d, j, i): the hours [24 d, 24 d + 24) after the epoch's start on tile (j, i)
  of the GOMu0.04 lattice (tiles of ``HINDCAST_TILE`` nodes a side), stored as HYCOM stores
  it (int16, scale factor 0.001 m/s, fill value on land; :func:`~.products.to_hycom_netcdf`'s
  encoding);
- forecast block (issue, d, j, i): the leads [24 d, 24 d + 24) h of the forecast issued at
  ``issue`` on tile (j, i) of the 1/12 degree lattice (``FORECAST_TILE`` nodes a side), float32
  with NaN on land as Copernicus stores it.

A block is made the first time any process reads it (written to a temporary sibling and moved
into place, so that a reader sees a whole block or none; two processes that race for one compute
the same numbers), and a tile that is land everywhere is never evaluated. :meth:`GulfStore.hindcast`
and :meth:`GulfStore.forecast` present the blocks as one lazy canonical Dataset (``water_u``,
``water_v`` [m/s] on (time, lat, lon), NaN on land; the layout of
:func:`~safeswarm.ocean.cf_currents.open_currents` with ``lazy=True``), so the synthetic world
reads its box and window with :func:`~safeswarm.experiment.worlds.file_data.read_region`, the
reader of the file world: only the blocks the box and window touch are read, and a process holds
the window it asked for, never the store.

The values are those of :meth:`SyntheticGulf.hindcast` / :meth:`SyntheticGulf.forecast` on the
block's nodes and hours, encoded and decoded by xarray's CF coders as a file would be. They may
differ from an evaluation over another box in their last bits before encoding (each evaluation
keeps the features within six widths of its own box), which the int16 packing of the hindcast
hides at all but the rounding boundaries.

The directory is ``cache_dir() / "gulf-<hash>"`` (:func:`~safeswarm.ocean.land.cache_dir`),
the hash of the world's constants (:meth:`SyntheticGulf.attrs`), the code that evaluates them
and the store's format (:meth:`GulfStore.key`); its ``store.json`` names them. Removing the
directory only costs the evaluations again.
"""

from __future__ import annotations

import functools
import itertools
import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Literal

import numpy as np
import xarray as xr
from xarray.backends import BackendArray
from xarray.core import indexing

from safeswarm._files import atomic_write, save_npy, sha256
from safeswarm.ocean.land import cache_dir, land_mask
from safeswarm.ocean.synthetic.products import (
    COPERNICUS_GRID,
    GOM_EXTENT,
    HYCOM_GRID,
    MAX_LEAD,
    _copernicus_encoding,
    _hycom_encoding,
    as_time,
    check_issue_time,
    grid_axis,
)
from safeswarm.ocean.synthetic.world import SyntheticGulf

__all__ = ["FORECAST_TILE", "HINDCAST_TILE", "GulfStore"]

#: Nodes per side of a hindcast tile (1/25 degree: 5.12 degrees; 5 x 3 tiles cover the lattice).
#: The 15 tiles of a day cost less than the whole lattice at once (1.2-1.3 s against 1.6-2.5 s
#: on five days of 2022, ``benchmarks/README.md``), and a small study makes only the tiles it
#: reads.
HINDCAST_TILE = 128
#: Nodes per side of a forecast tile (1/12 degree: 5.33 degrees; 5 x 3 tiles); a lead-day's
#: 15 tiles cost 0.37-0.53 s against 0.23-0.63 s for the whole lattice at once.
FORECAST_TILE = 64
#: Hours per block.
BLOCK_HOURS = 24
_FORMAT = 1
_HOUR = np.timedelta64(1, "h")

Product = Literal["hindcast", "forecast"]


@dataclass(frozen=True)
class _Lattice:
    """A product's nodes over the GOMu0.04 extent, its tiles and its encoding."""

    product: Product
    lon: np.ndarray
    lat: np.ndarray
    tile: int
    names: tuple[str, str]

    @classmethod
    def of(cls, product: Product) -> _Lattice:
        grid, tile, names = (
            (HYCOM_GRID, HINDCAST_TILE, ("water_u", "water_v"))
            if product == "hindcast"
            else (COPERNICUS_GRID, FORECAST_TILE, ("uo", "vo"))
        )
        lon = grid_axis(grid[0], grid[2], *GOM_EXTENT[:2], GOM_EXTENT[:2])
        lat = grid_axis(grid[1], grid[2], *GOM_EXTENT[2:], GOM_EXTENT[2:])
        return cls(product, lon, lat, tile, names)

    @cached_property
    def land(self) -> np.ndarray:
        """Land (True) at every node, (lat, lon)."""
        return land_mask(self.lon, self.lat)

    def encoding(self) -> dict:
        """The product file's encoding of its two variables (``products``)."""
        enc = _hycom_encoding() if self.product == "hindcast" else _copernicus_encoding()
        return {name: enc[name] for name in self.names}


@dataclass(frozen=True)
class GulfStore:
    """The synthetic Gulf's hindcast and forecasts, evaluated once per block (module docstring).

    Parameters
    ----------
    gulf : SyntheticGulf
        The world.
    root : Path, optional
        The store's directory (default: ``cache_dir() / "gulf-<hash of the world's constants>"``).
    """

    gulf: SyntheticGulf
    root: Path | None = None

    @cached_property
    def directory(self) -> Path:
        """The store's directory (``root``, or the default under the cache)."""
        if self.root is not None:
            return Path(self.root)
        return cache_dir() / f"gulf-{sha256(self.key().encode())[:16]}"

    def key(self) -> str:
        """What the blocks' values depend on, as JSON.

        The store's format and tiles, the world's constants and the SHA-256 of the code that
        evaluates them (the modules of :mod:`safeswarm.ocean.synthetic` and
        :mod:`safeswarm.ocean.land`), so that a changed kernel never reads blocks an older one
        wrote.
        """
        key = {"format": _FORMAT, "tiles": [HINDCAST_TILE, FORECAST_TILE],
               "code": _code_digest(), "world": self.gulf.attrs()}  # fmt: skip
        return json.dumps(key, sort_keys=True, default=_json_value)

    @cached_property
    def _lattices(self) -> dict[Product, _Lattice]:
        return {p: _Lattice.of(p) for p in ("hindcast", "forecast")}

    def _epoch(self) -> tuple[np.datetime64, np.datetime64]:
        start = as_time(self.gulf.epoch_start, "epoch_start")
        return start, as_time(self.gulf.epoch_end, "epoch_end")

    def hindcast(self) -> xr.Dataset:
        """The truth, hourly on the GOMu0.04 nodes over the world's epoch, as a lazy Dataset.

        Canonical layout: ``water_u``, ``water_v`` [m/s] float64 on (time, lat, lon), NaN on
        land; reading a region reads (and first makes) only the blocks it touches.
        """
        start, end = self._epoch()
        hours = int((end - start) // _HOUR)
        times = start + np.arange(hours + 1) * _HOUR
        return self._dataset(self._lattices["hindcast"], times, None)

    def forecast(self, issue_time: np.datetime64 | str) -> xr.Dataset:
        """The forecast issued at ``issue_time`` (daily at 12:00 UTC), as a lazy Dataset.

        Hourly on the 1/12 degree nodes from the issue to ten days after it (or the epoch's
        end), in the layout of :meth:`hindcast`.
        """
        issue = check_issue_time(issue_time)
        start, end = self._epoch()
        if issue < start or issue > end:
            raise ValueError(f"forecast: issue {issue} lies outside the epoch [{start}, {end}]")
        hours = int(min(MAX_LEAD, end - issue) // _HOUR)
        times = issue + np.arange(hours + 1) * _HOUR
        return self._dataset(self._lattices["forecast"], times, issue)

    def _dataset(
        self, lattice: _Lattice, times: np.ndarray, issue: np.datetime64 | None
    ) -> xr.Dataset:
        dims = ("time", "lat", "lon")
        data = {
            name: (dims, indexing.LazilyIndexedArray(_Blocks(self, lattice, times, issue, k)))
            for k, name in enumerate(("water_u", "water_v"))
        }
        coords = {"time": times.astype("datetime64[ns]"), "lat": lattice.lat, "lon": lattice.lon}
        source = f"safeswarm.ocean.synthetic.GulfStore {lattice.product}"
        return xr.Dataset(data, coords=coords, attrs={"source": source,
                                                      "files": str(self.directory)})  # fmt: skip

    def _block_path(self, lattice: _Lattice, issue: np.datetime64 | None, d: int,
                    j: int, i: int) -> Path:  # fmt: skip
        base = self.directory / lattice.product
        if issue is not None:
            base = base / str(issue.astype("datetime64[h]")).replace(":", "")
        return base / f"{d:05d}" / f"{j:02d}-{i:02d}.npy"

    def block(
        self, lattice: _Lattice, issue: np.datetime64 | None, d: int, j: int, i: int
    ) -> np.ndarray:
        """Block (d, j, i) as stored, (2, hours, ny, nx), memory-mapped (made first if absent).

        The map lasts as long as the returned array: a reader copies its part and lets it go, so
        that a process's resident set holds the windows it read, not the blocks.
        """
        path = self._block_path(lattice, issue, d, j, i)
        if not path.exists():
            self._write_block(path, self._evaluate_block(lattice, issue, d, j, i))
        return np.load(path, mmap_mode="r", allow_pickle=False)

    def _evaluate_block(
        self, lattice: _Lattice, issue: np.datetime64 | None, d: int, j: int, i: int
    ) -> np.ndarray:
        n = lattice.tile
        lon, lat = lattice.lon[i * n : (i + 1) * n], lattice.lat[j * n : (j + 1) * n]
        bounds = (float(lon[0]), float(lon[-1]), float(lat[0]), float(lat[-1]))
        t0, t1 = self._block_hours(issue, d)
        if issue is None:
            times, _, _, u, v = self.gulf._hindcast_values(bounds, t0, t1)
        else:
            lead = max(t1 - issue, _HOUR)
            times, _, _, u, v = self.gulf._forecast_values(issue, bounds, lead, t0 - issue)
            # the product's float32 values (copernicus_dataset), over the block's hours
            keep = (times >= t0) & (times <= t1)
            u, v = np.asarray(u, np.float32)[keep], np.asarray(v, np.float32)[keep]
        encoding = lattice.encoding()
        out = []
        for name, values in zip(lattice.names, (u, v), strict=True):
            var = xr.Variable(("time", "lat", "lon"), values, encoding=dict(encoding[name]))
            out.append(np.asarray(xr.conventions.encode_cf_variable(var).values))
        return np.stack(out)

    def _block_hours(self, issue: np.datetime64 | None, d: int) -> tuple[np.datetime64, ...]:
        """First and last hour of block ``d`` (clipped to the epoch, or the forecast's horizon)."""
        start, end = self._epoch()
        origin = start if issue is None else issue
        last = end if issue is None else min(end, issue + MAX_LEAD)
        t0 = origin + d * BLOCK_HOURS * _HOUR
        t1 = min(t0 + (BLOCK_HOURS - 1) * _HOUR, last)
        return t0, t1

    def _write_block(self, path: Path, values: np.ndarray) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        stamp = self.directory / "store.json"
        if not stamp.exists():

            def write_key(tmp: Path) -> None:
                tmp.write_text(self.key())

            atomic_write(stamp, write_key)

        atomic_write(path, lambda tmp: save_npy(tmp, values))

    def decode(self, lattice: _Lattice, raw: np.ndarray, k: int) -> np.ndarray:
        """Stored values of component ``k`` -> float64 [m/s], NaN on land.

        As xarray's CF decoder computes them (fill value -> NaN, then ``* scale_factor +
        add_offset`` in float64), without building a Variable per block.
        """
        enc = lattice.encoding()[lattice.names[k]]
        out = raw.astype(np.float64)
        fill = enc.get("_FillValue")
        if fill is not None and not np.isnan(fill):
            out[raw == fill] = np.nan
        if "scale_factor" in enc:
            out *= enc["scale_factor"]
        if "add_offset" in enc:
            out += enc["add_offset"]
        return out


@functools.lru_cache(maxsize=1)
def _code_digest() -> str:
    """SHA-256 of the source of the modules that evaluate the Gulf, in name order."""
    here = Path(__file__).parent
    files = sorted(here.glob("*.py")) + [here.parent / "land.py"]
    return sha256(b"".join(f.name.encode() + f.read_bytes() for f in files))


def _json_value(value: object) -> object:
    """JSON form of the world's array attributes."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot key the store on {value!r}")


class _Blocks(BackendArray):
    """One component of a product as a lazily indexed (time, lat, lon) array over its blocks."""

    def __init__(
        self,
        store: GulfStore,
        lattice: _Lattice,
        times: np.ndarray,
        issue: np.datetime64 | None,
        component: int,
    ) -> None:
        self.store, self.lattice, self.issue, self.component = store, lattice, issue, component
        origin = self.store._epoch()[0] if issue is None else issue
        # hour index of times[0] from the block origin (0 for both products' datasets)
        self.offset = int((times[0] - origin) // _HOUR)
        self.shape = (times.size, lattice.lat.size, lattice.lon.size)
        self.dtype = np.dtype(np.float64)

    def __getitem__(self, key: indexing.ExplicitIndexer) -> np.ndarray:
        return indexing.explicit_indexing_adapter(
            key, self.shape, indexing.IndexingSupport.BASIC, self._read
        )

    def _read(self, key: tuple) -> np.ndarray:
        """The values at a basic indexer (ints and unit-step slices), read block by block."""
        ranges = [_as_range(k, n) for k, n in zip(key, self.shape, strict=True)]
        wanted = [
            slice(r.start + o, r.stop + o) for r, o in zip(ranges, (self.offset, 0, 0), strict=True)
        ]
        out = np.full([s.stop - s.start for s in wanted], np.nan)
        sizes = (BLOCK_HOURS, self.lattice.tile, self.lattice.tile)
        blocks = (range(s.start // n, -(-s.stop // n)) for s, n in zip(wanted, sizes, strict=True))
        for index in itertools.product(*blocks):
            parts = [_overlap(s, k, n) for s, k, n in zip(wanted, index, sizes, strict=True)]
            if self.lattice.land[parts[1][0], parts[2][0]].all():
                continue  # a land tile is never evaluated: NaN
            raw = self.store.block(self.lattice, self.issue, *index)[self.component]
            values = np.array(raw[tuple(p[1] for p in parts)])
            out[tuple(p[2] for p in parts)] = self.store.decode(
                self.lattice, values, self.component
            )
        return out[tuple(0 if r.squeeze else slice(None) for r in ranges)]


def _overlap(wanted: slice, k: int, n: int) -> tuple[slice, slice, slice]:
    """Where ``wanted`` meets block ``k`` (size ``n``): in the whole axis, the block, the result."""
    lo, hi = max(wanted.start, k * n), min(wanted.stop, (k + 1) * n)
    return slice(lo, hi), slice(lo - k * n, hi - k * n), slice(lo - wanted.start, hi - wanted.start)


@dataclass(frozen=True)
class _Range:
    start: int
    stop: int
    squeeze: bool


def _as_range(key: int | slice, n: int) -> _Range:
    """A basic indexer of one axis as a contiguous range (steps other than 1 are refused)."""
    if isinstance(key, slice):
        start, stop, step = key.indices(n)
        if step != 1:
            raise IndexError("GulfStore: only contiguous slices are supported")
        return _Range(start, max(start, stop), False)
    k = int(key) + n if int(key) < 0 else int(key)
    return _Range(k, k + 1, True)
