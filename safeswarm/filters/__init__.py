"""Safety layers behind one interface: ``u = filter(obs, u_perf)``.

Every layer is registered by name in :data:`FILTERS` and built by :func:`build`.
"""

from safeswarm.filters.base import (
    THRUST_TOL,
    FilterInfo,
    FilterOutput,
    FilterStatus,
    Observation,
    Passthrough,
    SafetyFilter,
    SolverInfo,
    check_inputs,
)
from safeswarm.filters.cbf import CBFQP, BarrierStep
from safeswarm.filters.lisic import LISIC, LisicInfo, lisic_blend
from safeswarm.filters.mpc import MPCFilter
from safeswarm.filters.optimising import OptimisingFilter
from safeswarm.filters.reactive import RCGains, ReactiveConnectivity, ReactiveInfo
from safeswarm.filters.registry import FILTERS, FilterArgumentError, build, takes_params

__all__ = [
    "CBFQP",
    "FILTERS",
    "LISIC",
    "THRUST_TOL",
    "BarrierStep",
    "FilterArgumentError",
    "FilterInfo",
    "FilterOutput",
    "FilterStatus",
    "LisicInfo",
    "MPCFilter",
    "Observation",
    "OptimisingFilter",
    "Passthrough",
    "RCGains",
    "ReactiveConnectivity",
    "ReactiveInfo",
    "SafetyFilter",
    "SolverInfo",
    "build",
    "check_inputs",
    "lisic_blend",
    "takes_params",
]
