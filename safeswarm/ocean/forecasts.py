"""Forecasts issued on a schedule: when each one is issued, and the one in force at a time.

Operational products are issued at fixed times (HYCOM and Copernicus: daily, at 12:00 UTC
in the paper's set-up). :class:`IssueSchedule` is that rule as a value; :class:`IssuedForecast`
is a family of forecasts ``issue_time -> CurrentField`` seen as one field that, at each time,
answers with the forecast issued last; :meth:`IssuedForecast.issued_at` is the forecast as
issued at one time, the only one a controller may use then (every query, whatever its lead,
reads that issue: no controller reads a forecast issued after it acts).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from safeswarm.errors import MissingForecastError
from safeswarm.ocean.base import CurrentField, Domain

__all__ = [
    "DAILY_AT_NOON_UTC",
    "IssueSchedule",
    "IssuedForecast",
    "MissingForecastError",
    "describe_time",
    "forecast_as_issued",
]

_DAY = 86_400.0


def describe_time(t: float) -> str:
    """``t`` [s] as text: ISO 8601 UTC for POSIX seconds after 1990, else seconds."""
    if t > 631_152_000.0:  # 1990-01-01: analytic worlds count seconds from 0
        return str(np.datetime64(round(t * 1000), "ms").astype("datetime64[s]")) + "Z"
    return f"{t:g} s"


@dataclass(frozen=True)
class IssueSchedule:
    """Issue times offset + k every, k integer [s].

    Parameters
    ----------
    every : float
        Interval between issues [s] (> 0).
    offset : float
        One issue time [s]; for POSIX seconds 43 200 s is 12:00 UTC.
    """

    every: float = _DAY
    offset: float = _DAY / 2

    def __post_init__(self) -> None:
        if not (math.isfinite(self.every) and self.every > 0):
            raise ValueError(f"every: must be finite and positive, got {self.every!r}")
        if not math.isfinite(self.offset):
            raise ValueError(f"offset: must be finite, got {self.offset!r}")
        object.__setattr__(self, "every", float(self.every))
        object.__setattr__(self, "offset", float(self.offset))

    def issue_time(self, t: float) -> float:
        """The latest issue time at or before ``t``: offset + floor((t - offset) / every) every.

        The floor is taken with a relative slack of 1e-9 interval, so that a time that is an
        issue time up to rounding counts as that issue.
        """
        return self.offset + math.floor((t - self.offset) / self.every + 1e-9) * self.every


#: The paper's schedule: daily at 12:00 UTC (POSIX seconds).
DAILY_AT_NOON_UTC = IssueSchedule()


@dataclass(frozen=True)
class IssuedForecast:
    """The forecast issued last at or before the query time, as one field.

    v(t, x) = F(issue(t)).v(t, x) with issue(t) = ``schedule.issue_time(t)`` and F the source
    ``issue_time -> CurrentField``. The domain and land are those of the field issued at the
    schedule's offset.
    """

    source: Callable[[float], CurrentField]
    schedule: IssueSchedule = DAILY_AT_NOON_UTC

    def issue_time(self, t: float) -> float:
        """The issue time of the forecast in force at ``t`` [s]."""
        return self.schedule.issue_time(t)

    @property
    def domain(self) -> Domain:
        """The domain of the first issue."""
        return self.source(self.schedule.offset).domain

    def velocity(self, t: float, xy: np.ndarray) -> np.ndarray:
        """The velocity of the issue in force at ``t``."""
        return self.source(self.issue_time(t)).velocity(t, xy)

    def issued_at(self, t: float) -> CurrentField:
        """The forecast as issued at ``t``.

        The issue in force then (``issue_time(t)``), for every query time, so that a prediction made
        at ``t`` for t + lead reads no later issue.

        Raises
        ------
        MissingForecastError
            The issue in force at ``t`` is missing; the message names ``t``.
        """
        issue = self.issue_time(t)
        try:
            return self.source(issue)
        except MissingForecastError as err:
            raise MissingForecastError(f"{err} (asked for at {describe_time(t)})") from err

    def is_land(self, xy: np.ndarray) -> np.ndarray:
        """The land of the first issue."""
        return self.source(self.schedule.offset).is_land(xy)


def forecast_as_issued(forecast: CurrentField | None, t: float) -> CurrentField | None:
    """What a controller acting at ``t`` may use of ``forecast``.

    For an issued family (anything with ``issued_at``, e.g. :class:`IssuedForecast`) the issue in
    force at ``t``; a single field (a hindcast, an analytic forecast) or None as it is.
    """
    issued_at = getattr(forecast, "issued_at", None)
    return forecast if issued_at is None else issued_at(t)
