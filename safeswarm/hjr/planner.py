"""HJPlanner: the fleet's performance controller, one multi-time HJ solve per forecast.

At mission start the planner solves on a box around the fleet and the target (plus a margin)
with the forecast valid then; every vessel then follows u* = -u_max grad V / |grad V| from
the same :class:`~safeswarm.hjr.tube.ValueTube`. When a new forecast is issued (on an
:class:`~safeswarm.ocean.forecasts.IssueSchedule`, by default daily at 12:00 UTC) it solves
again, from the current time, on a box around the current fleet and the target. How each
tube is solved is one :class:`~safeswarm.hjr.settings.HJSettings` value.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from safeswarm.hjr.grid import Grid
from safeswarm.hjr.settings import HJSettings, check_positive
from safeswarm.hjr.solver import solve
from safeswarm.hjr.target import Disk
from safeswarm.hjr.tube import ValueTube
from safeswarm.missions import Mission, as_positions
from safeswarm.ocean.base import CurrentField
from safeswarm.ocean.forecasts import (
    DAILY_AT_NOON_UTC,
    IssueSchedule,
    MissingForecastError,
    describe_time,
)

__all__ = ["HJPlanner", "SolveRecord"]

ForecastSource = CurrentField | Callable[[float], CurrentField]


def _same(issue: float) -> float:
    """A source that uses each issue's own data."""
    return issue


@dataclass(frozen=True)
class SolveRecord:
    """One solve of the planner: when, with which forecast, on which grid, how long.

    Attributes
    ----------
    t : float
        Time the tube starts [s].
    issue_time : float or None
        Issue time of the forecast whose data the solve used (None for a single, fixed
        field): the issue in force at ``t``, or the earlier one a source stands in with when
        that issue is missing (a source's ``issue_used``, e.g. the file world's
        ``missing_forecast = "previous"``).
    seconds : float
        Wall time of the solve, field sampling included [s].
    shape : (ny, nx)
        Grid size.
    """

    t: float
    issue_time: float | None
    seconds: float
    shape: tuple[int, int]


class HJPlanner:
    """Time-optimal performance policy from multi-time HJ reachability.

    Parameters
    ----------
    forecast : CurrentField or callable
        One field used for the whole mission, or a function ``issue_time -> CurrentField``
        returning the forecast issued at ``issue_time`` [s].
    u_max : float
        Vessel speed through the water [m/s].
    target : Disk, optional
        Target; default: the mission's disk (set by :meth:`reset`).
    margin : float
        Margin [m] added on every side of the box around fleet and target (default 100 km),
        then clipped to the field's domain. It must be large enough that optimal paths stay
        inside.
    horizon : float, optional
        Length of each tube [s]; default: the mission duration. Clipped to the end of the
        forecast's time range.
    settings : HJSettings, optional
        How each tube is solved (grid spacing, scheme, ...; default ``HJSettings()``);
        ``settings.dx`` None: the longer side of the box / 200.
    schedule : IssueSchedule
        Issue times of a callable ``forecast`` (default: daily at 12:00 UTC for POSIX time).
    threads : int
        numba threads for each solve.
    """

    name = "hj"

    def __init__(
        self,
        forecast: ForecastSource,
        u_max: float,
        *,
        target: Disk | None = None,
        margin: float = 100_000.0,
        horizon: float | None = None,
        settings: HJSettings | None = None,
        schedule: IssueSchedule = DAILY_AT_NOON_UTC,
        threads: int = 1,
    ) -> None:
        self.u_max = check_positive(u_max, "u_max")
        self.margin = check_positive(margin, "margin")
        if horizon is not None:
            check_positive(horizon, "horizon")
        self.forecast = forecast
        self._single_field = isinstance(forecast, CurrentField)  # a Protocol check: slow
        self.fixed_target = target
        self.horizon = horizon
        self.settings = HJSettings() if settings is None else settings
        self.schedule = schedule
        self.threads = threads
        self.target: Disk | None = target
        self.tube: ValueTube | None = None
        self.solves: list[SolveRecord] = []
        self._horizon = horizon
        self._issue: float | None = None

    @property
    def solve_seconds(self) -> list[float]:
        """Wall time of each solve so far [s]."""
        return [s.seconds for s in self.solves]

    def issue_time(self, t: float) -> float | None:
        """Latest forecast issue time <= t [s]; None when the forecast is a single field."""
        if self._single_field:
            return None
        return self.schedule.issue_time(t)

    def _field(self, issue: float | None, t: float) -> CurrentField:
        """The field a solve at ``t`` uses: the single field, or the one issued at ``issue``."""
        forecast = self.forecast
        if isinstance(forecast, CurrentField):  # issue is None (a Protocol check: slow)
            return forecast
        if issue is None:
            raise RuntimeError(f"HJPlanner: no issue time for the forecast at {describe_time(t)}")
        try:
            field = forecast(issue)
        except MissingForecastError as err:
            raise MissingForecastError(f"{err} (asked for at {describe_time(t)})") from err
        if not isinstance(field, CurrentField):
            raise TypeError(f"forecast({issue}) returned {type(field).__name__}, not a field")
        return field

    def _grid(self, field: CurrentField, xy: np.ndarray, target: Disk) -> Grid:
        """Box around fleet and ``target`` plus the margin, clipped to the field, as a grid."""
        (cx, cy), r = target.center, target.radius
        lo = np.minimum(xy.min(axis=0), (cx - r, cy - r)) - self.margin
        hi = np.maximum(xy.max(axis=0), (cx + r, cy + r)) + self.margin
        dom = field.domain
        lo = np.maximum(lo, (dom.x[0], dom.y[0]))
        hi = np.minimum(hi, (dom.x[1], dom.y[1]))
        if np.any(hi <= lo):
            raise ValueError(f"the box around fleet and target misses the field's domain {dom}")
        dx = self.settings.dx
        dx = float(np.max(hi - lo)) / 200.0 if dx is None else dx
        n = np.floor((hi - lo) / dx + 1e-9)  # keep every cell centre inside the field
        return Grid.uniform(lo[0], lo[0] + n[0] * dx, lo[1], lo[1] + n[1] * dx, dx)

    def plan(self, t: float, xy: np.ndarray) -> ValueTube:
        """Solve from time ``t`` for the fleet at ``xy`` with the forecast valid at ``t``."""
        if self.target is None or self._horizon is None:
            raise RuntimeError("HJPlanner: no target or horizon; call reset(mission) first")
        xy = as_positions(xy, "xy")
        issue = self.issue_time(t)
        field = self._field(issue, t)
        horizon = min(self._horizon, field.domain.t[1] - t)
        if not horizon > 0:
            raise ValueError(
                f"forecast issued at {issue} ends at {field.domain.t[1]:.6g} s, not after t = {t}"
            )
        start = time.perf_counter()
        grid = self._grid(field, xy, self.target)
        self.tube = solve(field, grid, self.target, t, horizon, self.u_max,
                          settings=self.settings, threads=self.threads)  # fmt: skip
        used = issue if issue is None else getattr(self.forecast, "issue_used", _same)(issue)
        self.solves.append(SolveRecord(t, used, time.perf_counter() - start, grid.shape))
        self._issue = issue
        return self.tube

    def reset(self, mission: Mission, tube: ValueTube | None = None) -> None:
        """Take the mission's target (unless fixed) and horizon; solve at ``mission.t0``.

        ``tube``: a value function solved elsewhere for this mission with the planner's
        forecast at ``mission.t0`` (e.g. while sampling the mission) to use instead of the
        first solve; it is checked against the planner's target, ``u_max`` and start time.
        """
        self.target = self.fixed_target or Disk(mission.target, mission.target_radius)
        self._horizon = self.horizon or mission.duration
        self.solves = []
        if tube is None:
            self.plan(mission.t0, mission.starts)
            return
        (cx, cy), r = self.target.center, self.target.radius
        attrs = tube.ds.attrs
        mismatch = [
            name
            for name, ours, theirs in (
                ("u_max", self.u_max, attrs["u_max"]),
                ("target_x", cx, attrs["target_x"]),
                ("target_y", cy, attrs["target_y"]),
                ("target_radius", r, attrs["target_radius"]),
                ("t0", mission.t0, tube.t0),
            )
            if not math.isclose(float(ours), float(theirs), rel_tol=1e-9, abs_tol=1e-6)
        ]
        if mismatch:
            raise ValueError(f"HJPlanner.reset: the tube differs from the mission in {mismatch}")
        self.tube = tube
        self._issue = self.issue_time(mission.t0)

    def __call__(self, t: float, xy: np.ndarray) -> np.ndarray:
        """Controls u* (N, 2) [m/s] at time ``t``; replans on a new forecast or past the tube."""
        if self.tube is None:
            raise RuntimeError("HJPlanner: call reset(mission) before asking for controls")
        if self.issue_time(t) != self._issue or t > self.tube.t_end:
            self.plan(t, xy)
        return self.tube.control(t, xy)
