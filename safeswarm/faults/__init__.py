"""Faults the paper assumes away, applied by the simulator between the world and the filters.

A fault is a frozen dataclass of parameters. ``fault.start(mission, rng)`` (``mission`` a
:class:`FaultMission`: N, t0, t_end, R_com) returns its per-mission state (the parameters stay
immutable), drawing everything random from ``rng`` (a :class:`numpy.random.Generator`), so a
mission's fault realisation is fixed by the generator's seed. :func:`safeswarm.sim.simulate`
calls the state's hooks:

    observe(t, q)            positions the performance policy and the filter see  (noise)
    delivered(t, q)          (N, N) bool: pairs whose messages got through         (links)
    views(t, seen)           (N, N, 2): where each vessel believes each other is   (stale)
    failed(t)                (N,) bool: vessels whose thrust is 0 from t           (failure)
    applied(u_cmd)           thrust applied over the next RK4 sub-step             (actuation)
    advance(u_cmd, h)        the actuator's state one sub-step h later

``delivered`` and ``views`` are called once per control step, in that order, after
``observe``; the simulator hands their results to the filters as
:attr:`~safeswarm.filters.Observation.links` and :attr:`~safeswarm.filters.Observation.views`
(None where no fault gives them: the fault-free observation). ``views`` is built from the
history of the observed (noisy) positions. A :class:`FaultSet` applies several faults
together (at most one of each kind) in the fixed order of :data:`FAULTS`.
"""

from safeswarm.faults.base import Fault, FaultMission, FaultState, wrap_angle
from safeswarm.faults.comms import LinkDrop, StalePositions
from safeswarm.faults.sets import FAULTS, FaultRealisation, FaultSet, fault_from_dict
from safeswarm.faults.vessel import Actuation, ActuationState, PositionNoise, VesselFailure

__all__ = [
    "FAULTS",
    "Actuation",
    "ActuationState",
    "Fault",
    "FaultMission",
    "FaultRealisation",
    "FaultSet",
    "FaultState",
    "LinkDrop",
    "PositionNoise",
    "StalePositions",
    "VesselFailure",
    "fault_from_dict",
    "wrap_angle",
]
