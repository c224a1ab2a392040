from functools import partial

import numpy as np
import pytest
from fleet_cases import (
    COMFORTABLE_FLEET,
    COMFORTABLE_U,
    STILL,
    Divergent,
    FailingConic,
    P,
    links_lost,
    reset_filter,
)

import safeswarm as ss
from safeswarm.filters import FilterStatus, Observation, Passthrough
from safeswarm.filters.mpc import MPCFilter
from safeswarm.missions import demo_mission

_filter = partial(reset_filter, MPCFilter)


def test_safe_input_passes_unchanged():
    f, obs = _filter(COMFORTABLE_FLEET)
    out = f(obs, COMFORTABLE_U)
    np.testing.assert_allclose(out.u, COMFORTABLE_U, atol=1e-4)
    np.testing.assert_allclose(out.info.plan, np.broadcast_to(COMFORTABLE_U, (6, 4, 2)), atol=1e-4)
    assert np.all(out.status == FilterStatus.OK)


@pytest.mark.parametrize("solver", ["osqp", "ipopt"])
def test_head_on_pair_keeps_its_distance_over_the_horizon(solver):
    q = np.array([[0.0, 0.0], [700.0, 0.0], [0.0, 5000.0]])
    u_perf = np.array([[0.1, 0.0], [-0.1, 0.0], [0.0, 0.0]])
    f, obs = _filter(q, solver=solver)
    out = f(obs, u_perf)
    plan = out.info.plan
    assert np.all(np.hypot(plan[..., 0], plan[..., 1]) <= P.u_max * (1 + 1e-9))
    positions = q + 600.0 * np.cumsum(plan, axis=0)  # still water
    gap = np.hypot(*(positions[:, 0] - positions[:, 1]).T)
    assert gap.min() >= P.r_coll + 100.0 - 1.0  # r_c, up to solver tolerance
    # minimal intervention now: later steps are cheaper (later_weight), so the first step
    # stays close to u_perf while the plan still brakes in time
    assert out.u[0, 0] > 0.0 and out.u[1, 0] < 0.0
    assert out.status[2] == FilterStatus.OK


def test_infeasible_divergence_is_relaxed_not_an_error():
    q = np.array([[-4400.0, 0.0], [4400.0, 0.0], [-4400.0, 3000.0]])
    f, obs = _filter(q, field=Divergent())
    out = f(obs, np.zeros((3, 2)))
    assert np.all(np.isfinite(out.u)) and np.all(np.hypot(*out.u.T) <= P.u_max * (1 + 1e-9))
    assert out.status[0] == FilterStatus.RELAXED and out.status[1] == FilterStatus.RELAXED


def test_failure_uses_the_shifted_plan_then_the_fallback():
    q = np.array([[0.0, 0.0], [700.0, 0.0], [0.0, 5000.0]])
    u_perf = np.array([[0.1, 0.0], [-0.1, 0.0], [0.0, 0.0]])
    f, obs = _filter(q)
    good = f(obs, u_perf)
    working = f._conic
    f._conic = FailingConic()
    out = f(Observation(600.0, q, STILL), u_perf)
    assert np.all(out.status == FilterStatus.FAILED)
    assert out.info.fallback == "shifted previous plan"
    np.testing.assert_allclose(out.u, good.info.plan[1])
    f._conic = working
    f.reset(obs)  # no plan any more: the fallback filter answers
    f._conic = FailingConic()
    out = f(obs, u_perf)
    assert out.info.fallback == "lisic" and np.all(out.status == FilterStatus.FAILED)


def test_structure_is_built_once_per_fleet_size():
    q = np.array([[0.0, 0.0], [3000.0, 0.0], [0.0, 3000.0]])
    f, _ = _filter(q)
    solver = f._conic
    f.reset(Observation(5.0, q + 10.0, STILL))
    assert f._conic is solver
    f.reset(Observation(0.0, np.vstack([q, [[3000.0, 3000.0]]]), STILL))
    assert f._conic is not solver


@pytest.mark.parametrize(
    ("n_agents", "hours"),
    [(9, 48.0), pytest.param(30, 72.0, marks=pytest.mark.slow)],
)
def test_simulated_mission_bounded_and_loses_fewer_links_than_passthrough(n_agents, hours):
    """The demo fleet astride the double-gyre separatrix (72 h, 30 vessels: B disconnects)."""
    m = demo_mission(n_agents=n_agents, hours=hours)
    field = ss.ocean.DoubleGyre()
    policy = ss.policies.StraightToTarget(P.u_max)
    base = ss.simulate(m, field, policy, Passthrough(), P)
    traj = ss.simulate(m, field, policy, MPCFilter(P), P, forecast=field)
    u = traj.u.values
    assert np.all(np.isfinite(u)) and np.all(np.hypot(u[..., 0], u[..., 1]) <= P.u_max + 1e-12)
    assert links_lost(traj, P.r_com) < links_lost(base, P.r_com)
    ours, theirs = ss.metrics.evaluate(traj), ss.metrics.evaluate(base)
    assert ours["steps_failed"] == 0
    if n_agents == 30:
        assert theirs["disconnection"] and not ours["disconnection"]


@pytest.mark.parametrize(
    ("option", "value"),
    [("horizon", 0), ("solver", "cplex"), ("edges", "all"), ("later_weight", -1.0)],
)
def test_bad_options_are_named(option, value):
    with pytest.raises(ValueError, match=option):
        MPCFilter(P, **{option: value})
