"""Faults of the messages between vessels: dropped links and stale positions."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from safeswarm._checks import number, probability
from safeswarm.faults.base import Fault, FaultMission, FaultState


class _LinkDropState(FaultState):
    """Per-pair drop chains over the upper triangle (i < j) of the fleet's pairs."""

    def __init__(self, fault: LinkDrop, n: int, rng: np.random.Generator, r_com: float) -> None:
        self.p, self.rng, self.r_com, self.n = fault.p, rng, r_com, n
        self.iu, self.ju = np.triu_indices(n, k=1)
        self.a, self.b = fault.transition_probabilities()
        self.bad: np.ndarray | None = None

    def delivered(self, t: float, q: np.ndarray) -> np.ndarray:
        m = self.iu.size
        if self.a is None or self.b is None:  # independent drops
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
    true positions: the radio's reach depends on where the vessels are, not on where their
    noisy positions say they are. So under position noise a dropped pair tells a filter that
    the pair is truly within R_com, even where its observed distance is beyond (in an audit
    at sigma = 2 km, 41 of 169 dropped pair-steps). safeswarm's filters do not use that
    inference: a dropped pair is unseen, nothing more; a filter that did would learn about
    the true positions through the fault model. Every pair (i < j) carries its own drop process,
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
        p = probability(self.p, "p")
        object.__setattr__(self, "p", p)
        if self.burst_mean is not None:
            length = number(self.burst_mean, "burst_mean", low=1.0)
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
        """Name with the parameters, e.g. ``links_p0.1`` or ``links_p0.1_burst5``."""
        parts = [f"links_p{self.p:g}"]
        if self.burst_mean is not None:
            parts.append(f"burst{self.burst_mean:g}")
        return "_".join(parts)

    def to_dict(self) -> dict[str, Any]:
        """Parameters by name, ``burst_mean`` left out when None."""
        return {k: v for k, v in super().to_dict().items() if v is not None}

    def start(self, mission: FaultMission, rng: np.random.Generator) -> FaultState:
        """The drop chains of the pairs within the mission's R_com."""
        return _LinkDropState(self, mission.n_agents, rng, float(mission.r_com))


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
    """Stale positions: each vessel knows its own position now, the others' k steps before.

    Vessel i sees the others' positions from k control steps before,

        views[i, j] = q~_j(t_{max(m - k, 0)}),  views[i, i] = q~_i(t_m)

    at step m, with q~ the observed positions (after noise, if any), clamped at t0: for the
    first k steps the others are seen at their start positions (there is no older message).
    All vessels receive the same delayed message of vessel j. The performance policy still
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
        """Name with the delay, e.g. ``stale_k1``."""
        return f"stale_k{self.k}"

    def start(self, mission: FaultMission, rng: np.random.Generator) -> FaultState:
        """The per-mission state: the observed positions of the last k + 1 steps."""
        return _StaleState(self.k)


#: Fault kinds by name, in the order a :class:`FaultSet` applies them (new kinds go last,
#: so that the random stream of each kind, by its place here, stays the same).
