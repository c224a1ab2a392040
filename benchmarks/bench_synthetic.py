"""Realism and speed of the synthetic Gulf of Mexico (``SyntheticGulf``), printed as tables.

Speeds at full resolution (1/25 degree) against the satellite reference of NOTES.md, the
velocity differences across fleet-sized separations, how fast passive drifter clusters split,
the Loop Current's extent, ring shedding, size and swirl, the forecast-vs-hindcast RMSE
against lead time, and the cost of one mission's 4 x 4 degree, 7-day box.

    python benchmarks/bench_synthetic.py [--seed 0] [--year 2022] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from safeswarm.geo import EARTH_RADIUS, LocalFrame
from safeswarm.ocean import GridField
from safeswarm.ocean.land import gshhg_landmask
from safeswarm.ocean.synthetic import GOM_EXTENT, SyntheticGulf

DAY = np.timedelta64(1, "D")
HYCOM_LON = -98.0 + 0.04 * np.arange(541)
HYCOM_LAT = 18.09 + 0.04 * np.arange(348)
COPERNICUS_LON = -180.0 + np.arange(984, 1244) / 12.0
COPERNICUS_LAT = -80.0 + np.arange(1178, 1344) / 12.0
U_MAX = 0.1  # the vessels' speed [m/s] (Table II)
R_COM = 9_000.0  # communication radius [m] (Table II)


def _row(name: str, values: np.ndarray) -> str:
    v = values[np.isfinite(values)]
    return (
        f"  {name:<34s} mean {v.mean():.3f}  median {np.median(v):.3f}  "
        f"p95 {np.percentile(v, 95):.3f}  max {v.max():.3f}"
    )


def speeds(world: SyntheticGulf, year: int) -> np.ndarray:
    """24 snapshots (1st and 16th of each month) at 1/25 degree; prints the statistics."""
    times = [f"{year}-{m:02d}-{d:02d}T{h:02d}" for m in range(1, 13) for d, h in ((1, 0), (16, 12))]
    ds = world.surface_current(times, HYCOM_LON, HYCOM_LAT)
    speed = np.hypot(ds["water_u"].values, ds["water_v"].values)
    gulf = (ds["lon"].values <= -80.0)[None, None, :] & (ds["lat"].values <= 31.0)[None, :, None]
    print(f"surface speed [m/s], 24 snapshots of {year} at 1/25 degree (sea nodes)")
    print(_row("GOMu0.04 extent", speed))
    print(_row("lon -98..-80, lat 18..31", np.where(gulf, speed, np.nan)))
    print("  satellite 2019-02-23 (NOTES.md)   mean 0.26   median 0.18   p95 0.83   max 1.49")
    print("  target                            mean 0.2-0.4           p95 0.8-1.2  max 1.5-2")
    return ds


def fleet_scale(ds) -> None:
    """RMS velocity difference between nodes k apart (the strain across a fleet)."""
    u, v = ds["water_u"].values, ds["water_v"].values
    lat = np.deg2rad(ds["lat"].values)
    print("velocity difference across fleet-sized separations (same snapshots, 1/25 degree grid)")
    for k in (1, 2, 3, 5, 7):
        du_x = np.hypot(u[..., k:] - u[..., :-k], v[..., k:] - v[..., :-k])
        du_y = np.hypot(u[:, k:] - u[:, :-k], v[:, k:] - v[:, :-k])
        both = np.concatenate([du_x.ravel(), du_y.ravel()])
        both = both[np.isfinite(both)]
        km = 0.5 * (EARTH_RADIUS * np.deg2rad(0.04 * k) * (1 + np.cos(lat).mean())) / 1e3
        print(
            f"  {km:5.1f} km: rms |dv| {np.sqrt(np.mean(both**2)):.3f} m/s, median "
            f"{np.median(both):.3f}, P(|dv| > u_max = {U_MAX}) = {np.mean(both > U_MAX):.2f}"
        )


def drifter_split(world: SyntheticGulf, year: int) -> None:
    """30 passive drifters in a 15 km square: pairs within R_com at the start, apart later.

    The drift uses the hindcast through GridField (RK2, dt 600 s), the truth's code path.
    """
    rng = np.random.default_rng(0)
    places = [
        (-91.0, 25.0, 3),
        (-94.0, 24.0, 5),
        (-88.0, 27.0, 7),
        (-92.0, 22.5, 9),
        (-86.0, 26.0, 11),
    ]
    hours = (48, 144)
    split = {h: [] for h in hours}
    for lon0, lat0, month in places:
        start = np.datetime64(f"{year}-{month:02d}-01T00")
        box = (lon0 - 1.5, lon0 + 1.5, lat0 - 1.5, lat0 + 1.5)
        ds = world.hindcast(box, start, start + np.timedelta64(hours[-1] + 1, "h"))
        canonical = ds[["water_u", "water_v"]].isel(depth=0, drop=True)
        field = GridField.from_dataset(canonical, LocalFrame(lon0, lat0), out_of_bounds="clamp")
        xy = rng.uniform(-7.5e3, 7.5e3, (30, 2))
        linked = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
        linked = (linked > 0) & (linked < R_COM)
        dt, t = 600.0, float(field.time[0])
        for step in range(1, int(hours[-1] * 3600 / dt) + 1):
            k1 = field.velocity(t, xy)
            xy = xy + dt * field.velocity(t + dt / 2, xy + dt / 2 * k1)
            t += dt
            if step * dt / 3600 in hours:
                d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
                split[step * dt / 3600].append(np.mean(d[linked] > R_COM))
    print(
        f"passive drifters (30 in a 15 km square, {len(places)} places and months of {year}): "
        f"fraction of pairs within R_com = {R_COM / 1e3:g} km at the start that are farther apart"
    )
    for h in hours:
        values = "  ".join(f"{x:.2f}" for x in split[h])
        print(f"  after {h:3d} h: {values}   (mean {np.mean(split[h]):.2f})")


def loop_current(world: SyntheticGulf, year: int) -> None:
    days = np.arange(np.datetime64(f"{year}-01-01"), np.datetime64(f"{year + 1}-01-01"), DAY)
    north = world.loop_current_north(days)
    epoch = np.arange(np.datetime64("2001-01-01"), np.datetime64("2039-01-01"), DAY)
    whole = world.loop_current_north(epoch)
    weekly = np.abs(whole[7:] - whole[:-7])
    print("Loop Current: northernmost latitude of the tongue [deg N]")
    print(f"  {year}: min {north.min():.2f}  mean {north.mean():.2f}  max {north.max():.2f}")
    print(
        f"  2001-2038: min {whole.min():.2f}  mean {whole.mean():.2f}  max {whole.max():.2f}; "
        f"median change in a week {np.median(weekly):.3f} deg, p90 {np.percentile(weekly, 90):.3f}"
    )


def ring_profile(world: SyntheticGulf, shed: np.datetime64, age_days: int):
    """The ring shed at ``shed``, ``age_days`` later: rim diameter [km] (where the azimuthal
    mean clockwise swirl peaks), that mean swirl, and the peak speed on the rim [m/s]."""
    when = shed + age_days * DAY
    rings = world.rings(when)
    k = int(np.argmin(np.abs(rings["shed_time"].values - shed)))
    lon0, lat0 = float(rings["lon"][k]), float(rings["lat"][k])
    lon = lon0 + np.arange(-2.6, 2.6, 0.025)
    lat = lat0 + np.arange(-2.2, 2.2, 0.025)
    lon = lon[(lon > GOM_EXTENT[0]) & (lon < GOM_EXTENT[1])]
    lat = lat[(lat > GOM_EXTENT[2]) & (lat < GOM_EXTENT[3])]
    ds = world.surface_current([when], lon, lat)
    x = EARTH_RADIUS * np.cos(np.deg2rad(lat0)) * np.deg2rad(lon - lon0)
    gx, gy = np.meshgrid(x, EARTH_RADIUS * np.deg2rad(lat - lat0))
    r = np.hypot(gx, gy)
    swirl = (gy * ds["water_u"].values[0] - gx * ds["water_v"].values[0]) / np.maximum(r, 1.0)
    edges = np.arange(0.0, 230e3, 5e3)
    profile = np.array([np.nanmean(swirl[(r >= a) & (r < a + 5e3)]) for a in edges])
    rim = int(np.nanargmax(profile))
    on_rim = (r >= edges[rim] - 10e3) & (r < edges[rim] + 15e3)
    speed = np.hypot(ds["water_u"].values[0], ds["water_v"].values[0])
    return 2.0 * (edges[rim] + 2.5e3) / 1e3, profile[rim], np.nanmax(speed[on_rim])


def rings(world: SyntheticGulf) -> None:
    shed = world.shedding_times()
    months = np.diff(shed) / DAY / 30.44
    print(
        f"Loop Current rings: {shed.size} shed 2000-2039, interval [months] min {months.min():.1f}"
        f"  mean {months.mean():.1f}  max {months.max():.1f}   (observed 2-18, mean 9-11)"
    )
    for age in (30, 120):
        sizes = np.array([ring_profile(world, t, age) for t in shed[1:-2]])
        print(
            f"  {age:3d} days after shedding: rim diameter [km] min {sizes[:, 0].min():.0f} "
            f"median {np.median(sizes[:, 0]):.0f} max {sizes[:, 0].max():.0f}; "
            f"mean swirl [m/s] min {sizes[:, 1].min():.2f} median {np.median(sizes[:, 1]):.2f} "
            f"max {sizes[:, 1].max():.2f}; peak on the rim max {sizes[:, 2].max():.2f}"
        )
    print("  observed: 200-400 km across, swirl up to ~1.7-1.8 m/s")


def forecast_rmse(world: SyntheticGulf, year: int) -> None:
    leads = np.arange(8) * DAY
    issues = [np.datetime64(f"{year}-{m:02d}-03T12:00") for m in range(1, 13)]
    rmse = []
    for issue in issues:
        truth = world.surface_current(issue + leads, COPERNICUS_LON, COPERNICUS_LAT)
        fc = world.surface_current(issue + leads, COPERNICUS_LON, COPERNICUS_LAT, issue_time=issue)
        err2 = (fc["water_u"] - truth["water_u"]) ** 2 + (fc["water_v"] - truth["water_v"]) ** 2
        rmse.append(np.sqrt(err2.mean(dim=("lat", "lon")).values))
    rmse = np.array(rmse)
    print(
        f"forecast vs hindcast RMSE of the current vector [m/s], 1/12 degree sea nodes of the "
        f"GOMu0.04 extent, {len(issues)} issues ({year}, 3rd of each month, 12:00 UTC)"
    )
    print("  lead [d]  " + "  ".join(f"{d:5d}" for d in range(leads.size)))
    print("  mean      " + "  ".join(f"{x:5.3f}" for x in np.sqrt((rmse**2).mean(axis=0))))
    print("  min       " + "  ".join(f"{x:5.3f}" for x in rmse.min(axis=0)))
    print("  max       " + "  ".join(f"{x:5.3f}" for x in rmse.max(axis=0)))
    print("  target: 0.15-0.25 at lead 0, 0.3-0.4 by day 7")


def timing(world: SyntheticGulf, year: int, repeat: int) -> None:
    """Wall and CPU time (all threads) of one mission's hindcast and forecast."""
    bounds = (-90.0, -86.0, 24.0, 28.0)
    start, end = np.datetime64(f"{year}-05-01T00"), np.datetime64(f"{year}-05-08T00")
    world.hindcast(bounds, start, start + np.timedelta64(2, "h"))  # numba kernels loaded
    cost = {"hindcast": [], "forecast": []}

    def timed(name, call):
        wall, cpu = time.perf_counter(), time.process_time()
        out = call()
        cost[name].append((time.perf_counter() - wall, time.process_time() - cpu))
        return out

    for k in range(repeat):
        ds = timed("hindcast", lambda k=k: world.hindcast(bounds, start + k * DAY, end + k * DAY))
        issue = start + k * DAY + np.timedelta64(12, "h")
        fc = timed("forecast", lambda issue=issue: world.forecast(issue, bounds, 7 * DAY))
    print(f"generation time (median of {repeat}), 4 x 4 degree box, 7 days hourly")
    for name, shape, grid in (
        ("hindcast", ds["water_u"].shape, "1/25"),
        ("forecast", fc["uo"].shape, "1/12"),
    ):
        wall, cpu = np.median(np.array(cost[name]), axis=0)
        print(f"  {name} {shape} at {grid} degree: {wall:.2f} s wall, {cpu:.2f} s CPU")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--year", type=int, default=2022)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    t0 = time.perf_counter()
    gshhg_landmask()
    t1 = time.perf_counter()
    world = SyntheticGulf(seed=args.seed)
    world.hindcast((-90.0, -89.0, 25.0, 26.0), f"{args.year}-01-01", f"{args.year}-01-01T01")
    t2 = time.perf_counter()
    print(f"SyntheticGulf(seed={args.seed})")
    print(f"  GSHHG land mask, once per process: {t1 - t0:.1f} s")
    print(f"  world (coast raster, schedule, kernels loaded): {t2 - t1:.1f} s")
    timing(world, args.year, args.repeat)
    ds = speeds(world, args.year)
    fleet_scale(ds)
    drifter_split(world, args.year)
    loop_current(world, args.year)
    rings(world)
    forecast_rmse(world, args.year)


if __name__ == "__main__":
    main()
