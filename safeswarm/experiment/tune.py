"""Tuning one layer on the training missions: the resumable search of ``safeswarm tune``.

:func:`tune` searches the parameter ranges of a :class:`~safeswarm.experiment.tune_spec.TuneSpec`
with Optuna (imported here only, when a tune runs). Every trial is a study of the trial's
filter on the split's training missions, run through the run store
(:func:`~safeswarm.experiment.run_study`, any executor) in its own run directory. The tune
directory::

    DIR/.lock             locked by the tune that writes DIR
    DIR/tune.json         the tune spec (a resume under another one is refused)
    DIR/optuna.journal    Optuna's storage (a JournalStorage on a JournalFileBackend)
    DIR/trials/<k>/       the run directory of trial k
    DIR/trials.csv        every trial: state, filter label, parameters, objectives, runs, errors
    DIR/pareto.csv        the trials that no other trial dominates, with their training scores
    DIR/pareto.png        every trial and the Pareto set, the objectives pairwise
    DIR/confirm.toml      the confirmation study on the test missions (:func:`write_confirm`)

A killed tune resumes: run the same command again. Finished trials are kept. Trial k draws
its parameters from a sampler made for it, seeded with ``SeedSequence([seed, k])`` (the
samplers' own state is in the storage, their random state is not), so it draws the same
parameters whether or not the tune stopped before it. A trial left running is run again
with its parameters (its run directory resumes its finished missions) and completed in
place; one killed while its parameters were being drawn is marked failed and left out, the
next trial taking its number. So a resumed tune ends with the trials of an uninterrupted one.
A trial whose filter refuses its parameters (:func:`~safeswarm.experiment.check_study`), or
whose every run failed, fails and the tune goes on.
"""

from __future__ import annotations

import dataclasses
import fcntl
import itertools
import os
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import pandas as pd

from safeswarm._files import atomic_write
from safeswarm.errors import StudyError
from safeswarm.experiment.builders import FILTERS, FilterRegistry
from safeswarm.experiment.checks import check_study
from safeswarm.experiment.executors import Executor
from safeswarm.experiment.rundir.layout import json_normal, read_json, write_json
from safeswarm.experiment.study import run_study
from safeswarm.experiment.tune_spec import ParamRange, TuneSettings, TuneSpec, spec_toml

if TYPE_CHECKING:
    import optuna
    from matplotlib.figure import Figure

__all__ = [
    "CONFIRM",
    "JOURNAL",
    "PARETO_CSV",
    "PARETO_PNG",
    "TRIALS",
    "TRIALS_CSV",
    "TUNE_FILE",
    "TuneResult",
    "plot_front",
    "tune",
    "write_confirm",
]

TUNE_FILE = "tune.json"
JOURNAL = "optuna.journal"
TRIALS = "trials"
TRIALS_CSV = "trials.csv"
PARETO_CSV = "pareto.csv"
PARETO_PNG = "pareto.png"
CONFIRM = "confirm.toml"
_LOCK = ".lock"
_STUDY_NAME = "tune"


@dataclass(frozen=True)
class TuneResult:
    """What a tune found.

    Parameters
    ----------
    trials : pandas.DataFrame
        One row per trial (``DIR/trials.csv``): ``trial``, ``state`` ("COMPLETE" or "FAIL"),
        ``filter`` (its label), one column per parameter, one per objective (the summary
        column of its metric, e.g. ``disconnection_rate``, ``dmin_target_km_mean``; empty for
        a failed trial), ``n_runs``, ``n_errors`` (runs that raised, left out of the
        objectives) and ``error`` (why a trial failed).
    pareto : tuple of int
        The completed trials that no other dominates (``DIR/pareto.csv``), by trial.
    params : mapping
        Trial -> its parameters, as the filter receives them.
    """

    trials: pd.DataFrame
    pareto: tuple[int, ...]
    params: Mapping[int, Mapping[str, Any]]

    @property
    def pareto_table(self) -> pd.DataFrame:
        """The rows of :attr:`trials` on the Pareto set."""
        return self.trials[self.trials["trial"].isin(self.pareto)].reset_index(drop=True)


@contextmanager
def _claimed(out: Path, spec: TuneSpec) -> Iterator[None]:
    """Lock ``out`` and make sure it holds this tune (or make it this tune's)."""
    if out.exists() and not out.is_dir():
        raise StudyError(f"{out}: not a directory; choose another output directory")
    if (out.exists() and not (out / TUNE_FILE).exists()
            and {p.name for p in out.iterdir()} - {_LOCK}):  # fmt: skip
        raise StudyError(f"{out} is not empty and not a tune directory; choose another one")
    try:
        (out / TRIALS).mkdir(parents=True, exist_ok=True)
        fd = os.open(out / _LOCK, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as err:
        raise StudyError(f"{out}: cannot create the tune directory ({err.strerror})") from err
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as err:
            raise StudyError(f"{out} is in use by another tune; wait for it to finish or "
                             "choose another output directory") from err  # fmt: skip
        wanted = json_normal(spec.to_dict())
        if (out / TUNE_FILE).exists():
            old = read_json(out / TUNE_FILE)
            if old != wanted:
                keys = sorted(k for k in set(old) | set(wanted) if old.get(k) != wanted.get(k))
                raise StudyError(f"{out} holds a different tune (spec differs in {keys}); "
                                 "rerun with the same spec or choose another output "
                                 "directory")  # fmt: skip
        else:
            write_json(out / TUNE_FILE, wanted)
        # the journal's own lock file (its path + ".lock"), left by a tune killed while it
        # wrote: no other process can hold it while we hold DIR's lock
        (out / f"{JOURNAL}.lock").unlink(missing_ok=True)
        yield
    finally:
        os.close(fd)


def _number(p: ParamRange, value: float | None) -> int | float:
    """``value`` as the range's kind of number (a bound of a range, never None)."""
    assert value is not None  # a range: ParamRange checks its bounds
    return int(value) if p.kind == "int" else float(value)


def _distribution(p: ParamRange) -> optuna.distributions.BaseDistribution:
    from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

    if p.kind == "choice":
        return CategoricalDistribution(p.choices)
    low, high = _number(p, p.low), _number(p, p.high)
    if p.kind == "int":
        return IntDistribution(int(low), int(high), log=p.log, step=int(p.step or 1))
    return FloatDistribution(low, high, log=p.log, step=p.step)


def _sampler(t: TuneSettings, k: int) -> optuna.samplers.BaseSampler:
    """The sampler of trial ``k``, seeded with ``SeedSequence([seed, k])`` (module docstring)."""
    import optuna

    seed = int(np.random.SeedSequence([t.seed, k]).generate_state(1)[0])
    if t.sampler == "nsga2":
        if t.population is None:  # Optuna's default population
            return optuna.samplers.NSGAIISampler(seed=seed)
        return optuna.samplers.NSGAIISampler(seed=seed, population_size=t.population)
    if t.sampler == "tpe":
        return optuna.samplers.TPESampler(seed=seed)
    return optuna.samplers.RandomSampler(seed=seed)


def _open_study(out: Path, t: TuneSettings) -> optuna.Study:
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    storage = JournalStorage(JournalFileBackend(str(out / JOURNAL)))
    directions: list[Literal["minimize", "maximize"]] = [
        "minimize" if m.lower_is_better else "maximize" for m in t.metrics
    ]
    return optuna.create_study(storage=storage, study_name=_STUDY_NAME, directions=directions,
                               load_if_exists=True)  # fmt: skip


def _kept(study: optuna.Study, names: Sequence[str]) -> list[optuna.trial.FrozenTrial]:
    """The tune's trials in order: those whose parameters were all drawn."""
    return [t for t in study.get_trials(deepcopy=False) if set(t.params) == set(names)]


def _objectives(spec: TuneSpec, results: pd.DataFrame) -> tuple[list[float] | None, dict]:
    """The objective values of a trial's results (module docstring) and what the row says."""
    ok = results[results["error"] == ""]
    info: dict[str, Any] = {"n_runs": len(results), "n_errors": len(results) - len(ok)}
    if ok.empty:
        first = str(results["error"].iloc[0]).splitlines()[0]
        return None, {**info, "error": f"every run failed (first: {first})"}
    values = [float(m.to_display(ok[m.column].astype(float).mean())) for m in spec.tune.metrics]
    if not all(np.isfinite(values)):
        return None, {**info, "error": f"objectives not finite: {values}"}
    return values, info


def _run_trial(spec: TuneSpec, k: int, params: Mapping[str, Any], out: Path,
               executor: Executor | None, filters: FilterRegistry,
               progress: bool) -> tuple[list[float] | None, dict]:  # fmt: skip
    """Trial ``k``'s objective values (None: failed) and what its row of trials.csv says."""
    trial = spec.trial_spec(k, params)
    try:
        check_study(trial, filters)
    except StudyError as err:  # the filter refuses these parameters: this trial fails
        return None, {"n_runs": 0, "n_errors": 0, "error": " ".join(str(err).splitlines())}
    results = run_study(trial, out / TRIALS / str(k), executor=executor, filters=filters,
                        progress=progress)  # fmt: skip
    return _objectives(spec, results)


def tune(
    spec: TuneSpec,
    out: str | Path,
    *,
    executor: Executor | None = None,
    filters: FilterRegistry = FILTERS,
    progress: bool = True,
) -> TuneResult:
    """Run (or resume) the tune ``spec`` in the directory ``out``; write its tables and figure.

    Parameters
    ----------
    spec : TuneSpec
        The tune (:func:`~safeswarm.experiment.tune_spec.load_tune_spec`).
    out : path
        The tune directory (module docstring); a finished tune there is read back.
    executor : Executor, optional
        Where each trial's missions run (default: serial).
    filters : mapping, optional
        Filter registry (default :data:`safeswarm.experiment.FILTERS`).
    progress : bool
        One line per trial on stderr (its parameters, then its objectives and time), and
        each trial study's progress.

    Returns
    -------
    TuneResult
        Every trial, the Pareto set and the trials' parameters; also written to
        ``out/trials.csv``, ``out/pareto.csv`` and ``out/pareto.png``.

    Raises
    ------
    StudyError
        Optuna not installed; ``out`` in use by another tune, holding another tune or other
        files; what :func:`~safeswarm.experiment.run_study` refuses in a trial's study.
    """
    try:
        import optuna
    except ImportError as err:
        raise StudyError('safeswarm tune needs Optuna: pip install "safeswarm[tune]"') from err
    from optuna.trial import TrialState

    out = Path(out)
    t = spec.tune
    _check_before_trials(spec, filters)
    distributions = {p.name: _distribution(p) for p in t.params}
    verbosity = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # our lines say what a trial did
    try:
        with _claimed(out, spec):
            study = _open_study(out, t)
            running = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
            for trial in running:
                if set(trial.params) != set(distributions):  # killed while being drawn
                    study.tell(trial.number, state=TrialState.FAIL)
            for k in range(t.trials):
                kept = _kept(study, list(distributions))
                if k < len(kept) and kept[k].state.is_finished():
                    continue
                study.sampler = _sampler(t, k)
                if k < len(kept):  # left running by a killed tune: run it again
                    number, params = kept[k].number, kept[k].params
                else:
                    asked = study.ask(distributions)
                    number, params = asked.number, asked.params
                _say(progress, f"trial {k} ({k + 1} of {t.trials}): {_text(params)}")
                start = time.perf_counter()
                values, info = _run_trial(spec, k, params, out, executor, filters, progress)
                study.set_user_attr(f"trial.{number}", info)
                if values is None:
                    study.tell(number, state=TrialState.FAIL)
                    _say(progress, f"trial {k} failed: {info['error']}")
                else:
                    study.tell(number, values)
                    scores = dict(zip((m.summary_column for m in t.metrics), values, strict=True))
                    _say(progress, f"trial {k}: {_text(scores)} "
                                   f"({time.perf_counter() - start:.1f} s)")  # fmt: skip
            result = _result(spec, study, list(distributions))
            _write_outputs(spec, result, out)
    finally:
        optuna.logging.set_verbosity(verbosity)
    return result


def _check_before_trials(spec: TuneSpec, filters: FilterRegistry) -> None:
    """The study, the baseline, and the tuned filter at the ranges' low ends and first choices.

    So that an unknown world, filter or argument is refused at once, not in every trial.
    """
    check_study(dataclasses.replace(spec.study, filters=(spec.baseline_filter(),)), filters)
    first = {p.name: p.choices[0] if p.choices else _number(p, p.low) for p in spec.tune.params}
    try:
        check_study(spec.trial_spec(0, first), filters)
    except StudyError as err:
        raise StudyError(f"tune: the tuned filter at the ranges' first values {first} is "
                         f"refused: {err}") from err  # fmt: skip


def _say(progress: bool, line: str) -> None:
    if progress:
        print(f"safeswarm tune: {line}", file=sys.stderr, flush=True)


def _text(values: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in values.items())  # fmt: skip


def _result(spec: TuneSpec, study: optuna.Study, names: Sequence[str]) -> TuneResult:
    """The trials of the study as :class:`TuneResult` (trial k: the k-th kept trial)."""
    kept = _kept(study, names)[: spec.tune.trials]
    position = {trial.number: k for k, trial in enumerate(kept)}
    columns = [m.summary_column for m in spec.tune.metrics]
    attrs = study.user_attrs
    rows = []
    for k, trial in enumerate(kept):
        info = attrs.get(f"trial.{trial.number}", {})
        values = trial.values or [np.nan] * len(columns)
        rows.append({"trial": k, "state": trial.state.name,
                     "filter": spec.trial_filter(k, trial.params).key, **trial.params,
                     **dict(zip(columns, values, strict=True)), "n_runs": info.get("n_runs"),
                     "n_errors": info.get("n_errors"), "error": info.get("error", "")})  # fmt: skip
    best = [trial.number for trial in study.best_trials if trial.number in position]
    pareto = tuple(sorted(position[n] for n in best))
    return TuneResult(pd.DataFrame(rows), pareto, {k: dict(t.params) for k, t in enumerate(kept)})


def _write_outputs(spec: TuneSpec, result: TuneResult, out: Path) -> None:
    """``trials.csv``, ``pareto.csv`` (sorted by the first objective) and ``pareto.png``."""
    from safeswarm.viz import save_figure

    result.trials.to_csv(out / TRIALS_CSV, index=False)
    first = spec.tune.metrics[0].summary_column
    result.pareto_table.sort_values([first, "trial"]).to_csv(out / PARETO_CSV, index=False)
    save_figure(plot_front(spec, result), out / PARETO_PNG)


def plot_front(spec: TuneSpec, result: TuneResult) -> Figure:
    """Every completed trial and the Pareto set: one panel per pair of objectives.

    The Pareto set's trials (in colour, numbered) are those no trial dominates in all the
    objectives; with three objectives each panel shows two of them.
    """
    from matplotlib.figure import Figure

    from safeswarm.viz import label_points
    from safeswarm.viz.style import OKABE_ITO

    metrics = spec.tune.metrics
    pairs = list(itertools.combinations(metrics, 2))
    fig = Figure(figsize=(5.2 * len(pairs), 4.4), layout="constrained")
    done = result.trials[result.trials["state"] == "COMPLETE"]
    front = result.pareto_table
    for ax, (mx, my) in zip(fig.subplots(1, len(pairs), squeeze=False)[0], pairs, strict=True):
        x, y = mx.summary_column, my.summary_column
        ax.scatter(done[x], done[y], s=22, color="0.65", label="trial", zorder=2)
        ax.scatter(front[x], front[y], s=40, color=OKABE_ITO[1], edgecolor="black",
                   linewidth=0.6, label="Pareto set", zorder=3)  # fmt: skip
        for axis, m in (("x", mx), ("y", my)):
            getattr(ax, f"set_{axis}label")(f"{m.axis_label(summary=True)} ({m.better} is better)")
            if m.kind == "indicator":  # a rate: from 0, and at least up to 5 %
                top = max(0.05, float(np.nanmax(done[m.summary_column], initial=0.0)))
                getattr(ax, f"set_{axis}lim")(-0.02 * top, 1.05 * top)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(f"{len(done)} trials of {spec.trial_stem} on {spec.split.train} training "
                 "missions: the Pareto set numbered", fontsize=10)  # fmt: skip
    for ax, (mx, my) in zip(fig.axes, pairs, strict=True):
        label_points(ax, front[mx.summary_column], front[my.summary_column],
                     front["trial"].tolist())  # fmt: skip
    return fig


def write_confirm(
    spec: TuneSpec, result: TuneResult, chosen: Sequence[int], out: str | Path
) -> Path:
    """Write ``out/confirm.toml``: the confirmation study of the trials ``chosen``.

    On the test missions, with the baseline and the chosen trials' filters and the declared
    hypotheses (:meth:`~safeswarm.experiment.tune_spec.TuneSpec.confirm_spec`). Returns its path.

    Raises
    ------
    StudyError
        A chosen trial that is not a completed trial of the tune.
    """
    done = set(result.trials.loc[result.trials["state"] == "COMPLETE", "trial"])
    if bad := [k for k in chosen if k not in done]:
        raise StudyError(f"confirm: trials {bad} are not completed trials of the tune "
                         f"({sorted(done)})")  # fmt: skip
    confirm = spec.confirm_spec({k: result.params[k] for k in dict.fromkeys(chosen)})
    path = Path(out) / CONFIRM
    header = [f"The confirmation of trials {list(dict.fromkeys(chosen))} of the tune in {out}: "
              f"on its {spec.split.test} test missions, which the search never saw.",
              f"Run it: safeswarm compare --spec {path} --out RUN; then safeswarm analyse RUN "
              "--out REPORT judges its hypotheses."]  # fmt: skip
    text = spec_toml(confirm, header)

    def write(tmp: Path) -> None:
        tmp.write_text(text)

    atomic_write(path, write)
    return path
