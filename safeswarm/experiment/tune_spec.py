"""The tuning spec: a study spec with a ``[split]`` and a ``[tune]`` table.

A tune (:func:`safeswarm.experiment.tune.tune`, ``safeswarm tune``) searches one layer's
parameter ranges on the training missions of the split and writes a confirmation study on
the test missions. Its spec is a study spec (world, fleet, settings, planner: every trial
is that study, on the training side, with the trial's filter) plus::

    [split]                            # required: the pool's sides (safeswarm.experiment.splits)
    train = 40
    test = 200

    [tune]
    filter = "lisic"                   # the layer tuned: a registry name or "module:Class"
    objectives = ["disconnection", "dmin_target"]   # 2 or 3 metrics with a direction of better
    trials = 40                        # number of trials
    baseline = "lisic"                 # the confirmation's baseline: a [[filters]] key or name
    sampler = "nsga2"                  # "nsga2" (default), "tpe" or "random"
    seed = 0                           # the sampler's seed (default 0)
    population = 20                    # NSGA-II's population (default: Optuna's, 50)
    margins = { disconnection = 0.03 } # non-inferiority margins (metric's unit; every rate)
    alpha = 0.05                       # the confirmation's family-wise level
    fixed = { epsilon = 300.0 }        # arguments of the tuned filter that the search keeps

    [tune.params]                      # the ranges searched
    kappa = { low = 0.5, high = 8.0, log = true }   # float (a bound written as a float)
    steps = { low = 1, high = 6 }                   # int (both bounds integers); step optional
    mode = { choices = ["hard", "soft"] }           # a list of choices

Each objective is the metric over every run of the trial (all missions and settings) that
did not fail: the rate of an indicator, the mean of the others, in the unit of the summary
tables (d_min(T) in km), minimised or maximised as :data:`~safeswarm.evaluation.METRICS`
says. The confirmation (:meth:`TuneSpec.confirm_spec`) declares, for each chosen trial
against the baseline and each objective, non-inferiority within the objective's margin if it
has one (every rate must) and superiority otherwise, judged on the test missions.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import tomllib
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Literal

from safeswarm._checks import did_you_mean
from safeswarm.errors import StudyError
from safeswarm.evaluation.registry import METRICS, Metric
from safeswarm.experiment.hypotheses import Hypothesis
from safeswarm.experiment.spec import StudySpec, spec_from_dict
from safeswarm.experiment.spec_tables import (
    FilterSpec,
    Params,
    checked_table,
    expect,
    freeze_params,
    is_int,
    is_list_of,
    shown,
)
from safeswarm.experiment.splits import MissionSplit

__all__ = [
    "SAMPLERS",
    "ParamRange",
    "Sampler",
    "TuneSettings",
    "TuneSpec",
    "load_tune_spec",
    "spec_toml",
    "tune_spec_from_dict",
]

#: The samplers of a tune: Optuna's NSGA-II, multi-objective TPE and random search.
Sampler = Literal["nsga2", "tpe", "random"]
SAMPLERS: tuple[Sampler, ...] = typing.get_args(Sampler)
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class ParamRange:
    """The range of one tuned parameter: ``low..high`` (int or float), or ``choices``.

    Parameters
    ----------
    name : str
        The filter's argument (or a :class:`~safeswarm.config.SwarmParams` field it receives).
    low, high : int or float or None
        Bounds, ``low < high``; integers both for an integer parameter.
    log : bool
        Search on a log scale (``low > 0``; no ``step``).
    step : int or float or None
        Spacing of the values (None: continuous, or 1 for integers).
    choices : tuple
        The values of a categorical parameter (numbers, strings or bools; then no bounds).
    """

    name: str
    low: int | float | None = None
    high: int | float | None = None
    log: bool = False
    step: int | float | None = None
    choices: tuple[Any, ...] = ()

    def __post_init__(self) -> None:
        where = f"tune.params.{self.name}"
        expect(isinstance(self.log, bool), f"{where}.log", "true or false", self.log)
        expect(is_list_of(self.choices, (bool, int, float, str)), f"{where}.choices",
               "a list of numbers or strings", self.choices)  # fmt: skip
        object.__setattr__(self, "choices", tuple(self.choices))
        if self.choices:
            if (self.low, self.high, self.step, self.log) != (None, None, None, False):
                raise StudyError(f"{where}: give either choices or low and high, not both")
            if len({json.dumps(c) for c in self.choices}) != len(self.choices):
                raise StudyError(f"{where}.choices: repeated values {list(self.choices)}")
            return
        low, high = self.low, self.high
        if low is None or high is None:
            raise StudyError(f"{where}: give low and high, or choices")
        expect(_number(low), f"{where}.low", "a finite number", low)
        expect(_number(high), f"{where}.high", "a finite number", high)
        if self.step is not None:
            expect(_number(self.step) and self.step > 0, f"{where}.step", "a positive number",
                   self.step)  # fmt: skip
            if self.log:
                raise StudyError(f"{where}: a log-scale range takes no step")
        if not low < high:
            raise StudyError(f"{where}: low must be less than high, got {low!r}, {high!r}")
        if self.log and not low > 0:
            raise StudyError(f"{where}: a log-scale range needs low > 0, got {low!r}")

    @property
    def kind(self) -> Literal["int", "float", "choice"]:
        """``"choice"`` with choices, ``"int"`` when bounds (and step) are integers, else float."""
        if self.choices:
            return "choice"
        bounds = (self.low, self.high) if self.step is None else (self.low, self.high, self.step)
        return "int" if all(is_int(v) for v in bounds) else "float"

    def to_dict(self) -> dict[str, Any]:
        """The parameter's table in ``[tune.params]`` (defaults left out)."""
        if self.choices:
            return {"choices": list(self.choices)}
        d = {"low": self.low, "high": self.high, "log": self.log or None, "step": self.step}
        return {k: v for k, v in d.items() if v is not None}


@dataclass(frozen=True)
class TuneSettings:
    """The ``[tune]`` table (module docstring); checked against its study by :class:`TuneSpec`."""

    filter: str
    params: tuple[ParamRange, ...]
    objectives: tuple[str, ...]
    trials: int
    baseline: str
    sampler: Sampler = "nsga2"
    seed: int = 0
    population: int | None = None
    margins: tuple[tuple[str, float], ...] = ()
    alpha: float = 0.05
    fixed: Params = ()

    def __post_init__(self) -> None:
        for key in ("filter", "baseline", "sampler"):
            expect(isinstance(getattr(self, key), str), f"tune.{key}", "a string",
                   getattr(self, key))  # fmt: skip
        expect(is_list_of(self.objectives, str), "tune.objectives", "a list of metric names",
               self.objectives)  # fmt: skip
        object.__setattr__(self, "objectives", tuple(self.objectives))
        for key in ("trials", "seed"):
            expect(is_int(getattr(self, key)), f"tune.{key}", "an integer", getattr(self, key))
        if not self.params:
            raise StudyError("tune.params: give at least one parameter range")
        judged = sorted(k for k, m in METRICS.items() if m.better is not None)
        for name in self.objectives:
            if name not in judged:
                raise StudyError(
                    f"tune.objectives: {name!r} is not a metric with a direction of better"
                    f"{did_you_mean(name, judged)}; use {judged}"
                )
        if len(set(self.objectives)) != len(self.objectives) or not 2 <= len(self.objectives) <= 3:
            raise StudyError(
                f"tune.objectives: give 2 or 3 different metrics, got {list(self.objectives)}"
            )
        if self.trials < 1:
            raise StudyError(f"tune.trials: must be at least 1, got {self.trials!r}")
        if self.seed < 0:
            raise StudyError(f"tune.seed: must be a non-negative integer, got {self.seed!r}")
        if self.sampler not in SAMPLERS:
            raise StudyError(
                f"tune.sampler: expected one of {list(SAMPLERS)}, got {self.sampler!r}"
            )
        if self.population is not None:
            expect(is_int(self.population), "tune.population", "an integer", self.population)
            if self.sampler != "nsga2" or self.population < 2:
                raise StudyError(f"tune.population: NSGA-II's, an integer >= 2 (sampler "
                                 f"{self.sampler!r}, got {self.population!r})")  # fmt: skip
        self._check_margins()
        names = [p.name for p in self.params]
        taken = {"name", "label", "class", "trial", "state", "filter", "n_runs", "n_errors",
                 "error", *(m.summary_column for m in self.metrics)}  # fmt: skip
        bad = [n for n in names if not _NAME.fullmatch(n) or n in taken]
        if bad or len(set(names)) != len(names):
            raise StudyError(f"tune.params: invalid, reserved or repeated names {names}")
        if both := sorted(set(names) & set(self.fixed_kwargs)):
            raise StudyError(f"tune.fixed: {both} are searched (tune.params); fix them or search")
        if own := sorted({"name", "label", "class"} & set(self.fixed_kwargs)):
            raise StudyError(f"tune.fixed: {own} name the filter; set it with tune.filter")

    def _check_margins(self) -> None:
        for name, margin in self.margins:
            if name not in self.objectives:
                raise StudyError(
                    f"tune.margins: {name!r} is not an objective {list(self.objectives)}"
                )
            expect(_number(margin) and margin > 0, f"tune.margins.{name}", "a positive number",
                   margin)  # fmt: skip
        rates = [m.column for m in self.metrics if m.kind == "indicator"]
        if missing := [r for r in rates if r not in dict(self.margins)]:
            raise StudyError(
                f"tune.margins: give the non-inferiority margin of the rates {missing} (a "
                "proportion, e.g. 0.03): the confirmation declares non-inferiority for them"
            )
        if not (_number(self.alpha) and 0.0 < self.alpha < 0.5):
            raise StudyError(f"tune.alpha: must lie in (0, 0.5), got {shown(self.alpha)}")

    @property
    def metrics(self) -> tuple[Metric, ...]:
        """The objectives' registry entries, in order."""
        return tuple(METRICS[name] for name in self.objectives)

    @property
    def fixed_kwargs(self) -> dict[str, Any]:
        """The tuned filter's arguments that the search keeps."""
        return dict(self.fixed)

    def to_dict(self) -> dict[str, Any]:
        """The ``[tune]`` table (the inverse of :func:`tune_spec_from_dict`'s reading of it)."""
        d: dict[str, Any] = {f.name: getattr(self, f.name) for f in fields(self)}
        d["params"] = {p.name: p.to_dict() for p in self.params}
        d["objectives"] = list(self.objectives)
        d["margins"] = dict(self.margins)
        d["fixed"] = dict(self.fixed)
        return {k: v for k, v in d.items() if v is not None}


@dataclass(frozen=True)
class TuneSpec:
    """A tune: the study every trial runs on the training missions, and how it searches.

    Parameters
    ----------
    study : StudySpec
        With a ``split`` (no ``only``: the tune picks the side), no hypotheses (the
        confirmation declares its own) and no fault levels.
    tune : TuneSettings
        The ``[tune]`` table.
    """

    study: StudySpec
    tune: TuneSettings

    def __post_init__(self) -> None:
        split = self.study.split
        if split is None:
            raise StudyError("split: a tune needs a [split] table (train = ..., test = ...)")
        if split.only is not None:
            raise StudyError("split.only: leave it out; trials run on train, the confirmation "
                             "on test")  # fmt: skip
        if split.test < 2:
            raise StudyError(f"split.test: the confirmation needs >= 2 missions, got {split.test}")
        if self.study.hypotheses:
            raise StudyError("hypotheses: a tune declares the confirmation's hypotheses itself")
        if self.study.faults:
            raise StudyError("faults: a tune runs without fault levels")
        self.baseline_filter()  # a name that is no filter spec is refused here
        FilterSpec.parse(self.tune.filter)

    @property
    def split(self) -> MissionSplit:
        """The study's split (a tune has one)."""
        assert self.study.split is not None  # checked when built
        return self.study.split

    @property
    def trial_stem(self) -> str:
        """The tuned filter's default key, before ``_trial<k>`` in its trials' labels."""
        return FilterSpec.parse(self.tune.filter).key

    def trial_filter(self, k: int, params: Mapping[str, Any]) -> FilterSpec:
        """The filter of trial ``k`` with ``params``: labelled ``<filter>_trial<k>``."""
        base = FilterSpec.parse(self.tune.filter)
        kwargs = freeze_params({**self.tune.fixed_kwargs, **params}, "tune")
        return dataclasses.replace(base, params=kwargs, label=f"{self.trial_stem}_trial{k}")

    def trial_spec(self, k: int, params: Mapping[str, Any]) -> StudySpec:
        """The study of trial ``k``: its filter alone, on the training missions."""
        train = dataclasses.replace(self.split, only="train")
        return dataclasses.replace(self.study, filters=(self.trial_filter(k, params),),
                                   split=train)  # fmt: skip

    def baseline_filter(self) -> FilterSpec:
        """The baseline: the study's filter of that key, else that registry name or class."""
        found = [f for f in self.study.filters if f.key == self.tune.baseline]
        return found[0] if found else FilterSpec.parse(self.tune.baseline)

    def confirm_spec(self, chosen: Mapping[int, Mapping[str, Any]]) -> StudySpec:
        """The confirmation study of the trials ``chosen`` (trial -> parameters).

        On the test missions only: the baseline and each chosen trial's filter, and for each
        trial and objective a declared hypothesis against the baseline (module docstring) on
        all ``test`` missions, one family at ``alpha``.
        """
        if not chosen:
            raise StudyError("confirm: choose at least one trial")
        margins = dict(self.tune.margins)
        trials = [self.trial_filter(k, params) for k, params in chosen.items()]
        baseline = self.baseline_filter()
        hypotheses = tuple(
            Hypothesis(
                f.key, baseline.key, name,
                "non-inferiority" if name in margins else "superiority",
                self.split.test, margins.get(name, 0.0), alpha=self.tune.alpha,
            )
            for f in trials for name in self.tune.objectives
        )  # fmt: skip
        test = dataclasses.replace(self.split, only="test")
        return dataclasses.replace(self.study, filters=(baseline, *trials), split=test,
                                   hypotheses=hypotheses)  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        """The spec's dict: the study's layout with its ``tune`` table."""
        return {**self.study.to_dict(), "tune": self.tune.to_dict()}


_TUNE_KEYS = [f.name for f in fields(TuneSettings)]


def _param_range(name: str, entry: Any) -> ParamRange:
    where = f"tune.params.{name}"
    expect(isinstance(entry, Mapping), where, "a table (low, high, log, step or choices)", entry)
    known = [f.name for f in fields(ParamRange) if f.name != "name"]
    return ParamRange(name, **checked_table(entry, where, known))


def _tune_settings(entry: Any) -> TuneSettings:
    required = ("filter", "params", "objectives", "trials", "baseline")
    entry = checked_table(entry, "tune", _TUNE_KEYS, required)
    for key in ("params", "margins", "fixed"):
        expect(isinstance(entry.get(key, {}), Mapping), f"tune.{key}", "a table",
               entry.get(key))  # fmt: skip
    entry["params"] = tuple(_param_range(str(k), v) for k, v in entry["params"].items())
    entry["margins"] = tuple(entry.get("margins", {}).items())
    entry["fixed"] = freeze_params(entry.get("fixed", {}), "tune.fixed")
    return TuneSettings(**entry)


def tune_spec_from_dict(d: Mapping[str, Any]) -> TuneSpec:
    """The :class:`TuneSpec` of a spec's dict: the study's keys and a ``tune`` table.

    Raises
    ------
    StudyError
        What :func:`~safeswarm.experiment.spec.spec_from_dict` refuses in the study, a
        missing or refused ``[tune]`` entry, naming it (``tune.params.kappa.low: ...``).
    """
    expect(isinstance(d, Mapping), "a tune spec", "a table", d)
    if "tune" not in d:
        raise StudyError("a tune spec needs a [tune] table (module safeswarm.experiment.tune_spec)")
    study = spec_from_dict({k: v for k, v in d.items() if k != "tune"})
    return TuneSpec(study, _tune_settings(d["tune"]))


def load_tune_spec(path: str | Path) -> TuneSpec:
    """Read a tune spec from a TOML file; :class:`StudyError` naming the file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError as err:
        raise StudyError(f"tune spec not found: {path}") from err
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise StudyError(f"{path}: invalid TOML: {err}") from err
    try:
        return tune_spec_from_dict(data)
    except StudyError as err:
        raise StudyError(f"{path}: {err}") from err


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):  # repr: exact, and "inf", "-inf", "nan" as TOML has them
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, Sequence):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return (
            "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + " }"
        )
    raise TypeError(f"no TOML for {value!r}")


def _toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key)


def _toml_table(d: Mapping[str, Any]) -> list[str]:
    return [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in d.items()]


def spec_toml(spec: StudySpec, header: Sequence[str] = ()) -> str:
    """A study spec as TOML text that :func:`~safeswarm.experiment.load_spec` reads as ``spec``.

    ``header``: comment lines put first.
    """
    d = spec.to_dict()
    tables = {k: v for k, v in d.items() if isinstance(v, Mapping)}
    arrays = {k: v for k, v in d.items() if is_list_of(v, Mapping) and v}
    top = {k: v for k, v in d.items() if k not in tables and k not in arrays}
    lines = [f"# {line}" for line in header] + _toml_table(top)
    for name, table in tables.items():
        lines += ["", f"[{name}]", *_toml_table(table)]
    for name, entries in arrays.items():
        for entry in entries:
            lines += ["", f"[[{name}]]", *_toml_table(entry)]
    return "\n".join(lines) + "\n"
