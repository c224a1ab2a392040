"""The MPC filter's inactive-step shortcut: exact, switchable, counted, warm-start consistent.

The OSQP fast path runs at ``eps = 1e-4`` by default, and where its polish fails OSQP stops
that far from the optimum (the former CasADi path's plans were off by up to ~3e-3 m/s on
some inactive steps of the demo mission), so the comparisons with the solver are made at a
tight ``eps`` where its answer is the optimum to ~1e-9.
"""

from functools import partial

import numpy as np
import pytest
from fleet_cases import (
    STILL,
    FailingConic,
    P,
    Recorder,
    assert_same_trajectory,
    breathing_case,
    count_calls,
    pentagon,
    random_gyre,
    random_mission,
    shortcut_pair,
)

import safeswarm as ss
from safeswarm.filters import FilterStatus, Observation
from safeswarm.filters import mpc as mpc_module
from safeswarm.filters.mpc import MPCFilter
from safeswarm.missions import demo_mission
from safeswarm.ocean import DoubleGyre, UniformFlow

TIGHT = 1e-8  # OSQP tolerance at which the solver's answer is the optimum (see above)
_pair = partial(shortcut_pair, MPCFilter)


def _run_both(mission, field, policy, **kw):
    on = Recorder(MPCFilter(P, **kw))
    off = MPCFilter(P, skip_inactive=False, **kw)
    a = ss.simulate(mission, field, policy, on, P, forecast=field)
    b = ss.simulate(mission, field, policy, off, P, forecast=field)
    assert off.skipped_steps == 0
    return a, b, on, np.array([info.skipped for info in on.infos])


@pytest.mark.parametrize("seed", [7, 13, 19])
def test_random_missions_match_with_and_without_the_shortcut(seed):
    rng = np.random.default_rng(seed)
    mission, field = random_mission(rng), random_gyre(rng)
    policy = ss.policies.StraightToTarget(P.u_max)
    a, b, on, flags = _run_both(mission, field, policy, eps=TIGHT)
    assert_same_trajectory(a, b, weight=False)
    assert on.inner.skipped_steps == flags.sum() > 0 and on.inner.solved_steps > 0
    assert np.any(flags[:-1] & ~flags[1:])  # a solve right after a skipped step


def test_activity_that_comes_and_goes_matches_with_and_without_the_shortcut():
    """Skips hand over to solves and back: the stored plans and duals stay valid."""
    mission, field, policy = breathing_case()
    a, b, _, flags = _run_both(mission, field, policy, eps=TIGHT)
    assert_same_trajectory(a, b, weight=False)
    assert np.any(flags[:-1] & ~flags[1:]) and np.any(~flags[:-1] & flags[1:])


@pytest.mark.slow
def test_demo_scenario_matches_with_and_without_the_shortcut():
    """The existing 9-vessel, 48 h demo scenario (inactive until about 38 h)."""
    m = demo_mission(n_agents=9, hours=48.0)
    field = DoubleGyre()
    a, b, _, flags = _run_both(m, field, ss.policies.StraightToTarget(P.u_max), eps=TIGHT)
    assert_same_trajectory(a, b, weight=False)
    assert flags.sum() > 150 and (~flags).sum() > 20


def test_benign_mission_skips_every_step_and_counts_them():
    m = demo_mission(n_agents=30, hours=6.0)
    field = DoubleGyre()
    rec = Recorder(MPCFilter(P))
    traj = ss.simulate(m, field, ss.policies.StraightToTarget(P.u_max), rec, P, forecast=field)
    steps = traj.sizes["time"]
    assert rec.inner.skipped_steps == steps and rec.inner.solved_steps == 0
    assert [info.skipped_steps for info in rec.infos] == list(range(1, steps + 1))
    assert all(info.solver_status == "skipped" for info in rec.infos)
    assert np.all(traj.status.values == FilterStatus.OK)
    rec.inner.reset(Observation(0.0, m.starts, field))
    assert rec.inner.skipped_steps == 0


def test_a_skipped_step_stores_the_solvers_plan_and_duals():
    # links 7.4 - 7.7 km long: their rows can bind within the horizon, so they enter the QP
    # (mpc_qp.binding_rows), but hold at the separable optimum
    q = np.array([[0.0, 0.0], [7500.0, 0.0], [0.0, 7600.0], [7400.0, 7700.0]])
    ang = np.array([np.pi / 8, 0.3, 2.0, -1.0])  # full thrust, the first at a polygon corner
    u_perf = 0.1 * np.column_stack([np.cos(ang), np.sin(ang)])
    on, off, obs = _pair(q, field=UniformFlow(0.02, -0.01), eps=1e-9, later_weight=0.3)
    a, b = on(obs, u_perf), off(obs, u_perf)
    assert a.info.skipped and not b.info.skipped and b.info.iterations > 0
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.info.plan, b.info.plan, rtol=0, atol=1e-9)
    assert np.abs(a.u - u_perf).max() > 1e-3  # the input polygon binds: u is not u_perf
    mine, solvers = on._duals, off._duals
    assert solvers.pairs.size == 3  # the three tree links had rows in the QP
    assert np.abs(solvers.inputs).max() > 1e-3  # not trivially zero
    np.testing.assert_allclose(mine.inputs, solvers.inputs, rtol=0, atol=1e-8)
    np.testing.assert_allclose(mine.dynamics, solvers.dynamics, rtol=0, atol=1e-8)
    # the shortcut stores no pair row: the solver's are 0, its slacks' -w_s (what the warm
    # start assumes for a slot without stored multipliers)
    assert mine.pairs.size == 0
    np.testing.assert_allclose(solvers.rows, 0.0, rtol=0, atol=1e-8)
    np.testing.assert_allclose(solvers.slacks, -on.slack_weight, rtol=0, atol=1e-8)


def test_a_collision_predicted_late_in_the_horizon_is_not_skipped():
    # 850 m apart, closing at 2 x 0.0924 m/s (full thrust projected onto the polygon): the
    # first steps are fine, the 6th would end 185 m apart, inside r_c = 200 m
    q = np.array([[0.0, 0.0], [850.0, 0.0], [0.0, 5000.0]])
    u_perf = np.array([[0.1, 0.0], [-0.1, 0.0], [0.0, 0.0]])
    on, off, obs = _pair(q, eps=TIGHT)
    a, b = on(obs, u_perf), off(obs, u_perf)
    assert not a.info.skipped and on.solved_steps == 1
    np.testing.assert_allclose(a.info.plan, b.info.plan, atol=1e-6)
    assert np.abs(a.info.plan[-1] - u_perf).max() > 1e-3  # the plan brakes later on
    # the same pair 1.5 km apart is bound to a collision slot but cannot reach r_c: skipped
    on2, off2, obs2 = _pair(q * [[1.8, 1.0]], eps=TIGHT)
    a2, b2 = on2(obs2, u_perf), off2(obs2, u_perf)
    assert a2.info.skipped
    np.testing.assert_allclose(a2.info.plan, b2.info.plan, atol=1e-6)


def test_the_tree_is_built_only_when_the_edges_do_not_settle_it(monkeypatch):
    """All pairs (prune=False): the triangle test settles what it can without the dense tree
    (the pruned filter computes its sparse tree instead)."""
    calls = count_calls(monkeypatch, mpc_module, "connectivity_pairs")
    q = np.array([[0.0, 0.0], [4000.0, 0.0], [8400.0, 0.0]])  # outer pair: no tree link
    apart = np.array([[-0.05, 0.0], [0.0, 0.0], [0.05, 0.0]])
    on, off, obs = _pair(q, eps=TIGHT, prune=False)
    out = on(obs, apart)
    assert out.info.skipped and calls == []
    np.testing.assert_allclose(out.info.plan, off(obs, apart).info.plan, atol=1e-6)
    on5, off5, obs5 = _pair(
        pentagon(), eps=TIGHT, prune=False
    )  # its stretched side: the tree decides
    calls.clear()
    still = np.zeros((5, 2))
    out5 = on5(obs5, still)
    assert out5.info.skipped and len(calls) == 1
    np.testing.assert_allclose(out5.info.plan, off5(obs5, still).info.plan, atol=1e-6)
    on3, off3, obs3 = _pair(
        q[:2] * [[2.1, 1.0]], eps=TIGHT, prune=False
    )  # the tree link torn apart
    tear = apart[[0, 2]]
    out3 = on3(obs3, tear)
    assert not out3.info.skipped
    np.testing.assert_allclose(out3.u, off3(obs3, tear).u, atol=1e-6)


def test_zero_later_weight_never_skips():
    """The later steps' controls are then free in the cost: no unique plan to shortcut."""
    q = np.array([[0.0, 0.0], [4000.0, 0.0], [0.0, 4500.0]])
    f, _, obs = _pair(q, later_weight=0.0)
    out = f(obs, np.array([[0.03, 0.0], [0.0, 0.04], [-0.02, 0.01]]))
    assert not out.info.skipped and f.solved_steps == 1


def test_failure_after_a_skipped_step_applies_the_shifted_skipped_plan():
    q = np.array([[0.0, 0.0], [4000.0, 0.0], [0.0, 4500.0]])
    u_perf = 0.1 * np.array([[1.0, 0.0], [0.0, 1.0], [-0.6, 0.8]])
    f, _, obs = _pair(q)
    good = f(obs, u_perf)
    assert good.info.skipped
    f._conic = FailingConic()
    crash = np.array([[0.0, 0.0], [150.0, 0.0], [0.0, 4500.0]])  # must be solved
    out = f(Observation(600.0, crash, STILL), np.array([[0.1, 0.0], [-0.1, 0.0], [0, 0]]))
    assert out.info.fallback == "shifted previous plan"
    np.testing.assert_allclose(out.u, good.info.plan[1])


def test_ipopt_shortcut_agrees_with_ipopt_and_rejects_active_rows():
    q = np.array([[0.0, 0.0], [4000.0, 0.0], [0.0, 4500.0], [4200.0, 4100.0]])
    ang = np.array([0.1, 1.9, -2.5, 3.0])
    u_perf = 0.1 * np.column_stack([np.cos(ang), np.sin(ang)])
    on, off, obs = _pair(q, solver="ipopt")
    a, b = on(obs, u_perf), off(obs, u_perf)
    assert a.info.skipped
    np.testing.assert_allclose(a.u, u_perf, atol=1e-15)  # on the disc: u_perf itself
    # IPOPT stays inside the active input discs by up to ~1e-4 m/s (interior point), so its
    # plan is close to the exact optimum but no better in cost
    np.testing.assert_allclose(a.info.plan, b.info.plan, atol=5e-4)
    weights = np.r_[1.0, np.full(5, on.later_weight)][:, None, None]

    def cost(plan):
        return float(np.sum(weights * (plan - u_perf) ** 2))

    assert cost(a.info.plan) <= cost(b.info.plan) + 1e-12
    head_on = np.array([[0.0, 0.0], [700.0, 0.0], [0.0, 5000.0]])
    f, _, obs2 = _pair(head_on, solver="ipopt")
    assert not f(obs2, np.array([[0.1, 0.0], [-0.1, 0.0], [0.0, 0.0]])).info.skipped
