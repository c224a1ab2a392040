"""safeswarm: compare safety filters for fleets of vessels that ride ocean currents.

The command line: every command's arguments and entry (nothing else imports this package),
one module per group of commands:

- :mod:`safeswarm.cli.missions`: ``safeswarm demo``, ``replay`` and ``missions``;
- :mod:`safeswarm.cli.study`: ``safeswarm compare`` and ``sweep``;
- :mod:`safeswarm.cli.analyse`: ``safeswarm analyse``, ``diagnose`` and ``candidates``;
- :mod:`safeswarm.cli.fetch`: ``safeswarm fetch``;
- :mod:`safeswarm.cli._args`: what they share (:class:`UsageError`, argument types).

The commands call the library (:mod:`safeswarm.experiment`, :mod:`analysis`); the library
never parses arguments. ``python -m safeswarm`` runs the same command as the console script.

Every user error of every command (any :class:`~safeswarm.errors.SafeswarmError`, bad command
lines included) ends it in :func:`main` with a one-line message ``safeswarm COMMAND: ...`` on
stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from collections.abc import Callable, Sequence

from safeswarm.cli._args import UsageError, _Parser
from safeswarm.cli.analyse import _add_analyse, _add_candidates, _add_diagnose
from safeswarm.cli.fetch import _add_fetch
from safeswarm.cli.missions import _add_demo, _add_missions, _add_replay
from safeswarm.cli.study import _add_compare, _add_sweep
from safeswarm.errors import SafeswarmError
from safeswarm.experiment.allocator import keep_freed_memory

__all__ = ["INTERRUPTED", "USER_ERRORS", "UsageError", "main"]

#: The errors a user causes (bad spec, run directory, analysis option, data file: every
#: :class:`~safeswarm.errors.SafeswarmError`): a command ends with their message on one line
#: and exit status 2.
USER_ERRORS: tuple[type[Exception], ...] = (SafeswarmError,)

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
    "candidates": (
        "candidate safety layers against a baseline on the missions both ran",
        _add_candidates,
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


#: What a command says when Ctrl-C stops it (exit status 130, as a shell reports SIGINT).
INTERRUPTED = (
    "interrupted (Ctrl-C); a study's run directory keeps every mission it finished, and the "
    "same command resumes it"
)


def _working_directory_on_path() -> None:
    """The working directory first on ``sys.path``, as ``python -m`` puts it there.

    So that a filter given by import path (``mypkg:Half``) is found from the folder the
    command runs in, by the console script as by ``python -m safeswarm``; worker processes
    inherit the path.
    """
    cwd = os.getcwd()
    if "" not in sys.path and cwd not in sys.path:
        sys.path.insert(0, cwd)


def _report(prog: str, err: Exception) -> int:
    print(f"{prog}: {' '.join(str(err).splitlines())}", file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``safeswarm`` console script; returns the exit status.

    Parses ``argv`` (default: ``sys.argv[1:]``) and runs the chosen command, which gets the
    parsed options and ``command_line``, the command as typed. A bad command line
    (:class:`UsageError`) or a user error (:data:`USER_ERRORS`) ends it with the one-line
    message ``PROG: message`` on stderr and exit status 2; other exceptions are bugs and keep
    their traceback; Ctrl-C ends it with one line (:data:`INTERRUPTED`) and exit status 130.
    The working directory is put first on ``sys.path`` (:func:`_working_directory_on_path`).
    The process keeps freed memory for reuse
    (:func:`~safeswarm.experiment.allocator.keep_freed_memory`): a serial study runs here.
    """
    parser = _parser()
    keep_freed_memory()
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = parser.parse_args(argv)
    except UsageError as err:
        return _report(err.prog, err)
    args.command_line = shlex.join([*parser.prog.split(), *argv])
    _working_directory_on_path()
    try:
        return args.func(args)
    except USER_ERRORS as err:
        return _report(args.prog, err)
    except KeyboardInterrupt:
        print(f"{args.prog}: {INTERRUPTED}", file=sys.stderr)
        return 130
