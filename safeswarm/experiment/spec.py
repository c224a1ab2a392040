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
    name = "double-gyre"       # default "gulf" (DEFAULT_WORLD); further keys: its parameters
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

    [split]                    # optional: a pool of train + test missions, only = "test"
    train = 200                # runs one side (safeswarm.experiment.splits)
    test = 400

    [[hypotheses]]             # optional comparisons declared before the run
    candidate = "lisic-1km"    # (safeswarm.experiment.hypotheses)
    baseline = "lisic"
    metric = "disconnection"
    claim = "non-inferiority"
    margin = 0.03
    n_missions = 1000

    [swarm]                    # SwarmParams (paper Table II defaults)
    [sim]                      # SimSettings (dt, substep)
    [planner]                  # PlannerSpec (HJ grid spacing, margin, scheme, horizon)

The tables' dataclasses (:class:`WorldSpec`, :class:`FilterSpec`, :class:`PlannerSpec`,
:class:`FaultLevel`) are in :mod:`~safeswarm.experiment.spec_tables`; this module holds the
study spec itself and its reading from a dict or a TOML file.
"""

from __future__ import annotations

import math
import tomllib
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Literal

from safeswarm.config import SimSettings, SwarmParams, is_number
from safeswarm.errors import StudyError
from safeswarm.experiment.hypotheses import Hypothesis, hypothesis
from safeswarm.experiment.spec_tables import (
    DEFAULT_WORLD,
    MAX_HOURS,
    FaultLevel,
    FilterSpec,
    PlannerSpec,
    WorldSpec,
    checked_table,
    default_label,
    expect,
    fault_level,
    filter_spec,
    freeze_params,
    is_int,
    is_list_of,
    shown,
)
from safeswarm.experiment.splits import MissionSplit, mission_split

__all__ = [
    "DEFAULT_WORLD",
    "MAX_HOURS",
    "SETTINGS",
    "FaultLevel",
    "FilterSpec",
    "PlannerSpec",
    "Setting",
    "StudyError",
    "StudySpec",
    "WorldSpec",
    "default_label",
    "load_spec",
    "spec_from_dict",
]

#: Forecast settings: who plans on what. "hc-hc": planner and predictive filters see the
#: truth (hindcast); "fc-hc": they see the world's forecasts, the vessels move in the truth.
Setting = Literal["hc-hc", "fc-hc"]
#: The forecast settings, in the order of :data:`Setting`.
SETTINGS: tuple[Setting, ...] = typing.get_args(Setting)

#: Number of sampled missions when neither ``n_missions`` nor a missions file is given.
DEFAULT_N_MISSIONS = 10


def _default_filters() -> tuple[FilterSpec, ...]:
    return (FilterSpec("passthrough"), FilterSpec("reactive"), FilterSpec("lisic"))


@dataclass(frozen=True)
class StudySpec:
    """Everything that determines a study's results (not how it is executed).

    Parameters
    ----------
    world : WorldSpec
        Where missions happen and which currents are truth and forecast (default: the
        synthetic Gulf, :data:`~safeswarm.experiment.spec_tables.DEFAULT_WORLD`).
    filters : tuple of FilterSpec
        Safety layers compared (default: the paper's passthrough, reactive, lisic).
    settings : tuple of str
        Forecast settings, a subset of :data:`SETTINGS`.
    n_missions : int or None
        Number of missions: sampled from the world, or the first ones of ``missions_file``
        (None: all of the file, or :data:`DEFAULT_N_MISSIONS` sampled ones). With a
        ``split``: None or the pool's ``train + test``.
    missions_file : str or None
        JSON list of :meth:`~safeswarm.Mission.to_dict` (a run directory's ``missions.json`` works).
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
    hypotheses : tuple of Hypothesis
        Comparisons declared before the run (:mod:`~safeswarm.experiment.hypotheses`): their
        filters and settings are the study's, their ``n_missions`` at most the study's, one
        ``alpha`` for all; not in a study with fault levels.
    split : MissionSplit or None
        Training and test missions (:mod:`~safeswarm.experiment.splits`): a pool of ``train +
        test`` missions (sampled, or the first of ``missions_file``); with ``only`` the study
        runs that side's, numbered 0.. in pool order (:meth:`pool_index`). Default: none.
    """

    world: WorldSpec = field(default_factory=WorldSpec)
    filters: tuple[FilterSpec, ...] = field(default_factory=_default_filters)
    settings: tuple[Setting, ...] = SETTINGS
    n_missions: int | None = None
    missions_file: str | None = None
    n_agents: int = 30
    hours: float = 144.0
    seed: int = 0
    swarm: SwarmParams = field(default_factory=SwarmParams)
    sim: SimSettings = field(default_factory=SimSettings)
    planner: PlannerSpec = field(default_factory=PlannerSpec)
    save_trajectories: bool = False
    faults: tuple[FaultLevel, ...] = ()
    hypotheses: tuple[Hypothesis, ...] = ()
    split: MissionSplit | None = None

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
        if self.split is not None and self.n_missions not in (None, self.split.size):
            raise StudyError(
                f"n_missions: {self.n_missions} is not the split's pool of train + test = "
                f"{self.split.size} missions; leave n_missions out"
            )
        self._check_hypotheses()

    def _check_hypotheses(self) -> None:
        """The declared comparisons name this study's filters and settings (class doc)."""
        keys = [f.key for f in self.filters]
        levels = [level.key for level in self.faults]
        for i, h in enumerate(self.hypotheses):
            if levels and h.fault not in levels:
                raise StudyError(
                    f"hypotheses[{i}].fault: {h.fault!r} is not a fault level of the study "
                    f"({levels}); each entry names the level it compares at"
                )
            if not levels and h.fault:
                raise StudyError(
                    f"hypotheses[{i}].fault: {h.fault!r} given, but the study has no fault levels"
                )
            for role in ("candidate", "baseline"):
                if getattr(h, role) not in keys:
                    raise StudyError(
                        f"hypotheses[{i}].{role}: {getattr(h, role)!r} is not a filter of the "
                        f"study ({keys})"
                    )
            unknown = [s for s in h.settings if s not in self.settings]
            if unknown:
                raise StudyError(
                    f"hypotheses[{i}].settings: {unknown} not in {list(self.settings)}"
                )
            runs = self.n_missions if self.split is None else self.split.count()
            if runs is not None and h.n_missions > runs:
                raise StudyError(
                    f"hypotheses[{i}].n_missions: {h.n_missions} is more than the study's "
                    f"{runs} missions"
                )
        if len({h.alpha for h in self.hypotheses}) > 1:
            raise StudyError("hypotheses: one family, one alpha (Holm); the entries differ")

    def _check_types(self) -> None:
        """Every field's type, before any value is looked at (a bool is not a number)."""
        expect(isinstance(self.world, WorldSpec), "world", "a WorldSpec", self.world)
        for key, kind, items in (
            ("filters", FilterSpec, "FilterSpec"),
            ("settings", str, "strings"),
            ("faults", FaultLevel, "FaultLevel"),
        ):
            value = getattr(self, key)
            expect(is_list_of(value, kind), key, f"a list of {items}", value)
        expect(is_list_of(self.hypotheses, Hypothesis), "hypotheses", "a list of Hypothesis",
               self.hypotheses)  # fmt: skip
        expect(self.split is None or isinstance(self.split, MissionSplit), "split",
               "a MissionSplit", self.split)  # fmt: skip
        for name in ("filters", "settings", "faults", "hypotheses"):  # a list: the same, frozen
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if self.n_missions is not None:
            expect(is_int(self.n_missions), "n_missions", "an integer", self.n_missions)
        if self.missions_file is not None:
            expect(isinstance(self.missions_file, str), "missions_file", "a string (a path)",
                    self.missions_file)  # fmt: skip
        expect(is_int(self.n_agents), "n_agents", "an integer", self.n_agents)
        expect(is_number(self.hours), "hours", "a number", self.hours)
        expect(is_int(self.seed), "seed", "an integer", self.seed)
        expect(isinstance(self.swarm, SwarmParams), "swarm", "SwarmParams", self.swarm)
        expect(isinstance(self.sim, SimSettings), "sim", "SimSettings", self.sim)
        expect(isinstance(self.planner, PlannerSpec), "planner", "a PlannerSpec", self.planner)
        expect(isinstance(self.save_trajectories, bool), "save_trajectories", "true or false",
                self.save_trajectories)  # fmt: skip

    @property
    def duration(self) -> float:
        """Length of sampled missions [s]."""
        return float(self.hours) * 3600.0

    @property
    def n_sampled(self) -> int:
        """Missions a sampled study runs: the split's side, else ``n_missions`` or the default."""
        if self.split is not None:
            return self.split.count()
        return self.n_missions or DEFAULT_N_MISSIONS

    def pool_index(self, index: int) -> int:
        """The pool mission that mission ``index`` is, whose draws it makes (``split.only``).

        ``index`` itself without a split; see :meth:`MissionSplit.pool_index`.
        """
        return index if self.split is None else self.split.pool_index(index, self.seed)

    @property
    def key_columns(self) -> tuple[str, ...]:
        """The columns that identify a row.

        Mission, setting, (fault, if the study has fault levels), filter.
        """
        if self.faults:
            return ("mission", "setting", "fault", "filter")
        return ("mission", "setting", "filter")

    def row_keys(self, index: int) -> list[tuple[Any, ...]]:
        """The keys (:attr:`key_columns`) of mission ``index``'s rows, in the order they run."""
        levels: list[tuple[str, ...]] = [(level.key,) for level in self.faults] or [()]
        return [(index, s, *level, f.key) for s in self.settings for level in levels
                for f in self.filters]  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        """Plain dict in the TOML layout (None entries left out).

        The inverse of :func:`spec_from_dict`.
        """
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
        if self.hypotheses:
            d["hypotheses"] = [h.to_dict() for h in self.hypotheses]
        if self.split is not None:  # the spec.json of a study without a split stays as it was
            d["split"] = self.split.to_dict()
        return {k: v for k, v in d.items() if v is not None}


_TOP_KEYS = {f.name for f in fields(StudySpec)}


def _table(d: Mapping[str, Any], key: str) -> dict[str, Any]:
    value = d.get(key, {})
    if not isinstance(value, Mapping):
        raise StudyError(f"{key}: expected a table, got {value!r}")
    return dict(value)


def _from_table(cls: type, d: Mapping[str, Any], key: str) -> Any:
    """``cls(**table)`` of the spec's table ``key``.

    Unknown keys and refused values are a :class:`StudyError` naming ``key.field``.
    """
    table = checked_table(_table(d, key), key, [f.name for f in fields(cls)])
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
    :func:`~safeswarm.experiment.check_study`). A spec without a ``[world]`` table, or
    whose table has no ``name``, runs in :data:`DEFAULT_WORLD`, the synthetic Gulf (a run
    directory's ``spec.json`` always names its world).

    Raises
    ------
    StudyError
        Unknown keys, wrong types or invalid values, naming the offending entry, e.g.
        ``save_trajectories: expected true or false, got 'no'``.
    """
    if not isinstance(d, Mapping):
        raise StudyError(f"a study spec is a table, got {shown(d)}")
    unknown = sorted(set(d) - _TOP_KEYS)
    if unknown:
        raise StudyError(f"unknown spec keys {unknown}; known: {sorted(_TOP_KEYS)}")
    kwargs: dict[str, Any] = {
        k: d[k] for k in ("seed", "n_missions", "missions_file", "n_agents", "hours") if k in d
    }
    if is_int(kwargs.get("hours")):
        kwargs["hours"] = float(kwargs["hours"])
    if "settings" in d:
        expect(is_list_of(d["settings"], str), "settings", "a list of strings", d["settings"])
        kwargs["settings"] = tuple(d["settings"])
    if "save_trajectories" in d:
        kwargs["save_trajectories"] = d["save_trajectories"]
    if "world" in d:
        world = _table(d, "world")
        kwargs["world"] = WorldSpec(world.pop("name", DEFAULT_WORLD), freeze_params(world, "world"))
    if "filters" in d:
        entries = d["filters"]
        expect(isinstance(entries, list | tuple), "filters", "a list of filter tables", entries)
        kwargs["filters"] = tuple(filter_spec(e, i) for i, e in enumerate(entries))
    if "faults" in d:
        entries = d["faults"]
        expect(isinstance(entries, list | tuple), "faults", "a list of fault levels", entries)
        kwargs["faults"] = tuple(fault_level(e, i) for i, e in enumerate(entries))
    if "hypotheses" in d:
        entries = d["hypotheses"]
        expect(isinstance(entries, list | tuple), "hypotheses", "a list of tables", entries)
        kwargs["hypotheses"] = tuple(hypothesis(e, i) for i, e in enumerate(entries))
    if "split" in d:
        kwargs["split"] = mission_split(d["split"])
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
