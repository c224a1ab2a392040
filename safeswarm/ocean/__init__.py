"""Ocean currents: the CurrentField protocol, analytic flows, gridded fields and readers."""

from safeswarm.ocean.analytic import (
    AnalyticFlow,
    DoubleGyre,
    Highway,
    MovingEddy,
    SteadyVortex,
    UniformFlow,
)
from safeswarm.ocean.base import CurrentField, Domain, OutOfDomainError
from safeswarm.ocean.grid import GridField, sample_on_grid, to_posix_seconds

__all__ = [
    "AnalyticFlow",
    "CurrentField",
    "Domain",
    "DoubleGyre",
    "GridField",
    "Highway",
    "MovingEddy",
    "OutOfDomainError",
    "SteadyVortex",
    "UniformFlow",
    "sample_on_grid",
    "to_posix_seconds",
]
