"""HJ value functions solved once per mission and setting, shared by every filter.

:class:`HJPlanner` solves at mission start and again whenever a new forecast is issued (or
the tube ends). Its boxes follow the fleet, so two filters would get different grids. Here
the replanning instants are the same (they depend only on the control times and the issue
schedule), and every solve uses the box around the mission's *start* positions and the
target, so one set of tubes serves all filters: :class:`SharedPlan` solves lazily, the first
time any run reaches a replanning instant, and caches the tube; :class:`SharedPlanPolicy`
is the performance policy ``u = u*(t, q)`` read from the cached tube. For a single forecast
field (one solve, at t0) this is exactly what :class:`HJPlanner` computes.
"""

from __future__ import annotations

import numpy as np

from safeswarm.hjr.planner import HJPlanner
from safeswarm.hjr.tube import ValueTube
from safeswarm.missions import Mission

__all__ = ["SharedPlan", "SharedPlanPolicy"]

_TIME_TOL = 1e-6  # s


class SharedPlan:
    """The tubes of one mission and forecast source, solved once each.

    Parameters
    ----------
    planner : HJPlanner
        Configured planner (forecast source, u_max, grid spacing, margin, scheme); it is
        reset to ``mission`` here, which solves the first tube at ``mission.t0``.
    mission : Mission
        The mission every run of this plan flies.
    first : ValueTube, optional
        The tube at ``mission.t0``, solved elsewhere (the hindcast tube of mission sampling);
        see :meth:`HJPlanner.reset`.
    """

    def __init__(
        self, planner: HJPlanner, mission: Mission, first: ValueTube | None = None
    ) -> None:
        self.planner = planner
        self.mission = mission
        planner.reset(mission, first)
        if planner.tube is None:  # reset solves (or takes) the tube at mission.t0
            raise RuntimeError("SharedPlan: the planner holds no tube after its reset")
        self._tubes: list[tuple[float | None, ValueTube]] = [
            (planner.issue_time(mission.t0), planner.tube)
        ]

    @property
    def n_solves(self) -> int:
        """Number of tubes solved so far."""
        return len(self._tubes)

    def tube(self, t: float) -> ValueTube:
        """The tube in force at ``t``.

        The cached one for the forecast issued at or before ``t`` that covers ``t``, else a new
        solve from ``t`` (as :class:`HJPlanner` would).
        """
        issue = self.planner.issue_time(t)
        for tube_issue, tube in reversed(self._tubes):
            if tube_issue == issue and tube.t0 - _TIME_TOL <= t <= tube.t_end:
                return tube
        tube = self.planner.plan(t, self.mission.starts)
        self._tubes.append((issue, tube))
        return tube


class SharedPlanPolicy:
    """Performance policy u* = -u_max grad V / |grad V| from a :class:`SharedPlan`."""

    name = "hj"

    def __init__(self, plan: SharedPlan) -> None:
        self.plan = plan

    def reset(self, mission: Mission) -> None:
        """Check that the simulated mission is the plan's (the tubes are for that one)."""
        if mission != self.plan.mission:
            raise ValueError("SharedPlanPolicy: the mission differs from the plan's mission")

    def __call__(self, t: float, xy: np.ndarray) -> np.ndarray:
        """The control u* = -u_max grad V / |grad V| of the tube in force at ``t``."""
        return self.plan.tube(t).control(t, xy)
