"""Safety layers behind one interface: ``u = filter(obs, u_perf)``.

Every layer is registered by name in :data:`FILTERS` and built by :func:`build`; a class
outside the registry is named by import path, ``"module.path:ClassName"`` (:func:`resolve`).
:mod:`safeswarm.filters.contract` checks any filter class against the SafetyFilter contract;
:mod:`safeswarm.filters.prototype` (needs cvxpy, the ``prototype`` extra) is a base for
layers written as parametrised cvxpy problems.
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
from safeswarm.filters.dcbf import DecentralisedCBF
from safeswarm.filters.lisic import LISIC, LisicInfo, lisic_blend
from safeswarm.filters.mpc import MPCFilter
from safeswarm.filters.optimising import OptimisingFilter
from safeswarm.filters.reactive import RCGains, ReactiveConnectivity, ReactiveInfo
from safeswarm.filters.registry import (
    FILTERS,
    FilterArgumentError,
    UnknownFilterError,
    build,
    resolve,
    takes_params,
)

__all__ = [
    "CBFQP",
    "FILTERS",
    "LISIC",
    "THRUST_TOL",
    "BarrierStep",
    "DecentralisedCBF",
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
    "UnknownFilterError",
    "build",
    "check_inputs",
    "lisic_blend",
    "resolve",
    "takes_params",
]
