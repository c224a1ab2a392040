"""Safety layers behind one interface: ``u = filter(obs, u_perf)``."""

from safeswarm.filters.base import (
    FilterOutput,
    FilterStatus,
    Observation,
    Passthrough,
    SafetyFilter,
)
from safeswarm.filters.cbf import CBFQP
from safeswarm.filters.lisic import LISIC, lisic_blend
from safeswarm.filters.mpc import MPCFilter
from safeswarm.filters.reactive import RCGains, ReactiveConnectivity

#: Every safety layer by its study / command-line name.
FILTERS: dict[str, type[SafetyFilter]] = {
    "passthrough": Passthrough,
    "reactive": ReactiveConnectivity,
    "lisic": LISIC,
    "cbf": CBFQP,
    "mpc": MPCFilter,
}

__all__ = [
    "CBFQP",
    "FILTERS",
    "LISIC",
    "FilterOutput",
    "FilterStatus",
    "MPCFilter",
    "Observation",
    "Passthrough",
    "RCGains",
    "ReactiveConnectivity",
    "SafetyFilter",
    "lisic_blend",
]
