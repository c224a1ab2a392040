"""The study spec: which world, missions, filters and settings a comparison runs.

A :class:`StudySpec` is a tree of frozen dataclasses. It is read from TOML once at the edge
(:func:`load_spec`) or built from command-line flags, and it serialises to a plain dict
(:meth:`StudySpec.to_dict`, stored as ``spec.json`` in the run directory) that
:func:`spec_from_dict` turns back into an equal spec. The TOML layout is the dict layout::

    seed = 0
    n_missions = 1000          # or: missions_file = "missions.json"
    n_agents = 30
    hours = 144.0
    settings = ["hc-hc", "fc-hc"]
    save_trajectories = false

    [world]
    name = "double-gyre"       # further keys: the world's parameters
    forecast_error = 0.3

    [[filters]]
    name = "passthrough"

    [[filters]]
    name = "lisic"             # further keys: the filter's constructor arguments
    label = "lisic-1km"        # optional row label (default: the name)
    length_scale = 1000.0

    [[filters]]
    class = "mypkg.filters:MyLayer"   # a filter class outside the registry, by import path
    gain = 2.0                 # (default label: the class's own ``name``, else "mylayer")

    [[faults]]                 # optional fault levels (safeswarm.faults): every mission x
    label = "gnss50"           # setting x filter runs once per level, column ``fault``
    noise = { sigma = 50.0 }   # one table per fault kind: noise, failure, actuation

    [[faults]]                 # a level without faults: label "none"

    [swarm]                    # SwarmParams (paper Table II defaults)
    [sim]                      # SimSettings (dt, substep)
    [planner]                  # PlannerSpec (HJ grid spacing, margin, scheme, horizon)
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from safeswarm.config import SimSettings, SwarmParams, is_number
from safeswarm.errors import StudyError
from safeswarm.faults import FAULTS, FaultSet, fault_from_dict
from safeswarm.filters.registry import FilterFactory, UnknownFilterError, is_import_path, resolve
from safeswarm.hjr.schemes import SCHEMES
from safeswarm.hjr.settings import BOUNDARIES, NEAR_OBSTACLES, TARGET_INTERIORS, HJSettings

__all__ = [
    "MAX_HOURS",
    "SETTINGS",
    "FaultLevel",
    "FilterSpec",
    "PlannerSpec",
    "StudyError",
    "StudySpec",
    "WorldSpec",
    "default_label",
    "load_spec",
    "spec_from_dict",
]

#: Forecast settings: who plans on what. "hc-hc": planner and predictive filters see the
#: truth (hindcast); "fc-hc": they see the world's forecasts, the vessels move in the truth.
SETTINGS: tuple[str, ...] = ("hc-hc", "fc-hc")

#: Number of sampled missions when neither ``n_missions`` nor a missions file is given.
DEFAULT_N_MISSIONS = 10

#: Longest mission a study runs [h]: ten years (of 365.25 days). It bounds ``hours``, a
#: missions file's durations and ``planner.horizon``; the synthetic Gulf spans 40 years and
#: the paper's missions last 144 h, so only a mistyped value (``hours = 1e300``) is refused.
MAX_HOURS: float = 10 * 365.25 * 24.0

Params = tuple[tuple[str, Any], ...]
_LABEL = re.compile(r"[A-Za-z0-9._-]+")
_FAULT_LABEL = re.compile(r"[A-Za-z0-9._+-]+")


def _shown(value: Any) -> str:
    """A value as a spec writer sees it: ``true``/``false`` for bools, else its repr."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)


def _expect(condition: bool, key: str, expected: str, value: Any) -> None:
    """``StudyError("key: expected ..., got ...")`` unless ``condition`` (a type check)."""
    if not condition:
        raise StudyError(f"{key}: expected {expected}, got {_shown(value)}")


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_string_list(value: Any) -> bool:
    return isinstance(value, list | tuple) and all(isinstance(v, str) for v in value)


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
    """A world by registry name (see :data:`safeswarm.experiment.worlds.WORLDS`) and its
    keyword parameters."""

    name: str = "double-gyre"
    params: Params = ()

    def __post_init__(self) -> None:
        _expect(isinstance(self.name, str), "world.name", "a string", self.name)

    @property
    def kwargs(self) -> dict[str, Any]:
        return dict(self.params)

    def to_dict(self) -> dict[str, Any]:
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
    """A safety filter by registry name or import path, its constructor keyword arguments
    and a row label.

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
        _expect(isinstance(self.name, str), "filters: name", "a string", self.name)
        _expect(isinstance(self.class_path, str), "filters: class", "a string", self.class_path)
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
        _expect(isinstance(self.label, str), f"filters: {self.target}: label", "a string",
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
        """The filter of a name as a list entry or a command line gives it: an import path
        (with a ``":"``) as ``class_path``, anything else as a registry ``name``."""
        return cls(class_path=text) if is_import_path(text) else cls(text)

    @property
    def target(self) -> str:
        """What the filter is resolved from: the import path, else the registry name
        (:func:`safeswarm.filters.registry.resolve` takes either)."""
        return self.class_path or self.name

    @property
    def key(self) -> str:
        """Row label in the results table: ``label`` or, by default, ``name``."""
        return self.label or self.name

    @property
    def kwargs(self) -> dict[str, Any]:
        return dict(self.params)

    def to_dict(self) -> dict[str, Any]:
        head = {"class": self.class_path} if self.class_path else {"name": self.name}
        d: dict[str, Any] = {**head, **{k: _thaw(v) for k, v in self.params}}
        if self.label:
            d["label"] = self.label
        return d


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
    scheme : str
        Spatial scheme, one of :data:`safeswarm.hjr.schemes.SCHEMES` ("weno5", "weno5-shared",
        "eno2", "upwind1").
    horizon : float or None
        Tube length [s], at most :data:`MAX_HOURS` h; None: the mission duration.
    target_interior : {"profile", "flat"}
        Values inside the target (:class:`~safeswarm.hjr.settings.HJSettings`): "profile"
        pulls vessels inside the target toward its centre, "flat" (the original code's) does
        not steer them once they are well inside.
    boundary : {"obstacle", "extrapolate"}
        The HJ grid's edge (:class:`~safeswarm.hjr.settings.HJSettings`): a wall
        ("obstacle", the default), or linear extrapolation (safeswarm before issue 16).
    near_obstacles : {"upwind1", "scheme"}
        The HJ differences next to land, walls and the target: first order ("upwind1", the
        default), or the scheme's own (safeswarm before issue 16).
    """

    dx: float | None = None
    margin: float = 100_000.0
    scheme: str = "weno5"
    horizon: float | None = None
    target_interior: str = "profile"
    boundary: str = "obstacle"
    near_obstacles: str = "upwind1"

    def __post_init__(self) -> None:
        for name in ("dx", "margin", "horizon"):
            value = getattr(self, name)
            if value is None and name != "margin":
                continue
            _expect(is_number(value), f"planner.{name}", "a number", value)
            if not (math.isfinite(value) and value > 0):
                raise StudyError(f"planner.{name}: must be a finite positive number, got {value!r}")
        if self.horizon is not None and self.horizon > MAX_HOURS * 3600.0:
            raise StudyError(
                f"planner.horizon: {self.horizon!r} s is longer than the longest mission "
                f"(MAX_HOURS = {MAX_HOURS:g} h, ten years)"
            )
        _expect(isinstance(self.scheme, str), "planner.scheme", "a string", self.scheme)
        if self.scheme not in SCHEMES:
            raise StudyError(
                f"planner.scheme: unknown scheme {self.scheme!r}; known: {sorted(SCHEMES)}"
            )
        for name, choices in (("target_interior", TARGET_INTERIORS), ("boundary", BOUNDARIES),
                              ("near_obstacles", NEAR_OBSTACLES)):  # fmt: skip
            value = getattr(self, name)
            if value not in choices:
                raise StudyError(f"planner.{name}: expected one of {list(choices)}, got {value!r}")

    def hj(self, default_dx: float) -> HJSettings:
        """The planner's :class:`HJSettings`: ``dx`` (else ``default_dx``, the world's),
        ``scheme``, ``target_interior``, ``boundary`` and ``near_obstacles``; the other
        settings are the solver's defaults."""
        return HJSettings(dx=self.dx if self.dx is not None else default_dx, scheme=self.scheme,
                          target_interior=self.target_interior, boundary=self.boundary,
                          near_obstacles=self.near_obstacles)  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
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
        _expect(isinstance(self.faults, FaultSet), "faults", "a FaultSet", self.faults)
        _expect(isinstance(self.label, str), "faults: label", "a string", self.label)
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
        d: dict[str, Any] = {"label": self.label} if self.label else {}
        return {**d, **self.faults.to_dict()}


def _fault_level(entry: Any, i: int) -> FaultLevel:
    """A ``[[faults]]`` table: an optional ``label`` and one table of parameters per kind."""
    _expect(isinstance(entry, Mapping), f"faults[{i}]", "a table of fault tables", entry)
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
        _expect(isinstance(params, Mapping), where, "a table of parameters", params)
        try:
            faults.append(fault_from_dict(kind, dict(params)))
        except ValueError as err:
            raise StudyError(f"{where}: {err}") from err
    return FaultLevel(FaultSet(tuple(faults)), label)


def _default_filters() -> tuple[FilterSpec, ...]:
    return (FilterSpec("passthrough"), FilterSpec("reactive"), FilterSpec("lisic"))


@dataclass(frozen=True)
class StudySpec:
    """Everything that determines a study's results (not how it is executed).

    Parameters
    ----------
    world : WorldSpec
        Where missions happen and which currents are truth and forecast.
    filters : tuple of FilterSpec
        Safety layers compared (default: the paper's passthrough, reactive, lisic).
    settings : tuple of str
        Forecast settings, a subset of :data:`SETTINGS`.
    n_missions : int or None
        Number of missions: sampled from the world, or the first ones of ``missions_file``
        (None: all of the file, or :data:`DEFAULT_N_MISSIONS` sampled ones).
    missions_file : str or None
        JSON list of :meth:`Mission.to_dict` (a run directory's ``missions.json`` works).
    n_agents, hours : int, float
        Fleet size and mission length [h] of sampled missions (a file's missions keep
        theirs); ``hours`` at most :data:`MAX_HOURS` (ten years).
    seed : int
        Root seed; mission i draws from ``numpy.random.default_rng([seed, i, stream])``.
    swarm, sim, planner
        Fleet parameters, simulator settings, HJ planner settings.
    save_trajectories : bool
        Also write every trajectory as NetCDF under ``trajectories/``.
    faults : tuple of FaultLevel
        Fault levels (:mod:`safeswarm.faults`); each runs every mission x setting x filter
        with its faults, drawn from ``default_rng([seed, i, 2, level])`` (the same for every
        filter and setting of mission i), and its rows carry the column ``fault``. Empty
        (the default): no faults and no ``fault`` column.
    """

    world: WorldSpec = WorldSpec()
    filters: tuple[FilterSpec, ...] = field(default_factory=_default_filters)
    settings: tuple[str, ...] = SETTINGS
    n_missions: int | None = None
    missions_file: str | None = None
    n_agents: int = 30
    hours: float = 144.0
    seed: int = 0
    swarm: SwarmParams = field(default_factory=SwarmParams)
    sim: SimSettings = field(default_factory=SimSettings)
    planner: PlannerSpec = PlannerSpec()
    save_trajectories: bool = False
    faults: tuple[FaultLevel, ...] = ()

    def __post_init__(self) -> None:
        self._check_types()
        levels = [level.key for level in self.faults]
        if len(set(levels)) != len(levels):
            raise StudyError(f"faults: duplicate levels {levels}; set 'label' to tell them apart")
        if not self.filters:
            raise StudyError("filters: give at least one filter")
        labels = [f.key for f in self.filters]
        if len(set(labels)) != len(labels):
            raise StudyError(f"filters: duplicate labels {labels}; set 'label' to tell them apart")
        if not self.settings:
            raise StudyError("settings: give at least one setting")
        unknown = [s for s in self.settings if s not in SETTINGS]
        if unknown or len(set(self.settings)) != len(self.settings):
            raise StudyError(
                f"settings: unknown or repeated {list(self.settings)}; known: {list(SETTINGS)}"
            )
        if self.n_missions is not None and not self.n_missions >= 1:
            raise StudyError(f"n_missions: must be a positive integer, got {self.n_missions!r}")
        if not self.n_agents >= 1:
            raise StudyError(f"n_agents: must be a positive integer, got {self.n_agents!r}")
        if not (math.isfinite(self.hours) and self.hours > 0):
            raise StudyError(f"hours: must be a finite positive number, got {self.hours!r}")
        if self.hours > MAX_HOURS:
            raise StudyError(
                f"hours: {self.hours!r} is longer than the longest mission "
                f"(MAX_HOURS = {MAX_HOURS:g} h, ten years)"
            )
        if not self.seed >= 0:
            raise StudyError(f"seed: must be a non-negative integer, got {self.seed!r}")

    def _check_types(self) -> None:
        """Every field's type, before any value is looked at (a bool is not a number)."""
        _expect(isinstance(self.world, WorldSpec), "world", "a WorldSpec", self.world)
        _expect(
            isinstance(self.filters, list | tuple)
            and all(isinstance(f, FilterSpec) for f in self.filters),
            "filters",
            "a list of FilterSpec",
            self.filters,
        )
        _expect(_is_string_list(self.settings), "settings", "a list of strings", self.settings)
        _expect(
            isinstance(self.faults, list | tuple)
            and all(isinstance(f, FaultLevel) for f in self.faults),
            "faults",
            "a list of FaultLevel",
            self.faults,
        )
        for name in ("filters", "settings", "faults"):  # a list given: the same items, frozen
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if self.n_missions is not None:
            _expect(_is_int(self.n_missions), "n_missions", "an integer", self.n_missions)
        if self.missions_file is not None:
            _expect(isinstance(self.missions_file, str), "missions_file", "a string (a path)",
                    self.missions_file)  # fmt: skip
        _expect(_is_int(self.n_agents), "n_agents", "an integer", self.n_agents)
        _expect(is_number(self.hours), "hours", "a number", self.hours)
        _expect(_is_int(self.seed), "seed", "an integer", self.seed)
        _expect(isinstance(self.swarm, SwarmParams), "swarm", "SwarmParams", self.swarm)
        _expect(isinstance(self.sim, SimSettings), "sim", "SimSettings", self.sim)
        _expect(isinstance(self.planner, PlannerSpec), "planner", "a PlannerSpec", self.planner)
        _expect(isinstance(self.save_trajectories, bool), "save_trajectories", "true or false",
                self.save_trajectories)  # fmt: skip

    @property
    def duration(self) -> float:
        """Length of sampled missions [s]."""
        return float(self.hours) * 3600.0

    @property
    def key_columns(self) -> tuple[str, ...]:
        """The columns that identify a row: mission, setting, (fault, if the study has fault
        levels), filter."""
        if self.faults:
            return ("mission", "setting", "fault", "filter")
        return ("mission", "setting", "filter")

    def row_keys(self, index: int) -> list[tuple[Any, ...]]:
        """The keys (:attr:`key_columns`) of mission ``index``'s rows, in the order they run."""
        levels = [(level.key,) for level in self.faults] or [()]
        return [(index, s, *level, f.key) for s in self.settings for level in levels
                for f in self.filters]  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        """Plain dict in the TOML layout (None entries left out); inverse of
        :func:`spec_from_dict`."""
        d: dict[str, Any] = {
            "seed": self.seed,
            "n_missions": self.n_missions,
            "missions_file": self.missions_file,
            "n_agents": self.n_agents,
            "hours": float(self.hours),
            "settings": list(self.settings),
            "save_trajectories": self.save_trajectories,
            "world": self.world.to_dict(),
            "filters": [f.to_dict() for f in self.filters],
            "swarm": self.swarm.to_dict(),
            "sim": self.sim.to_dict(),
            "planner": self.planner.to_dict(),
        }
        if self.faults:
            d["faults"] = [level.to_dict() for level in self.faults]
        return {k: v for k, v in d.items() if v is not None}


_TOP_KEYS = {f.name for f in fields(StudySpec)}


def _table(d: Mapping[str, Any], key: str) -> dict[str, Any]:
    value = d.get(key, {})
    if not isinstance(value, Mapping):
        raise StudyError(f"{key}: expected a table, got {value!r}")
    return dict(value)


def _filter_spec(entry: Any, i: int) -> FilterSpec:
    if isinstance(entry, str):
        return FilterSpec.parse(entry)
    if not isinstance(entry, Mapping) or ("name" in entry) == ("class" in entry):
        raise StudyError(
            f"filters[{i}]: expected a table with a 'name' or a 'class' (not both), got "
            f"{_shown(entry)}"
        )
    entry = dict(entry)
    name, class_path = entry.pop("name", ""), entry.pop("class", "")
    label = entry.pop("label", "")
    _expect(isinstance(name, str), f"filters[{i}].name", "a string", name)
    _expect(isinstance(class_path, str), f"filters[{i}].class", "a string", class_path)
    _expect(isinstance(label, str), f"filters[{i}].label", "a string", label)
    return FilterSpec(name, freeze_params(entry, f"filters[{i}]"), label, class_path)


def _from_table(cls: type, d: Mapping[str, Any], key: str) -> Any:
    """``cls(**table)`` of the spec's table ``key``: unknown keys and refused values are a
    :class:`StudyError` naming ``key.field``."""
    table = _table(d, key)
    known = [f.name for f in fields(cls)]
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise StudyError(f"{key}: unknown keys {unknown}; known: {known}")
    try:
        return cls(**table)
    except StudyError:
        raise
    except ValueError as err:  # the parameter classes name the field first: "dt: ..."
        raise StudyError(f"{key}.{err}") from err


def spec_from_dict(d: Mapping[str, Any]) -> StudySpec:
    """Build a :class:`StudySpec` from the TOML/JSON layout (see the module docstring).

    Types are checked before values, and nothing is converted but an integer ``hours`` to a
    float: ``save_trajectories = "no"``, ``n_missions = true``, ``filters = 3`` or
    ``missions_file = 5`` are refused, not read as true, 1, ... (the types of a filter's
    arguments are checked against its constructor by
    :func:`~safeswarm.experiment.check_study`).

    Raises
    ------
    StudyError
        Unknown keys, wrong types or invalid values, naming the offending entry, e.g.
        ``save_trajectories: expected true or false, got 'no'``.
    """
    if not isinstance(d, Mapping):
        raise StudyError(f"a study spec is a table, got {_shown(d)}")
    unknown = sorted(set(d) - _TOP_KEYS)
    if unknown:
        raise StudyError(f"unknown spec keys {unknown}; known: {sorted(_TOP_KEYS)}")
    kwargs: dict[str, Any] = {
        k: d[k] for k in ("seed", "n_missions", "missions_file", "n_agents", "hours") if k in d
    }
    if _is_int(kwargs.get("hours")):
        kwargs["hours"] = float(kwargs["hours"])
    if "settings" in d:
        _expect(_is_string_list(d["settings"]), "settings", "a list of strings", d["settings"])
        kwargs["settings"] = tuple(d["settings"])
    if "save_trajectories" in d:
        kwargs["save_trajectories"] = d["save_trajectories"]
    if "world" in d:
        world = _table(d, "world")
        kwargs["world"] = WorldSpec(world.pop("name", "double-gyre"), freeze_params(world, "world"))
    if "filters" in d:
        entries = d["filters"]
        _expect(isinstance(entries, list | tuple), "filters", "a list of filter tables", entries)
        kwargs["filters"] = tuple(_filter_spec(e, i) for i, e in enumerate(entries))
    if "faults" in d:
        entries = d["faults"]
        _expect(isinstance(entries, list | tuple), "faults", "a list of fault levels", entries)
        kwargs["faults"] = tuple(_fault_level(e, i) for i, e in enumerate(entries))
    if "swarm" in d:
        kwargs["swarm"] = _from_table(SwarmParams, d, "swarm")
    if "sim" in d:
        kwargs["sim"] = _from_table(SimSettings, d, "sim")
    if "planner" in d:
        kwargs["planner"] = _from_table(PlannerSpec, d, "planner")
    return StudySpec(**kwargs)


def load_spec(path: str | Path) -> StudySpec:
    """Read a study spec from a TOML file (parsed once, here).

    Raises
    ------
    StudyError
        Missing file, TOML syntax error or invalid spec; the message names the file.
    """
    path = Path(path)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError as err:
        raise StudyError(f"spec file not found: {path}") from err
    except tomllib.TOMLDecodeError as err:
        raise StudyError(f"{path}: invalid TOML: {err}") from err
    try:
        return spec_from_dict(data)
    except StudyError as err:
        raise StudyError(f"{path}: {err}") from err
