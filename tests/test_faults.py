"""Faults between the world and the filters (safeswarm.faults) and their study dimension."""

import json
import math
from types import SimpleNamespace

import control
import numpy as np
import pytest
import xarray as xr
from scipy.special import expit

import safeswarm as ss
from safeswarm.faults import (
    Actuation,
    FaultMission,
    FaultSet,
    LinkDrop,
    PositionNoise,
    StalePositions,
    VesselFailure,
    wrap_angle,
)
from safeswarm.filters import (
    LISIC,
    FilterOutput,
    FilterStatus,
    Observation,
    Passthrough,
    ReactiveConnectivity,
    SafetyFilter,
)
from safeswarm.filters.base import check_inputs
from safeswarm.filters.cbf import CBFQP
from safeswarm.filters.mpc import MPCFilter
from safeswarm.filters.optimising import coordinator_positions
from safeswarm.graph import initial_edges
from safeswarm.ocean import DoubleGyre, UniformFlow
from safeswarm.policies import FunctionPolicy, StraightToTarget
from safeswarm.potential import PairPotential
from safeswarm.trajectory import read_trajectory, write_trajectory

PARAMS = ss.SwarmParams()
R_COM = PARAMS.r_com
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
        FaultMission(1, 0.0, n * h, R_COM), np.random.default_rng(0)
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
        FaultMission(1, 0.0, 1e6, R_COM), np.random.default_rng(0)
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
        FaultMission(1, 0.0, 1e6, R_COM), np.random.default_rng(0)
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
    state = VesselFailure(probability=0.3).start(
        FaultMission(20000, 100.0, 1100.0, R_COM), np.random.default_rng(3)
    )
    t_fail = state.t_fail
    failing = np.isfinite(t_fail)
    assert abs(failing.mean() - 0.3) < 4 * math.sqrt(0.3 * 0.7 / 20000)
    assert t_fail[failing].min() >= 100.0 and t_fail[failing].max() < 1100.0
    assert abs(t_fail[failing].mean() - 600.0) < 4 * 1000 / math.sqrt(12 * failing.sum())
    assert not state.failed(99.0).any()


def test_failure_of_a_vessel_not_in_the_fleet_is_refused():
    with pytest.raises(ValueError, match="vessels"):
        VesselFailure(vessels=(9,)).start(FaultMission(4, 0.0, 1.0, R_COM), np.random.default_rng())


# --- noise ---------------------------------------------------------------------------------


def test_noise_has_the_requested_sigma_and_independent_draws():
    sigma, n = 50.0, 200000
    state = PositionNoise(sigma).start(FaultMission(n, 0.0, 1.0, R_COM), np.random.default_rng(1))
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
    traj = _run((LinkDrop(0.5, 2.0), StalePositions(2)), starts=_close_starts())
    back = read_trajectory(write_trajectory(traj, tmp_path / "links.nc"))
    xr.testing.assert_identical(back, traj)
    assert back["dropped_links"].dtype == np.int64 and back["dropped_links"].values.sum() > 0


# --- the study dimension -------------------------------------------------------------------

FAULTS_TOML = """
n_missions = 2
n_agents = 4
hours = 2.0
settings = ["hc-hc"]
filters = ["passthrough", "lisic"]
save_trajectories = true
[world]
name = "double-gyre"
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

    from safeswarm.experiment.results_summary import format_summary, summary

    table = summary(results)  # one row per setting x fault level x filter, never mixed
    assert list(table.columns[:3]) == ["setting", "fault", "filter"]
    assert len(table) == 3 * 2 and (table["n_missions"] == 2).all()
    mine = results[(results["fault"] == "gnss") & (results["filter"] == "lisic")]
    row = table[(table["fault"] == "gnss") & (table["filter"] == "lisic")].iloc[0]
    assert row["disconnection_rate"] == mine["disconnection"].astype(float).mean()
    assert "HC-HC, fault gnss" in format_summary(table)

    from safeswarm.cli.analyse import _analyse as run_command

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

    gyre = {"name": "double-gyre"}
    spec = spec_from_dict({"n_agents": 4, "world": gyre, "faults": [{"failure": {"vessels": [4]}}]})
    with pytest.raises(StudyError, match=r"failure\.vessels"):
        check_study(spec)


# ---- dropped links and stale positions (the faults the filters see) ------------------------

STILL = UniformFlow(0.0, 0.0)


class Probe(SafetyFilter):
    """Passthrough that keeps every Observation it was given (links and views included)."""

    name = "probe"

    def __init__(self):
        self.obs = []

    def reset(self, obs):
        self.obs = []

    def __call__(self, obs, u_perf):
        check_inputs(obs, u_perf, None, self.name, handles=("links", "views"))
        self.obs.append(obs)
        n = u_perf.shape[0]
        return FilterOutput(u=u_perf.copy(), weight=np.zeros(n),
                            status=np.zeros(n, np.int8))  # fmt: skip


def _close_starts(n=6, seed=1):
    return np.random.default_rng(seed).uniform([60e3, 40e3], [72e3, 52e3], (n, 2))


def test_a_dropped_link_is_not_seen_and_out_of_range_pairs_are_untouched():
    starts = _close_starts()
    starts[0] = [20e3, 20e3]  # far from the others: its pairs are out of range
    probe = Probe()
    traj = _run([LinkDrop(p=1.0)], safety=probe, policy=FunctionPolicy(lambda t, q: 0 * q),
                starts=starts, field=STILL, hours=1.0)  # fmt: skip
    q = traj.position.values
    for k, obs in enumerate(probe.obs):
        d = np.hypot(*(q[k][:, None] - q[k][None]).transpose(2, 0, 1))
        in_range = (d < PARAMS.r_com) & ~np.eye(len(starts), dtype=bool)
        assert np.array_equal(obs.links, ~in_range & ~np.eye(len(starts), dtype=bool))
        assert obs.views is None
        assert traj.dropped_links.values[k] == np.triu(in_range).sum() > 0
    assert traj.dropped_links.dtype == np.int64


def _chain(fault, n_pairs_side=40, steps=600, seed=3):
    state = FaultSet((fault,)).start(
        FaultMission(n_pairs_side, 0.0, 1.0, PARAMS.r_com), np.random.default_rng(seed)
    )
    q = np.zeros((n_pairs_side, 2))  # every pair in range
    iu, ju = np.triu_indices(n_pairs_side, 1)
    return np.array([~state.delivered(0.0, q)[iu, ju] for _ in range(steps)])  # (T, P)


def _burst_lengths(drops):
    """Lengths of the runs of True in each column, leaving out runs cut by either end."""
    padded = np.pad(drops.astype(np.int8), ((1, 1), (0, 0)))
    edges = np.diff(padded, axis=0)
    out = []
    for p in range(drops.shape[1]):
        starts, ends = np.flatnonzero(edges[:, p] == 1), np.flatnonzero(edges[:, p] == -1)
        keep = (starts > 0) & (ends < drops.shape[0])
        out.extend(ends[keep] - starts[keep])
    return np.array(out)


@pytest.mark.parametrize(("p", "length"), [(0.2, 5.0), (0.5, 3.0), (0.1, 1.5)])
def test_the_markov_chain_drops_at_rate_p_in_bursts_of_mean_length_L(p, length):
    drops = _chain(LinkDrop(p=p, burst_mean=length))
    n = drops.size
    # the chain's drops are correlated over a burst: the rate's standard error grows by
    # about sqrt(2 L); 5 such errors
    assert drops.mean() == pytest.approx(p, abs=5 * math.sqrt(p * (1 - p) * 2 * length / n))
    assert drops[0].mean() == pytest.approx(p, abs=5 * math.sqrt(p * (1 - p) / drops.shape[1]))
    bursts = _burst_lengths(drops)
    # geometric with mean L, sd sqrt(L (L - 1)) <= L
    assert bursts.mean() == pytest.approx(length, abs=5 * length / math.sqrt(bursts.size))
    a, b = LinkDrop(p=p, burst_mean=length).transition_probabilities()
    assert b == 1 / length and a / (a + b) == pytest.approx(p, rel=1e-12)


def test_independent_drops_have_rate_p_and_no_memory():
    p = 0.3
    drops = _chain(LinkDrop(p=p), steps=300)
    assert drops.mean() == pytest.approx(p, abs=5 * math.sqrt(p * (1 - p) / drops.size))
    x = drops.astype(float) - drops.mean()
    lag1 = np.mean(x[1:] * x[:-1]) / np.mean(x * x)
    assert abs(lag1) < 5 / math.sqrt(drops.size)
    assert _burst_lengths(drops).mean() == pytest.approx(1 / (1 - p), rel=0.05)


def test_link_drop_parameters_are_checked_and_labelled():
    with pytest.raises(ValueError, match="burst_mean"):
        LinkDrop(p=0.9, burst_mean=2.0)  # a = p b / (1 - p) > 1
    with pytest.raises(ValueError, match="p: must be in"):
        LinkDrop(p=1.5)
    with pytest.raises(ValueError, match="burst_mean"):
        LinkDrop(p=0.1, burst_mean=0.5)
    with pytest.raises(ValueError, match="k: expected"):
        StalePositions(k=-1)
    assert LinkDrop(0.2, 5).label == "links_p0.2_burst5"
    assert LinkDrop(0.2).to_dict() == {"p": 0.2}
    s = FaultSet((StalePositions(3), LinkDrop(0.2, 5), PositionNoise(5.0)))
    assert [f.kind for f in s.faults] == ["noise", "links", "stale"]
    assert FaultSet.from_dict(s.to_dict()) == s and s.label.endswith("stale_k3")


def test_stale_views_are_the_observed_positions_k_steps_back_clamped_at_t0():
    k = 3
    for faults in ([StalePositions(k)], [StalePositions(k), PositionNoise(20.0)]):
        probe = Probe()
        traj = _run(faults, safety=probe, hours=4.0)
        seen = (traj.observed_position if "observed_position" in traj else traj.position).values
        n = seen.shape[1]
        assert len(probe.obs) == seen.shape[0] > k + 1
        for m, obs in enumerate(probe.obs):
            old = seen[max(m - k, 0)]
            assert obs.links is None
            np.testing.assert_array_equal(obs.positions, seen[m])
            np.testing.assert_array_equal(obs.views[np.arange(n), np.arange(n)], seen[m])
            off = ~np.eye(n, dtype=bool)
            np.testing.assert_array_equal(obs.views[off], np.broadcast_to(old, (n, n, 2))[off])


def test_links_and_stale_compose_and_the_faults_parse_from_a_spec():
    from safeswarm.experiment.spec import spec_from_dict

    spec = spec_from_dict({"faults": [{"links": {"p": 0.2, "burst_mean": 5}, "stale": {"k": 3}}]})
    level = spec.faults[0]
    assert level.faults.kind("links") == LinkDrop(0.2, 5.0)
    assert level.faults.kind("stale") == StalePositions(3)
    probe = Probe()
    _run(level.faults.faults, safety=probe, starts=_close_starts(), hours=2.0)
    obs = probe.obs[-1]
    assert obs.links is not None and obs.views is not None


def _brute_gradient(pot, own, views, seen, sigma):
    n = own.shape[0]
    g = np.zeros((n, 2))
    for i in range(n):
        for j in range(n):
            if i == j or not seen[i, j]:
                continue
            r = own[i] - views[i, j]
            d = math.hypot(*r)
            if d == 0:
                continue
            g[i] += pot.derivative(np.array(d), np.array(sigma[i, j])) * r / d
    return g


def test_seen_gradient_is_the_brute_force_sum_over_seen_pairs_and_the_kernel_without_faults():
    rng = np.random.default_rng(5)
    pot = PairPotential(PARAMS)
    q = _close_starts(7)
    sigma = initial_edges(q, PARAMS.r_com)
    # every pair seen at the true positions: the fused kernel
    s1, s2 = sigma.copy(), np.ascontiguousarray(sigma.copy())
    g = pot.seen_gradient(q, np.broadcast_to(q, (7, 7, 2)), np.ones((7, 7), bool), s1)
    np.testing.assert_allclose(g, pot.update_edges_and_gradient(q, s2), rtol=1e-12, atol=1e-12)
    assert np.array_equal(s1, s2)
    # views that differ per vessel and a random seen mask
    views = q[None] + rng.normal(0, 800.0, (7, 7, 2))
    seen = rng.random((7, 7)) < 0.6
    seen = seen & seen.T
    before = sigma.copy()
    g = pot.seen_gradient(q, views, seen, sigma, update=False)
    np.testing.assert_allclose(g, _brute_gradient(pot, q, views, seen, sigma), rtol=1e-12)
    assert np.array_equal(sigma, before)


def test_lisic_with_the_only_link_dropped_is_a_lone_vessel():
    q = np.array([[0.0, 0.0], [5000.0, 0.0]])
    u_perf = np.array([[0.05, 0.0], [0.0, 0.05]])
    f = LISIC(PARAMS)
    f.reset(Observation(0.0, q))
    out = f(Observation(0.0, q, links=np.zeros((2, 2), bool)), u_perf)
    np.testing.assert_array_equal(out.info.grad_norm, 0.0)
    c1 = expit(-PARAMS.rho)
    np.testing.assert_allclose(out.u, (1 - c1) * u_perf, rtol=1e-15)
    # the unseen pair keeps its edge
    assert f.edges[0, 1] and f.edges[1, 0]
    # with the link delivered, the tension acts again (and equals the fault-free filter)
    g = LISIC(PARAMS)
    g.reset(Observation(0.0, q))
    f_out = f(Observation(0.0, q, links=~np.eye(2, dtype=bool)), u_perf)
    np.testing.assert_allclose(f_out.u, g(Observation(0.0, q), u_perf).u, rtol=1e-12)


def test_lisic_with_stale_views_uses_the_believed_positions():
    q = _close_starts(5)
    old = q + np.random.default_rng(2).normal(0, 500.0, q.shape)
    views = np.broadcast_to(old, (5, 5, 2)).copy()
    views[np.arange(5), np.arange(5)] = q
    u_perf = np.zeros((5, 2))
    f = LISIC(PARAMS)
    f.reset(Observation(0.0, q))
    out = f(Observation(0.0, q, views=views), u_perf)
    sigma = initial_edges(q, PARAMS.r_com)
    pot = PairPotential(PARAMS)
    sigma_new = sigma.copy()
    pot.seen_gradient(q, views, np.ones((5, 5), bool), sigma_new)
    g = _brute_gradient(pot, q, views, np.ones((5, 5), bool), sigma_new)
    np.testing.assert_allclose(out.info.grad_norm, np.hypot(g[:, 0], g[:, 1]), rtol=1e-12)


def test_rc_takes_the_nearest_seen_vessels_at_their_viewed_positions():
    q = np.array([[0.0, 0.0], [1000.0, 0.0], [2000.0, 0.0], [3500.0, 0.0], [8000.0, 0.0]])
    u = np.zeros((5, 2))
    f = ReactiveConnectivity(PARAMS)
    assert f(Observation(0.0, q), u).info.neighbours[0].tolist() == [1, 2]
    links = ~np.eye(5, dtype=bool)
    links[0, 1] = links[1, 0] = False
    assert f(Observation(0.0, q, links=links), u).info.neighbours[0].tolist() == [2, 3]
    views = np.broadcast_to(q, (5, 5, 2)).copy()
    views[0, 4] = [1500.0, 0.0]  # vessel 0 believes 4 is near
    out = f(Observation(0.0, q, links=links, views=views), u)
    assert out.info.neighbours[0].tolist() == [4, 2]
    # the same as RC on the believed fleet of vessel 0 (its row only), without the pair (0, 1)
    alone = np.delete(views[0], 1, axis=0)
    ref = f(Observation(0.0, alone), np.zeros((4, 2)))
    np.testing.assert_array_equal(out.u[0], ref.u[0])
    assert out.mode[0] == ref.mode[0]
    # a vessel that sees nobody goes to its goal
    none = np.zeros((5, 5), bool)
    u_perf = np.full((5, 2), 0.03)
    out = f(Observation(0.0, q, links=none), u_perf)
    assert np.all(out.mode == 0) and np.array_equal(out.u, u_perf)
    assert np.all(out.info.neighbours == -1)


def test_rc_without_faults_through_the_fault_path_is_the_same():
    q = _close_starts(8)
    u_perf = np.random.default_rng(0).uniform(-0.05, 0.05, (8, 2))
    f = ReactiveConnectivity(PARAMS)
    a = f(Observation(0.0, q), u_perf)
    b = f(Observation(0.0, q, links=~np.eye(8, dtype=bool)), u_perf)
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.mode, b.mode)


def _apart():
    """Two vessels near R_com asked to move apart: the connectivity row binds."""
    q = np.array([[0.0, 0.0], [8450.0, 0.0]])
    return q, np.array([[-0.1, 0.0], [0.1, 0.0]])


@pytest.mark.parametrize(
    "make",
    [lambda: CBFQP(PARAMS), lambda: CBFQP(PARAMS, prune=False),
     lambda: CBFQP(PARAMS, skip_inactive=False), lambda: CBFQP(PARAMS, edges="all"),
     lambda: MPCFilter(PARAMS), lambda: MPCFilter(PARAMS, prune=False)],
)  # fmt: skip
def test_optimising_filters_protect_only_delivered_links(make):
    q, u_perf = _apart()
    f = make()
    f.reset(Observation(0.0, q, STILL))
    held = f(Observation(0.0, q, STILL), u_perf).u
    assert held[1, 0] - held[0, 0] < 0.1  # the pair is held together
    f = make()
    f.reset(Observation(0.0, q, STILL))
    out = f(Observation(0.0, q, STILL, links=np.zeros((2, 2), bool)), u_perf)
    np.testing.assert_allclose(out.u, clip_speed_polygon(f, u_perf), atol=1e-6)


def clip_speed_polygon(f, u):
    from safeswarm.filters.barriers import polygon_projection

    return polygon_projection(u, f.normals, PARAMS.u_max_array(len(u)) * f.apothem)[0]


def test_cbf_connectivity_rows_are_on_the_delivered_spanning_tree_only():
    q = np.array([[0.0, 0.0], [8450.0, 0.0], [16900.0, 0.0]])
    f = CBFQP(PARAMS, prune=False, skip_inactive=False)
    f.reset(Observation(0.0, q, STILL))
    _, lower = f.rows(Observation(0.0, q, STILL))
    conn = lower[3:6]  # pairs (0,1), (0,2), (1,2): both tree links are on
    assert np.isfinite(conn).tolist() == [True, False, True]
    links = ~np.eye(3, dtype=bool)
    links[1, 2] = links[2, 1] = False
    _, lower = f.rows(Observation(0.0, q, STILL, links=links))
    assert np.isfinite(lower[3:6]).tolist() == [True, False, False]
    # collision rows are not changed by dropped links
    np.testing.assert_array_equal(lower[:3], f.rows(Observation(0.0, q, STILL))[1][:3])


@pytest.mark.parametrize("make", [lambda: CBFQP(PARAMS), lambda: MPCFilter(PARAMS)])
def test_optimising_filters_pose_the_problem_at_the_stale_positions(make):
    q, u_perf = _apart()
    old = q + np.array([[0.0, 0.0], [-3000.0, 0.0]])
    views = np.broadcast_to(old, (2, 2, 2)).copy()
    views[[0, 1], [0, 1]] = q
    assert np.array_equal(coordinator_positions(Observation(0.0, q, views=views)), old)
    a, b = make(), make()
    a.reset(Observation(0.0, q, STILL))
    b.reset(Observation(0.0, old, STILL))
    out = a(Observation(0.0, q, STILL, views=views), u_perf)
    np.testing.assert_array_equal(out.u, b(Observation(0.0, old, STILL), u_perf).u)
    q3 = np.vstack([q, [[4000.0, 0.0]]])
    views = np.broadcast_to(q3, (3, 3, 2)).copy()
    views[0, 1] += 1.0  # per-receiver views: no central model
    a.reset(Observation(0.0, q3, STILL))
    with pytest.raises(ValueError, match="one message per vessel"):
        a(Observation(0.0, q3, STILL, views=views), np.zeros((3, 2)))


def test_filters_that_do_not_model_a_fault_refuse_it_naming_the_field():
    q, u_perf = _apart()
    with pytest.raises(ValueError, match=r"Observation.links \(dropped links\) is not"):
        check_inputs(Observation(0.0, q, links=np.zeros((2, 2), bool)), u_perf, None, "x")
    with pytest.raises(ValueError, match=r"Observation.views \(stale positions\)"):
        check_inputs(Observation(0.0, q, views=np.zeros((2, 2, 2))), u_perf, None, "x")
    f = CBFQP(PARAMS, edges="lambda2")
    f.reset(Observation(0.0, q, STILL))
    with pytest.raises(ValueError, match="edges='lambda2'"):
        f(Observation(0.0, q, STILL, links=np.zeros((2, 2), bool)), u_perf)
    bad = np.zeros((2, 2), bool)
    bad[0, 1] = True  # not symmetric
    with pytest.raises(ValueError, match="symmetric"):
        LISIC(PARAMS)(Observation(0.0, q, links=bad), u_perf)


def test_every_filter_runs_a_mission_with_both_faults():
    starts = _close_starts(5)
    faults = [LinkDrop(0.3, 3.0), StalePositions(2), PositionNoise(10.0)]
    for safety in (LISIC(PARAMS), ReactiveConnectivity(PARAMS), Passthrough(PARAMS),
                   CBFQP(PARAMS), MPCFilter(PARAMS)):  # fmt: skip
        traj = ss.simulate(_mission(starts, 2.0), GYRE, StraightToTarget(PARAMS.u_max), safety,
                           PARAMS, forecast=GYRE, faults=FaultSet(tuple(faults)),
                           fault_rng=np.random.default_rng(1))  # fmt: skip
        assert np.all(np.isfinite(traj.u.values))
        assert "dropped_links" in traj
