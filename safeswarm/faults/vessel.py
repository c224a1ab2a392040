"""Faults of a vessel's own sensing and thrust: position noise, thruster failure, actuation."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

if TYPE_CHECKING:  # python-control takes 2 s to import: only actuation faults load it
    import control

from safeswarm import _libm as libm
from safeswarm._checks import number, probability
from safeswarm.faults.base import Fault, FaultMission, FaultState, wrap_angle


class _NoiseState(FaultState):
    def __init__(self, sigma: float, rng: np.random.Generator) -> None:
        self.sigma, self.rng = sigma, rng

    def observe(self, t: float, q: np.ndarray) -> np.ndarray:
        return q + self.sigma * self.rng.standard_normal(q.shape)


@dataclass(frozen=True)
class PositionNoise(Fault):
    """GNSS-like position error: the controllers see ``q_i + sigma * xi_i``, xi_i ~ N(0, I_2).

    The error is drawn at every control instant, independent over vessels and steps.

    Both the performance policy and the safety filter see the noisy positions (the vessels
    localise themselves by GNSS for both); the simulator integrates, and the trajectory
    records, the true ones (``observed_position`` holds what the controllers saw).

    Parameters
    ----------
    sigma : float
        Standard deviation of each coordinate's error [m], >= 0.
    """

    kind: ClassVar[str] = "noise"
    sigma: float = 10.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "sigma", number(self.sigma, "sigma", low=0.0))

    def start(self, mission: FaultMission, rng: np.random.Generator) -> FaultState:
        """The per-mission state: the noise drawn from ``rng`` at each control instant."""
        return _NoiseState(self.sigma, rng)


class _FailureState(FaultState):
    def __init__(self, t_fail: np.ndarray) -> None:
        self.t_fail = t_fail

    def failed(self, t: float) -> np.ndarray:
        return t >= self.t_fail


@dataclass(frozen=True)
class VesselFailure(Fault):
    """Thruster failures: a failed vessel's applied thrust is 0 and it drifts with the current.

    Each vessel fails with ``probability`` per mission, at t0 + tau_i with tau_i uniform on
    [0, T) (T the mission duration), or at t0 + ``after`` if given; the ``vessels`` listed
    fail for sure. A failure takes effect at the first control instant t_k >= t_fail; from
    then on u_i = 0 (after the filter, as for a stranded vessel) and q_i' = v(q_i, t). A
    failed vessel still reports its position: the filters see it and the metrics count it
    as a member of the fleet (it stays in the graph). Both draws (who, when) are made for
    every vessel, so the realisation does not depend on ``vessels`` or ``after``.

    Parameters
    ----------
    probability : float
        Per-vessel failure probability over the mission, in [0, 1].
    vessels : tuple of int
        Vessels that fail for sure (indices).
    after : float or None
        Failure time after the mission start [s] (None: drawn per vessel).
    """

    kind: ClassVar[str] = "failure"
    probability: float = 0.0
    vessels: tuple[int, ...] = ()
    after: float | None = None

    def __post_init__(self) -> None:
        p = probability(self.probability, "probability")
        object.__setattr__(self, "probability", p)
        if not isinstance(self.vessels, list | tuple) or not all(
            isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in self.vessels
        ):
            raise ValueError(f"vessels: expected a list of vessel indices, got {self.vessels!r}")
        object.__setattr__(self, "vessels", tuple(self.vessels))
        if self.after is not None:
            object.__setattr__(self, "after", number(self.after, "after", low=0.0))

    @property
    def label(self) -> str:
        """Name with the parameters, e.g. ``failure_p0.1`` or ``failure_p0_vessels0-2_after60``."""
        parts = [f"failure_p{self.probability:g}"]
        if self.vessels:
            parts.append("vessels" + "-".join(map(str, self.vessels)))
        if self.after is not None:
            parts.append(f"after{self.after:g}")
        return "_".join(parts)

    def to_dict(self) -> dict[str, Any]:
        """Parameters by name, ``after`` left out when None."""
        d = super().to_dict()
        return {k: v for k, v in d.items() if v is not None}

    def start(self, mission: FaultMission, rng: np.random.Generator) -> FaultState:
        """The per-mission state: every vessel's failure time, drawn from ``rng`` (inf: never)."""
        n_agents, t0, t_end = mission.n_agents, mission.t0, mission.t_end
        if any(i >= n_agents for i in self.vessels):
            raise ValueError(f"vessels: {list(self.vessels)} not all in 0..{n_agents - 1}")
        drawn = rng.random(n_agents) < self.probability
        times = t0 + rng.uniform(0.0, t_end - t0, n_agents)
        if self.after is not None:
            times = np.full(n_agents, t0 + self.after)
        fails = drawn | np.isin(np.arange(n_agents), self.vessels)
        return _FailureState(np.where(fails, times, math.inf))


def first_order(tau: float) -> control.StateSpace:
    """The lag ``tau s' = s_cmd - s`` as a state-space model (A = -1/tau, B = 1/tau, C = 1)."""
    import control

    return control.ss([[-1.0 / tau]], [[1.0 / tau]], [[1.0]], [[0.0]])


class ActuationState(FaultState):
    """Thrust magnitude s_i and heading theta_i of every vessel, advanced per sub-step.

    With (a, b) the zero-order-hold discretisation of :func:`first_order` at step h
    (``control.c2d``; a = exp(-h / tau), b = 1 - a):

        s_{j+1} = a_s s_j + b_s |u_cmd|
        theta_{j+1} = wrap(theta_j + clip(b_theta e_j, -r h, r h)),
        e_j = wrap(atan2(u_cmd) - theta_j)

    (the heading model taken in the frame of the current heading, so the turn is the
    shortest one; e_j = 0 while |u_cmd| = 0), r = ``heading_rate_max``. The thrust applied
    over sub-step j is s_j (cos theta_j, sin theta_j). The vessels start at rest (s = 0)
    pointing along their first command.
    """

    def __init__(self, params: Actuation, n_agents: int) -> None:
        self.params = params
        self.speed = np.zeros(n_agents)
        self.heading: np.ndarray | None = None
        self._discrete: dict[float, tuple[float, float, float, float]] = {}

    def _coefficients(self, h: float) -> tuple[float, float, float, float]:
        """(a_s, b_s, a_theta, b_theta) of the ZOH models at step h (computed once per h)."""
        if h not in self._discrete:
            import control

            models = (self.params.thrust_model(), self.params.heading_model())
            ab = [control.c2d(m, h, method="zoh") for m in models]
            (a_s, b_s), (a_theta, b_theta) = ((float(d.A[0, 0]), float(d.B[0, 0])) for d in ab)
            self._discrete[h] = (a_s, b_s, a_theta, b_theta)
        return self._discrete[h]

    def _current_heading(self, u_cmd: np.ndarray) -> np.ndarray:
        """Heading theta (N,) [rad], set along the command ``u_cmd`` (N, 2) on the first call."""
        if self.heading is None:
            self.heading = libm.arctan2(u_cmd[:, 1], u_cmd[:, 0])
        return self.heading

    def applied(self, u_cmd: np.ndarray) -> np.ndarray:
        """Thrust (N, 2) [m/s] applied over the next sub-step (the actuator's output)."""
        heading = self._current_heading(u_cmd)
        return self.speed[:, None] * np.stack([np.cos(heading), np.sin(heading)], -1)

    def advance(self, u_cmd: np.ndarray, h: float) -> None:
        """The state one sub-step h [s] later, under the command ``u_cmd`` (N, 2) held."""
        a_s, b_s, _, b_theta = self._coefficients(h)
        heading = self._current_heading(u_cmd)  # it starts along the first command
        s_cmd = np.hypot(u_cmd[:, 0], u_cmd[:, 1])
        error = np.where(
            s_cmd > 0.0, wrap_angle(libm.arctan2(u_cmd[:, 1], u_cmd[:, 0]) - heading), 0.0
        )
        turn = b_theta * error
        limit = self.params.heading_rate_max * h
        if math.isfinite(limit):
            turn = np.clip(turn, -limit, limit)
        self.heading = wrap_angle(heading + turn)
        self.speed = a_s * self.speed + b_s * s_cmd


@dataclass(frozen=True)
class Actuation(Fault):
    """Actuator dynamics: thrust and heading follow the command with lags and a rate limit.

    Thrust magnitude and heading follow the command with first-order lags and a
    heading-rate limit (see :class:`ActuationState` for the discrete update):

        tau_s s' = |u_cmd| - s,    tau_theta theta' = wrap(theta_cmd - theta),
        |theta'| <= heading_rate_max,    u_applied = s (cos theta, sin theta).

    The simulator advances it at every RK4 sub-step, so within a control step
    q' = v(q, t) + u_applied(t) with u_applied held over each sub-step only.

    Parameters
    ----------
    thrust_tau, heading_tau : float
        Time constants [s] of the thrust and the heading, > 0.
    heading_rate_max : float
        Largest turn rate [rad/s], > 0 (``inf``: no limit).
    """

    kind: ClassVar[str] = "actuation"
    thrust_tau: float = 60.0
    heading_tau: float = 60.0
    heading_rate_max: float = 0.01

    def __post_init__(self) -> None:
        for name in ("thrust_tau", "heading_tau", "heading_rate_max"):
            value = number(getattr(self, name), name, inf=name == "heading_rate_max", low=0.0)
            if value == 0.0:
                raise ValueError(f"{name}: must be > 0, got {value!r}")
            object.__setattr__(self, name, value)

    def thrust_model(self) -> control.StateSpace:
        """The thrust magnitude's lag, :func:`first_order` (thrust_tau)."""
        return first_order(self.thrust_tau)

    def heading_model(self) -> control.StateSpace:
        """The heading's lag, :func:`first_order` (heading_tau)."""
        return first_order(self.heading_tau)

    def start(self, mission: FaultMission, rng: np.random.Generator) -> ActuationState:
        """The per-mission state: vessels at rest, pointing along their first command."""
        return ActuationState(self, mission.n_agents)
