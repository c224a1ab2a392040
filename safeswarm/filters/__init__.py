"""Safety layers behind one interface: ``u = filter(obs, u_perf)``."""

from safeswarm.filters.base import (
    FilterOutput,
    FilterStatus,
    Observation,
    Passthrough,
    SafetyFilter,
)

__all__ = ["FilterOutput", "FilterStatus", "Observation", "Passthrough", "SafetyFilter"]
