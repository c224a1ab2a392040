"""The commands of one mission or one set of missions: demo, replay and missions.

``safeswarm demo [--out DIR] [--filter NAME] [--animate]``: 30 vessels in a time-varying
double gyre, each steering straight at the target behind a safety layer (default: none);
prints the paper's metrics and writes the trajectory (NetCDF), a figure (PNG) and, with
``--animate``, an animation (GIF, and MP4 where ffmpeg exists) beside the passthrough's.

``safeswarm replay RUN --mission K [--setting S] [--filters a,b] [--out DIR]``: the
animation (:mod:`safeswarm.viz.animation`) of one mission of a run directory, from its saved
trajectories or a replay of the mission.

``safeswarm missions``: sample missions in the synthetic Gulf.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from tqdm import tqdm

from safeswarm.cli._args import _at_least, _greater_than, _json_file
from safeswarm.config import SimSettings, SwarmParams
from safeswarm.evaluation.metrics import UNITS, evaluate
from safeswarm.experiment import Run, StudyError, build_world, replay
from safeswarm.experiment.sampling import MissionSampler, SamplingSettings
from safeswarm.filters import FILTERS, build
from safeswarm.missions import demo_mission, save_missions
from safeswarm.ocean import CurrentField, DoubleGyre
from safeswarm.ocean.synthetic import SyntheticGulf
from safeswarm.policies import StraightToTarget
from safeswarm.sim import simulate
from safeswarm.trajectory import write_trajectory
from safeswarm.viz import plot_missions, plot_trajectories, save_figure
from safeswarm.viz.animation import animate_missions

#: Metrics printed in another unit than the SI one they are computed in: key -> (unit, scale).
_SHOWN = {"duration": ("h", 1 / 3600), "mean_time_to_target": ("h", 1 / 3600),
          "dmin_target": ("km", 1e-3)}  # fmt: skip


def _format_metrics(metrics: dict) -> str:
    """One line a metric: its value in its unit (hours and km where they read better)."""
    width = max(len(k) for k in metrics)
    lines = []
    for key, value in metrics.items():
        unit = UNITS.get(key, "")
        if key in _SHOWN and isinstance(value, int | float) and not isinstance(value, bool):
            unit, scale = _SHOWN[key]
            value = float(value) * scale
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        lines.append(f"  {key:<{width}}  {text} {unit}".rstrip())
    return "\n".join(lines)


def _cmd_demo(args: argparse.Namespace) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    params = SwarmParams()
    field = DoubleGyre()
    mission = demo_mission(args.n_agents, args.hours)
    start = time.perf_counter()
    safety = build(args.filter, params)
    # predictive filters (cbf, mpc) see the analytic field itself as their forecast
    traj = simulate(
        mission,
        field,
        StraightToTarget(params.u_max),
        safety,
        params,
        SimSettings(),
        forecast=field,
    )
    elapsed = time.perf_counter() - start
    metrics = evaluate(traj, params)
    print(
        f"safeswarm demo: {mission.n_agents} vessels, {args.hours:g} h in a double gyre "
        f"(|v| up to {2 * field.u0 * (1 + 2 * field.epsilon):.2f} m/s), straight-to-target, "
        f"safety filter {safety.name}; simulated in {elapsed:.2f} s"
    )
    print(_format_metrics(metrics))
    nc = out / "demo_trajectory.nc"
    write_trajectory(traj, nc)
    png = save_figure(plot_trajectories(traj, field), out / "demo_trajectories.png")
    print(f"wrote {nc}\nwrote {png}")
    if args.animate:  # beside the passthrough (B) on the same mission
        trajs = {safety.name: traj}
        if safety.name != "passthrough":
            policy, passthrough = StraightToTarget(params.u_max), build("passthrough", params)
            b = simulate(mission, field, policy, passthrough, params, SimSettings(), forecast=field)
            trajs = {"passthrough": b, **trajs}
        _write_animation(trajs, field, out / "demo.gif", args)
    return 0


def _write_animation(
    trajs: dict, field: CurrentField, path: Path, args: argparse.Namespace
) -> None:
    """Write the animation of ``trajs`` (``args.frames``, ``args.fps``) with a progress bar."""
    start = time.perf_counter()
    with tqdm(unit="frame", desc="writing frames", file=sys.stderr) as bar:

        def progress(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)

        paths = animate_missions(trajs, field, path, frames=args.frames, fps=args.fps,
                                 progress=progress)  # fmt: skip
    sizes = ", ".join(f"{p} ({p.stat().st_size / 1e6:.1f} MB)" for p in paths)
    print(f"wrote {sizes} in {time.perf_counter() - start:.1f} s")


def _mission_trajectories(args: argparse.Namespace) -> tuple[dict, CurrentField]:
    """The run's saved trajectories of ``--mission`` in ``--setting``, else a replay of it.

    The trajectories behind ``--filters`` and the truth field; when they were not saved, a replay of
    the mission.
    """
    run = Run.open(args.run)
    spec, keys = run.spec, [k.strip() for k in args.filters.split(",")]
    known = [f.key for f in spec.filters]
    if unknown := [k for k in keys if k not in known]:
        raise StudyError(f"filters {unknown} are not in the study; known: {','.join(known)}")
    if args.setting not in spec.settings:
        raise StudyError(f"setting {args.setting!r} is not in the study; known: "
                         f"{','.join(spec.settings)}")  # fmt: skip
    if not 0 <= args.mission < run.n_missions:
        raise StudyError(f"mission {args.mission} is not in the study (0..{run.n_missions - 1})")
    saved = {k: run.trajectory(args.mission, args.setting, k) for k in keys}
    if all(traj is not None for traj in saved.values()):
        mission = run.missions[args.mission]
        return saved, build_world(spec).truth(mission, spec.pool_index(args.mission), spec.seed)
    print(f"{args.prog}: replaying mission {args.mission} ({args.setting}) behind "
          f"{', '.join(keys)} ...", file=sys.stderr)  # fmt: skip
    return replay(run, args.mission, args.setting, keys)


def _cmd_replay(args: argparse.Namespace) -> int:
    trajs, truth = _mission_trajectories(args)
    _write_animation(trajs, truth, Path(args.out) / f"mission{args.mission}_{args.setting}.gif",
                     args)  # fmt: skip
    return 0


def _cmd_missions(args: argparse.Namespace) -> int:
    out: Path = args.out
    sampler = MissionSampler(SyntheticGulf(seed=args.world_seed),
                             settings=SamplingSettings(n_agents=args.n_agents))  # fmt: skip
    with tqdm(total=args.n, unit="mission", desc="missions", file=sys.stderr) as bar:
        missions = sampler.sample(args.n, args.seed, tube_dir=args.tubes,
                                  progress=lambda i: bar.update())  # fmt: skip
    save_missions(missions, out)
    png = save_figure(plot_missions(missions), out.with_suffix(".png"))
    print(f"wrote {len(missions)} missions to {out}\nwrote {png}")
    return 0


def _add_demo(parser: argparse.ArgumentParser) -> None:
    add = parser.add_argument
    add("--out", default="demo_out", help="output directory (default: demo_out)")
    add("--n-agents", type=_at_least(2), default=30, help="fleet size (default 30)")
    add("--hours", type=_greater_than(0.0), default=144.0, help="mission length (default 144)")
    add("--filter", choices=sorted(FILTERS), default="passthrough",
        help="safety layer (default: passthrough, i.e. none)")  # fmt: skip
    add("--animate", action="store_true",
        help="also write demo.gif (and .mp4 with ffmpeg) beside the passthrough")  # fmt: skip
    _add_animation_arguments(parser)
    parser.set_defaults(func=_cmd_demo)


def _add_animation_arguments(parser: argparse.ArgumentParser) -> None:
    add = parser.add_argument
    add("--frames", type=_at_least(1), default=120, help="animation frames at most (default 120)")
    add("--fps", type=_at_least(1), default=10, help="animation frames per second (default 10)")


def _add_replay(parser: argparse.ArgumentParser) -> None:
    add = parser.add_argument
    add("run", help="run directory (of safeswarm compare)")
    add("--mission", type=int, required=True, metavar="K", help="mission index")
    add("--setting", default="hc-hc", help="forecast setting (default hc-hc)")
    add("--filters", default="passthrough,lisic",
        help="comma-separated filters, one panel each (default: passthrough,lisic)")  # fmt: skip
    _add_animation_arguments(parser)
    add("--out", default="replay_out",
        help="output directory of mission<K>_<setting>.gif (default: replay_out)")  # fmt: skip
    parser.set_defaults(func=_cmd_replay)


def _add_missions(parser: argparse.ArgumentParser) -> None:
    add = parser.add_argument
    add("--n", type=_at_least(1), default=100, help="number of missions (default 100)")
    add("--seed", type=int, default=0, help="sampling seed (default 0)")
    add("--world-seed", type=int, default=0, help="synthetic Gulf seed (default 0)")
    add("--n-agents", type=_at_least(1), default=30, help="fleet size (default 30)")
    add("--out", type=_json_file, default="missions.json",
        help="missions file (JSON) and map (.png)")  # fmt: skip
    add("--tubes", help="directory to cache each mission's hindcast value function")
    parser.set_defaults(func=_cmd_missions)
