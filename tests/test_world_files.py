"""The file world: a season of hindcast and forecast files, in each layout, as a study world.

Small seasons of the synthetic Gulf are written in the products' layouts (HYCOM int16 with
scale_factor, Copernicus float32, an L4 altimetry file with ugos/vgos as int32, a file with
only sea surface height), and ``safeswarm compare`` runs on them from the command line.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from safeswarm.cli import main
from safeswarm.experiment.builders import build_world
from safeswarm.experiment.rundir.run import Run
from safeswarm.experiment.spec import StudyError
from safeswarm.experiment.worlds import FileWorld, MissingForecastError
from safeswarm.experiment.worlds.file_data import issue_times, open_lazily
from safeswarm.ocean import open_currents, open_hycom
from safeswarm.ocean.geostrophy import GRAVITY, coriolis_parameter
from safeswarm.ocean.readers import OceanDataError
from safeswarm.ocean.regions import read_region
from safeswarm.ocean.synthetic import SyntheticGulf, to_copernicus_netcdf, to_hycom_netcdf
from safeswarm.ocean.synthetic.products import copernicus_dataset

DATA_BOX = (-92.0, -86.0, 22.5, 27.5)  # [deg] the files' extent: the central Gulf
SAMPLING_BOX = (-90.5, -87.5, 24.0, 26.0)  # targets >= 111 km from land all over it
DAY0 = np.datetime64("2020-06-01T00:00", "s")
HOUR, DAY = np.timedelta64(1, "h"), np.timedelta64(1, "D")
ISSUES = [DAY0 + 12 * HOUR + k * DAY for k in range(3)]  # daily at 12:00 UTC


@functools.cache
def gulf() -> SyntheticGulf:
    return SyntheticGulf(seed=0)


def _hindcast(day: int) -> xr.Dataset:
    """One day of the synthetic hindcast (hourly, 00:00 .. 23:00) in the HYCOM layout."""
    start = DAY0 + day * DAY
    return gulf().hindcast(DATA_BOX, start, start + 23 * HOUR)


def _l4(ds: xr.Dataset, names: tuple[str, str], values: tuple) -> xr.Dataset:
    """The L4 altimetry layout: int32 with scale_factor 1e-4 on (time, latitude, longitude)."""
    lat = ("latitude", ds["lat"].values, {"units": "degrees_north", "axis": "Y",
                                          "standard_name": "latitude"})  # fmt: skip
    lon = ("longitude", ds["lon"].values, {"units": "degrees_east", "axis": "X",
                                           "standard_name": "longitude"})  # fmt: skip
    dims = ("time", "latitude", "longitude")
    return xr.Dataset(
        {name: (dims, v, attrs) for name, (v, attrs) in zip(names, values, strict=True)},
        coords={"time": ("time", ds["time"].values, {"axis": "T"}), "latitude": lat,
                "longitude": lon},
    )  # fmt: skip


def _packed(names: tuple[str, ...]) -> dict:
    enc = {"dtype": "int32", "scale_factor": 1e-4, "_FillValue": np.int32(-2147483647)}
    return {n: dict(enc) for n in names}


def write_hindcast(directory: Path, layout: str, days: int = 3) -> list[Path]:
    """``days`` daily hindcast files of the data box in ``layout``."""
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for day in range(days):
        ds = _hindcast(day)
        path = directory / f"{layout}_{day}.nc"
        u, v = ds["water_u"].values[:, 0], ds["water_v"].values[:, 0]
        if layout == "hycom":
            to_hycom_netcdf(ds, path)
        elif layout == "copernicus":
            cop = copernicus_dataset(ds["time"].values, ds["lon"].values, ds["lat"].values,
                                     u, v, {})  # fmt: skip
            to_copernicus_netcdf(cop, path)
        elif layout == "l4":
            sg = "surface_geostrophic_{}_sea_water_velocity"
            values = ((u, {"units": "m/s", "standard_name": sg.format("eastward")}),
                      (v, {"units": "m/s", "standard_name": sg.format("northward")}))  # fmt: skip
            _l4(ds, ("ugos", "vgos"), values).to_netcdf(path, encoding=_packed(("ugos", "vgos")))
        else:
            raise ValueError(layout)
        paths.append(path)
    return paths


def _ssh(issue: np.datetime64, lead_h: int = 48) -> xr.Dataset:
    """A sea-surface-height-only forecast: adt = f0 psi / g of the synthetic Gulf (so that
    geostrophy gives u = -(f0/f) dpsi/dy), NaN on the hindcast's land."""
    times = issue + np.arange(lead_h + 1) * HOUR
    land = np.isnan(_hindcast(0)["water_u"].values[0, 0])
    ref = _hindcast(0)
    sc = gulf().surface_current(times, ref["lon"].values, ref["lat"].values, issue_time=issue)
    f0 = float(coriolis_parameter(np.array([25.0]))[0])
    adt = np.where(land, np.nan, f0 * sc["psi"].values / GRAVITY)
    attrs = {"units": "m", "standard_name": "sea_surface_height_above_geoid"}
    return _l4(sc, ("adt",), ((adt, attrs),))


def write_forecasts(directory: Path, layout: str, issues, how) -> list[Path]:
    """One forecast file per issue; ``how[k]`` says how file k states its issue time:
    "coordinate" (the scalar coordinate forecast_reference_time, as ``safeswarm fetch``
    writes it), "attribute" (the global attribute, ISO 8601) or "none"."""
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for issue, stated in zip(issues, how, strict=True):
        if layout == "copernicus":
            ds = gulf().forecast(issue, DATA_BOX, lead=np.timedelta64(48, "h"))
        else:
            ds = _ssh(issue)
        if stated == "coordinate":
            frt = xr.DataArray(issue.astype("datetime64[ns]"),
                               attrs={"standard_name": "forecast_reference_time"})  # fmt: skip
            ds = ds.assign_coords(forecast_reference_time=frt)
        elif stated == "attribute":
            ds.attrs["forecast_reference_time"] = f"{issue}Z"
        path = directory / f"{layout}_fc_{str(issue)[:10]}.nc"
        if layout == "copernicus":
            to_copernicus_netcdf(ds, path)
        else:
            ds.to_netcdf(path, encoding=_packed(("adt",)))
        paths.append(path)
    return paths


SPEC = """\
n_missions = 2
n_agents = 6
hours = 24.0
settings = ["hc-hc", "fc-hc"]
seed = 1
filters = ["passthrough", "lisic"]

[world]
name = "files"
hindcast = ["{hindcast}"]
forecasts = ["{forecasts}"]
issue_times = [["{unstated}", "{unstated_issue}"]]
sampling_box = {box}
start = "{start}"
end = "{end}"

[planner]
dx = 8000.0
"""


def _rows(out: Path) -> pd.DataFrame:
    return pd.read_parquet(out / "results.parquet")


def _replanning_times(world: FileWorld, run: Run, index: int) -> list[float]:
    """The mission's start and every scheduled issue during it (the planner's replanning)."""
    m = run.missions[index]
    every = world.schedule.every
    first = world.schedule.issue_time(m.t0)
    return [m.t0, *np.arange(first + every, m.t0 + m.duration, every)]


@pytest.fixture(scope="module")
def hycom_season(tmp_path_factory):
    root = tmp_path_factory.mktemp("season")
    write_hindcast(root / "hindcast", "hycom")
    fc = write_forecasts(root / "forecasts", "copernicus", ISSUES, ("coordinate", "attribute",
                                                                    "none"))  # fmt: skip
    return root, fc


def test_compare_runs_on_hycom_and_copernicus_files(hycom_season, tmp_path):
    root, fc = hycom_season
    spec = tmp_path / "study.toml"
    spec.write_text(SPEC.format(
        hindcast=root / "hindcast" / "hycom_*.nc", forecasts=root / "forecasts" / "*.nc",
        unstated=fc[2].name, unstated_issue=f"{ISSUES[2]}", box=list(SAMPLING_BOX),
        start=str(ISSUES[0]), end=str(DAY0 + 71 * HOUR),
    ))  # fmt: skip
    out = tmp_path / "run"
    assert main(["compare", "--spec", str(spec), "--out", str(out), "--workers", "1"]) == 0
    rows = _rows(out)
    assert len(rows) == 2 * 2 * 2 and (rows["error"] == "").all(), rows["error"].tolist()
    assert set(rows["setting"]) == {"hc-hc", "fc-hc"}
    assert set(rows["filter"]) == {"passthrough", "lisic"}
    run = Run.open(out)
    world = build_world(run.spec)
    issues = sorted(world.issues)
    assert issues == [float((t - np.datetime64(0, "s")) / np.timedelta64(1, "s")) for t in ISSUES]
    for index in range(2):
        m = run.missions[index]
        times = _replanning_times(world, run, index)
        assert len(times) >= 2  # a 24 h mission sees one new issue
        for t in times:
            used = world.forecast_issue(t)
            assert used == max(s for s in issues if s <= t)  # the latest issue before t
            assert 0.0 <= t - used < world.schedule.every
        # the forecast the planner gets for an issue is that file's data, not the truth's
        forecast = world.forecast(m, index, run.spec.seed)
        t1 = times[1]
        field = forecast.planner(world.schedule.issue_time(t1))
        ds = open_currents(fc[issues.index(world.forecast_issue(t1))])
        probe = m.starts[:1]
        lon, lat = m.frame.to_lonlat(probe[:, 0], probe[:, 1])
        when = np.datetime64(round(t1), "s")
        east = ds["water_u"].interp(time=when, lon=lon[0], lat=lat[0]).item()
        north = ds["water_v"].interp(time=when, lon=lon[0], lat=lat[0]).item()
        speed = float(np.hypot(*field.velocity(t1, probe)[0]))
        assert speed == pytest.approx(np.hypot(east, north), rel=1e-3)
        truth = float(np.hypot(*world.truth(m, index, run.spec.seed).velocity(t1, probe)[0]))
        assert abs(truth - speed) > 1e-4


@pytest.mark.parametrize(("hindcast", "missing"), [("l4", "error"), ("copernicus", "previous")])
def test_compare_on_l4_and_ssh_files_reports_a_missing_day(tmp_path, hindcast, missing):
    write_hindcast(tmp_path / "hindcast", hindcast)
    issues = [ISSUES[0], ISSUES[2]]  # the issue of day 1 is missing
    write_forecasts(tmp_path / "forecasts", "ssh", issues, ("attribute", "coordinate"))
    out = tmp_path / "run"
    # whole missions in [day 0 12:00, day 1 14:00]: t0 is 12:00 or 13:00 of day 0, and the
    # planner replans at 12:00 of day 1, the missing issue
    argv = ["compare", "--hindcast", str(tmp_path / "hindcast" / "*.nc"),
            "--forecasts", str(tmp_path / "forecasts" / "*.nc"),
            "--box", *map(str, SAMPLING_BOX),
            "--window", f"{ISSUES[0]},{ISSUES[1] + 2 * HOUR}", "--missing-forecast", missing,
            "--n-missions", "1", "--n-agents", "6", "--hours", "24", "--seed", "2",
            "--filters", "passthrough,lisic", "--out", str(out), "--workers", "1"]  # fmt: skip
    status = main(argv)
    rows = _rows(out)
    hc, fc = rows[rows["setting"] == "hc-hc"], rows[rows["setting"] == "fc-hc"]
    assert status == 0 and len(hc) == 2 and len(fc) == 2
    assert (hc["error"] == "").all(), hc["error"].tolist()
    world = build_world(Run.open(out).spec)
    day1 = float((ISSUES[1] - np.datetime64(0, "s")) / np.timedelta64(1, "s"))
    if missing == "error":
        assert fc["error"].str.contains("MissingForecastError").all(), fc["error"].tolist()
        assert fc["error"].str.contains("2020-06-02T12:00:00").all()
        with pytest.raises(MissingForecastError, match="2020-06-02T12:00:00"):
            world.forecast_issue(day1 + 3600.0)
    else:
        assert (fc["error"] == "").all(), fc["error"].tolist()
        assert world.forecast_issue(day1 + 3600.0) == day1 - 86_400.0  # the previous issue


def test_issue_times_come_from_metadata_or_the_spec_and_are_never_guessed(hycom_season):
    root, fc = hycom_season
    with pytest.raises(StudyError, match=rf"{fc[2].name}: no issue time"):
        issue_times(fc, {}, "world.issue_times")
    got = issue_times(fc, {fc[2].name: f"{ISSUES[2]}"}, "world.issue_times")
    assert list(got) == ISSUES and [p for (p,) in got.values()] == fc
    with pytest.raises(StudyError, match="states forecast_reference_time"):
        issue_times(fc, {fc[0].name: f"{ISSUES[1]}", fc[2].name: f"{ISSUES[2]}"}, "k")
    with pytest.raises(StudyError, match="name none of the forecast files"):
        issue_times(fc, {fc[2].name: f"{ISSUES[2]}", "other.nc": f"{ISSUES[0]}"}, "k")
    # an off-schedule issue names its file
    with pytest.raises(StudyError, match="not on the schedule"):
        FileWorld(hindcast=(str(root / "hindcast" / "*.nc"),),
                  forecasts=(str(root / "forecasts" / "*.nc"),),
                  issue_times=((fc[2].name, f"{ISSUES[2] + 3 * HOUR}"),))  # fmt: skip
    with pytest.raises(StudyError, match="matches no file"):
        FileWorld(hindcast=(str(root / "nowhere" / "*.nc"),))


def test_lazy_reading_reads_the_region_and_checks_what_it_reads(tmp_path):
    path = write_hindcast(tmp_path, "hycom", days=1)[0]
    eager = open_currents(path)
    lazy = open_lazily((path,))
    assert lazy["water_u"].chunks is not None  # dask: nothing read at open
    box, start, end = (-90.0, -89.0, 24.0, 25.0), DAY0 + 2 * HOUR, DAY0 + 5 * HOUR
    part = read_region(lazy, box, start, end)
    lon, lat = part["lon"].values, part["lat"].values
    assert lon[0] <= -90.0 and lon[-1] >= -89.0 and lon.size < eager.sizes["lon"] / 4
    xr.testing.assert_identical(part, eager.sel(lon=lon, lat=lat, time=part["time"].values))
    # damaged bytes in one corner: the eager reader refuses the file, the lazy one only the
    # region that holds them, naming the file
    with xr.open_dataset(path) as ds:
        damaged = ds.load()
    damaged["water_u"][0, 0, -1, -1] = 30.0  # 30 m/s in the north-east corner
    bad = tmp_path / "damaged.nc"
    to_hycom_netcdf(damaged, bad)
    with pytest.raises(OceanDataError, match="MAX_SURFACE_SPEED"):
        open_hycom(bad)
    lazy_bad = open_currents(bad, lazy=True)
    read_region(lazy_bad, box, start, end)  # far from the corner: read and accepted
    with pytest.raises(OceanDataError, match=r"damaged\.nc: water_u = 30 m/s"):
        read_region(lazy_bad, (-86.5, -86.0, 27.0, 27.5), DAY0, DAY0 + HOUR)
