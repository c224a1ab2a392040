"""Frozen parameter dataclasses with the paper's Table II as defaults.

Every parameter object validates itself on construction and raises a ``ValueError`` that
names the offending field. Objects serialise to plain dicts (and JSON) so that they can be
stored in trajectory attributes and study specs, and be rebuilt exactly.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from safeswarm._checks import (
    did_you_mean,
    finite_positive,
    is_number,
    number,
    number_array,
    require,
)

__all__ = ["SWARM_FIELDS", "JsonRecord", "SimSettings", "SwarmParams", "is_number"]


class JsonRecord:
    """Mixin: JSON, equality and hashing of a value object from its ``to_dict``.

    A subclass defines ``to_dict()`` (plain JSON types) and the classmethod ``from_dict``
    (its inverse); equality is equality of the dicts, so objects holding arrays compare by
    value, and the hash is that of the JSON text.
    """

    def to_dict(self) -> dict[str, Any]:
        """The object as a dict of plain JSON types (the subclass defines it)."""
        raise NotImplementedError

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Any:
        """The object from a dict of :meth:`to_dict` (the subclass defines it)."""
        raise NotImplementedError

    def to_json(self) -> str:
        """The object as JSON text (the dict of :meth:`to_dict`)."""
        return json.dumps(self.to_dict())

    @classmethod
    def from_json(cls, text: str) -> Any:
        """Inverse of :meth:`to_json`."""
        return cls.from_dict(json.loads(text))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, type(self)) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(self.to_json())


@dataclass(frozen=True, eq=False)
class SwarmParams(JsonRecord):
    """Parameters of the fleet and of the paper's safety layer (Table II).

    Parameters
    ----------
    u_max : float or array of shape (N,)
        Maximum thrust speed of each vessel [m/s]. An array gives a heterogeneous fleet.
    r_com : float
        Communication range R_com [m]: vessels i, j are linked iff |q_i - q_j| < R_com.
    r_coll : float
        Collision distance R_coll [m]: a pair closer than this has collided.
    epsilon : float
        Hysteresis width eps [m]: a missing link is only added when |q_ij| < R_com - eps.
    kappa : float
        Shape factor of the connected potential kappa R / (d (R - d)) [-].
    rho : float
        Offset of the softmax safety weight c1 = e^|g| / (e^|g| + e^rho) [-].
    """

    u_max: float | np.ndarray = 0.1
    r_com: float = 9000.0
    r_coll: float = 100.0
    epsilon: float = 300.0
    kappa: float = 2.0
    rho: float = 1.0

    def __post_init__(self) -> None:
        u_max = self.u_max
        if isinstance(u_max, np.ndarray) and u_max.ndim == 0:
            u_max = u_max[()]  # a 0-d array: its scalar
        if is_number(u_max):
            finite_positive(float(u_max), "u_max")
            object.__setattr__(self, "u_max", float(u_max))
        else:
            require(
                isinstance(u_max, list | tuple | np.ndarray),
                "u_max",
                f"expected a number or a list of numbers, got {type(u_max).__name__} {u_max!r}",
            )
            arr = number_array(u_max, "u_max")
            require(arr.ndim == 1 and arr.size > 0, "u_max", "an array must be 1-D, non-empty")
            require(
                bool(np.all(np.isfinite(arr) & (arr > 0))),
                "u_max",
                "every entry must be finite and positive",
            )
            arr.setflags(write=False)
            object.__setattr__(self, "u_max", arr)
        for name in ("r_com", "r_coll", "epsilon", "kappa"):
            finite_positive(getattr(self, name), name)
        number(self.rho, "rho")
        require(
            self.epsilon < self.r_com,
            "epsilon",
            f"must be smaller than r_com ({self.r_com}), got {self.epsilon}",
        )
        require(
            self.r_coll < self.r_com,
            "r_coll",
            f"must be smaller than r_com ({self.r_com}), got {self.r_coll}",
        )

    def u_max_array(self, n: int) -> np.ndarray:
        """Per-vessel maximum thrust as an array of shape (n,) [m/s].

        Raises ``ValueError`` when a heterogeneous ``u_max`` does not have ``n`` entries.
        """
        if isinstance(self.u_max, np.ndarray):
            if self.u_max.shape != (n,):
                raise ValueError(f"u_max: has {self.u_max.size} entries but the fleet has {n}")
            return self.u_max
        return np.full(n, self.u_max)

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dict of the parameters (arrays become lists)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        if isinstance(d["u_max"], np.ndarray):
            d["u_max"] = d["u_max"].tolist()
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SwarmParams:
        """Inverse of :meth:`to_dict`.

        Raises ``ValueError`` for keys that are not parameters (naming them) and for the
        invalid values the constructor refuses.
        """
        known = [f.name for f in fields(cls)]
        unknown = sorted(set(d) - set(known))
        hint = did_you_mean(unknown, known)
        require(not unknown, "swarm", f"unknown keys {unknown}{hint}; known: {known}")
        return cls(**d)


#: The field names of :class:`SwarmParams`: a filter argument of one of these names sets it in
#: the copy of the fleet parameters that filter receives (sweeps and study specs).
SWARM_FIELDS: frozenset[str] = frozenset(f.name for f in fields(SwarmParams))


@dataclass(frozen=True)
class SimSettings:
    """Settings of the simulator's step loop.

    Parameters
    ----------
    dt : float
        Control period [s]: the policy and the safety filter are evaluated every dt and
        their output is held constant over the step (paper: 600 s).
    substep : float
        RK4 sub-step [s] used to integrate q' = v(q, t) + u within one control period.
        ``dt`` must be an integer multiple of it.
    """

    dt: float = 600.0
    substep: float = 60.0

    def __post_init__(self) -> None:
        finite_positive(self.dt, "dt")
        finite_positive(self.substep, "substep")
        ratio = self.dt / self.substep
        require(
            abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1,
            "substep",
            f"dt ({self.dt}) must be an integer multiple of substep ({self.substep})",
        )

    @property
    def n_substeps(self) -> int:
        """Number of RK4 sub-steps per control period."""
        return round(self.dt / self.substep)

    def to_dict(self) -> dict[str, Any]:
        """The parameters as a dict of plain JSON types (field name to value)."""
        return asdict(self)
