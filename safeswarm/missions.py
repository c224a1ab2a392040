"""Missions: where a fleet starts, where it must go, and for how long.

A :class:`Mission` is expressed in metres of its :class:`~safeswarm.geo.LocalFrame`
(``frame=None`` for analytic, already-metric fields). It serialises to JSON so that a
trajectory or a study can store everything needed to rerun it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from safeswarm._checks import check_numbers, is_number
from safeswarm.config import JsonRecord
from safeswarm.geo import LocalFrame

__all__ = [
    "Mission",
    "as_positions",
    "demo_mission",
    "lattice_offsets",
    "load_missions",
    "save_missions",
]


def as_positions(xy: Any, name: str = "positions") -> np.ndarray:
    """Validate and return positions as a float64 array of shape (N, 2) [m].

    Raises ``ValueError`` naming ``name`` for a wrong shape, an empty fleet or non-finite
    entries.
    """
    arr = np.asarray(xy, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0:
        raise ValueError(f"{name}: expected an array of shape (N, 2) with N >= 1, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
        raise ValueError(f"{name}: non-finite coordinates in rows {bad[:10].tolist()}")
    return arr


def _first_coincident(starts: np.ndarray) -> tuple[int, int] | None:
    """The first pair (i, j), i < j, of vessels with exactly equal start positions, or None.

    Rows sorted lexicographically put equal positions side by side: O(N log N).
    """
    order = np.lexsort((starts[:, 1], starts[:, 0]))
    ranked = starts[order]
    same = np.flatnonzero(np.all(ranked[1:] == ranked[:-1], axis=1))
    if same.size == 0:
        return None
    pairs = np.sort(np.column_stack([order[same], order[same + 1]]), axis=1)
    i, j = pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))[0]]
    return int(i), int(j)


@dataclass(frozen=True, eq=False)
class Mission(JsonRecord):
    """One fleet mission.

    Parameters
    ----------
    t0 : float
        Start time [s] (POSIX seconds, UTC, for geographic fields).
    starts : array (N, 2)
        Start positions [m] in the mission frame.
    target : (x, y)
        Centre of the target disk [m].
    target_radius : float
        Radius of the target disk [m] (paper: 0.1 degree, about 11.1 km).
    duration : float
        Mission length T [s] (paper: 144 h).
    frame : LocalFrame or None
        Frame the metres refer to; ``None`` for analytic metric fields.
    name : str
        Free-form identifier.
    """

    t0: float
    starts: np.ndarray
    target: tuple[float, float]
    target_radius: float = 11_100.0
    duration: float = 144 * 3600.0
    frame: LocalFrame | None = None
    name: str = ""

    def __post_init__(self) -> None:
        """Check types first, then values; ``ValueError`` names the field.

        Types: numbers are ints or floats, never strings or bools. Values: positions of shape
        (N, 2), finite, no two vessels at the same point; a finite target, t0; a finite positive
        radius and duration.
        """
        for name in ("t0", "target_radius", "duration"):
            value = getattr(self, name)
            if not is_number(value):
                raise ValueError(f"{name}: expected a number, got {type(value).__name__} {value!r}")
        check_numbers(self.starts, "starts")
        check_numbers(self.target, "target")
        if not isinstance(self.name, str):
            raise ValueError(
                f"name: expected a string, got {type(self.name).__name__} {self.name!r}"
            )
        starts = as_positions(self.starts, "starts").copy()
        pair = _first_coincident(starts)
        if pair is not None:
            i, j = pair
            raise ValueError(
                f"starts: vessels {i} and {j} start at the same point {starts[i].tolist()} "
                "(coincident vessels never separate)"
            )
        starts.setflags(write=False)
        object.__setattr__(self, "starts", starts)
        target = np.asarray(self.target, dtype=float)
        if target.shape != (2,) or not np.all(np.isfinite(target)):
            raise ValueError(f"target: expected two finite coordinates, got {self.target!r}")
        object.__setattr__(self, "target", (float(target[0]), float(target[1])))
        if not np.isfinite(self.t0):
            raise ValueError(f"t0: must be finite, got {self.t0!r}")
        object.__setattr__(self, "t0", float(self.t0))
        for name in ("target_radius", "duration"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be finite and positive, got {value!r}")
            object.__setattr__(self, name, float(value))

    @property
    def n_agents(self) -> int:
        """Number of vessels N (rows of ``starts``)."""
        return self.starts.shape[0]

    @property
    def target_xy(self) -> np.ndarray:
        """Target centre as an array of shape (2,) [m]."""
        return np.array(self.target)

    def to_dict(self) -> dict[str, Any]:
        """The mission as a dict of plain JSON types (the inverse of :meth:`from_dict`)."""
        return {
            "t0": self.t0,
            "starts": self.starts.tolist(),
            "target": list(self.target),
            "target_radius": self.target_radius,
            "duration": self.duration,
            "frame": None if self.frame is None else self.frame.to_dict(),
            "name": self.name,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Mission:
        """Inverse of :meth:`to_dict`; ``ValueError`` for anything but a table (a dict)."""
        if not isinstance(d, Mapping):
            shown = "null" if d is None else f"{type(d).__name__} {d!r}"
            raise ValueError(f"expected a mission table (JSON object), got {shown}")
        d = dict(d)
        frame = d.pop("frame", None)
        return cls(frame=None if frame is None else LocalFrame(**frame), **d)


def save_missions(missions: list[Mission], path: str | Path) -> Path:
    """Write missions to a JSON file (everything needed to rerun them).

    Raises ``ValueError`` for a path that does not end in ``.json`` (the only format).
    """
    path = Path(path)
    if path.suffix != ".json":
        raise ValueError(f"missions are saved as JSON: the path must end in .json, got {path}")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps({"missions": [m.to_dict() for m in missions]}, indent=1))
    tmp.replace(path)
    return path


def load_missions(path: str | Path) -> list[Mission]:
    """Missions from a JSON file: :func:`save_missions`'s ``{"missions": [...]}`` or a list.

    Raises ``ValueError`` for a missing file, invalid JSON or an invalid mission (named by its
    position in the file).
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError as err:
        raise ValueError(f"missions file not found: {path}") from err
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: invalid JSON: {err}") from err
    if isinstance(data, dict):
        data = data.get("missions")
    if not isinstance(data, list) or not data:
        raise ValueError(f"{path}: expected a non-empty JSON list of missions")
    missions = []
    for i, entry in enumerate(data):
        try:
            missions.append(Mission.from_dict(entry))
        except (TypeError, ValueError) as err:
            raise ValueError(f"{path}: mission {i}: {err}") from err
    return missions


def lattice_offsets(n: int, spacing: float) -> np.ndarray:
    """Offsets (n, 2) [m] of a near-square lattice (ceil(sqrt n) columns), centred on 0.

    Vessel k sits at spacing (k mod c, k div c) minus the lattice's mean, c = ceil(sqrt n).
    """
    cols = math.ceil(math.sqrt(n))
    idx = np.arange(n)
    lattice = np.column_stack([idx % cols, idx // cols]).astype(float)
    return spacing * (lattice - lattice.mean(axis=0))


def demo_mission(n_agents: int = 30, hours: float = 144.0, spacing: float = 4000.0) -> Mission:
    """The demo's mission: a connected lattice of vessels in the west gyre of the double gyre.

    Vessels start on a near-square lattice (:func:`lattice_offsets`) with ``spacing`` [m]
    (< R_com, so the network is connected) centred at (95 km, 120 km), astride the separatrix
    between the two gyres of the default 200 km double gyre; the target disk (radius 10 km)
    is at (150 km, 60 km), in the east gyre.
    """
    return Mission(
        t0=0.0,
        starts=np.array([95e3, 120e3]) + lattice_offsets(n_agents, spacing),
        target=(150e3, 60e3),
        target_radius=10e3,
        duration=hours * 3600.0,
        name="demo-double-gyre",
    )
