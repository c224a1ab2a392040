"""safeswarm: compare safety layers for fleets of underactuated vessels in ocean currents.

The subpackages, each with a short public API in its ``__init__``: :mod:`~safeswarm.ocean`
(currents), :mod:`~safeswarm.hjr` (HJ reachability, the performance controller),
:mod:`~safeswarm.filters` (the safety layers), :mod:`~safeswarm.faults`,
:mod:`~safeswarm.evaluation` (metrics, the notebooks' metrics, the energy check),
:mod:`~safeswarm.viz` (figures), :mod:`~safeswarm.experiment` (studies) and
:mod:`~safeswarm.analysis` (statistics and reports of studies; imported on demand). The
command line is :mod:`safeswarm.cli`. ``safeswarm.metrics`` and ``safeswarm.theory`` name
:mod:`safeswarm.evaluation.metrics` and :mod:`safeswarm.evaluation.theory`. Every name is
imported on first use: ``import safeswarm`` itself loads nothing heavy.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # what the names below are, for type checkers; imported on first use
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

#: The package's names and where they live: (module, attribute), None for the module itself.
#: Each is imported on first use (PEP 562), so that ``import safeswarm`` and the command
#: line's help start at once and a worker loads only what it runs.
_LAZY: dict[str, tuple[str, str | None]] = {
    **{name: (f"safeswarm.{name}", None) for name in (
        "errors", "evaluation", "experiment", "faults", "filters", "geo", "graph", "hjr",
        "ocean", "policies", "potential",
    )},
    "SimSettings": ("safeswarm.config", "SimSettings"),
    "SwarmParams": ("safeswarm.config", "SwarmParams"),
    "SafeswarmError": ("safeswarm.errors", "SafeswarmError"),
    "metrics": ("safeswarm.evaluation.metrics", None),
    "theory": ("safeswarm.evaluation.theory", None),
    "Mission": ("safeswarm.missions", "Mission"),
    "simulate": ("safeswarm.sim", "simulate"),
}  # fmt: skip


def __getattr__(name: str) -> Any:
    """A name of :data:`__all__`, imported on first use (and kept in the module)."""
    if name not in _LAZY:
        raise AttributeError(f"module 'safeswarm' has no attribute {name!r}")
    module, attribute = _LAZY[name]
    value = importlib.import_module(module)
    if attribute is not None:
        value = getattr(value, attribute)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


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
