"""safeswarm: compare safety layers for fleets of underactuated vessels in ocean currents."""

from safeswarm import (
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
from safeswarm.missions import Mission
from safeswarm.sim import simulate

__version__ = "0.1.0"

__all__ = [
    "Mission",
    "SimSettings",
    "SwarmParams",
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
