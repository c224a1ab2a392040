"""Studies end to end: rows, shared HJ tubes, failures recorded, resume after SIGKILL,
identical results on every executor, worker deaths retried, the run directory read back."""

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import safeswarm as ss
from safeswarm.evaluation.metrics import UNITS
from safeswarm.experiment import (
    FILTERS,
    DaskExecutor,
    DoubleGyreWorld,
    FilterSpec,
    PlannerSpec,
    ProcessExecutor,
    Run,
    StudyError,
    StudySpec,
    WorldSpec,
    format_summary,
    replay,
    run_study,
    summary,
)
from safeswarm.experiment.planning import SharedPlan, SharedPlanPolicy
from safeswarm.experiment.rundir import TIMING_COLUMNS
from safeswarm.filters import FilterOutput, Observation, Passthrough, SafetyFilter
from safeswarm.hjr import HJPlanner, HJSettings
from safeswarm.missions import load_missions, save_missions

SMALL_TOML = """
n_agents = 4
hours = 4.0
[world]
name = "double-gyre"
[planner]
dx = 10000.0
scheme = "eno2"
"""
PLANNER = PlannerSpec(dx=10_000.0, scheme="eno2")
HJ = HJSettings(dx=10_000.0, scheme="eno2")  # what PLANNER solves with


def small_spec(**changes) -> StudySpec:
    base = {"n_missions": 3, "n_agents": 4, "hours": 4.0, "planner": PLANNER,
            "world": WorldSpec("double-gyre")}  # fmt: skip
    return StudySpec(**{**base, **changes})


def _identity(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=list(TIMING_COLUMNS))


class RaisingFilter(SafetyFilter):
    """Passes controls through, then raises at its ``at``-th call."""

    name = "raising"

    def __init__(self, at: int = 3) -> None:
        self.at = at
        self.calls = 0

    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
        self.calls += 1
        if self.calls == self.at:
            raise RuntimeError(f"boom at t={obs.t:.0f}")
        return Passthrough()(obs, u_perf)


class DieOnceFilter(Passthrough):
    """Kills its worker process the first time any mission starts (marker file absent)."""

    name = "die-once"

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def reset(self, obs: Observation) -> None:
        if not os.path.exists(self.marker):
            Path(self.marker).touch()
            os._exit(3)


REGISTRY = {**FILTERS, "raising": RaisingFilter, "die-once": DieOnceFilter}


@pytest.fixture(scope="module")
def serial_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    return out, run_study(small_spec(), out, progress=False)


def test_a_study_gives_one_row_per_mission_setting_and_filter(serial_run):
    out, df = serial_run
    assert len(df) == 3 * 2 * 3
    assert list(df.columns[:3]) == ["mission", "setting", "filter"]
    assert set(UNITS) | {"steps_ok", *TIMING_COLUMNS, "error"} <= set(df.columns)
    assert df[["mission", "setting", "filter"]].drop_duplicates().shape[0] == len(df)
    assert set(df["setting"]) == {"hc-hc", "fc-hc"}
    assert (df["error"] == "").all() and (df["n_agents"] == 4).all()
    assert (df["steps_ok"] + df["steps_relaxed"] + df["steps_failed"] == 4 * 25).all()
    assert (df["hj_seconds"] > 0).all() and (df["filter_ms_per_step"] > 0).all()
    # every filter of a (mission, setting) reports the same, shared solve time
    assert (df.groupby(["mission", "setting"])["hj_seconds"].nunique() == 1).all()
    pd.testing.assert_frame_equal(Run.open(out).results, df)
    assert sorted(p.name for p in (out / "parts").iterdir()) == sorted(
        f"mission_{i:05d}.{ext}" for i in range(3) for ext in ("json", "parquet", "sha256")
    )
    # the sampled missions are stored, and they are the world's missions
    world = DoubleGyreWorld()
    assert load_missions(out / "missions.json") == [
        world.mission(i, 0, 4, 4 * 3600.0) for i in range(3)
    ]
    table = summary(df).set_index(["setting", "filter"])
    assert list(table.index) == [(s, f) for s in ("hc-hc", "fc-hc")
                                 for f in ("passthrough", "reactive", "lisic")]  # fmt: skip
    row = df[(df.setting == "fc-hc") & (df["filter"] == "lisic")]
    assert table.loc[("fc-hc", "lisic"), "ipm_mean"] == pytest.approx(row["ipm"].mean())
    assert table.loc[("fc-hc", "lisic"), "dmin_target_km_mean"] == pytest.approx(
        row["dmin_target"].mean() / 1000
    )
    text = format_summary(table.reset_index())
    assert "HC-HC" in text and "FC-HC" in text and "centroid d_min km" in text


def test_the_shared_plan_is_the_planners_and_is_solved_once():
    world, params = DoubleGyreWorld(), ss.SwarmParams()
    mission = world.mission(0, 0, 4, 6 * 3600.0)
    truth = world.truth(mission, 0, 0)
    planner = HJPlanner(truth, params.u_max, settings=HJ)
    reference = ss.simulate(mission, truth, planner, Passthrough(), params)
    plan = SharedPlan(HJPlanner(truth, params.u_max, settings=HJ), mission)
    for _ in range(2):
        traj = ss.simulate(mission, truth, SharedPlanPolicy(plan), Passthrough(), params)
        np.testing.assert_array_equal(traj["position"].values, reference["position"].values)
    assert plan.n_solves == 1 and len(plan.planner.solves) == 1
    # daily forecasts: one solve per issue time, reused by the second run
    mission = world.mission(1, 0, 4, 60 * 3600.0)
    fc = DoubleGyreWorld(daily_forecasts=True).forecast(mission, 1, 0)
    planner = HJPlanner(fc.planner, params.u_max, settings=HJ)
    plan = SharedPlan(planner, mission)
    for _ in range(2):
        ss.simulate(mission, truth, SharedPlanPolicy(plan), Passthrough(), params)
    control_times = mission.t0 + 600.0 * np.arange(6 * 60 + 1)
    issues = {planner.issue_time(t) for t in control_times}
    assert plan.n_solves == len(issues) == len(planner.solves) >= 3
    assert [s.issue_time for s in planner.solves] == sorted(issues)


def test_a_raising_filter_is_a_failed_row_and_the_study_goes_on(tmp_path):
    spec = small_spec(n_missions=2, filters=(FilterSpec("raising"), FilterSpec("lisic")))
    df = run_study(spec, tmp_path, filters=REGISTRY, progress=False)
    failed = df[df["filter"] == "raising"]
    assert len(failed) == 4 and len(df) == 8
    assert failed["error"].str.fullmatch(r"RuntimeError: boom at t=\d+").all()
    assert failed["error_where"].str.contains("test_experiment_run.py:").all()
    assert failed["ipm"].isna().all()
    assert (df.loc[df["filter"] == "lisic", "error"] == "").all()
    assert df.loc[df["filter"] == "lisic", "ipm"].notna().all()
    table = summary(df).set_index(["setting", "filter"])
    assert table.loc[("hc-hc", "raising"), "n_failed"] == 2
    assert table.loc[("hc-hc", "raising"), "n_missions"] == 0
    assert np.isnan(table.loc[("hc-hc", "raising"), "collision_rate"])
    assert table.loc[("hc-hc", "lisic"), "n_failed"] == 0
    # a replay of the failed mission says so in one flat sentence, naming the filter
    with pytest.raises(StudyError) as failed_replay:
        replay(tmp_path, 0, "hc-hc", ["raising"], registry=REGISTRY)
    assert re.fullmatch(r"replay: mission 0 \(hc-hc\) failed: filter raising: RuntimeError: "
                        r"boom at t=\d+", str(failed_replay.value))  # fmt: skip


def test_a_run_directory_of_another_study_is_refused(serial_run, tmp_path):
    out, _ = serial_run
    with pytest.raises(StudyError, match=r"different study \(spec differs in \['seed'\]\)"):
        run_study(small_spec(seed=1), out, progress=False)
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(StudyError, match="not a run directory"):
        run_study(small_spec(), tmp_path, progress=False)


def test_resume_recomputes_only_missing_missions(serial_run, tmp_path):
    _, reference = serial_run
    run = tmp_path / "run"
    run_study(small_spec(), run, progress=False)
    (run / "parts" / "mission_00001.parquet").unlink()
    (run / "results.parquet").unlink()
    kept = (run / "parts" / "mission_00002.parquet").stat().st_mtime_ns
    df = run_study(small_spec(), run, progress=False)
    assert (run / "parts" / "mission_00002.parquet").stat().st_mtime_ns == kept
    pd.testing.assert_frame_equal(_identity(df), _identity(reference))


def test_study_killed_mid_run_resumes_to_the_uninterrupted_results(tmp_path):
    spec_file = tmp_path / "small.toml"
    spec_file.write_text(SMALL_TOML)
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "safeswarm", "compare", "--spec", str(spec_file),
           "--n-missions", "8", "--workers", "1", "--out", str(out)]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while not (out / "parts").exists() or not any((out / "parts").glob("*.parquet")):
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    n_done = len(list((out / "parts").glob("*.parquet")))
    assert 0 < n_done < 8 and not (out / "results.parquet").exists()
    resumed = subprocess.run(cmd, capture_output=True, text=True, timeout=180, check=True)
    assert "HC-HC" in resumed.stdout
    # one line above the table says what was run and how to read it
    spec = small_spec(n_missions=8)
    line = f"8 missions of {spec.n_agents} vessels, {spec.hours:g} h each; per setting"
    assert line in resumed.stdout and "the 9 km graph split" in resumed.stdout
    # and the line before it the command's wall time
    assert re.search(r"run directory .*killed; (\d+ min \d\d s|\d+\.\d s) wall\n", resumed.stdout)
    reference = run_study(small_spec(n_missions=8), tmp_path / "uninterrupted", progress=False)
    pd.testing.assert_frame_equal(_identity(Run.open(out).results), _identity(reference))


def test_dask_local_cluster_gives_the_serial_results(serial_run, tmp_path):
    _, reference = serial_run
    executor = DaskExecutor("local", workers=2, processes=False)
    df = run_study(small_spec(), tmp_path, executor=executor, progress=False)
    pd.testing.assert_frame_equal(_identity(df), _identity(reference))


def test_process_pool_retries_a_mission_whose_worker_died(tmp_path):
    def spec(marker):
        filters = (FilterSpec("die-once", (("marker", str(marker)),)), FilterSpec("lisic"))
        return small_spec(n_missions=4, filters=filters, world=WorldSpec("double-gyre"))

    marker = tmp_path / "died"
    marker.touch()  # serial reference: nothing dies
    reference = run_study(spec(marker), tmp_path / "serial", filters=REGISTRY, progress=False)
    marker.unlink()
    executor = ProcessExecutor(workers=2)
    df = run_study(spec(marker), tmp_path / "pool", filters=REGISTRY, executor=executor,
                   progress=False)  # fmt: skip
    assert marker.exists()  # a worker did die
    assert (df["error"] == "").all()
    pd.testing.assert_frame_equal(_identity(df), _identity(reference))


@pytest.mark.slow
def test_dask_worker_processes_give_the_serial_results(serial_run, tmp_path):
    _, reference = serial_run
    executor = DaskExecutor("local", workers=2, processes=True)
    df = run_study(small_spec(), tmp_path, executor=executor, progress=False)
    pd.testing.assert_frame_equal(_identity(df), _identity(reference))


def test_replay_reproduces_the_stored_rows(serial_run):
    from safeswarm.evaluation.metrics import evaluate

    out, df = serial_run
    trajs, truth = replay(out, 1, "fc-hc", ["lisic", "passthrough"])
    assert sorted(trajs) == ["lisic", "passthrough"]
    assert truth == DoubleGyreWorld().truth(None, 1, 0)
    spec_params = ss.SwarmParams()
    for key, traj in trajs.items():
        row = df[(df.mission == 1) & (df.setting == "fc-hc") & (df["filter"] == key)].iloc[0]
        metrics = evaluate(traj, spec_params)
        for name in ("ipm", "lambda2_min", "dmin_target", "mean_interference"):
            assert metrics[name] == pytest.approx(row[name], rel=1e-12, abs=1e-12)
    with pytest.raises(StudyError, match="not in the study"):
        replay(out, 1, "fc-hc", ["cbf"])
    with pytest.raises(StudyError, match="mission 7"):
        replay(out, 7, "fc-hc")


def test_a_run_gives_back_the_spec_missions_and_rows_the_study_wrote(serial_run):
    out, df = serial_run
    run = Run.open(out)
    assert run.root == out and run.spec == small_spec() and run.n_missions == 3
    world = DoubleGyreWorld()
    assert run.missions == [world.mission(i, 0, 4, 4 * 3600.0) for i in range(3)]
    pd.testing.assert_frame_equal(run.results, df)
    assert run.trajectory(0, "hc-hc", "lisic") is None  # the study saved none


def test_a_run_of_a_missions_file_gives_back_its_missions_and_trajectories(serial_run, tmp_path):
    missions = Run.open(serial_run[0]).missions
    spec = small_spec(n_missions=2, missions_file=str(save_missions(missions, tmp_path / "m.json")),
                      settings=("hc-hc",), filters=(FilterSpec("passthrough"),),
                      save_trajectories=True)  # fmt: skip
    df = run_study(spec, tmp_path / "run", progress=False)
    run = Run.open(tmp_path / "run")
    assert run.spec == spec and run.n_missions == 2 and run.missions == missions[:2]
    pd.testing.assert_frame_equal(run.results, df)
    saved = run.trajectory(1, "hc-hc", "passthrough")
    replayed = replay(run, 1, "hc-hc")[0]["passthrough"]
    np.testing.assert_array_equal(saved["position"].values, replayed["position"].values)
    assert run.trajectory(1, "fc-hc", "passthrough") is None


def test_a_missing_or_unfinished_run_directory_is_a_clear_error(serial_run, tmp_path):
    with pytest.raises(StudyError, match="no such run directory"):
        Run.open(tmp_path / "nothing")
    with pytest.raises(StudyError, match=r"not a run directory \(no spec\.json\)"):
        Run.open(tmp_path)
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "spec.json").write_text("{")
    with pytest.raises(StudyError, match="invalid JSON"):
        Run.open(tmp_path / "bad")
    half = tmp_path / "half"  # a sampled study stopped after two of its three missions
    shutil.copytree(serial_run[0], half)
    for name in ("results.parquet", "missions.json", "parts/mission_00002.parquet"):
        (half / name).unlink()
    run = Run.open(half)
    assert run.spec == small_spec() and run.n_missions == 3
    unfinished = r"the study has not finished: 2 missions done; rerun it to complete"
    with pytest.raises(StudyError, match=r"no results\.parquet \(" + unfinished):
        _ = run.results
    with pytest.raises(StudyError, match=r"no missions\.json \(" + unfinished):
        _ = run.missions
    with pytest.raises(StudyError, match=r"mission 3 not in 0\.\.2"):
        replay(half, 3, "hc-hc")


def test_parts_with_bool_or_float_flags_consolidate_to_booleans():
    from safeswarm.experiment.rundir import normalise_results

    old = pd.DataFrame({"mission": [0], "setting": ["hc-hc"], "filter": ["b"],
                        "collision": [1.0], "hj_reused": [0.0], "error": [""]})  # fmt: skip
    new = pd.DataFrame({"mission": [1, 2], "setting": ["hc-hc"] * 2, "filter": ["b"] * 2,
                        "collision": [False, None], "hj_reused": [True, True],
                        "error": ["", "boom"]})  # fmt: skip
    df = normalise_results(pd.concat([old, new], ignore_index=True))
    assert df["collision"].dtype == "boolean" and df["hj_reused"].dtype == "boolean"
    assert df["collision"].tolist() == [True, False, pd.NA]
    assert df["hj_reused"].tolist() == [False, True, True]


STUDY_LAYERS = """
import numpy as np
from safeswarm.filters import FilterOutput, Passthrough


class Damped(Passthrough):
    \"\"\"u = factor u_perf, weight 1 - factor.\"\"\"

    name = "damped"

    def __init__(self, params=None, factor: float = 0.5) -> None:
        super().__init__(params)
        self.factor = factor

    def __call__(self, obs, u_perf):
        out = super().__call__(obs, u_perf)
        n = len(out.u)
        return FilterOutput(u=self.factor * out.u, weight=np.full(n, 1.0 - self.factor),
                            status=out.status)
"""


def test_a_filter_class_by_import_path_runs_in_the_study_and_its_workers(tmp_path, monkeypatch):
    """The class lives in a module outside the package (a folder on sys.path, which the
    spawned workers of the ProcessExecutor inherit); its rows carry its label."""
    (tmp_path / "study_layers.py").write_text(STUDY_LAYERS)
    monkeypatch.syspath_prepend(str(tmp_path))
    filters = (
        FilterSpec(class_path="study_layers:Damped"),
        FilterSpec(params=(("factor", 0.8),), label="damped-0.8", class_path="study_layers:Damped"),
        FilterSpec("passthrough"),
    )
    spec = small_spec(n_missions=2, filters=filters)
    df = run_study(spec, tmp_path / "serial", progress=False)
    assert (df["error"] == "").all() and len(df) == 2 * 2 * 3
    assert sorted(set(df["filter"])) == ["damped", "damped-0.8", "passthrough"]
    weight = df.groupby("filter")["mean_weight"].mean()
    assert weight["damped"] == pytest.approx(0.5) and weight["damped-0.8"] == pytest.approx(0.2)
    assert Run.open(tmp_path / "serial").spec == spec  # spec.json keeps the class and label
    pool = run_study(spec, tmp_path / "pool", executor=ProcessExecutor(workers=1),
                     progress=False)  # fmt: skip
    pd.testing.assert_frame_equal(_identity(pool), _identity(df))


def test_a_study_with_a_bad_import_path_is_refused_before_any_mission(tmp_path):
    spec = small_spec(filters=(FilterSpec(class_path="study_nowhere:Layer", label="x"),))
    with pytest.raises(StudyError, match=r"'study_nowhere:Layer': no module named"):
        run_study(spec, tmp_path / "run", progress=False)
    assert not (tmp_path / "run").exists()
