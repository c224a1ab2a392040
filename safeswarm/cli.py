"""safeswarm: compare safety filters for fleets of vessels that ride ocean currents.

``safeswarm demo [--out DIR] [--filter NAME] [--animate]``: 30 vessels in a time-varying
double gyre, each steering straight at the target behind a safety layer (default: none);
prints the paper's metrics and writes the trajectory (NetCDF), a figure (PNG) and, with
``--animate``, an animation (GIF, and MP4 where ffmpeg exists) beside the passthrough's.

``safeswarm replay RUN --mission K [--setting S] [--filters a,b] [--out DIR]``: the
animation (:mod:`safeswarm.animation`) of one mission of a run directory, from its saved
trajectories or a replay of the mission.

``safeswarm compare [--spec FILE] [--n-missions M] [--filters a,b] [--out DIR] ...``: the
safety-filter comparison on many missions (resumable, all cores or Dask); prints the
paper's table per setting and filter and writes the run directory DIR.

``safeswarm missions``: sample missions in the synthetic Gulf. ``safeswarm analyse RUN
--out DIR`` (:mod:`analysis.cli`): statistics, tables, figures and report of a run.
``safeswarm sweep OUT --filter F --param NAME=V1,V2`` (:mod:`analysis.sweep`): a parameter
sweep of one filter and its Pareto fronts. ``python -m analysis`` and ``python -m
analysis.sweep`` run the last two under their module names (:func:`module_main`).

``safeswarm fetch hycom|copernicus --box LON0 LON1 LAT0 LAT1 --start ISO --end ISO --out
DIR`` (:mod:`safeswarm.ocean.fetch`): download HYCOM (OPeNDAP) or Copernicus Marine (its
toolbox) currents into files that the readers and the file world read; needs network access.

Every user error of every command (:data:`USER_ERRORS` and bad command lines) ends it in
:func:`main` with a one-line message ``safeswarm COMMAND: ...`` on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

import numpy as np
from tqdm import tqdm

import analysis.cli
import analysis.diagnose
import analysis.sweep
from analysis.stats import AnalysisError
from safeswarm.animation import animate_missions
from safeswarm.config import SimSettings, SwarmParams
from safeswarm.experiment import (
    FilterSpec,
    Run,
    StudyError,
    StudySpec,
    WorldSpec,
    build_world,
    format_summary,
    load_spec,
    make_executor,
    replay,
    run_study,
    summary,
)
from safeswarm.experiment.sampling import MissionSampler, SamplingSettings
from safeswarm.experiment.spec import freeze_params
from safeswarm.filters import FILTERS, build
from safeswarm.metrics import UNITS, evaluate
from safeswarm.missions import demo_mission, save_missions
from safeswarm.ocean import CurrentField, DoubleGyre, OceanDataError
from safeswarm.ocean.fetch import (
    COPERNICUS_VARIABLES,
    DEFAULT_DATASET_ID,
    HYCOM_URLS,
    FetchError,
    FetchRequest,
    Span,
    fetch_copernicus,
    fetch_hycom,
    parse_time,
)
from safeswarm.ocean.synthetic import SyntheticGulf
from safeswarm.plotting import plot_missions, plot_trajectories, save_figure
from safeswarm.policies import StraightToTarget
from safeswarm.sim import simulate
from safeswarm.trajectory import write_trajectory

__all__ = ["MODULES", "USER_ERRORS", "UsageError", "main", "module_main"]

#: The errors a user causes (bad spec, run directory, analysis option, data file): a
#: command ends with their message on one line and exit status 2.
USER_ERRORS: tuple[type[Exception], ...] = (StudyError, AnalysisError, OceanDataError, FetchError)
#: Names of the commands that also run as ``python -m`` modules.
MODULES: dict[str, str] = {
    "analyse": "python -m analysis",
    "sweep": "python -m analysis.sweep",
    "diagnose": "python -m analysis.diagnose",
}


class UsageError(Exception):
    """A bad command line: unknown command or option, a missing or malformed value.

    Parameters
    ----------
    prog : str
        The (sub)command whose options are wrong, e.g. "safeswarm compare".
    message : str
        What is wrong.
    """

    def __init__(self, prog: str, message: str) -> None:
        super().__init__(message)
        self.prog = prog


class _Parser(argparse.ArgumentParser):
    """An argument parser that raises :class:`UsageError` instead of printing usage."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(self.prog, f"{message} (see {self.prog} --help)")


def _at_least(lowest: int) -> Callable[[str], int]:
    """An argparse type: an integer >= ``lowest``."""

    def integer(text: str) -> int:
        value = int(text)
        if value < lowest:
            raise argparse.ArgumentTypeError(f"must be at least {lowest}, got {value}")
        return value

    return integer


def _greater_than(bound: float) -> Callable[[str], float]:
    """An argparse type: a finite number > ``bound``."""

    def number(text: str) -> float:
        value = float(text)
        if not bound < value < float("inf"):
            raise argparse.ArgumentTypeError(f"must be a finite number > {bound:g}, got {text}")
        return value

    return number


def _json_file(text: str) -> Path:
    """An argparse type: a path ending in .json."""
    if not text.endswith(".json"):
        raise argparse.ArgumentTypeError(f"must end in .json (saved as JSON), got {text}")
    return Path(text)


def _format_metrics(metrics: dict) -> str:
    width = max(len(k) for k in metrics)
    lines = []
    for key, value in metrics.items():
        text = f"{value:.6g}" if isinstance(value, float) else str(value)
        lines.append(f"  {key:<{width}}  {text} {UNITS.get(key, '')}".rstrip())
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
    """The run's saved trajectories of ``--mission`` in ``--setting`` behind ``--filters``
    and the truth field, else (not saved) a replay of the mission."""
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
        return saved, build_world(spec).truth(mission, args.mission, spec.seed)
    print(f"{args.prog}: replaying mission {args.mission} ({args.setting}) behind "
          f"{', '.join(keys)} ...", file=sys.stderr)  # fmt: skip
    return replay(run, args.mission, args.setting, keys)


def _cmd_replay(args: argparse.Namespace) -> int:
    trajs, truth = _mission_trajectories(args)
    _write_animation(trajs, truth, Path(args.out) / f"mission{args.mission}_{args.setting}.gif",
                     args)  # fmt: skip
    return 0


def _compare_spec(args: argparse.Namespace) -> StudySpec:
    """The study of ``compare``: the ``--spec`` TOML (or the defaults), then the flags given."""
    if args.spec:
        spec = load_spec(args.spec)
    else:  # the quick default study: the synthetic Gulf, both settings, 20 missions of 48 h
        # (sampled; with --missions FILE all of the file's), every filter but the MPC filter,
        # whose 25-90 ms per step would take most of the time (add it with --filters ...,mpc)
        quick = tuple(FilterSpec(name) for name in FILTERS if name != "mpc")
        n_quick = None if args.missions is not None else 20
        spec = StudySpec(world=WorldSpec("gulf"), n_missions=n_quick, hours=48.0, filters=quick)
    changes: dict = {}
    if args.world is not None and args.world != spec.world.name:
        changes["world"] = WorldSpec(args.world)
    files = _file_world(args, changes.get("world", spec.world))
    if files is not None:
        changes["world"] = files
    if args.filters is not None:
        known = {f.key: f for f in spec.filters}
        names = [n.strip() for n in args.filters.split(",") if n.strip()]
        changes["filters"] = tuple(known.get(n, FilterSpec.parse(n)) for n in names)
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
    """Run the study, print its table; exit status 1 if every run of it failed."""
    import warnings

    from safeswarm.experiment.store import DamagedPartWarning

    spec = _compare_spec(args)
    show = warnings.showwarning

    def warn(message: Warning | str, category: type[Warning], *rest: object) -> None:
        if issubclass(category, DamagedPartWarning):  # one line, as errors are
            print(f"{args.prog}: warning: {message}", file=sys.stderr)
        else:
            show(message, category, *rest)

    with warnings.catch_warnings():
        warnings.simplefilter("always", DamagedPartWarning)
        warnings.showwarning = warn
        results = run_study(spec, args.out, executor=make_executor(args.workers, args.dask))
    n = results["mission"].nunique()
    print(f"safeswarm compare: {n} missions in world {spec.world.name}; run directory "
          f"{args.out}")  # fmt: skip
    print(_what_the_table_shows(spec, n))
    print(format_summary(summary(results)), end="")
    failed = results["error"] != ""
    if len(results) and failed.all():  # nothing to compare: say so in the exit status
        lines = str(results["error"].iloc[0]).splitlines() or [""]
        more = f" and {len(lines) - 1} more lines" if len(lines) > 1 else ""
        print(f"{args.prog}: every run of the study failed ({len(results)} of {len(results)}); "
              f"see the error column of {Path(args.out) / 'results.parquet'} "
              f"(first: {lines[0]}{more})", file=sys.stderr)  # fmt: skip
        return 1
    return 0


def _what_the_table_shows(spec: StudySpec, n: int) -> str:
    """One line above compare's table: what was run and how to read each column."""
    return (
        f"{n} missions of {spec.n_agents} vessels, {spec.hours:g} h each; per setting and "
        "filter: % of missions with a collision (pair < R_coll) or a disconnection (the "
        f"{spec.swarm.r_com / 1000:g} km graph split), mean isolated vessels (IPM), mean "
        "lambda2 min, the fleet centroid's closest approach to the target, % of vessels "
        "that reached it, interference |u - u_perf| / u_max, filter failures and time per "
        "step (lower is better except lambda2 and reached)"
    )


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


def _cmd_sweep(args: argparse.Namespace) -> int:
    return analysis.sweep.run_command(args, make_executor(args.workers, args.dask))


def _add_executor_arguments(parser: argparse.ArgumentParser) -> None:
    add = parser.add_argument
    add("--workers", type=_at_least(1), help="worker processes (default: all cores; 1: serial)")
    add("--dask", metavar="ADDRESS", help="run on a Dask scheduler, or 'local' for a LocalCluster")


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
    add("--out", default="replay_out",
        help="output directory of mission<K>_<setting>.gif (default: replay_out)")  # fmt: skip
    _add_animation_arguments(parser)
    parser.set_defaults(func=_cmd_replay)


def _add_compare(parser: argparse.ArgumentParser) -> None:
    add = parser.add_argument
    add("--spec", help="study spec (TOML); the flags below override it")
    add("--world", help="world: gulf (default), double-gyre or files")
    add("--n-missions", type=int,
        help="number of missions: sampled ones (default 20), or the first ones of --missions "
             "(default: all of the file)")  # fmt: skip
    add("--missions", help="missions file (JSON list of missions, e.g. a run's missions.json); "
                           "runs all of its missions unless --n-missions is given")  # fmt: skip
    add(
        "--filters",
        help=f"comma-separated filters from {','.join(FILTERS)} or classes by "
        "import path, module.path:ClassName (default: all but mpc)",
    )
    add("--settings", help="comma-separated settings (default: hc-hc,fc-hc)")
    add("--seed", type=int, help="root seed (default 0)")
    add("--hours", type=float, help="mission length of sampled missions (default 48)")
    add("--n-agents", type=int, help="fleet size of sampled missions (default 30)")
    add("--out", default="compare_out", help="run directory (default: compare_out)")
    _add_executor_arguments(parser)
    add("--save-trajectories", action="store_true", help="write every trajectory as NetCDF")
    files = parser.add_argument_group(
        "ocean files (world files; each flag sets that [world] key of the spec)"
    ).add_argument
    files("--hindcast", nargs="+", metavar="GLOB", help="hindcast files: the truth")
    files("--forecasts", nargs="+", metavar="GLOB",
          help="forecast files (fc-hc) stating their issue (forecast_reference_time)")  # fmt: skip
    files("--box", nargs=4, type=float, metavar=("LON0", "LON1", "LAT0", "LAT1"),
          help="sampling box [deg], e.g. --box -90 -87 24 26 (default: all the files)")  # fmt: skip
    files("--window", type=_window, metavar="START,END",
          help="time window of the missions, ISO 8601 UTC (default: the hindcast's)")  # fmt: skip
    files("--missing-forecast", choices=("error", "previous"),
          help="a day without forecast: an error row (default) or the previous issue")  # fmt: skip
    parser.set_defaults(func=_cmd_compare)


def _window(text: str) -> tuple[str, str]:
    """An argparse type: START,END as ISO 8601 times."""
    parts = [v.strip() for v in text.split(",")]
    try:
        if len(parts) != 2 or any(np.isnat(np.datetime64(v, "s")) for v in parts):
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected START,END (ISO 8601), got {text}") from None
    return parts[0], parts[1]


def _file_world(args: argparse.Namespace, world: WorldSpec) -> WorldSpec | None:
    """The world of the ocean-file flags: the spec's files world with the flags' keys set,
    None without such flags; a UsageError if they are given for another world."""
    keys = {"hindcast": args.hindcast, "forecasts": args.forecasts, "sampling_box": args.box,
            "missing_forecast": args.missing_forecast}  # fmt: skip
    if args.window is not None:
        keys["start"], keys["end"] = args.window
    given = {k: list(v) if isinstance(v, list | tuple) else v for k, v in keys.items()
             if v is not None}  # fmt: skip
    if not given:
        return None
    if args.world not in (None, "files"):
        raise UsageError(args.prog, f"--hindcast, --forecasts, --box, --window and "
                         f"--missing-forecast are for --world files, not {args.world}")  # fmt: skip
    base = world.kwargs if world.name == "files" else {}
    return WorldSpec("files", freeze_params({**base, **given}, "world"))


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


def _add_analyse(parser: argparse.ArgumentParser) -> None:
    analysis.cli.add_arguments(parser)
    parser.set_defaults(func=analysis.cli.run_command)


def _add_diagnose(parser: argparse.ArgumentParser) -> None:
    analysis.diagnose.add_arguments(parser)
    parser.set_defaults(func=analysis.diagnose.run_command)


def _add_sweep(parser: argparse.ArgumentParser) -> None:
    analysis.sweep.add_arguments(parser)
    _add_executor_arguments(parser)
    parser.set_defaults(func=_cmd_sweep)


def _fetch_request(args: argparse.Namespace) -> FetchRequest:
    """The request of ``fetch hycom`` / ``fetch copernicus`` from their common flags."""
    return FetchRequest(
        box=tuple(args.box),
        start=parse_time(args.start, "--start"),
        end=parse_time(args.end, "--end"),
        depth=args.depth,
        span=np.timedelta64(args.span_hours, "h"),
    )


def _fetch_progress(desc: str) -> Callable[[Sequence[Span]], tqdm]:
    return lambda spans: tqdm(spans, unit="file", desc=desc, file=sys.stderr)


def _fetched(prog: str, paths: list[Path], out: str) -> int:
    where = f" ({paths[0].name} .. {paths[-1].name})" if paths else ""
    print(f"{prog}: wrote {len(paths)} files to {out}{where}")
    return 0


def _cmd_fetch_hycom(args: argparse.Namespace) -> int:
    request = _fetch_request(args)
    paths = fetch_hycom(request, args.out, urls=tuple(args.url),
                        progress=_fetch_progress("hycom"))  # fmt: skip
    return _fetched(args.prog, paths, args.out)


def _cmd_fetch_copernicus(args: argparse.Namespace) -> int:
    request = _fetch_request(args)
    variables = None
    if args.variables is not None:
        names = tuple(n.strip() for n in args.variables.split(","))
        if len(names) != 2 or not all(names):
            raise FetchError(f"--variables: need two names U,V, got {args.variables!r}")
        variables = names
    issued = None if args.issued is None else parse_time(args.issued, "--issued")
    paths = fetch_copernicus(request, args.out, dataset_id=args.dataset_id, variables=variables,
                             issued=issued, progress=_fetch_progress("copernicus"))  # fmt: skip
    return _fetched(args.prog, paths, args.out)


def _add_fetch_window(parser: argparse.ArgumentParser) -> None:
    """The flags both sources share: box, window, output, depth and file span."""
    add = parser.add_argument
    add("--box", nargs=4, type=float, required=True, metavar=("LON0", "LON1", "LAT0", "LAT1"),
        help="lon/lat box [deg]: lon in -180..360 (either convention), lat in -90..90")  # fmt: skip
    add("--start", required=True, metavar="ISO", help="window start (UTC), e.g. 2022-04-01T00:00")
    add("--end", required=True, metavar="ISO", help="window end (UTC), not before the start")
    add("--out", required=True, metavar="DIR", help="directory of the files (made if missing)")
    add("--depth", type=float, metavar="M",
        help="depth [m]: the nearest level is fetched (default: the surface)")  # fmt: skip
    add("--span-hours", type=_at_least(1), default=24, metavar="H",
        help="hours of data per file, aligned on multiples since 1970 (default 24: one per "
             "UTC day)")  # fmt: skip


def _add_fetch(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="source", required=True, metavar="SOURCE")
    line = "HYCOM through its OPeNDAP server: HYCOM-layout files (open_hycom)"
    hycom = sub.add_parser("hycom", help=line, description=f"{line}; needs network access.")
    _add_fetch_window(hycom)
    hycom.add_argument(
        "--url",
        nargs="+",
        default=list(HYCOM_URLS),
        metavar="URL",
        help="OPeNDAP URL(s) holding water_u and water_v, one for both or one each "
        f"(default: {' '.join(HYCOM_URLS)}, GOMu0.04 expt_90.1m000)",
    )
    hycom.set_defaults(func=_cmd_fetch_hycom, prog=hycom.prog)
    line = ("Copernicus Marine through the copernicusmarine toolbox: Copernicus-layout files "
            "(open_copernicus, open_currents)")  # fmt: skip
    copernicus = sub.add_parser(
        "copernicus", help=line,
        description=f"{line}; needs network access and an account: the toolbox reads "
                    "COPERNICUSMARINE_SERVICE_USERNAME/PASSWORD or the file `copernicusmarine "
                    "login` writes.")  # fmt: skip
    _add_fetch_window(copernicus)
    add = copernicus.add_argument
    add(
        "--dataset-id",
        default=DEFAULT_DATASET_ID,
        metavar="ID",
        help=f"dataset (default {DEFAULT_DATASET_ID}); known: {', '.join(COPERNICUS_VARIABLES)}",
    )
    add(
        "--variables",
        metavar="U,V",
        help="its eastward,northward current variables (default: those of a known dataset)",
    )
    add("--issued", metavar="ISO",
        help="the forecast's issue time (UTC), written as forecast_reference_time")  # fmt: skip
    copernicus.set_defaults(func=_cmd_fetch_copernicus, prog=copernicus.prog)


#: The commands: name -> (one-line summary, the function that adds its options and runner).
_COMMANDS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None]]] = {
    "demo": ("30 vessels in a double gyre: metrics, NetCDF, PNG and an animation", _add_demo),
    "replay": ("animation of one mission of a run: the fleet over the currents", _add_replay),
    "compare": ("safety-filter comparison on many missions: the paper's table", _add_compare),
    "missions": ("sample missions in the synthetic Gulf (paper Sec. VI)", _add_missions),
    "analyse": (
        "statistics, Table I beside the paper's, figures and report of a run",
        _add_analyse,
    ),
    "sweep": ("parameter sweep of one safety filter and its Pareto fronts", _add_sweep),
    "diagnose": (
        "why a run's Table I cells differ from the paper's: metric ingredients, collisions, "
        "forecast error",
        _add_diagnose,
    ),
    "fetch": ("download HYCOM or Copernicus Marine currents into NetCDF files", _add_fetch),
}


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="safeswarm", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (line, add_command) in _COMMANDS.items():
        command = sub.add_parser(name, help=line, description=line)
        add_command(command)
        command.set_defaults(prog=command.prog)
    return parser


def _report(prog: str, err: Exception) -> int:
    print(f"{prog}: {' '.join(str(err).splitlines())}", file=sys.stderr)
    return 2


def _execute(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> int:
    """Parse ``argv`` (default: ``sys.argv[1:]``) and run the chosen command.

    The command gets the parsed options and ``command_line``, the command as typed. A bad
    command line (:class:`UsageError`) or a user error (:data:`USER_ERRORS`) ends it with
    the one-line message ``PROG: message`` on stderr and exit status 2; other exceptions are
    bugs and keep their traceback.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = parser.parse_args(argv)
    except UsageError as err:
        return _report(err.prog, err)
    args.command_line = shlex.join([*parser.prog.split(), *argv])
    try:
        return args.func(args)
    except USER_ERRORS as err:
        return _report(args.prog, err)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``safeswarm`` console script; returns the exit status."""
    return _execute(_parser(), argv)


def module_main(command: str, argv: Sequence[str] | None = None) -> int:
    """One command as a program of its own, under its name in :data:`MODULES`: ``python -m
    analysis`` ("analyse") and ``python -m analysis.sweep`` ("sweep"); same options and
    errors as ``safeswarm COMMAND``."""
    line, add_command = _COMMANDS[command]
    parser = _Parser(prog=MODULES[command], description=line)
    add_command(parser)
    parser.set_defaults(prog=parser.prog)
    return _execute(parser, argv)


if __name__ == "__main__":
    sys.exit(main())
