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

__all__ = [
    "AnalyticFlow",
    "CurrentField",
    "Domain",
    "DoubleGyre",
    "Highway",
    "MovingEddy",
    "OutOfDomainError",
    "SteadyVortex",
    "UniformFlow",
]
