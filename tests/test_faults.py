"""Faults between the world and the filters (safeswarm.faults) and their study dimension."""

import json
import math
from types import SimpleNamespace

import control
import numpy as np
import pytest
import xarray as xr

import safeswarm as ss
from safeswarm.faults import (
    Actuation,
    FaultSet,
    PositionNoise,
    VesselFailure,
    wrap_angle,
)
from safeswarm.filters import FilterOutput, FilterStatus, Passthrough, SafetyFilter
from safeswarm.ocean import DoubleGyre, UniformFlow
from safeswarm.policies import FunctionPolicy, StraightToTarget
from safeswarm.trajectory import read_trajectory, write_trajectory

PARAMS = ss.SwarmParams()
GYRE = DoubleGyre()


def _mission(starts, hours=6.0, target=(150e3, 50e3)):
    return ss.Mission(t0=0.0, starts=np.asarray(starts, float), target=target,
                      duration=hours * 3600.0)  # fmt: skip


def _starts(n=8, seed=0):
    return np.random.default_rng(seed).uniform([40e3, 30e3], [120e3, 70e3], (n, 2))


def _run(faults, seed=7, safety=None, policy=None, hours=6.0, starts=None, field=GYRE):
    starts = _starts() if starts is None else starts
    return ss.simulate(
        _mission(starts, hours), field, policy or StraightToTarget(PARAMS.u_max),
        safety or Passthrough(), PARAMS, faults=FaultSet(faults),
        fault_rng=np.random.default_rng(seed),
    )  # fmt: skip


class Recorder(SafetyFilter):
    """Passthrough that keeps the positions it was shown."""

    name = "recorder"

    def __init__(self):
        self.seen = []

    def reset(self, obs):
        self.seen = [obs.positions.copy()]

    def __call__(self, obs, u_perf):
        self.seen.append(obs.positions.copy())
        n = u_perf.shape[0]
        return FilterOutput(u=u_perf, weight=np.zeros(n), status=np.full(n, FilterStatus.OK))


# --- actuation -----------------------------------------------------------------------------


def _thrust_response(tau, h, n, s_cmd=0.08):
    state = Actuation(thrust_tau=tau, heading_tau=tau, heading_rate_max=math.inf).start(
        1, np.random.default_rng(0), 0.0, n * h
    )
    u = np.array([[s_cmd, 0.0]])
    out = []
    for _ in range(n):
        out.append(state.applied(u)[0, 0])
        state.advance(u, h)
    return np.array(out)


@pytest.mark.parametrize(("tau", "h"), [(60.0, 10.0), (300.0, 60.0), (3600.0, 60.0)])
def test_thrust_step_response_is_the_zoh_models_and_the_analytic_lag(tau, h):
    n, s_cmd = 200, 0.08
    got = _thrust_response(tau, h, n, s_cmd)
    t = h * np.arange(n)
    model = Actuation(thrust_tau=tau).thrust_model()
    discrete = control.forced_response(control.c2d(model, h, "zoh"), T=t, U=np.full(n, s_cmd))
    np.testing.assert_allclose(got, discrete.outputs, rtol=0, atol=1e-12 * s_cmd)
    continuous = control.step_response(model, T=t)  # the continuous lag at the sub-steps
    np.testing.assert_allclose(got, s_cmd * continuous.outputs, rtol=0, atol=1e-9 * s_cmd)
    np.testing.assert_allclose(got, s_cmd * (1 - np.exp(-t / tau)), rtol=0, atol=1e-12 * s_cmd)


def test_heading_follows_its_lag_the_short_way_and_within_the_rate_limit():
    h, tau, rate = 60.0, 120.0, 0.002
    state = Actuation(thrust_tau=1.0, heading_tau=tau, heading_rate_max=rate).start(
        1, np.random.default_rng(0), 0.0, 1e6
    )
    start, target = math.radians(170.0), math.radians(-170.0)  # 20 degrees apart across pi
    state.applied(np.array([[math.cos(start), math.sin(start)]]))
    cmd = 0.05 * np.array([[math.cos(target), math.sin(target)]])
    headings = [float(state.heading[0])]
    for _ in range(400):
        state.advance(cmd, h)
        headings.append(float(state.heading[0]))
    turns = wrap_angle(np.diff(headings))
    assert np.all(turns >= 0.0)  # counter-clockwise through pi: the short way
    assert np.max(np.abs(turns)) <= rate * h * (1 + 1e-12)
    assert np.isclose(np.max(np.abs(turns)), rate * h)  # the limit binds at first
    assert abs(wrap_angle(headings[-1] - target)) < 1e-9


def test_unlimited_heading_step_is_the_zoh_model():
    h, tau, n = 30.0, 200.0, 100
    state = Actuation(thrust_tau=1.0, heading_tau=tau, heading_rate_max=math.inf).start(
        1, np.random.default_rng(0), 0.0, 1e6
    )
    state.applied(np.array([[1.0, 0.0]]))
    cmd = np.array([[math.cos(1.0), math.sin(1.0)]]) * 0.1
    got = []
    for _ in range(n):
        got.append(float(state.heading[0]))
        state.advance(cmd, h)
    model = control.c2d(Actuation(heading_tau=tau).heading_model(), h, "zoh")
    ref = control.forced_response(model, T=h * np.arange(n), U=np.ones(n))
    np.testing.assert_allclose(got, ref.outputs, rtol=0, atol=1e-12)


def test_actuation_changes_the_applied_thrust_within_a_control_step():
    slow = _run((Actuation(thrust_tau=3600.0, heading_tau=600.0),), hours=2.0)
    fast = _run(())  # same mission, ideal actuators
    applied = slow["u_applied"].values
    speed = np.hypot(applied[..., 0], applied[..., 1])
    assert np.all(speed[0] == 0.0)  # at rest at the start
    expected = PARAMS.u_max * (1 - np.exp(-600.0 / 3600.0))  # after one step of the lag
    np.testing.assert_allclose(speed[1], expected, rtol=1e-6)
    assert np.all(np.hypot(*np.moveaxis(slow["u"].values, -1, 0)) <= PARAMS.u_max * (1 + 1e-9))
    # lagging thrust: the vessels are behind the ideal ones
    assert not np.allclose(slow.position.values[1], fast.position.values[1])


# --- failures ------------------------------------------------------------------------------


def test_a_failed_vessel_drifts_exactly_with_the_current():
    after = 3 * 600.0
    traj = _run((VesselFailure(vessels=(2, 5), after=after),))
    failed = traj["failed"].values
    k = int(np.argmax(failed[:, 2]))
    assert float(traj.time[k]) == after and failed[k:, [2, 5]].all() and not failed[:, 0].any()
    assert np.all(traj["u"].values[k:, [2, 5]] == 0.0)
    assert np.any(traj["u"].values[k:, 0] != 0.0)
    q = traj.position.values[k, [2, 5]]
    h, n_sub = 60.0, 10
    for j in range(k + 1, traj.sizes["time"]):
        q = GYRE.advect(float(traj.time[j - 1]), q, np.zeros_like(q), h, n_sub)[-1]
        np.testing.assert_allclose(traj.position.values[j, [2, 5]], q, rtol=0, atol=1e-9)


def test_failure_draws_follow_the_probability_and_the_mission_window():
    state = VesselFailure(probability=0.3).start(20000, np.random.default_rng(3), 100.0, 1100.0)
    t_fail = state.t_fail
    failing = np.isfinite(t_fail)
    assert abs(failing.mean() - 0.3) < 4 * math.sqrt(0.3 * 0.7 / 20000)
    assert t_fail[failing].min() >= 100.0 and t_fail[failing].max() < 1100.0
    assert abs(t_fail[failing].mean() - 600.0) < 4 * 1000 / math.sqrt(12 * failing.sum())
    assert not state.failed(99.0).any()


def test_failure_of_a_vessel_not_in_the_fleet_is_refused():
    with pytest.raises(ValueError, match="vessels"):
        VesselFailure(vessels=(9,)).start(4, np.random.default_rng(0), 0.0, 1.0)


# --- noise ---------------------------------------------------------------------------------


def test_noise_has_the_requested_sigma_and_independent_draws():
    sigma, n = 50.0, 200000
    state = PositionNoise(sigma).start(n, np.random.default_rng(1), 0.0, 1.0)
    q = np.full((n, 2), 1e5)
    e1, e2 = state.observe(0.0, q) - q, state.observe(600.0, q) - q
    for e in (e1, e2):
        assert abs(e.mean()) < 5 * sigma / math.sqrt(2 * n)
        assert abs(e.std() / sigma - 1) < 5 / math.sqrt(n)
    assert abs(np.corrcoef(e1[:, 0], e2[:, 0])[0, 1]) < 5 / math.sqrt(n)
    assert abs(np.corrcoef(e1[:, 0], e1[:, 1])[0, 1]) < 5 / math.sqrt(n)


def test_noise_reaches_policy_and_filter_and_the_trajectory_keeps_the_truth():
    shown = []

    def policy(t, xy):
        shown.append(xy.copy())
        return np.zeros_like(xy)

    rec = Recorder()
    field = UniformFlow(0.2, 0.0)
    traj = _run((PositionNoise(100.0),), safety=rec, policy=FunctionPolicy(policy), field=field)
    truth = _starts() + np.array([0.2, 0.0]) * traj.time.values[:, None, None]
    np.testing.assert_allclose(traj.position.values, truth, rtol=0, atol=1e-6)
    seen = traj["observed_position"].values
    np.testing.assert_array_equal(np.array(shown), seen)
    np.testing.assert_array_equal(np.array(rec.seen[1:]), seen)
    np.testing.assert_array_equal(rec.seen[0], seen[0])  # reset sees the first step's draw
    err = (seen - truth).ravel()
    assert 80.0 < err.std() < 120.0


def test_the_same_seed_gives_every_filter_the_same_realisation():
    faults = (PositionNoise(30.0), VesselFailure(probability=0.5))
    a = _run(faults, seed=11, safety=Passthrough())
    b = _run(faults, seed=11, safety=ss.filters.LISIC(PARAMS))
    noise_a = a["observed_position"].values - a.position.values
    noise_b = b["observed_position"].values - b.position.values
    np.testing.assert_allclose(noise_a, noise_b, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(a["failed"].values, b["failed"].values)
    c = _run(faults, seed=12)
    assert not np.array_equal(a["failed"].values, c["failed"].values) or not np.allclose(
        noise_a, c["observed_position"].values - c.position.values
    )


def test_no_faults_is_the_fault_free_simulation_bit_for_bit():
    plain = ss.simulate(_mission(_starts()), GYRE, StraightToTarget(PARAMS.u_max),
                        ss.filters.LISIC(PARAMS), PARAMS)  # fmt: skip
    empty = _run((), safety=ss.filters.LISIC(PARAMS))
    xr.testing.assert_identical(plain, empty)
    assert "faults" not in plain.attrs and "failed" not in plain


# --- sets, files ---------------------------------------------------------------------------


def test_fault_set_order_labels_and_dict_round_trip():
    s = FaultSet((Actuation(), PositionNoise(50), VesselFailure(0.1)))
    assert [f.kind for f in s.faults] == ["noise", "failure", "actuation"]
    assert s.label.startswith("noise_sigma50+failure_p0.1+actuation_")
    assert FaultSet.from_dict(json.loads(json.dumps(s.to_dict()))) == s
    assert FaultSet().label == "none" and not FaultSet()
    with pytest.raises(ValueError, match="at most one"):
        FaultSet((PositionNoise(1.0), PositionNoise(2.0)))
    with pytest.raises(ValueError, match="sigma"):
        PositionNoise(-1.0)
    with pytest.raises(ValueError, match="probability"):
        VesselFailure(1.5)
    with pytest.raises(ValueError, match="heading_tau"):
        Actuation(heading_tau=0.0)


def test_faults_without_a_generator_are_refused():
    with pytest.raises(ValueError, match="fault_rng"):
        ss.simulate(_mission(_starts()), GYRE, StraightToTarget(PARAMS.u_max), Passthrough(),
                    PARAMS, faults=FaultSet((PositionNoise(1.0),)))  # fmt: skip


def test_a_trajectory_with_faults_round_trips_through_its_cf_file(tmp_path):
    traj = _run((PositionNoise(10.0), VesselFailure(vessels=(1,), after=1200.0), Actuation()))
    back = read_trajectory(write_trajectory(traj, tmp_path / "t.nc"))
    xr.testing.assert_identical(back, traj)
    assert back["failed"].dtype == bool and json.loads(back.attrs["faults"])["noise"]


# --- the study dimension -------------------------------------------------------------------

FAULTS_TOML = """
n_missions = 2
n_agents = 4
hours = 2.0
settings = ["hc-hc"]
filters = ["passthrough", "lisic"]
save_trajectories = true
[planner]
dx = 10000.0
scheme = "eno2"

[[faults]]

[[faults]]
label = "gnss"
noise = { sigma = 200.0 }
failure = { probability = 0.5 }

[[faults]]
actuation = { thrust_tau = 600.0, heading_tau = 300.0, heading_rate_max = 0.005 }
"""


def _fault_spec(tmp_path):
    from safeswarm.experiment import load_spec

    path = tmp_path / "study.toml"
    path.write_text(FAULTS_TOML)
    return load_spec(path)


def test_fault_levels_parse_and_round_trip_through_json_exactly(tmp_path):
    from safeswarm.experiment.spec import spec_from_dict

    spec = _fault_spec(tmp_path)
    keys = [level.key for level in spec.faults]
    assert keys == ["none", "gnss", "actuation_thrust_tau600_heading_tau300_heading_rate_max0.005"]
    assert spec.faults[1].faults.kind("noise") == PositionNoise(200.0)
    d = json.loads(json.dumps(spec.to_dict()))
    assert spec_from_dict(d) == spec and spec_from_dict(d).to_dict() == d
    assert "faults" not in spec_from_dict({"n_agents": 4}).to_dict()
    assert spec.row_keys(0)[:3] == [(0, "hc-hc", "none", "passthrough"),
                                    (0, "hc-hc", "none", "lisic"),
                                    (0, "hc-hc", "gnss", "passthrough")]  # fmt: skip


@pytest.mark.parametrize(
    ("faults", "message"),
    [
        ([{"noise": {"sigma": -1.0}}], r"faults\[0\]\.noise: sigma"),
        ([{"noise": {"sigmaa": 1.0}}], "unknown parameters"),
        ([{"wind": {}}], "unknown faults"),
        ([{"noise": 3.0}], "a table of parameters"),
        ([{}, {}], "duplicate levels"),
        ([{"label": "a b"}], "label"),
    ],
)
def test_bad_fault_levels_are_refused_naming_them(faults, message):
    from safeswarm.experiment import StudyError
    from safeswarm.experiment.spec import spec_from_dict

    with pytest.raises(StudyError, match=message):
        spec_from_dict({"faults": faults})


def test_a_study_runs_every_fault_level_and_each_mission_sees_one_realisation(tmp_path):
    from safeswarm.experiment import Run, replay, run_study

    spec = _fault_spec(tmp_path)
    results = run_study(spec, tmp_path / "run", progress=False)
    assert list(results.columns[:4]) == ["mission", "setting", "fault", "filter"]
    assert len(results) == 2 * 3 * 2 and (results["error"] == "").all()
    run = Run.open(tmp_path / "run")
    assert run.results.equals(results)
    for i in range(2):
        a = run.trajectory(i, "hc-hc_gnss", "passthrough")
        b = run.trajectory(i, "hc-hc_gnss", "lisic")
        np.testing.assert_array_equal(a["failed"].values, b["failed"].values)
        np.testing.assert_allclose(a["observed_position"].values - a.position.values,
                                   b["observed_position"].values - b.position.values,
                                   rtol=0, atol=1e-8)  # fmt: skip
        assert "failed" not in run.trajectory(i, "hc-hc_none", "lisic")
    noise = [run.trajectory(i, "hc-hc_gnss", "lisic") for i in range(2)]
    assert not np.allclose(*(t["observed_position"].values - t.position.values for t in noise))
    again, _ = replay(tmp_path / "run", 1, "hc-hc", filters=["lisic"], fault="gnss")
    xr.testing.assert_allclose(again["lisic"].drop_attrs(), noise[1].drop_attrs())

    from safeswarm.experiment.table import format_summary, summary

    table = summary(results)  # one row per setting x fault level x filter, never mixed
    assert list(table.columns[:3]) == ["setting", "fault", "filter"]
    assert len(table) == 3 * 2 and (table["n_missions"] == 2).all()
    mine = results[(results["fault"] == "gnss") & (results["filter"] == "lisic")]
    row = table[(table["fault"] == "gnss") & (table["filter"] == "lisic")].iloc[0]
    assert row["disconnection_rate"] == mine["disconnection"].astype(float).mean()
    assert "HC-HC, fault gnss" in format_summary(table)

    from analysis.cli import run_command

    # a fault study gets the robustness report (Table I would mix the levels)
    args = SimpleNamespace(compare=None, formats="png", discussion=None, sweep=None,
                           beside=None, baseline=None, no_figures=True, alpha=0.05,
                           run_dir=tmp_path / "run", out=tmp_path / "report",
                           command_line="safeswarm analyse")  # fmt: skip
    assert run_command(args) == 0
    report = (tmp_path / "report" / "README.md").read_text()
    assert "Under `gnss`, `lisic` disconnects" in report
    assert not (tmp_path / "report" / "table1.md").exists()


def test_a_failure_of_a_vessel_outside_the_fleet_is_refused_before_any_work():
    from safeswarm.experiment import StudyError, check_study
    from safeswarm.experiment.spec import spec_from_dict

    spec = spec_from_dict({"n_agents": 4, "faults": [{"failure": {"vessels": [4]}}]})
    with pytest.raises(StudyError, match=r"failure\.vessels"):
        check_study(spec)
