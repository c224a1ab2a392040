"""safeswarm: compare safety filters for fleets of vessels that ride ocean currents.

The ``safeswarm`` command; the options and runners of its commands live beside it:
``safeswarm demo``, ``replay`` and ``missions`` in :mod:`safeswarm.cli_missions`,
``safeswarm compare`` and ``sweep`` in :mod:`safeswarm.cli_study`, ``safeswarm fetch`` in
:mod:`safeswarm.cli_fetch`, and what they share (:class:`~safeswarm.cli_args.UsageError`,
argument types) in :mod:`safeswarm.cli_args`.

``safeswarm analyse RUN --out DIR`` (:mod:`analysis.cli`): statistics, tables, figures and
report of a run. ``python -m analysis`` and ``python -m analysis.sweep`` run it and
``safeswarm sweep`` under their module names (:func:`module_main`).

Every user error of every command (:data:`USER_ERRORS` and bad command lines) ends it in
:func:`main` with a one-line message ``safeswarm COMMAND: ...`` on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Callable, Sequence

import analysis.cli
import analysis.diagnose
from safeswarm.cli_args import UsageError, _Parser
from safeswarm.cli_fetch import _add_fetch
from safeswarm.cli_missions import _add_demo, _add_missions, _add_replay
from safeswarm.cli_study import _add_compare, _add_sweep
from safeswarm.errors import SafeswarmError
from safeswarm.experiment.allocator import keep_freed_memory

__all__ = ["MODULES", "USER_ERRORS", "UsageError", "main", "module_main"]

#: The errors a user causes (bad spec, run directory, analysis option, data file: every
#: :class:`~safeswarm.errors.SafeswarmError`): a command ends with their message on one line
#: and exit status 2.
USER_ERRORS: tuple[type[Exception], ...] = (SafeswarmError,)
#: Names of the commands that also run as ``python -m`` modules.
MODULES: dict[str, str] = {
    "analyse": "python -m analysis",
    "sweep": "python -m analysis.sweep",
    "diagnose": "python -m analysis.diagnose",
}


def _add_analyse(parser: argparse.ArgumentParser) -> None:
    analysis.cli.add_arguments(parser)
    parser.set_defaults(func=analysis.cli.run_command)


def _add_diagnose(parser: argparse.ArgumentParser) -> None:
    analysis.diagnose.add_arguments(parser)
    parser.set_defaults(func=analysis.diagnose.run_command)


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
    bugs and keep their traceback. The process keeps freed memory for reuse
    (:func:`~safeswarm.experiment.allocator.keep_freed_memory`): a serial study runs here.
    """
    keep_freed_memory()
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
