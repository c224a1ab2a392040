"""safeswarm: compare safety filters for fleets of vessels that ride ocean currents.

The command line: every command's arguments and entry (nothing else imports this package),
one module per group of commands:

- :mod:`safeswarm.cli.missions`: ``safeswarm demo``, ``replay`` and ``missions``;
- :mod:`safeswarm.cli.study`: ``safeswarm compare`` and ``sweep``;
- :mod:`safeswarm.cli.tune`: ``safeswarm tune``;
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
import faulthandler
import importlib
import os
import shlex
import signal
import sys
from collections.abc import Sequence

from safeswarm.cli._args import UsageError, _Parser
from safeswarm.errors import SafeswarmError

__all__ = ["INTERRUPTED", "USER_ERRORS", "UsageError", "main"]

#: The errors a user causes (bad spec, run directory, analysis option, data file: every
#: :class:`~safeswarm.errors.SafeswarmError`): a command ends with their message on one line
#: and exit status 2.
USER_ERRORS: tuple[type[Exception], ...] = (SafeswarmError,)

#: The commands: name -> (one-line summary, ``module:function`` that adds its options and
#: runner). A command's module is imported only when that command runs (or shows its help),
#: so that ``safeswarm --help`` loads none of them.
_COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("30 vessels in a double gyre: metrics, NetCDF, PNG and an animation",
             "missions:_add_demo"),
    "replay": ("animation of one mission of a run: the fleet over the currents",
               "missions:_add_replay"),
    "compare": ("safety-filter comparison on many missions: the paper's table",
                "study:_add_compare"),
    "missions": ("sample missions in the synthetic Gulf (paper Sec. VI)", "missions:_add_missions"),
    "analyse": ("statistics, Table I beside the paper's, figures and report of a run",
                "analyse:_add_analyse"),
    "sweep": ("parameter sweep of one safety filter and its Pareto fronts", "study:_add_sweep"),
    "tune": ("tune one safety filter on training missions (Optuna), confirm on test missions",
             "tune:_add_tune"),
    "diagnose": ("why a run's Table I cells differ from the paper's: metric ingredients, "
                 "collisions, forecast error", "analyse:_add_diagnose"),
    "candidates": ("candidate safety layers against a baseline on the missions both ran",
                   "analyse:_add_candidates"),
    "fetch": ("download HYCOM or Copernicus Marine currents into NetCDF files", "fetch:_add_fetch"),
}  # fmt: skip


def _parser(chosen: str | None = None) -> argparse.ArgumentParser:
    """The command line's parser, with the options of the command ``chosen``.

    Every command is listed (``safeswarm --help``), but only ``chosen``'s module is imported
    and its options added (every command's where ``chosen`` is None, none for "").
    """
    parser = _Parser(prog="safeswarm", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (line, target) in _COMMANDS.items():
        command = sub.add_parser(name, help=line, description=line)
        if chosen is None or name == chosen:
            module, function = target.split(":")
            getattr(importlib.import_module(f"safeswarm.cli.{module}"), function)(command)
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


def _stacks_on_sigusr1() -> None:
    """Make SIGUSR1 print every thread's stack to stderr (:func:`faulthandler.register`).

    Where the system has SIGUSR1 and stderr is a file (a terminal, a pipe, a log); a stderr
    without a file descriptor (a test's captured stream) leaves the signal as it is.
    """
    if not hasattr(signal, "SIGUSR1"):
        return
    try:
        sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):  # io.UnsupportedOperation is an OSError
        return
    faulthandler.register(signal.SIGUSR1, all_threads=True)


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
    SIGUSR1 prints the stack of every thread to stderr and the command goes on
    (:func:`_stacks_on_sigusr1`): ``kill -USR1 PID`` shows where a long or stuck command is.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    chosen = next((a for a in argv if not a.startswith("-")), None)
    parser = _parser(chosen if chosen in _COMMANDS else "")  # "": no command's options
    try:
        args = parser.parse_args(argv)
    except UsageError as err:
        return _report(err.prog, err)
    from safeswarm.experiment.allocator import keep_freed_memory

    keep_freed_memory()
    _stacks_on_sigusr1()
    args.command_line = shlex.join([*parser.prog.split(), *argv])
    _working_directory_on_path()
    try:
        return args.func(args)
    except USER_ERRORS as err:
        return _report(args.prog, err)
    except KeyboardInterrupt:
        print(f"{args.prog}: {INTERRUPTED}", file=sys.stderr)
        return 130
