"""safeswarm: compare safety layers for fleets of underactuated vessels in ocean currents.

The subpackages, each with a short public API in its ``__init__``: :mod:`~safeswarm.ocean`
(currents), :mod:`~safeswarm.hjr` (HJ reachability, the performance controller),
:mod:`~safeswarm.filters` (the safety layers), :mod:`~safeswarm.faults`,
:mod:`~safeswarm.evaluation` (metrics, the notebooks' metrics, the energy check),
:mod:`~safeswarm.viz` (figures), :mod:`~safeswarm.experiment` (studies) and
:mod:`~safeswarm.analysis` (statistics and reports of studies; imported on demand). The
command line is :mod:`safeswarm.cli`. ``safeswarm.metrics`` and ``safeswarm.theory`` name
:mod:`safeswarm.evaluation.metrics` and :mod:`safeswarm.evaluation.theory`.
"""

from safeswarm import (
    errors,
    evaluation,
    experiment,
    faults,
    filters,
    geo,
    graph,
    hjr,
    ocean,
    policies,
    potential,
)
from safeswarm.config import SimSettings, SwarmParams
from safeswarm.errors import SafeswarmError
from safeswarm.evaluation import metrics, theory
from safeswarm.missions import Mission
from safeswarm.sim import simulate

__version__ = "0.1.0"

__all__ = [
    "Mission",
    "SafeswarmError",
    "SimSettings",
    "SwarmParams",
    "errors",
    "evaluation",
    "experiment",
    "faults",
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
