"""The ``safeswarm`` command.

``safeswarm demo [--out DIR] [--filter NAME]``: 30 vessels in a time-varying double gyre,
each steering straight at the target behind a safety layer (default: none); prints the
paper's metrics and writes the trajectory (NetCDF) and a figure (PNG).

``safeswarm compare [--spec FILE] [--n-missions M] [--filters a,b] [--out DIR] ...``: the
safety-filter comparison on many missions (resumable, all cores or Dask); prints the
paper's table per setting and filter and writes DIR/results.parquet.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from safeswarm.config import SimSettings, SwarmParams
from safeswarm.experiment import (
    FilterSpec,
    StudyError,
    StudySpec,
    WorldSpec,
    format_summary,
    load_spec,
    make_executor,
    run_study,
    summary_table,
)
from safeswarm.experiment.sampling import MissionSampler, SamplingSettings
from safeswarm.filters import FILTERS, Passthrough
from safeswarm.metrics import UNITS, evaluate
from safeswarm.missions import demo_mission, save_missions
from safeswarm.ocean import DoubleGyre
from safeswarm.ocean.synthetic import SyntheticGulf
from safeswarm.plotting import plot_missions, plot_trajectories, save_figure
from safeswarm.policies import StraightToTarget
from safeswarm.sim import simulate

__all__ = ["main"]


def _format_metrics(metrics: dict) -> str:
    width = max(len(k) for k in metrics)
    lines = []
    for key, value in metrics.items():
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        lines.append(f"  {key:<{width}}  {text} {UNITS.get(key, '')}".rstrip())
    return "\n".join(lines)


def _cmd_demo(args: argparse.Namespace) -> int:
    if args.n_agents < 2:
        raise SystemExit("demo: --n-agents must be at least 2")
    if args.hours <= 0:
        raise SystemExit("demo: --hours must be positive")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    params = SwarmParams()
    field = DoubleGyre()
    mission = demo_mission(args.n_agents, args.hours)
    start = time.perf_counter()
    safety = Passthrough() if args.filter == "passthrough" else FILTERS[args.filter](params)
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
    traj.to_netcdf(nc)
    png = save_figure(plot_trajectories(traj, field), out / "demo_trajectories.png")
    print(f"wrote {nc}\nwrote {png}")
    return 0


def _compare_spec(args: argparse.Namespace) -> StudySpec:
    """The study of ``compare``: the ``--spec`` TOML (or the defaults), then the flags given."""
    if args.spec:
        spec = load_spec(args.spec)
    else:  # the quick default study: the synthetic Gulf, both settings, 20 missions of 48 h,
        # every filter but the MPC filter, whose 25-90 ms per step would take most of the
        # time (add it with --filters ...,mpc)
        quick = tuple(FilterSpec(name) for name in FILTERS if name != "mpc")
        spec = StudySpec(world=WorldSpec("gulf"), n_missions=20, hours=48.0, filters=quick)
    changes: dict = {}
    if args.world is not None and args.world != spec.world.name:
        changes["world"] = WorldSpec(args.world)
    if args.filters is not None:
        known = {f.key: f for f in spec.filters}
        names = [n.strip() for n in args.filters.split(",") if n.strip()]
        changes["filters"] = tuple(known.get(n, FilterSpec(n)) for n in names)
    if args.settings is not None:
        changes["settings"] = tuple(s.strip() for s in args.settings.split(",") if s.strip())
    if args.missions is not None:
        changes["missions_file"] = args.missions
    flags = {"n_missions": args.n_missions, "seed": args.seed, "hours": args.hours,
             "n_agents": args.n_agents}  # fmt: skip
    changes.update({k: v for k, v in flags.items() if v is not None})
    if args.save_trajectories:
        changes["save_trajectories"] = True
    return dataclasses.replace(spec, **changes)


def _cmd_compare(args: argparse.Namespace) -> int:
    if args.workers is not None and args.workers < 1:
        raise SystemExit(f"compare: --workers must be at least 1, got {args.workers}")
    try:
        spec = _compare_spec(args)
        results = run_study(spec, args.out, executor=make_executor(args.workers, args.dask))
    except StudyError as err:
        raise SystemExit(f"compare: {err}") from None
    n = results["mission"].nunique()
    print(f"safeswarm compare: {n} missions in world {spec.world.name}; results in "
          f"{Path(args.out) / 'results.parquet'}")  # fmt: skip
    print(format_summary(summary_table(results)), end="")
    return 0


def _cmd_missions(args: argparse.Namespace) -> int:
    if args.n < 1:
        raise SystemExit(f"missions: --n must be at least 1, got {args.n}")
    out = Path(args.out)
    if out.suffix != ".json":
        raise SystemExit(f"missions: --out must end in .json (saved as JSON), got {out}")
    sampler = MissionSampler(SyntheticGulf(seed=args.world_seed),
                             settings=SamplingSettings(n_agents=args.n_agents))  # fmt: skip
    with tqdm(total=args.n, unit="mission", desc="missions", file=sys.stderr) as bar:
        missions = sampler.sample(args.n, args.seed, tube_dir=args.tubes,
                                  progress=lambda i: bar.update())  # fmt: skip
    save_missions(missions, out)
    png = save_figure(plot_missions(missions), out.with_suffix(".png"))
    print(f"wrote {len(missions)} missions to {out}\nwrote {png}")
    return 0


def _add_missions(sub: argparse._SubParsersAction) -> None:
    cmd = sub.add_parser("missions", help="sample missions in the synthetic Gulf (paper Sec. VI)")
    cmd.add_argument("--n", type=int, default=100, help="number of missions (default 100)")
    cmd.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    cmd.add_argument("--world-seed", type=int, default=0, help="synthetic Gulf seed (default 0)")
    cmd.add_argument("--n-agents", type=int, default=30, help="fleet size (default 30)")
    cmd.add_argument("--out", default="missions.json", help="missions file (JSON) and map (.png)")
    cmd.add_argument("--tubes", help="directory to cache each mission's hindcast value function")
    cmd.set_defaults(func=_cmd_missions)


def _add_compare(sub: argparse._SubParsersAction) -> None:
    cmp = sub.add_parser(
        "compare", help="safety-filter comparison on many missions: the paper's table"
    )
    add = cmp.add_argument
    add("--spec", help="study spec (TOML); the flags below override it")
    add("--world", help="world: gulf (default) or double-gyre")
    add("--n-missions", type=int, help="number of missions (default 20, or all of --missions)")
    add("--missions", help="missions file (JSON list of missions, e.g. a run's missions.json)")
    add(
        "--filters", help=f"comma-separated filters from {','.join(FILTERS)} (default: all but mpc)"
    )
    add("--settings", help="comma-separated settings (default: hc-hc,fc-hc)")
    add("--seed", type=int, help="root seed (default 0)")
    add("--hours", type=float, help="mission length of sampled missions (default 48)")
    add("--n-agents", type=int, help="fleet size of sampled missions (default 30)")
    add("--out", default="compare_out", help="run directory (default: compare_out)")
    add("--workers", type=int, help="worker processes (default: all cores; 1: serial)")
    add("--dask", metavar="ADDRESS", help="run on a Dask scheduler, or 'local' for a LocalCluster")
    add("--save-trajectories", action="store_true", help="write every trajectory as NetCDF")
    cmp.set_defaults(func=_cmd_compare)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="safeswarm", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="30 vessels in a double gyre: metrics, NetCDF and PNG")
    demo.add_argument("--out", default="demo_out", help="output directory (default: demo_out)")
    demo.add_argument("--n-agents", type=int, default=30, help="fleet size (default 30)")
    demo.add_argument("--hours", type=float, default=144.0, help="mission length (default 144)")
    demo.add_argument(
        "--filter",
        choices=sorted(FILTERS),
        default="passthrough",
        help="safety layer (default: passthrough, i.e. none)",
    )
    demo.set_defaults(func=_cmd_demo)
    _add_compare(sub)
    _add_missions(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``safeswarm`` console script."""
    args = _parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
