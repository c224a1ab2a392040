"""Tuning a layer (safeswarm.experiment.tune, ``safeswarm tune``): the tune spec, a tiny real
tune whose Pareto set is the brute-force non-dominated set of its trials, a tune killed
mid-trial (SIGKILL) or while drawing a trial's parameters that resumes to the trials of an
uninterrupted one, and the confirmation spec on the test missions with its hypotheses."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

pytest.importorskip("optuna")

from safeswarm.cli import main
from safeswarm.errors import StudyError
from safeswarm.evaluation import METRICS
from safeswarm.experiment import Run, check_study, load_spec
from safeswarm.experiment import tune as tune_module
from safeswarm.experiment.tune import tune, write_confirm
from safeswarm.experiment.tune_spec import (
    load_tune_spec,
    spec_toml,
    tune_spec_from_dict,
)

ROOT = Path(__file__).resolve().parents[1]
#: A tune of three objectives that trade off on this world: 4 trials of LISIC on 3 training
#: missions of 8 vessels, 48 h with 60 s steps (a trial takes about 1.5 s: long enough for a
#: kill to land in one); NSGA-II with a population of 2, so trials 2 and 3 are its children.
SPEC = """
n_agents = 8
hours = 48.0
settings = ["hc-hc"]

[world]
name = "double-gyre"

[planner]
dx = 10000.0
scheme = "eno2"

[sim]
dt = 60.0
substep = 60.0

[split]
train = 3
test = 2
seed = 1

[tune]
filter = "lisic"
objectives = ["dmin_target", "mean_time_to_target", "lambda2_min"]
trials = 4
baseline = "lisic"
population = 2
seed = 3

[tune.params]
rho = { low = 0.0, high = 3.0 }
kappa = { low = 0.5, high = 8.0, log = true }
length_scale = { choices = [500.0, 1000.0, 2000.0] }
"""
OBJECTIVES = ["dmin_target_km_mean", "mean_time_to_target_mean", "lambda2_min_mean"]


def _write_spec(folder: Path, text: str = SPEC) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "tune.toml").write_text(text)
    return folder / "tune.toml"


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    """The uninterrupted tune of SPEC."""
    root = tmp_path_factory.mktemp("tune")
    spec = load_tune_spec(_write_spec(root))
    return spec, root / "out", tune(spec, root / "out", progress=False)


def _final(out: Path) -> pd.DataFrame:
    return pd.read_csv(out / "trials.csv")


def _brute_pareto(trials: pd.DataFrame) -> set[int]:
    """Completed trials that no other completed trial dominates (O(n^2), signs by METRICS)."""
    done = trials[trials["state"] == "COMPLETE"]
    signs = np.array([1.0 if METRICS[m].better == "lower" else -1.0
                      for m in ("dmin_target", "mean_time_to_target", "lambda2_min")])  # fmt: skip
    values = done[OBJECTIVES].to_numpy(float) * signs
    keep = set()
    for i, row in enumerate(values):
        dominated = any((other <= row).all() and (other < row).any() for other in values)
        if not dominated:
            keep.add(int(done["trial"].iloc[i]))
    return keep


def test_a_tune_writes_its_trials_pareto_set_and_front(tuned):
    spec, out, result = tuned
    trials = _final(out)
    assert trials["trial"].tolist() == [0, 1, 2, 3] and (trials["state"] == "COMPLETE").all()
    assert trials["filter"].tolist() == [f"lisic_trial{k}" for k in range(4)]
    assert list(trials.columns) == ["trial", "state", "filter", "rho", "kappa", "length_scale",
                                    *OBJECTIVES, "n_runs", "n_errors", "error"]  # fmt: skip
    assert (trials["n_runs"] == 3).all() and (trials["n_errors"] == 0).all()
    assert trials["rho"].between(0, 3).all() and trials["kappa"].between(0.5, 8).all()
    assert set(trials["length_scale"]) <= {500.0, 1000.0, 2000.0}
    pareto = pd.read_csv(out / "pareto.csv")
    assert set(pareto["trial"]) == _brute_pareto(trials) == set(result.pareto)
    assert 1 <= len(pareto) < 4  # the objectives trade off, but not every trial is on the set
    assert pareto[OBJECTIVES[0]].is_monotonic_increasing
    assert (out / "pareto.png").read_bytes().startswith(b"\x89PNG")
    # each objective is the trial's runs' metric on the training missions only
    for k in range(4):
        run = Run.open(out / "trials" / str(k))
        assert run.spec.split.only == "train" and run.n_missions == spec.split.train
        assert [f.key for f in run.spec.filters] == [f"lisic_trial{k}"]
        results = run.results
        assert trials.loc[k, OBJECTIVES[0]] == pytest.approx(results["dmin_target"].mean() / 1e3)
        params = dict(run.spec.filters[0].params)
        assert (
            params == result.params[k] == trials.loc[k, ["rho", "kappa", "length_scale"]].to_dict()
        )


def test_the_pareto_check_can_fail():
    trials = pd.DataFrame({"trial": [0, 1, 2], "state": ["COMPLETE"] * 3,
                           OBJECTIVES[0]: [1.0, 2.0, 3.0], OBJECTIVES[1]: [3.0, 1.0, 3.0],
                           OBJECTIVES[2]: [5.0, 5.0, 5.0]})  # fmt: skip
    assert _brute_pareto(trials) == {0, 1}  # 2 is dominated by 0


def test_a_finished_tune_reads_back_and_refuses_another_spec(tuned, tmp_path):
    spec, out, result = tuned
    again = tune(spec, out, progress=False)
    pd.testing.assert_frame_equal(again.trials, result.trials)
    other = tune_spec_from_dict({**spec.to_dict(), "tune": {**spec.tune.to_dict(), "seed": 4}})
    with pytest.raises(StudyError, match=r"holds a different tune \(spec differs in \['tune'\]\)"):
        tune(other, out, progress=False)
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    with pytest.raises(StudyError, match="not empty and not a tune directory"):
        tune(spec, tmp_path / "busy", progress=False)


def _killed_mid_trial(root: Path) -> Path:
    """Run SPEC's tune in a subprocess and SIGKILL it once trial 1 has stored its first
    mission (and not its last)."""
    spec_path = _write_spec(root)
    out = root / "out"
    first = out / "trials" / "1" / "parts" / "mission_00000.parquet"
    command = [sys.executable, "-m", "safeswarm", "tune", str(spec_path), "--out", str(out),
               "--workers", "1"]  # fmt: skip
    with (root / "stderr.txt").open("w") as log:
        proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=log)
        deadline = time.monotonic() + 240
        while not first.exists():
            assert proc.poll() is None, (root / "stderr.txt").read_text()
            assert time.monotonic() < deadline, "trial 1 never stored a mission"
            time.sleep(0.005)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    return out


def test_a_tune_killed_mid_trial_resumes_to_the_same_trials(tuned, tmp_path):
    spec, reference, _ = tuned
    out = _killed_mid_trial(tmp_path)
    import optuna

    storage = optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(out / "optuna.journal"))
    )
    states = [t.state.name for t in optuna.load_study(study_name="tune", storage=storage).trials]
    assert states == ["COMPLETE", "RUNNING"]  # killed in trial 1 ...
    parts = sorted(p.name for p in (out / "trials" / "1" / "parts").glob("*.parquet"))
    assert 1 <= len(parts) < spec.split.train  # ... between its missions
    kept = {p: (out / "trials" / "1" / "parts" / p).stat().st_mtime_ns for p in parts}
    assert main(["tune", str(tmp_path / "tune.toml"), "--out", str(out), "--workers", "1"]) == 0
    pd.testing.assert_frame_equal(_final(out), _final(reference))
    assert pd.read_csv(out / "pareto.csv").equals(pd.read_csv(reference / "pareto.csv"))
    for p, mtime in kept.items():  # the killed trial's finished missions were kept
        assert (out / "trials" / "1" / "parts" / p).stat().st_mtime_ns == mtime
    states = [t.state.name for t in optuna.load_study(study_name="tune", storage=storage).trials]
    assert states == ["COMPLETE"] * 4  # trial 1 completed in place


def test_a_tune_stopped_while_drawing_a_trial_resumes_to_the_same_trials(tuned, tmp_path,
                                                                         monkeypatch):  # fmt: skip
    """Ctrl-C (or a kill) after Optuna created trial 2 and before its parameters were drawn:
    the resumed tune marks it failed, leaves it out, and draws trial 2 as an uninterrupted
    tune does."""
    import optuna

    spec, reference, _ = tuned
    ask = optuna.Study.ask

    def interrupted(study, fixed_distributions=None):
        if len(study.trials) == 2:
            ask(study)  # the trial exists, without parameters
            raise KeyboardInterrupt
        return ask(study, fixed_distributions)

    monkeypatch.setattr(optuna.Study, "ask", interrupted)
    with pytest.raises(KeyboardInterrupt):
        tune(spec, tmp_path / "out", progress=False)
    monkeypatch.setattr(optuna.Study, "ask", ask)
    result = tune(spec, tmp_path / "out", progress=False)
    pd.testing.assert_frame_equal(_final(tmp_path / "out"), _final(reference))
    assert result.trials["trial"].tolist() == [0, 1, 2, 3]
    storage = optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(tmp_path / "out" / "optuna.journal"))
    )
    states = [t.state.name for t in optuna.load_study(study_name="tune", storage=storage).trials]
    assert states == ["COMPLETE", "COMPLETE", "FAIL", "COMPLETE", "COMPLETE"]


def test_the_confirmation_runs_the_test_missions_with_its_hypotheses(tuned, tmp_path, capsys):
    spec, out, result = tuned
    chosen = sorted(result.pareto)[:2]
    assert main(["tune", str(out.parent / "tune.toml"), "--out", str(out), "--confirm",
                 ",".join(map(str, chosen))]) == 0  # fmt: skip
    assert "wrote" in capsys.readouterr().out
    confirm = load_spec(out / "confirm.toml")
    assert confirm.split.only == "test" and confirm.n_sampled == spec.split.test == 2
    assert confirm.split.indices("test", confirm.seed) == spec.split.indices(
        "test", spec.study.seed
    )
    assert [f.key for f in confirm.filters] == ["lisic", *(f"lisic_trial{k}" for k in chosen)]
    for f, k in zip(confirm.filters[1:], chosen, strict=True):
        assert f.kwargs == result.params[k]
    assert [(h.candidate, h.metric, h.claim, h.n_missions) for h in confirm.hypotheses] == [
        (f"lisic_trial{k}", m, "superiority", 2) for k in chosen
        for m in ("dmin_target", "mean_time_to_target", "lambda2_min")
    ]  # fmt: skip
    assert check_study(confirm) is None  # a sampled study: its missions are drawn by its tasks
    # judged: the same trials confirmed on a rate and d_min(T) (the test missions' vessels
    # reach no target: mean_time_to_target has no value there to compare)
    d = spec.to_dict()
    d["tune"] = {**d["tune"], "objectives": ["disconnection", "dmin_target"],
                 "margins": {"disconnection": 0.5}}  # fmt: skip
    path = write_confirm(tune_spec_from_dict(d), result, chosen, tmp_path)
    run = tmp_path / "confirm"
    assert main(["compare", "--spec", str(path), "--out", str(run), "--workers", "1"]) == 0
    train = {
        json.dumps(m.to_dict())
        for k in range(4)
        for m in Run.open(out / "trials" / str(k)).missions
    }
    tested = [json.dumps(m.to_dict()) for m in Run.open(run).missions]
    assert len(tested) == 2 and not set(tested) & train  # missions the search never saw
    assert main(["analyse", str(run), "--out", str(tmp_path / "report"), "--no-figures"]) == 0
    verdicts = pd.read_csv(tmp_path / "report" / "hypotheses.csv")
    assert len(verdicts) == 2 * len(chosen) and verdicts["p_holm"].notna().all()


def test_a_confirmation_declares_non_inferiority_for_the_rates(tuned):
    spec, _, result = tuned
    d = spec.to_dict()
    d["tune"] = {**d["tune"], "objectives": ["disconnection", "dmin_target"],
                 "margins": {"disconnection": 0.03}, "alpha": 0.1}  # fmt: skip
    rated = tune_spec_from_dict(d)
    confirm = rated.confirm_spec({1: result.params[1]})
    assert [(h.metric, h.claim, h.margin, h.alpha) for h in confirm.hypotheses] == [
        ("disconnection", "non-inferiority", 0.03, 0.1),
        ("dmin_target", "superiority", 0.0, 0.1),
    ]
    assert load_spec_text(spec_toml(confirm)) == confirm


def load_spec_text(text: str):
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        (Path(folder) / "s.toml").write_text(text)
        return load_spec(Path(folder) / "s.toml")


def test_a_confirmation_refuses_trials_that_did_not_complete(tuned, tmp_path):
    spec, _, result = tuned
    with pytest.raises(StudyError, match=r"trials \[7\] are not completed trials"):
        write_confirm(spec, result, [1, 7], tmp_path)


def test_a_trial_whose_filter_refuses_its_parameters_fails_and_the_tune_goes_on(tmp_path):
    d = tune_spec_from_dict(
        _toml(SPEC.replace("dt = 60.0", "dt = 600.0").replace("trials = 4", "trials = 3"))
    ).to_dict()
    d["tune"]["params"]["thrust"] = {"choices": ["blend", "bogus"]}
    d["tune"]["sampler"], d["tune"]["seed"] = "random", 0
    del d["tune"]["population"]
    result = tune(tune_spec_from_dict(d), tmp_path / "out", progress=False)
    trials = result.trials
    failed = trials[trials["state"] == "FAIL"]
    assert set(trials["state"]) == {"COMPLETE", "FAIL"}
    assert (failed["thrust"] == "bogus").all() and (
        trials.loc[trials["state"] == "COMPLETE", "thrust"] == "blend"
    ).all()
    assert failed["error"].str.contains("argument .thrust.: expected one of").all()
    assert not set(failed["trial"]) & set(result.pareto)


def _toml(text: str) -> dict:
    import tomllib

    return tomllib.loads(text)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d.pop("split"), "a tune needs a \\[split\\] table"),
        (lambda d: d["split"].update(only="train"), "split.only: leave it out"),
        (lambda d: d["split"].update(test=1), "the confirmation needs >= 2 missions"),
        (lambda d: d.pop("tune"), "needs a \\[tune\\] table"),
        (
            lambda d: d["tune"].update(objectives=["disconnection", "dmin_target"]),
            r"give the non-inferiority margin of the rates \['disconnection'\]",
        ),
        (
            lambda d: d["tune"].update(objectives=["dmin_target", "mean_interference"]),
            "'mean_interference' is not a metric with a direction of better",
        ),
        (lambda d: d["tune"].update(objectives=["dmin_target"]), "give 2 or 3 different metrics"),
        (lambda d: d["tune"].update(sampler="tpe"), "tune.population: NSGA-II's"),
        (lambda d: d["tune"].update(sampler="grid"), "tune.sampler: expected one of"),
        (
            lambda d: d["tune"].update(trails=3),
            "unknown keys \\['trails'\\].*did you mean 'trials'",
        ),
        (lambda d: d["tune"].update(fixed={"rho": 1.0}), "tune.fixed: \\['rho'\\] are searched"),
        (
            lambda d: d["tune"]["params"].update(rho={"low": 3.0, "high": 1.0}),
            "tune.params.rho: low must be less than high",
        ),
        (
            lambda d: d["tune"]["params"].update(kappa={"low": 0.0, "high": 1.0, "log": True}),
            "tune.params.kappa: a log-scale range needs low > 0",
        ),
        (lambda d: d["tune"]["params"].update(rho={"low": 0.0}), "give low and high, or choices"),
        (
            lambda d: d["tune"]["params"].update(n_runs={"low": 0.0, "high": 1.0}),
            "invalid, reserved or repeated names",
        ),
        (lambda d: d.update(hypotheses=[HYPOTHESIS]), "a tune declares the confirmation's"),
    ],
)
def test_a_bad_tune_spec_is_refused_in_one_line(change, message):
    d = _toml(SPEC)
    change(d)
    with pytest.raises(StudyError, match=message) as info:
        tune_spec_from_dict(d)
    assert "\n" not in str(info.value)


HYPOTHESIS = {"candidate": "lisic", "baseline": "passthrough", "metric": "dmin_target",
              "claim": "superiority", "n_missions": 2}  # fmt: skip


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d["tune"].update(baseline="no_such_filter"), "unknown filter 'no_such_filter'"),
        (lambda d: d["tune"].update(filter="lisc"), "tune: the tuned filter .* unknown filter"),
        (
            lambda d: d["tune"]["params"].update(rh0={"low": 0.0, "high": 1.0}),
            "tune: the tuned filter at the ranges' first values .* argument 'rh0'",
        ),
    ],
)
def test_a_tune_refuses_unknown_filters_and_arguments_before_any_trial(change, message, tmp_path):
    d = _toml(SPEC)
    change(d)
    with pytest.raises(StudyError, match=message) as info:
        tune(tune_spec_from_dict(d), tmp_path / "out", progress=False)
    assert "\n" not in str(info.value) and not (tmp_path / "out").exists()


def test_the_spec_reads_ranges_as_optuna_distributions():
    spec = tune_spec_from_dict(_toml(SPEC.replace(
        'length_scale = { choices = [500.0, 1000.0, 2000.0] }',
        'length_scale = { low = 500, high = 2000, step = 500 }')))  # fmt: skip
    kinds = {
        p.name: (p.kind, type(tune_module._distribution(p)).__name__) for p in spec.tune.params
    }
    assert kinds == {"rho": ("float", "FloatDistribution"), "kappa": ("float", "FloatDistribution"),
                     "length_scale": ("int", "IntDistribution")}  # fmt: skip
    assert tune_spec_from_dict(json.loads(json.dumps(spec.to_dict()))) == spec


def test_importing_the_package_and_the_command_loads_no_optuna():
    code = ("import sys, safeswarm, safeswarm.experiment, safeswarm.cli.tune, "
            "safeswarm.experiment.tune; print('optuna' in sys.modules)")  # fmt: skip
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["tune", "/nonexistent/tune.toml"], "tune spec not found: /nonexistent/tune.toml"),
        (["tune", "SPEC", "--confirm", "1,x"], "--confirm: expected trial numbers K[,K2...]"),
        (["tune", "SPEC", "--workers", "0"], "--workers: must be at least 1"),
        (["tune", "SPEC", "--confirm", "9"], "confirm: trials [9] are not completed trials"),
    ],
)
def test_a_tune_user_error_is_one_line_and_exit_status_2(argv, message, tuned, capsys):
    _, out, _ = tuned
    argv = [str(out.parent / "tune.toml") if a == "SPEC" else a for a in argv]
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("safeswarm tune: ") and message in err and err.count("\n") == 1


def test_the_tune_command_has_help(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["tune", "--help"])
    assert stop.value.code == 0 and "usage: safeswarm tune" in capsys.readouterr().out
