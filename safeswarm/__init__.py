"""safeswarm: compare safety layers for fleets of underactuated vessels in ocean currents."""

from safeswarm import (
    errors,
    experiment,
    filters,
    geo,
    graph,
    hjr,
    metrics,
    ocean,
    policies,
    potential,
    theory,
)
from safeswarm.config import SimSettings, SwarmParams
from safeswarm.errors import SafeswarmError
from safeswarm.missions import Mission
from safeswarm.sim import simulate

__version__ = "0.1.0"

__all__ = [
    "Mission",
    "SafeswarmError",
    "SimSettings",
    "SwarmParams",
    "errors",
    "experiment",
    "filters",
    "geo",
    "graph",
    "hjr",
    "metrics",
    "ocean",
    "policies",
    "potential",
    "simulate",
    "theory",
]
