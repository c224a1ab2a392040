"""Every public exception and warning of safeswarm, under one base class each.

A program that uses safeswarm catches :class:`SafeswarmError` for whatever the toolkit
refuses (the ``safeswarm`` command does: it prints the message on one line and exits with
status 2), or one of the classes below. Each also derives from the built-in exception its
kind of error has always been (``ValueError``, ``TypeError``, ``LookupError``), so code
written against those keeps working. The classes are defined here only; the modules that
raise them import them from here (and still export them under their old paths).
"""

from __future__ import annotations

__all__ = [
    "ClassicHeaderError",
    "DamagedPartWarning",
    "FetchError",
    "FilterArgumentError",
    "GeostrophyError",
    "MissingForecastError",
    "OceanDataError",
    "OutOfDomainError",
    "ProvenanceWarning",
    "SafeswarmError",
    "SafeswarmWarning",
    "StudyError",
    "UnknownFilterError",
]


class SafeswarmError(Exception):
    """Base of every exception safeswarm raises on purpose.

    For bad input, missing data, a study that cannot run; its message says what is wrong and what to
    do.
    """


class SafeswarmWarning(UserWarning):
    """Base of every warning safeswarm issues."""


# -- currents and data ----------------------------------------------------------------------
class OutOfDomainError(SafeswarmError, ValueError):
    """A query lies outside a field's spatial domain or time range."""


class OceanDataError(SafeswarmError, ValueError):
    """An ocean data file is missing, malformed, or inconsistent with the others."""


class ClassicHeaderError(SafeswarmError, ValueError):
    """The header of a classic-format file ends early or holds an unknown type."""


class GeostrophyError(SafeswarmError, ValueError):
    """The grid or the latitudes do not allow a geostrophic current to be derived."""


class MissingForecastError(SafeswarmError, LookupError):
    """A scheduled forecast issue has no data (and no earlier issue may stand in for it)."""


class FetchError(SafeswarmError, ValueError):
    """A fetch cannot be done.

    A bad request, a server that cannot be reached or refuses it, missing credentials, or data that
    do not fit the layout.
    """


# -- safety layers ---------------------------------------------------------------------------
class FilterArgumentError(SafeswarmError, TypeError):
    """Keyword arguments that a filter's constructor does not take, or of a type it does not allow.

    Types are those its annotations allow; the message names the filter, the argument, the expected
    and the given type.
    """


class UnknownFilterError(SafeswarmError, ValueError):
    """A filter name that is not registered, or an import path that names no filter.

    An import path ``"module.path:ClassName"`` whose module or attribute is missing or whose object
    is no filter class or factory; the message names the name or path.
    """


# -- studies ----------------------------------------------------------------------------------
class StudyError(SafeswarmError, ValueError):
    """A study cannot start: bad spec, bad missions, or a run directory of another study."""


class DamagedPartWarning(SafeswarmWarning):
    """A mission's part failed verification and was moved aside; it is computed again."""


class ProvenanceWarning(SafeswarmWarning):
    """A run directory is resumed under a provenance other than the one it was started with.

    Its rows come from two machines or two versions of the code.
    """
