"""Multi-time Hamilton–Jacobi reachability: value functions backward from a target disk.

``solve(field, grid, target=Disk(...), t0, horizon, u_max, settings=HJSettings(...))``
returns a :class:`ValueTube` whose level sets give the time to reach and whose gradient
gives the time-optimal heading; :class:`HJPlanner` wraps it as a performance policy that
replans on new forecasts.
"""

from safeswarm.hjr.grid import Grid
from safeswarm.hjr.planner import HJPlanner, SolveRecord
from safeswarm.hjr.settings import HJSettings
from safeswarm.hjr.solver import compile_kernels, solve
from safeswarm.hjr.target import Disk
from safeswarm.hjr.tube import ValueTube

__all__ = [
    "Disk",
    "Grid",
    "HJPlanner",
    "HJSettings",
    "SolveRecord",
    "ValueTube",
    "compile_kernels",
    "solve",
]
