"""The synthetic Gulf's block store: the products' values, each block evaluated once, shared."""

import pickle

import numpy as np
import pytest
import xarray as xr

from safeswarm.ocean.readers import open_copernicus, open_hycom
from safeswarm.ocean.regions import read_region
from safeswarm.ocean.synthetic import SyntheticGulf, stored_copernicus, stored_hycom
from safeswarm.ocean.synthetic import store as store_module
from safeswarm.ocean.synthetic.store import BLOCK_HOURS, GulfStore, _Lattice

# a box across a tile edge in lon (-92.88) and one in lat (23.21) of the 1/25 degree lattice
BOX = (-93.3, -91.9, 22.8, 23.9)
START = np.datetime64("2022-05-01T20:30:00")
END = np.datetime64("2022-05-02T03:10:00")  # across a day's block


@pytest.fixture(scope="module")
def gulf():
    return SyntheticGulf(seed=0)


@pytest.fixture(autouse=True)
def small_tiles(monkeypatch):
    """Tiles of 64 (hindcast) and 32 (forecast) nodes, so that boxes cross tile edges."""
    monkeypatch.setattr(store_module, "HINDCAST_TILE", 64)
    monkeypatch.setattr(store_module, "FORECAST_TILE", 32)


def _assert_same_nodes(a: xr.Dataset, b: xr.Dataset) -> None:
    for name in ("time", "lat", "lon"):
        np.testing.assert_array_equal(a[name].values, b[name].values)


def test_hindcast_is_the_hycom_files_values(gulf, tmp_path):
    store = GulfStore(gulf, tmp_path)
    part = read_region(store.hindcast(), BOX, START, END)
    direct = open_hycom(stored_hycom(gulf.hindcast(BOX, START, END)))
    _assert_same_nodes(part, direct)
    assert part.sizes["time"] == 9  # 20:00 to 04:00: the covering hours, two blocks
    for name in ("water_u", "water_v"):
        # int16 packing: the same values, bit for bit (an evaluation on another box may
        # differ in its last bits before packing, which no node here rounds differently)
        np.testing.assert_array_equal(part[name].values, direct[name].values)


def test_forecast_is_the_copernicus_files_values(gulf, tmp_path):
    store = GulfStore(gulf, tmp_path)
    issue = np.datetime64("2022-05-01T12:00:00")
    lead = np.timedelta64(30, "h")  # two lead-day blocks
    part = read_region(store.forecast(issue), BOX, issue, issue + lead)
    direct = open_copernicus(stored_copernicus(gulf.forecast(issue, BOX, lead)))
    _assert_same_nodes(part, direct)
    for name in ("water_u", "water_v"):
        a, b = part[name].values, direct[name].values
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
        assert np.isfinite(a).any()
        # each evaluation leaves out the features beyond six widths of its own box (a block's
        # tile, or this box): velocities of at most a few 1e-7 m/s, then stored as float32
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-6)
        assert np.mean(a == b) > 0.5  # most nodes bit for bit


def test_decode_is_xarrays_cf_decoder(tmp_path, gulf):
    store = GulfStore(gulf, tmp_path)
    hycom = _Lattice.of("hindcast")
    raw = np.array([[[-30000, -1, 0, 1, 32767, -32767]]], dtype=np.int16)
    enc = hycom.encoding()["water_u"]
    var = xr.Variable(("time", "lat", "lon"), raw, attrs={k: enc[k] for k in
                      ("scale_factor", "add_offset", "_FillValue")})  # fmt: skip
    expected = xr.conventions.decode_cf_variable("water_u", var).values
    got = store.decode(hycom, raw, 0)
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got, expected)
    assert np.isnan(got[0, 0, 0]) and got[0, 0, 3] == 0.001


def test_blocks_are_evaluated_once_and_shared(gulf, tmp_path, monkeypatch):
    first = GulfStore(gulf, tmp_path)
    a = read_region(first.hindcast(), BOX, START, END)
    blocks = sorted((tmp_path / "hindcast").rglob("*.npy"))
    assert len(blocks) == 2 * 2 * 2  # two days x two tiles in lon x two in lat

    def refuse(*args, **kwargs):
        raise AssertionError("a stored block was evaluated again")

    monkeypatch.setattr(SyntheticGulf, "hindcast", refuse)
    second = pickle.loads(pickle.dumps(GulfStore(gulf, tmp_path)))  # as another process
    b = read_region(second.hindcast(), BOX, START, END)
    xr.testing.assert_identical(a, b)
    assert sorted((tmp_path / "hindcast").rglob("*.npy")) == blocks
    assert (tmp_path / "store.json").read_text() == first.key()


def test_land_tiles_are_never_evaluated(gulf, tmp_path):
    store = GulfStore(gulf, tmp_path)
    land = _Lattice.of("hindcast").land
    n = store_module.HINDCAST_TILE
    tiles = [(j, i) for j in range(-(-land.shape[0] // n)) for i in range(-(-land.shape[1] // n))]
    dry = next((j, i) for j, i in tiles if land[j * n : (j + 1) * n, i * n : (i + 1) * n].all())
    ds = store.hindcast()
    rows, cols = slice(dry[0] * n, dry[0] * n + 5), slice(dry[1] * n, dry[1] * n + 5)
    values = ds["water_u"].isel(time=slice(0, BLOCK_HOURS), lat=rows, lon=cols).values
    assert np.isnan(values).all()
    assert not (tmp_path / "hindcast").exists()


def test_the_key_names_code_and_world(gulf, tmp_path):
    other = SyntheticGulf(seed=1)
    assert GulfStore(gulf).directory != GulfStore(other).directory
    assert GulfStore(gulf).directory == GulfStore(SyntheticGulf(seed=0)).directory
    assert '"code"' in GulfStore(gulf).key()


def test_bad_requests(gulf, tmp_path):
    store = GulfStore(gulf, tmp_path)
    with pytest.raises(ValueError, match="12:00 UTC"):
        store.forecast("2022-05-01T06:00")
    with pytest.raises(ValueError, match="outside the epoch"):
        store.forecast("2050-05-01T12:00")
    with pytest.raises(IndexError, match="contiguous"):
        store.hindcast()["water_u"].isel(time=slice(0, 10, 2), lat=0, lon=0).load()


def test_the_default_tiles(gulf, tmp_path, monkeypatch):
    monkeypatch.undo()
    store = GulfStore(gulf, tmp_path)
    read_region(store.hindcast(), (-92.5, -91.0, 24.0, 25.0), START, START)  # in one tile
    (path,) = (tmp_path / "hindcast").rglob("*.npy")
    block = np.load(path)
    assert block.shape == (2, BLOCK_HOURS, 128, 128) and block.dtype == np.int16
    assert path.name == "01-01.npy"  # lat from 23.21, lon from -92.88 (128-node tiles)
