"""What the commands of ``safeswarm`` share: the usage error, its parser and argument types.

A bad command line raises :class:`UsageError` (:class:`_Parser` raises it instead of
printing usage); :func:`safeswarm.cli.main` ends the command with its one-line message and
exit status 2.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

from safeswarm.errors import SafeswarmError


class UsageError(SafeswarmError):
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
