"""The commands that run studies of many missions: compare and sweep.

``safeswarm compare [--spec FILE] [--n-missions M] [--filters a,b] [--out DIR] ...``: the
safety-filter comparison on many missions (resumable, all cores or Dask); prints the
paper's table per setting and filter and writes the run directory DIR.

Both commands, like a spec file without ``[world] name``, run in
:data:`~safeswarm.experiment.spec.DEFAULT_WORLD` (the synthetic Gulf) unless ``--world`` or
the ``--spec`` file names another world.

``safeswarm sweep OUT --filter F --param NAME=V1,V2 [--world W] [--n-missions N] [--hours H]
[--settings hc-hc,fc-hc] [--workers N]`` (:func:`safeswarm.experiment.sweep.sweep`): a
parameter sweep of one filter; writes the run directory OUT (resumable), ``OUT/sweep.csv`` and
``OUT/pareto.png`` and prints the table and its Pareto fronts
(:func:`safeswarm.analysis.pareto.pareto_front`).
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
import time
from pathlib import Path
from typing import Any, TextIO

import numpy as np
import pandas as pd

from safeswarm.analysis.pareto import pareto_front, plot_pareto
from safeswarm.cli._args import UsageError, _at_least
from safeswarm.experiment import (
    FilterSpec,
    StudySpec,
    WorldSpec,
    format_summary,
    load_spec,
    make_executor,
    run_study,
    summary,
)
from safeswarm.experiment.spec import DEFAULT_WORLD, freeze_params
from safeswarm.experiment.sweep import check_grid, sweep
from safeswarm.filters import FILTERS
from safeswarm.viz import save_figure

#: The filters of the quick ``compare`` (without ``--spec``).
QUICK_FILTERS = ("passthrough", "reactive", "lisic", "cbf")


def _compare_spec(args: argparse.Namespace) -> StudySpec:
    """The study of ``compare``: the ``--spec`` TOML (or the defaults), then the flags given."""
    if args.spec:
        spec = load_spec(args.spec)
    else:  # the quick default study: DEFAULT_WORLD, both settings, 20 missions of 48 h
        # (sampled; with --missions FILE all of the file's): the paper's three layers and the
        # CBF-QP; not the MPC filter, whose 25-90 ms per step would take most of the time, nor
        # the layers beyond the paper (add them with --filters ...,mpc,gated)
        quick = tuple(FilterSpec(name) for name in QUICK_FILTERS)
        n_quick = None if args.missions is not None else 20
        spec = StudySpec(
            world=WorldSpec(DEFAULT_WORLD), n_missions=n_quick, hours=48.0, filters=quick
        )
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

    from safeswarm.experiment.rundir.store import DamagedPartWarning

    spec = _compare_spec(args)
    show = warnings.showwarning

    def warn(
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: TextIO | None = None,
        line: str | None = None,
    ) -> None:
        if issubclass(category, DamagedPartWarning):  # one line, as errors are
            print(f"{args.prog}: warning: {message}", file=sys.stderr)
        else:
            show(message, category, filename, lineno, file, line)

    started = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("always", DamagedPartWarning)
        warnings.showwarning = warn
        results = run_study(spec, args.out, executor=make_executor(args.workers, args.dask))
    wall = time.perf_counter() - started
    n = results["mission"].nunique()
    print(f"safeswarm compare: {n} missions in world {spec.world.name}; run directory "
          f"{args.out}; {_duration(wall)} wall")  # fmt: skip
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


def _duration(seconds: float) -> str:
    """Seconds as "1 h 02 min 03 s", "2 min 03 s" or "4.2 s"."""
    if seconds < 60:
        return f"{seconds:.1f} s"
    m, s = divmod(round(seconds), 60)
    h, m = divmod(m, 60)
    return f"{h} h {m:02d} min {s:02d} s" if h else f"{m} min {s:02d} s"


def _what_the_table_shows(spec: StudySpec, n: int) -> str:
    """One line above compare's table: what was run and how to read each column."""
    return (
        f"{n} missions of {spec.n_agents} vessels, {spec.hours:g} h each; per setting and "
        "filter: % of missions with a collision (pair < R_coll) or a disconnection (the "
        f"{spec.swarm.r_com / 1000:g} km graph split) with its 95 % Wilson interval in "
        "brackets, mean isolated vessels (IPM), mean "
        "lambda2 min, the fleet centroid's closest approach to the target, % of vessels "
        "that reached it, interference |u - u_perf| / u_max, filter failures and time per "
        "step (lower is better except lambda2 and reached)"
    )


def _world_help(*others: str) -> str:
    """The help of ``--world``: :data:`DEFAULT_WORLD` (the default), then ``others``."""
    *first, last = (f"{DEFAULT_WORLD} (default)", *others)
    return f"world: {', '.join(first)} or {last}"


def _add_executor_arguments(parser: argparse.ArgumentParser) -> None:
    add = parser.add_argument
    add("--workers", type=_at_least(1), help="worker processes (default: all cores; 1: serial)")
    add("--dask", metavar="ADDRESS", help="run on a Dask scheduler, or 'local' for a LocalCluster")


def _add_compare(parser: argparse.ArgumentParser) -> None:
    add = parser.add_argument
    add("--spec", help="study spec (TOML); the flags below override it")
    add("--world", help=_world_help("double-gyre", "files"))
    add("--n-missions", type=int,
        help="number of missions: sampled ones (default 20), or the first ones of --missions "
             "(default: all of the file)")  # fmt: skip
    add("--missions", help="missions file (JSON list of missions, e.g. a run's missions.json); "
                           "runs all of its missions unless --n-missions is given")  # fmt: skip
    add(
        "--filters",
        help=f"comma-separated filters from {','.join(FILTERS)} or classes by "
        "import path, module.path:ClassName, found from the working directory as with python -m "
        f"(default: the spec's, without --spec {','.join(QUICK_FILTERS)})",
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
    """The world of the ocean-file flags: the spec's files world with the flags' keys set.

    None without such flags; a UsageError if they are given for another world.
    """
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


def _parse_value(text: str) -> Any:
    text = text.strip()
    if re.fullmatch(r"[+-]?\d+", text):
        return int(text)
    try:
        return float(text)
    except ValueError:
        pass
    return {"true": True, "false": False}.get(text.lower(), text)


def _parse_param(text: str) -> tuple[str, list[Any]]:
    """``NAME=v1,v2,...`` -> (name, values), checked as a grid axis."""
    name, sep, values = text.partition("=")
    if not sep or not name.strip() or not values.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=v1,v2,..., got {text!r}")
    axis = [_parse_value(v) for v in values.split(",") if v.strip()]
    try:
        check_grid({name.strip(): axis})
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from err
    return name.strip(), axis


class _GridAxis(argparse.Action):
    """``--param NAME=V1,V2``: one axis more of the grid (a dict name -> values)."""

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        name, axis = values
        grid = dict(getattr(namespace, self.dest) or {})
        if name in grid:
            raise argparse.ArgumentError(self, f"{name!r} is given twice")
        setattr(namespace, self.dest, {**grid, name: axis})


def _add_sweep(parser: argparse.ArgumentParser) -> None:
    """Add the options of the sweep command to ``parser``."""
    add = parser.add_argument
    add("out", help="run directory (resumable); sweep.csv and pareto.png are written there")
    add("--filter", required=True, help=f"filter to sweep, one of {','.join(FILTERS)}")
    add("--param", action=_GridAxis, type=_parse_param, required=True, metavar="NAME=V1,V2",
        help="a grid axis (repeat for more axes)")  # fmt: skip
    add("--spec", help="base study spec (TOML); the flags below override it")
    add("--world", help=_world_help("double-gyre"))
    add("--n-missions", type=int, help="number of missions (default 10)")
    add("--n-agents", type=int, help="fleet size (default 30)")
    add("--hours", type=float, help="mission length [h] (default 48)")
    add("--seed", type=int, help="root seed (default 0)")
    add("--settings", help="comma-separated settings (default: hc-hc,fc-hc)")
    add("-x", default="dmin_target_km_mean", help="front's first objective (minimised)")
    add("-y", default="disconnection_rate", help="front's second objective (minimised)")
    _add_executor_arguments(parser)
    parser.set_defaults(func=_sweep_command)


def _base_spec(args: argparse.Namespace) -> StudySpec:
    """The base study of ``sweep``: the ``--spec`` TOML (or the defaults), then the flags given.

    Without ``--spec``: 10 sampled missions of 48 h in :data:`DEFAULT_WORLD`.
    """
    default = StudySpec(world=WorldSpec(DEFAULT_WORLD), n_missions=10, hours=48.0)
    spec = load_spec(args.spec) if args.spec else default
    changes: dict[str, Any] = {}
    if args.world is not None and args.world != spec.world.name:
        changes["world"] = WorldSpec(args.world)
    if args.settings is not None:
        changes["settings"] = tuple(s.strip() for s in args.settings.split(",") if s.strip())
    flags = {"n_missions": args.n_missions, "n_agents": args.n_agents, "hours": args.hours,
             "seed": args.seed}  # fmt: skip
    changes.update({k: v for k, v in flags.items() if v is not None})
    return dataclasses.replace(spec, **changes)


def _sweep_command(args: argparse.Namespace) -> int:
    """Run the sweep command on parsed options; returns 0.

    The sweep runs on the chosen executor, then writes ``OUT/sweep.csv`` and ``OUT/pareto.png``, and
    prints the table and its fronts.

    Raises
    ------
    StudyError
        A bad spec, an unknown filter or parameter, or what :func:`run_study` refuses.
    """
    executor = make_executor(args.workers, args.dask)
    df = sweep(_base_spec(args), args.filter, args.param, args.out, executor)
    out = Path(args.out)
    df.to_csv(out / "sweep.csv", index=False)
    png = save_figure(plot_pareto(df, args.x, args.y), out / "pareto.png")
    with pd.option_context("display.width", 200, "display.max_columns", 50):
        print(df.drop(columns="filter").to_string(index=False))
        print(f"\nPareto front ({args.x}, {args.y} minimised):")
        print(pareto_front(df, args.x, args.y).drop(columns="filter").to_string(index=False))
    print(f"\nwrote {out / 'sweep.csv'}\nwrote {png}")
    return 0
