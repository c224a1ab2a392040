"""The tables of a study spec: a world, a safety filter, the HJ planner, a fault level.

Each is a frozen dataclass checked when it is built (types before values, every error a
:class:`~safeswarm.errors.StudyError` naming the spec's key, e.g. ``planner.dx: expected a
number, got '5000'``) that serialises to the dict of its TOML table (``to_dict``); the study
spec that holds them is :class:`~safeswarm.experiment.spec.StudySpec`. The planner's HJ
settings are :class:`~safeswarm.hjr.settings.HJSettings`' own: their defaults and value checks
live there only.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, TypedDict

from safeswarm._checks import did_you_mean
from safeswarm.config import is_number
from safeswarm.errors import StudyError
from safeswarm.faults import FAULTS, FaultSet, fault_from_dict
from safeswarm.filters.registry import FilterFactory, UnknownFilterError, is_import_path, resolve
from safeswarm.hjr.settings import Boundary, HJSettings, NearObstacles, Scheme, TargetInterior

__all__ = [
    "DEFAULT_WORLD",
    "MAX_HOURS",
    "PLANNER_HJ_FIELDS",
    "FaultLevel",
    "FilterSpec",
    "Params",
    "PlannerSpec",
    "WorldSpec",
    "checked_table",
    "default_label",
    "expect",
    "fault_level",
    "filter_spec",
    "freeze_params",
    "is_int",
    "is_list_of",
    "shown",
]

#: Longest mission a study runs [h]: ten years (of 365.25 days). It bounds ``hours``, a
#: missions file's durations and ``planner.horizon``; the synthetic Gulf spans 40 years and
#: the paper's missions last 144 h, so only a mistyped value (``hours = 1e300``) is refused.
MAX_HOURS: float = 10 * 365.25 * 24.0

#: The world of a spec without ``[world] name`` (and of ``safeswarm compare`` and ``safeswarm
#: sweep`` without ``--spec`` or ``--world``): the embedded synthetic Gulf of Mexico. The
#: analytic double gyre is ``"double-gyre"``; every world is in
#: :data:`safeswarm.experiment.worlds.WORLDS`.
DEFAULT_WORLD: str = "gulf"

Params = tuple[tuple[str, Any], ...]
_LABEL = re.compile(r"[A-Za-z0-9._-]+")
_FAULT_LABEL = re.compile(r"[A-Za-z0-9._+-]+")


def shown(value: Any) -> str:
    """A value as a spec writer sees it: ``true``/``false`` for bools, else its repr."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def expect(condition: bool, key: str, expected: str, value: Any) -> None:
    """``StudyError("key: expected ..., got ...")`` unless ``condition`` (a type check)."""
    if not condition:
        raise StudyError(f"{key}: expected {expected}, got {shown(value)}")


def checked_table(
    entry: Any, where: str, known: Sequence[str], required: Sequence[str] = ()
) -> dict[str, Any]:
    """The spec table ``entry`` as a dict, once it is a table of ``known`` keys with ``required``.

    Raises
    ------
    StudyError
        Naming ``where``: ``entry`` is not a table, has keys not in ``known`` (with the nearest
        known names), or lacks one of ``required``.
    """
    expect(isinstance(entry, Mapping), where, "a table", entry)
    if unknown := sorted(set(entry) - set(known)):
        raise StudyError(
            f"{where}: unknown keys {unknown}{did_you_mean(unknown, known)}; known: {list(known)}"
        )
    if missing := [k for k in required if k not in entry]:
        raise StudyError(f"{where}: missing keys {missing}")
    return dict(entry)


def is_int(value: Any) -> bool:
    """Whether ``value`` is an int (a bool is not)."""
    return isinstance(value, int) and not isinstance(value, bool)


def is_list_of(value: Any, kind: type | tuple[type, ...]) -> bool:
    """Whether ``value`` is a list or tuple whose items are all instances of ``kind``."""
    return isinstance(value, list | tuple) and all(isinstance(v, kind) for v in value)


def _freeze(value: Any, where: str) -> Any:
    """TOML/JSON value -> hashable value (lists become tuples); tables are refused."""
    if isinstance(value, list | tuple):
        return tuple(_freeze(v, where) for v in value)
    if isinstance(value, Mapping):
        raise StudyError(f"{where}: nested tables are not supported, got {dict(value)!r}")
    return value


def _thaw(value: Any) -> Any:
    return [_thaw(v) for v in value] if isinstance(value, tuple) else value


def freeze_params(d: Mapping[str, Any], where: str) -> Params:
    """Keyword arguments as a sorted tuple of (name, value) pairs (hashable, frozen)."""
    return tuple(sorted((str(k), _freeze(v, f"{where}.{k}")) for k, v in d.items()))


@dataclass(frozen=True)
class WorldSpec:
    """A world by registry name and its keyword parameters.

    See :data:`safeswarm.experiment.worlds.WORLDS`. The name defaults to
    :data:`DEFAULT_WORLD`, the synthetic Gulf (``WorldSpec()`` is ``WorldSpec("gulf")``).
    """

    name: str = DEFAULT_WORLD
    params: Params = ()

    def __post_init__(self) -> None:
        expect(isinstance(self.name, str), "world.name", "a string", self.name)

    @property
    def kwargs(self) -> dict[str, Any]:
        """The world's keyword parameters."""
        return dict(self.params)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict in the TOML layout (``name`` and the parameters)."""
        return {"name": self.name, **{k: _thaw(v) for k, v in self.params}}


def default_label(factory: FilterFactory) -> str:
    """The row label of a filter given by import path and no ``label``.

    The class's ``name`` attribute when the class itself (or a base class outside the
    ``safeswarm`` package) sets it to a valid label; else the class's (or function's) name
    lower-cased. A ``name`` inherited from safeswarm's own classes ("filter" of
    :class:`~safeswarm.filters.SafetyFilter`, "cbf" of :class:`~safeswarm.filters.CBFQP`)
    is not used for a subclass: its rows would read as the package's layer.
    """
    owners = factory.__mro__ if isinstance(factory, type) else (factory,)
    for owner in owners:
        if "name" in vars(owner):
            name = vars(owner)["name"]
            own = owner is factory or not owner.__module__.startswith("safeswarm.")
            if own and isinstance(name, str) and _LABEL.fullmatch(name):
                return name
            break
    return factory.__name__.lower()


@dataclass(frozen=True)
class FilterSpec:
    """A safety filter by registry name or import path, its arguments and a row label.

    The arguments are its constructor's keyword arguments.

    Exactly one of ``name`` (a registered filter, TOML ``name = "lisic"``) and
    ``class_path`` (an import path ``"module.path:ClassName"``, TOML ``class = "..."``, see
    :func:`safeswarm.filters.registry.resolve`) is given. The filter is built as
    ``cls(params=SwarmParams, **kwargs)`` when its constructor takes ``params``, else
    ``cls(**kwargs)``. A ``class_path`` without a ``label`` is imported here, once, to find
    its default label (:func:`default_label`), which is then stored as ``label``: the
    spec's dict (a run directory's ``spec.json``) carries it, so reading a run back never
    imports the class.
    """

    name: str = ""
    params: Params = ()
    label: str = ""
    class_path: str = ""

    def __post_init__(self) -> None:
        expect(isinstance(self.name, str), "filters: name", "a string", self.name)
        expect(isinstance(self.class_path, str), "filters: class", "a string", self.class_path)
        if bool(self.name) == bool(self.class_path):
            raise StudyError(
                "filters: give either 'name' (a registered filter) or 'class' (an import "
                f"path 'module.path:ClassName'), got name = {self.name!r}, "
                f"class = {self.class_path!r}"
            )
        if is_import_path(self.name):
            raise StudyError(
                f"filters: name {self.name!r} is an import path: write class = {self.name!r}"
            )
        if self.class_path and not is_import_path(self.class_path):
            raise StudyError(
                f"filters: class {self.class_path!r}: expected an import path "
                "'module.path:ClassName' (a registered filter is given as name = ...)"
            )
        expect(isinstance(self.label, str), f"filters: {self.target}: label", "a string",
                self.label)  # fmt: skip
        if self.class_path and not self.label:
            try:
                factory = resolve(self.class_path)
            except UnknownFilterError as err:
                raise StudyError(f"filters: {err}") from err
            object.__setattr__(self, "label", default_label(factory))
        if not _LABEL.fullmatch(self.key):
            raise StudyError(
                f"filters: name/label {self.key!r} must be letters, digits, '.', '_' or '-' "
                "(it names files)"
            )

    @classmethod
    def parse(cls, text: str) -> FilterSpec:
        """The filter of a name as a list entry or a command line gives it.

        An import path (with a ``":"``) as ``class_path``, anything else as a registry ``name``.
        """
        return cls(class_path=text) if is_import_path(text) else cls(text)

    @property
    def target(self) -> str:
        """What the filter is resolved from.

        The import path, else the registry name (:func:`safeswarm.filters.registry.resolve` takes
        either).
        """
        return self.class_path or self.name

    @property
    def key(self) -> str:
        """Row label in the results table: ``label`` or, by default, ``name``."""
        return self.label or self.name

    @property
    def kwargs(self) -> dict[str, Any]:
        """The filter's constructor keyword arguments."""
        return dict(self.params)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict in the TOML layout (``name`` or ``class``, the arguments, ``label``)."""
        head = {"class": self.class_path} if self.class_path else {"name": self.name}
        d: dict[str, Any] = {**head, **{k: _thaw(v) for k, v in self.params}}
        if self.label:
            d["label"] = self.label
        return d


#: The solver's own settings: the planner's HJ settings start from their defaults.
_SOLVER = HJSettings()


class _PlannerHJFields(TypedDict):
    """The :class:`HJSettings` keywords a study's planner sets besides ``dx``."""

    scheme: Scheme
    target_interior: TargetInterior
    boundary: Boundary
    near_obstacles: NearObstacles


#: The fields of :class:`HJSettings` a study's planner sets besides ``dx``.
PLANNER_HJ_FIELDS: tuple[str, ...] = tuple(_PlannerHJFields.__annotations__)


@dataclass(frozen=True)
class PlannerSpec:
    """Settings of the HJ performance planner (:class:`safeswarm.hjr.HJPlanner`).

    Parameters
    ----------
    dx : float or None
        Grid spacing [m]; None: the world's ``hj_dx`` (2 km on the 200 km double gyre,
        4 km = the 1/25 degree HYCOM grid in the Gulf).
    margin : float
        Margin [m] around fleet and target, clipped to the field's domain.
    scheme, target_interior, boundary, near_obstacles : str
        The planner's :class:`~safeswarm.hjr.settings.HJSettings` of these names (their
        defaults and allowed values are that class's): the spatial scheme (one of
        :data:`safeswarm.hjr.schemes.SCHEMES`), the values inside the target ("profile" pulls
        vessels inside the target toward its centre, "flat", the original code's, does not
        steer them once they are well inside), the grid's edge (a wall, "obstacle", or
        linear extrapolation, "extrapolate") and the differences next to land, walls and the
        target (first order, "upwind1", or the scheme's own, "scheme").
    horizon : float or None
        Tube length [s], at most :data:`MAX_HOURS` h; None: the mission duration.
    """

    dx: float | None = None
    margin: float = 100_000.0
    scheme: Scheme = _SOLVER.scheme
    horizon: float | None = None
    target_interior: TargetInterior = _SOLVER.target_interior
    boundary: Boundary = _SOLVER.boundary
    near_obstacles: NearObstacles = _SOLVER.near_obstacles

    def __post_init__(self) -> None:
        for name in ("dx", "margin", "horizon"):
            value = getattr(self, name)
            if value is None and name != "margin":
                continue
            expect(is_number(value), f"planner.{name}", "a number", value)
            if name != "dx" and not (math.isfinite(value) and value > 0):
                raise StudyError(f"planner.{name}: must be a finite positive number, got {value!r}")
        if self.horizon is not None and self.horizon > MAX_HOURS * 3600.0:
            raise StudyError(
                f"planner.horizon: {self.horizon!r} s is longer than the longest mission "
                f"(MAX_HOURS = {MAX_HOURS:g} h, ten years)"
            )
        for name in PLANNER_HJ_FIELDS:
            expect(isinstance(getattr(self, name), str), f"planner.{name}", "a string",
                   getattr(self, name))  # fmt: skip
        try:  # the values: HJSettings' checks (dx None: the world's, checked there)
            HJSettings(dx=self.dx, **self._hj_fields())
        except ValueError as err:  # HJSettings names the field first: "scheme: ..."
            raise StudyError(f"planner.{err}") from err

    def _hj_fields(self) -> _PlannerHJFields:
        return _PlannerHJFields(
            scheme=self.scheme,
            target_interior=self.target_interior,
            boundary=self.boundary,
            near_obstacles=self.near_obstacles,
        )

    def hj(self, default_dx: float) -> HJSettings:
        """The planner's :class:`HJSettings`.

        ``dx`` (else ``default_dx``, the world's) and :data:`PLANNER_HJ_FIELDS`; the other settings
        are the solver's defaults.
        """
        return HJSettings(dx=self.dx if self.dx is not None else default_dx, **self._hj_fields())

    def to_dict(self) -> dict[str, Any]:
        """Plain dict in the TOML layout (None entries left out)."""
        return {
            f.name: getattr(self, f.name) for f in fields(self) if getattr(self, f.name) is not None
        }


@dataclass(frozen=True)
class FaultLevel:
    """One fault level of a study: faults applied together and the row label.

    Its rows carry ``fault = key``: ``label``, by default the set's own label
    (:attr:`FaultSet.label`, e.g. ``noise_sigma50``; ``none`` for a level without faults).
    """

    faults: FaultSet = field(default_factory=FaultSet)
    label: str = ""

    def __post_init__(self) -> None:
        expect(isinstance(self.faults, FaultSet), "faults", "a FaultSet", self.faults)
        expect(isinstance(self.label, str), "faults: label", "a string", self.label)
        if not _FAULT_LABEL.fullmatch(self.key):
            raise StudyError(
                f"faults: label {self.key!r} must be letters, digits, '.', '_', '-' or '+' "
                "(it names files)"
            )

    @property
    def key(self) -> str:
        """The level's value in the ``fault`` column."""
        return self.label or self.faults.label

    def to_dict(self) -> dict[str, Any]:
        """Plain dict in the TOML layout (``label`` and the faults by kind)."""
        d: dict[str, Any] = {"label": self.label} if self.label else {}
        return {**d, **self.faults.to_dict()}


def fault_level(entry: Any, i: int) -> FaultLevel:
    """A ``[[faults]]`` table: an optional ``label`` and one table of parameters per kind."""
    expect(isinstance(entry, Mapping), f"faults[{i}]", "a table of fault tables", entry)
    entry = dict(entry)
    label = entry.pop("label", "")
    unknown = sorted(set(entry) - set(FAULTS))
    if unknown:
        raise StudyError(
            f"faults[{i}]: unknown faults {unknown}; known: {list(FAULTS)} (and label)"
        )
    faults = []
    for kind, params in entry.items():
        where = f"faults[{i}].{kind}"
        expect(isinstance(params, Mapping), where, "a table of parameters", params)
        try:
            faults.append(fault_from_dict(kind, dict(params)))
        except ValueError as err:
            raise StudyError(f"{where}: {err}") from err
    return FaultLevel(FaultSet(tuple(faults)), label)


def filter_spec(entry: Any, i: int) -> FilterSpec:
    """The :class:`FilterSpec` of entry ``i`` of the spec's filter list (a name or a table)."""
    if isinstance(entry, str):
        return FilterSpec.parse(entry)
    if not isinstance(entry, Mapping) or ("name" in entry) == ("class" in entry):
        raise StudyError(
            f"filters[{i}]: expected a table with a 'name' or a 'class' (not both), got "
            f"{shown(entry)}"
        )
    entry = dict(entry)
    name, class_path = entry.pop("name", ""), entry.pop("class", "")
    label = entry.pop("label", "")
    expect(isinstance(name, str), f"filters[{i}].name", "a string", name)
    expect(isinstance(class_path, str), f"filters[{i}].class", "a string", class_path)
    expect(isinstance(label, str), f"filters[{i}].label", "a string", label)
    return FilterSpec(name, freeze_params(entry, f"filters[{i}]"), label, class_path)
