"""Faults the paper assumes away, applied by the simulator between the world and the filters.

A fault is a frozen dataclass of parameters. ``fault.start(n_agents, rng, t0, t_end)``
returns its per-mission state (the parameters stay immutable), drawing everything random
from ``rng`` (a :class:`numpy.random.Generator`), so a mission's fault realisation is fixed
by the generator's seed. :func:`safeswarm.sim.simulate` calls the state's hooks:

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

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

if TYPE_CHECKING:  # python-control takes 2 s to import: only actuation faults load it
    import control

__all__ = [
    "FAULTS",
    "Actuation",
    "ActuationState",
    "Fault",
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


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Angle(s) in [-pi, pi): ``wrap(a) = (a + pi) mod 2 pi - pi``; ``wrap(b - a)`` is the
    shortest signed turn from heading a to heading b."""
    return np.mod(np.asarray(a, dtype=float) + math.pi, 2.0 * math.pi) - math.pi


class FaultState:
    """Per-mission state of a fault: hooks that leave the world unchanged unless overridden."""

    def observe(self, t: float, q: np.ndarray) -> np.ndarray:
        """Positions (N, 2) [m] the controllers see at control instant t of true ``q``."""
        return q

    def failed(self, t: float) -> np.ndarray | None:
        """(N,) bool of vessels whose thruster has failed by t (None: no failures)."""
        return None

    def delivered(self, t: float, q: np.ndarray) -> np.ndarray | None:
        """(N, N) bool: pairs whose messages got through at t, true positions ``q`` (None:
        all). Called once per control step."""
        return None

    def views(self, t: float, seen: np.ndarray) -> np.ndarray | None:
        """(N, N, 2) believed positions at t from the observed positions ``seen`` (None:
        everyone sees ``seen``). Called once per control step."""
        return None


class Fault(ABC):
    """A fault: frozen parameters, a registry ``kind`` and a per-mission :meth:`start`."""

    kind: ClassVar[str]

    @abstractmethod
    def start(self, n_agents: int, rng: np.random.Generator, t0: float, t_end: float) -> FaultState:
        """The fault's state for a mission of ``n_agents`` vessels over [t0, t_end] [s]."""

    @property
    def label(self) -> str:
        """Name of the fault with its parameters, e.g. ``noise_sigma50``."""
        parts = []
        for f in fields(self):
            value = getattr(self, f.name)
            shown = "-".join(map(str, value)) if isinstance(value, tuple) else f"{value:g}"
            parts.append(f"{f.name}{shown}")
        return "_".join([self.kind, *parts])

    def to_dict(self) -> dict[str, Any]:
        """Parameters by name (tuples as lists); ``type(self)(**d)`` is an equal fault."""
        return {
            f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v
            for f in fields(self)
        }


def _number(value: Any, name: str, *, low: float = 0.0, inf: bool = False) -> float:
    """``value`` as a float >= ``low`` (finite unless ``inf``); ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    value = float(value)
    if math.isnan(value) or value < low or (math.isinf(value) and not inf):
        bound = "a number" if inf else "a finite number"
        raise ValueError(f"{name}: must be {bound} >= {low:g}, got {value!r}")
    return value


class _NoiseState(FaultState):
    def __init__(self, sigma: float, rng: np.random.Generator) -> None:
        self.sigma, self.rng = sigma, rng

    def observe(self, t: float, q: np.ndarray) -> np.ndarray:
        return q + self.sigma * self.rng.standard_normal(q.shape)


@dataclass(frozen=True)
class PositionNoise(Fault):
    """GNSS-like position error: at every control instant the controllers see
    ``q_i + sigma * xi_i``, xi_i ~ N(0, I_2), independent over vessels and steps.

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
        object.__setattr__(self, "sigma", _number(self.sigma, "sigma"))

    def start(self, n_agents: int, rng: np.random.Generator, t0: float, t_end: float) -> FaultState:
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
        p = _number(self.probability, "probability")
        if p > 1.0:
            raise ValueError(f"probability: must be in [0, 1], got {p!r}")
        object.__setattr__(self, "probability", p)
        if not isinstance(self.vessels, list | tuple) or not all(
            isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in self.vessels
        ):
            raise ValueError(f"vessels: expected a list of vessel indices, got {self.vessels!r}")
        object.__setattr__(self, "vessels", tuple(self.vessels))
        if self.after is not None:
            object.__setattr__(self, "after", _number(self.after, "after"))

    @property
    def label(self) -> str:
        parts = [f"failure_p{self.probability:g}"]
        if self.vessels:
            parts.append("vessels" + "-".join(map(str, self.vessels)))
        if self.after is not None:
            parts.append(f"after{self.after:g}")
        return "_".join(parts)

    def to_dict(self) -> dict[str, Any]:
        d = super().to_dict()
        return {k: v for k, v in d.items() if v is not None}

    def start(self, n_agents: int, rng: np.random.Generator, t0: float, t_end: float) -> FaultState:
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
            self._discrete[h] = tuple(float(x) for d in ab for x in (d.A[0, 0], d.B[0, 0]))
        return self._discrete[h]

    def applied(self, u_cmd: np.ndarray) -> np.ndarray:
        """Thrust (N, 2) [m/s] applied over the next sub-step (the actuator's output)."""
        if self.heading is None:
            self.heading = np.arctan2(u_cmd[:, 1], u_cmd[:, 0])
        return self.speed[:, None] * np.stack([np.cos(self.heading), np.sin(self.heading)], -1)

    def advance(self, u_cmd: np.ndarray, h: float) -> None:
        """The state one sub-step h [s] later, under the command ``u_cmd`` (N, 2) held."""
        a_s, b_s, _, b_theta = self._coefficients(h)
        self.applied(u_cmd)  # the heading starts along the first command
        s_cmd = np.hypot(u_cmd[:, 0], u_cmd[:, 1])
        error = np.where(
            s_cmd > 0.0, wrap_angle(np.arctan2(u_cmd[:, 1], u_cmd[:, 0]) - self.heading), 0.0
        )
        turn = b_theta * error
        limit = self.params.heading_rate_max * h
        if math.isfinite(limit):
            turn = np.clip(turn, -limit, limit)
        self.heading = wrap_angle(self.heading + turn)
        self.speed = a_s * self.speed + b_s * s_cmd


@dataclass(frozen=True)
class Actuation(Fault):
    """Actuator dynamics: thrust magnitude and heading follow the command with first-order
    lags and a heading-rate limit (see :class:`ActuationState` for the discrete update):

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
            value = _number(getattr(self, name), name, inf=name == "heading_rate_max")
            if value == 0.0:
                raise ValueError(f"{name}: must be > 0, got {value!r}")
            object.__setattr__(self, name, value)

    def thrust_model(self) -> control.StateSpace:
        """The thrust magnitude's lag, :func:`first_order` (thrust_tau)."""
        return first_order(self.thrust_tau)

    def heading_model(self) -> control.StateSpace:
        """The heading's lag, :func:`first_order` (heading_tau)."""
        return first_order(self.heading_tau)

    def start(
        self, n_agents: int, rng: np.random.Generator, t0: float, t_end: float
    ) -> ActuationState:
        return ActuationState(self, n_agents)


class _LinkDropState(FaultState):
    """Per-pair drop chains over the upper triangle (i < j) of the fleet's pairs."""

    def __init__(self, fault: LinkDrop, n: int, rng: np.random.Generator, r_com: float) -> None:
        self.p, self.rng, self.r_com, self.n = fault.p, rng, r_com, n
        self.iu, self.ju = np.triu_indices(n, k=1)
        self.a, self.b = fault.transition_probabilities()
        self.bad: np.ndarray | None = None

    def delivered(self, t: float, q: np.ndarray) -> np.ndarray:
        m = self.iu.size
        if self.b is None:  # independent drops
            self.bad = self.rng.random(m) < self.p
        elif self.bad is None:  # the chain starts in its stationary distribution
            self.bad = self.rng.random(m) < self.p
        else:
            draw = self.rng.random(m)
            self.bad = np.where(self.bad, draw >= self.b, draw < self.a)
        d = np.hypot(*(q[self.iu] - q[self.ju]).T)
        dropped = self.bad & (d < self.r_com)
        links = np.ones((self.n, self.n), dtype=bool)
        links[self.iu[dropped], self.ju[dropped]] = False
        links[self.ju[dropped], self.iu[dropped]] = False
        np.fill_diagonal(links, False)
        return links


@dataclass(frozen=True)
class LinkDrop(Fault):
    """Dropped links: each pair within R_com is delivered or dropped at every control step.

    A dropped pair is not seen by the filters that step: neither end knows the other's
    position (:attr:`~safeswarm.filters.Observation.links` False for it). Pairs beyond R_com
    are not affected (they are seen, as in the fault-free model, where the filters know
    every position), so ``p = 0`` is the fault-free observation. Range is judged on the
    true positions (the radio's). Every pair (i < j) carries its own drop process,
    symmetric (i and j lose the same messages), drawn at every step whatever the range:

    - ``burst_mean`` None: independent drops, P(dropped) = p at every step;
    - ``burst_mean`` L [steps]: a Gilbert-Elliott chain, good -> bad with probability a,
      bad -> good with b = 1 / L, dropped while bad, so bursts last L steps on average
      (geometric), a = p b / (1 - p) makes the stationary drop probability
      a / (a + b) = p, and the chain starts in that stationary distribution. Needs
      L >= 1 and a <= 1, i.e. p <= L / (L + 1).

    Parameters
    ----------
    p : float
        Stationary drop probability of an in-range pair per step, in [0, 1].
    burst_mean : float or None
        Mean burst length L [control steps], >= 1 (None: independent drops).
    """

    kind: ClassVar[str] = "links"
    p: float = 0.1
    burst_mean: float | None = None

    def __post_init__(self) -> None:
        p = _number(self.p, "p")
        if p > 1.0:
            raise ValueError(f"p: must be in [0, 1], got {p!r}")
        object.__setattr__(self, "p", p)
        if self.burst_mean is not None:
            length = _number(self.burst_mean, "burst_mean", low=1.0)
            object.__setattr__(self, "burst_mean", length)
            if p > length / (length + 1.0):
                raise ValueError(
                    f"p: a drop probability {p:g} needs bursts longer than "
                    f"p / (1 - p) = {p / (1.0 - p) if p < 1 else math.inf:g} steps "
                    f"(burst_mean = {length:g}): a = p b / (1 - p) must be <= 1"
                )

    def transition_probabilities(self) -> tuple[float | None, float | None]:
        """(a, b): good -> bad and bad -> good per step (None, None for independent drops)."""
        if self.burst_mean is None:
            return None, None
        b = 1.0 / self.burst_mean
        return self.p * b / (1.0 - self.p) if self.p < 1.0 else 1.0, b

    @property
    def label(self) -> str:
        parts = [f"links_p{self.p:g}"]
        if self.burst_mean is not None:
            parts.append(f"burst{self.burst_mean:g}")
        return "_".join(parts)

    def to_dict(self) -> dict[str, Any]:
        return {k: v for k, v in super().to_dict().items() if v is not None}

    def start(
        self,
        n_agents: int,
        rng: np.random.Generator,
        t0: float,
        t_end: float,
        r_com: float | None = None,
    ) -> FaultState:
        """The drop chains; ``r_com`` [m] is the fleet's communication radius (required)."""
        if r_com is None:
            raise ValueError("LinkDrop.start: r_com (the fleet's R_com) is required")
        return _LinkDropState(self, n_agents, rng, float(r_com))


class _StaleState(FaultState):
    def __init__(self, k: int) -> None:
        self.k = k
        self.history: list[np.ndarray] = []

    def views(self, t: float, seen: np.ndarray) -> np.ndarray:
        self.history.append(np.array(seen, dtype=float))
        if len(self.history) > self.k + 1:
            self.history.pop(0)
        old = self.history[0]  # k steps back, or the first step (t0) while fewer exist
        n = seen.shape[0]
        views = np.broadcast_to(old, (n, n, 2)).copy()
        idx = np.arange(n)
        views[idx, idx] = seen
        return views


@dataclass(frozen=True)
class StalePositions(Fault):
    """Stale positions: each vessel knows its own position now and the others' from k
    control steps before,

        views[i, j] = q~_j(t_{max(m - k, 0)}),  views[i, i] = q~_i(t_m)

    at step m, with q~ the observed positions (after noise, if any), clamped at t0. All
    vessels receive the same delayed message of vessel j. The performance policy still
    sees the current positions (each vessel plans on its own GNSS).

    Parameters
    ----------
    k : int
        Delay [control steps], >= 0 (0: current positions, through the views path).
    """

    kind: ClassVar[str] = "stale"
    k: int = 1

    def __post_init__(self) -> None:
        if isinstance(self.k, bool) or not isinstance(self.k, int) or self.k < 0:
            raise ValueError(f"k: expected an integer number of steps >= 0, got {self.k!r}")

    @property
    def label(self) -> str:
        return f"stale_k{self.k}"

    def start(self, n_agents: int, rng: np.random.Generator, t0: float, t_end: float) -> FaultState:
        return _StaleState(self.k)


#: Fault kinds by name, in the order a :class:`FaultSet` applies them (new kinds go last,
#: so that the random stream of each kind, by its place here, stays the same).
FAULTS: dict[str, type[Fault]] = {
    "noise": PositionNoise,
    "failure": VesselFailure,
    "actuation": Actuation,
    "links": LinkDrop,
    "stale": StalePositions,
}


def fault_from_dict(kind: str, params: dict[str, Any]) -> Fault:
    """The fault of kind ``kind`` (a key of :data:`FAULTS`) with keyword ``params``."""
    if kind not in FAULTS:
        raise ValueError(f"unknown fault {kind!r}; known: {list(FAULTS)}")
    cls = FAULTS[kind]
    known = [f.name for f in fields(cls)]
    unknown = sorted(set(params) - set(known))
    if unknown:
        raise ValueError(f"{kind}: unknown parameters {unknown}; known: {known}")
    return cls(**params)


class FaultRealisation:
    """A started :class:`FaultSet`: the states' hooks combined in the set's order.

    ``observe`` applies every state's in turn; ``failed(t, n)`` is the union of the
    failures; ``delivered`` and ``views`` are those of the one state that gives them (None
    without); ``actuator`` is the set's :class:`ActuationState` (None without actuation).
    """

    def __init__(self, states: list[FaultState]) -> None:
        self.states = states
        self.actuator = next((s for s in states if isinstance(s, ActuationState)), None)

    def observe(self, t: float, q: np.ndarray) -> np.ndarray:
        for state in self.states:
            q = state.observe(t, q)
        return q

    def delivered(self, t: float, q: np.ndarray) -> np.ndarray | None:
        out = None
        for state in self.states:
            links = state.delivered(t, q)
            if links is not None:
                out = links if out is None else out & links
        return out

    def views(self, t: float, seen: np.ndarray) -> np.ndarray | None:
        out = None
        for state in self.states:
            views = state.views(t, seen)
            if views is not None:
                if out is not None:
                    raise ValueError("faults: two faults give views")
                out = views
        return out

    def failed(self, t: float, n: int) -> np.ndarray:
        out = np.zeros(n, dtype=bool)
        for state in self.states:
            mask = state.failed(t)
            if mask is not None:
                out |= mask
        return out


@dataclass(frozen=True)
class FaultSet:
    """Faults applied together, at most one of each kind, kept in the order of
    :data:`FAULTS` (noise, failure, actuation) whatever order they are given in.

    :meth:`start` gives each fault its own stream, ``rng.spawn``: adding a fault to a set
    does not change the draws of the others.
    """

    faults: tuple[Fault, ...] = ()

    def __post_init__(self) -> None:
        if not all(isinstance(f, Fault) for f in self.faults):
            raise TypeError(f"faults: expected Fault instances, got {self.faults!r}")
        kinds = [f.kind for f in self.faults]
        if len(set(kinds)) != len(kinds):
            raise ValueError(f"faults: at most one fault of each kind, got {kinds}")
        order = list(FAULTS)
        ordered = tuple(sorted(self.faults, key=lambda f: order.index(f.kind)))
        object.__setattr__(self, "faults", ordered)

    def __bool__(self) -> bool:
        return bool(self.faults)

    def kind(self, kind: str) -> Fault | None:
        """The set's fault of ``kind``, or None."""
        return next((f for f in self.faults if f.kind == kind), None)

    @property
    def label(self) -> str:
        """The faults' labels joined with ``+`` (``none`` for the empty set)."""
        return "+".join(f.label for f in self.faults) or "none"

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Kind -> parameters; :meth:`from_dict` gives an equal set."""
        return {f.kind: f.to_dict() for f in self.faults}

    @classmethod
    def from_dict(cls, d: dict[str, dict[str, Any]]) -> FaultSet:
        return cls(tuple(fault_from_dict(kind, dict(params)) for kind, params in d.items()))

    def start(
        self,
        n_agents: int,
        rng: np.random.Generator,
        t0: float,
        t_end: float,
        r_com: float | None = None,
    ) -> FaultRealisation:
        """The set's per-mission state; one child stream of ``rng`` per fault kind (by its
        place in :data:`FAULTS`, so a fault's draws do not depend on the other faults).
        ``r_com`` [m], the fleet's communication radius, is needed by :class:`LinkDrop`."""
        streams = rng.spawn(len(FAULTS))
        order = list(FAULTS)
        states = []
        for f in self.faults:
            stream = streams[order.index(f.kind)]
            if isinstance(f, LinkDrop):
                states.append(f.start(n_agents, stream, t0, t_end, r_com=r_com))
            else:
                states.append(f.start(n_agents, stream, t0, t_end))
        return FaultRealisation(states)
