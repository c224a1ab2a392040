"""Real ocean data: read a HYCOM hindcast and a Copernicus forecast, run one mission on them.

The vessels move in the hindcast (the truth, HYCOM GOMu0.04 files) while the HJ planner
plans on the forecast (Copernicus Marine GLOBAL_ANALYSISFORECAST_PHY_001_024 files): the
paper's FC-HC setting, here with a single forecast issue. Both files are read with
``safeswarm.ocean.open_hycom`` / ``open_copernicus`` into lon/lat Datasets and projected
onto one local metric frame with ``GridField.from_dataset(ds, LocalFrame(lon0, lat0))``.

Without ``--hycom`` / ``--copernicus`` (no downloads here) the script first writes small
files in the two products' real encodings (int16 HYCOM with scale factor and fill value,
float32 Copernicus with its own time units) from the embedded synthetic Gulf of Mexico, and
then reads those. The first use of the synthetic Gulf builds a global land mask (about 15 s).

    python examples/real_data.py [--hycom FILE ...] [--copernicus FILE ...] [--out DIR]
                                 [--hours H] [--n-agents N]

The frame and the fleet are centred on the hindcast box; the target lies near the path of
a passive drifter in the forecast. Outputs (the
synthetic files, a plot) go to ``--out`` (default: a new temporary directory).
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np

import safeswarm as ss
from safeswarm.ocean import GridField, to_posix_seconds
from safeswarm.plotting import plot_trajectories, save_figure

CENTRE = (-89.5, 25.5)  # synthetic box centre [deg]: open water, currents of 0.2-0.6 m/s
HALF_WIDTH = 0.75  # [deg]: a 1.5 x 1.5 degree box
START = "2020-06-01T12:00"  # a forecast issue time (daily at 12:00 UTC)


def write_synthetic(out: Path, hours: float) -> tuple[Path, Path]:
    """A synthetic HYCOM hindcast and Copernicus forecast of the box, in their encodings."""
    world = ss.ocean.SyntheticGulf(seed=0)
    lon0, lat0 = CENTRE
    bounds = (lon0 - HALF_WIDTH, lon0 + HALF_WIDTH, lat0 - HALF_WIDTH, lat0 + HALF_WIDTH)
    start = np.datetime64(START)
    span = np.timedelta64(round(hours) + 2, "h")
    hycom = ss.ocean.to_hycom_netcdf(world.hindcast(bounds, start, start + span),
                                     out / "hycom_synthetic.nc")  # fmt: skip
    copernicus = ss.ocean.to_copernicus_netcdf(world.forecast(start, bounds, lead=span),
                                               out / "copernicus_synthetic.nc")  # fmt: skip
    return hycom, copernicus


def drift(field: ss.ocean.CurrentField, xy: np.ndarray, t0: float, duration: float) -> np.ndarray:
    """Path (K+1, 2) [m] of a passive drifter, dq/dt = v(t, q), forward Euler with 600 s steps;
    it stops where it would leave the field's domain."""
    dt = 600.0
    path = [np.asarray(xy, float)]
    for k in range(int(duration // dt)):
        step = path[-1] + dt * field.velocity(t0 + k * dt, path[-1][None])[0]
        if not field.domain.contains(step[None])[0]:
            break
        path.append(step)
    return np.array(path)


def make_mission(
    forecast: GridField, frame: ss.geo.LocalFrame, t0: float, hours: float, n_agents: int
) -> ss.Mission:
    """N vessels 4 km apart around the frame centre; the target disk (0.1 degree) 5 km to the
    side of where a passive drifter in the forecast is half-way through the mission."""
    duration = hours * 3600.0
    path = drift(forecast, np.zeros(2), t0, 0.5 * duration)
    cols = int(np.ceil(np.sqrt(n_agents)))
    lattice = 4000.0 * np.array([(i % cols, i // cols) for i in range(n_agents)], float)
    starts = lattice - lattice.mean(axis=0)
    shift = path[-1] - path[0]
    side = np.array([-shift[1], shift[0]]) / max(float(np.hypot(*shift)), 1.0)
    target = path[-1] + 5000.0 * side
    for what, xy in (("fleet", starts), ("target", target[None])):
        forecast.domain.check_positions(xy, f"mission {what} vs forecast data")
    return ss.Mission(t0=t0, starts=starts, target=(float(target[0]), float(target[1])),
                      target_radius=11_100.0, duration=duration, frame=frame,
                      name="real-data")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hycom", nargs="+", help="HYCOM hindcast file(s) (truth)")
    parser.add_argument("--copernicus", nargs="+", help="Copernicus forecast file(s) (planner)")
    parser.add_argument("--out", help="output directory (default: a new temporary directory)")
    parser.add_argument("--hours", type=float, default=36.0, help="mission length (default 36)")
    parser.add_argument("--n-agents", type=int, default=8, help="fleet size (default 8)")
    args = parser.parse_args()
    if (args.hycom is None) != (args.copernicus is None):
        parser.error("give both --hycom and --copernicus, or neither (synthetic files)")
    out = Path(args.out or tempfile.mkdtemp(prefix="safeswarm-real-data-"))
    out.mkdir(parents=True, exist_ok=True)
    if args.hycom is None:
        hycom_paths, copernicus_paths = write_synthetic(out, args.hours)
        print(f"wrote synthetic {hycom_paths.name} and {copernicus_paths.name} in {out}")
    else:
        hycom_paths, copernicus_paths = args.hycom, args.copernicus

    # read both products into canonical lon/lat Datasets (water_u, water_v on time, lat, lon)
    hycom = ss.ocean.open_hycom(hycom_paths)
    copernicus = ss.ocean.open_copernicus(copernicus_paths)
    # one metric frame at the centre of the hindcast box; both fields projected onto it
    lon, lat = hycom["lon"].values, hycom["lat"].values
    frame = ss.geo.LocalFrame(float(lon.mean()), float(lat.mean()))
    truth = GridField.from_dataset(hycom, frame)
    forecast = GridField.from_dataset(copernicus, frame)
    t0 = float(max(to_posix_seconds(ds["time"].values[:1])[0] for ds in (hycom, copernicus)))
    t1 = float(min(to_posix_seconds(ds["time"].values[-1:])[0] for ds in (hycom, copernicus)))
    hours = min(args.hours, (t1 - t0) / 3600.0 - 1.0)
    start = np.datetime64(round(t0), "s")
    print(f"hindcast {dict(hycom.sizes)}, forecast {dict(copernicus.sizes)}; frame at "
          f"({frame.lon0:.2f}, {frame.lat0:.2f}); {hours:g} h from {start} UTC")  # fmt: skip

    params = ss.SwarmParams()
    mission = make_mission(forecast, frame, t0, hours, args.n_agents)
    keys = ("collision", "disconnection", "ipm", "lambda2_min", "dmin_target",
            "reached_fraction", "mean_weight")  # fmt: skip
    print(f"{'filter':<12}" + "".join(f"{k:>17}" for k in keys))
    for safety in (ss.filters.Passthrough(), ss.filters.LISIC(params)):
        planner = ss.hjr.HJPlanner(
            forecast, u_max=params.u_max, settings=ss.hjr.HJSettings(dx=4000.0), margin=30_000.0
        )
        traj = ss.simulate(mission, truth=truth, policy=planner, safety=safety, params=params,
                           forecast=forecast)  # fmt: skip
        m = ss.metrics.evaluate(traj, params)
        print(f"{safety.name:<12}" + "".join(f"{float(m[k]):>17.4g}" for k in keys))
    png = save_figure(plot_trajectories(traj, truth), out / "real_data.png")
    print(f"wrote {png}")


if __name__ == "__main__":
    main()
