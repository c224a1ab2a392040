"""A study on real ocean files
===========================

Real ocean data: point a study at hindcast and forecast files and run it on them.

The ``files`` world samples missions in the hindcast files (the truth: HYCOM, Copernicus,
L4 ugos/vgos or sea-surface-height-only files, read lazily with ``open_currents``) exactly
as on the synthetic Gulf, and gives the planner, in FC-HC, the forecast issued most recently
before each replanning (each forecast file states its issue time in
``forecast_reference_time``). Without ``--hindcast`` / ``--forecasts`` (no downloads here)
the script first writes two days of small files in the two products' real encodings (int16
HYCOM, float32 Copernicus with a ``forecast_reference_time`` coordinate) from the embedded
synthetic Gulf of Mexico, as ``DIR/hycom_<day>.nc`` and ``DIR/copernicus_<day>.nc`` in the
folder it prints. The same study on those files from the command line::

    safeswarm compare --hindcast 'DIR/hycom_*.nc' --forecasts 'DIR/copernicus_*.nc' \\
        --box -90.5 -87.5 24 26 --n-missions 1 --n-agents 6 --hours 24 --out DIR/cli_run

Run it::

    python examples/real_data.py [--hindcast GLOB ...] [--forecasts GLOB ...] [--out DIR]
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

import safeswarm as ss
from safeswarm.experiment import (
    FilterSpec,
    PlannerSpec,
    StudySpec,
    WorldSpec,
    format_summary,
    run_study,
    summary,
)

DATA_BOX = (-91.5, -86.5, 23.0, 27.0)  # [deg] the synthetic files' extent
SAMPLING_BOX = (-90.5, -87.5, 24.0, 26.0)  # targets and fleets, >= 111 km from land
DAY0 = np.datetime64("2020-06-01T00:00", "s")
HOUR = np.timedelta64(1, "h")


def write_synthetic(out: Path) -> tuple[str, str]:
    """Two days of hourly HYCOM hindcast files and two daily Copernicus forecasts."""
    gulf = ss.ocean.SyntheticGulf(seed=0)
    for day in range(2):
        start = DAY0 + np.timedelta64(day, "D")
        ss.ocean.to_hycom_netcdf(gulf.hindcast(DATA_BOX, start, start + 23 * HOUR),
                                 out / f"hycom_{day}.nc")  # fmt: skip
        issue = start + 12 * HOUR
        ds = gulf.forecast(issue, DATA_BOX, lead=np.timedelta64(36, "h"))
        frt = xr.DataArray(issue.astype("datetime64[ns]"),
                           attrs={"standard_name": "forecast_reference_time"})  # fmt: skip
        ss.ocean.to_copernicus_netcdf(ds.assign_coords(forecast_reference_time=frt),
                                      out / f"copernicus_{day}.nc")  # fmt: skip
    return str(out / "hycom_*.nc"), str(out / "copernicus_*.nc")


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n", 1)[0])
    parser.add_argument("--hindcast", nargs="+", help="hindcast files or globs (truth)")
    parser.add_argument("--forecasts", nargs="+", help="forecast files or globs (planner)")
    parser.add_argument("--out", help="output directory (default: a new temporary directory)")
    args = parser.parse_args()
    if (args.hindcast is None) != (args.forecasts is None):
        parser.error("give both --hindcast and --forecasts, or neither (synthetic files)")
    out = Path(args.out or tempfile.mkdtemp(prefix="safeswarm-real-data-"))
    out.mkdir(parents=True, exist_ok=True)
    params: dict = {}
    if args.hindcast is None:
        hindcast, forecasts = write_synthetic(out)
        params = {"sampling_box": SAMPLING_BOX, "start": str(DAY0 + 12 * HOUR)}
        print(f"wrote synthetic HYCOM and Copernicus files in {out}")
        args.hindcast, args.forecasts = [hindcast], [forecasts]
    world = WorldSpec("files", (("forecasts", tuple(args.forecasts)),
                                ("hindcast", tuple(args.hindcast)),
                                *sorted(params.items())))  # fmt: skip
    filters = (FilterSpec("passthrough"), FilterSpec("lisic"))
    spec = StudySpec(world=world, filters=filters, n_missions=1, n_agents=6, hours=24.0,
                     planner=PlannerSpec(dx=8000.0))  # fmt: skip
    results = run_study(spec, out / "run", progress=False)
    print(format_summary(summary(results)), end="")
    print(f"run directory: {out / 'run'}")


if __name__ == "__main__":
    main()
