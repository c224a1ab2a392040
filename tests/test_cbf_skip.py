"""The CBF-QP's inactive-step shortcut: exact, switchable, counted, warm-start consistent."""

from functools import partial

import numpy as np
import pytest
from fleet_cases import (
    P,
    Recorder,
    assert_same_trajectory,
    breathing_case,
    count_calls,
    pentagon,
    random_chain,
    random_gyre,
    random_mission,
    shortcut_pair,
)

import safeswarm as ss
from safeswarm.config import SwarmParams
from safeswarm.filters import FilterStatus, Observation, barriers, cbf_qp
from safeswarm.filters.barriers import input_polygon, polygon_projection
from safeswarm.filters.cbf import CBFQP
from safeswarm.missions import demo_mission
from safeswarm.ocean import DoubleGyre, UniformFlow

_pair = partial(shortcut_pair, CBFQP)


def test_polygon_projection_satisfies_the_projection_kkt_conditions():
    rng = np.random.default_rng(0)
    for sides in (8, 12):
        normals, apothem = input_polygon(sides)
        u = rng.normal(0.0, 0.12, (4000, 2))
        u[:50] = 0.1 * np.column_stack([np.cos(np.pi / sides), np.sin(np.pi / sides)])  # corner
        bound = apothem * rng.uniform(0.05, 0.15, u.shape[0])
        bound[:50] = apothem * 0.08  # the corner points lie outside
        u_hat, mu = polygon_projection(u, normals, bound)
        slack = bound[:, None] - u_hat @ normals.T
        assert np.all(slack >= -1e-15)  # feasible
        assert np.all(mu >= -1e-15)  # dual feasible
        np.testing.assert_allclose(u - u_hat, mu @ normals, rtol=0, atol=1e-15)  # stationary
        assert np.all(np.abs(mu * slack) <= 1e-16)  # complementary
        inside = np.all(u @ normals.T <= bound[:, None], axis=1)
        assert 0 < inside.sum() < u.shape[0]
        assert np.array_equal(u_hat[inside], u[inside])  # bit for bit
        assert np.all((mu[:50] > 1e-6).sum(axis=1) == 2)  # the corner needs both sides


@pytest.mark.parametrize("edges", ["mst", "all", "lambda2"])
def test_single_steps_on_random_fleets_match_the_solver(edges):
    rng = np.random.default_rng(1)
    skipped = solved = 0
    for _ in range(60):
        n = int(rng.integers(3, 9))
        q = random_chain(rng, n, 350.0, 8700.0)  # close pairs, links near R_c
        u_max = rng.uniform(0.05, 0.15, n)
        params = SwarmParams(u_max=u_max)
        speed = u_max * rng.uniform(0.0, 1.0, n) ** 0.3  # often at or near full thrust
        ang = rng.uniform(0.0, 2 * np.pi, n)
        u_perf = speed[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
        field = UniformFlow(*rng.normal(0.0, 0.05, 2))
        obs = Observation(0.0, q, field)
        on, off = CBFQP(params, edges=edges), CBFQP(params, edges=edges, skip_inactive=False)
        on.reset(obs)
        off.reset(obs)
        a, b = on(obs, u_perf), off(obs, u_perf)
        np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-6)
        np.testing.assert_array_equal(a.status, b.status)
        assert not b.info.skipped
        if a.info.skipped:
            skipped += 1
            assert a.info.solver_status == "skipped" and a.info.max_slack == 0.0
            assert np.all(a.status == FilterStatus.OK) or edges == "lambda2"
        else:
            solved += 1
    assert skipped >= 5 and solved >= 5  # both branches were exercised


@pytest.mark.parametrize(("seed", "edges"), [(7, "mst"), (13, "mst"), (5, "all"), (3, "lambda2")])
def test_random_missions_match_with_and_without_the_shortcut(seed, edges):
    rng = np.random.default_rng(seed)
    mission, field = random_mission(rng), random_gyre(rng)
    policy = ss.policies.StraightToTarget(P.u_max)
    on = Recorder(CBFQP(P, edges=edges))
    off = CBFQP(P, edges=edges, skip_inactive=False)
    a = ss.simulate(mission, field, policy, on, P, forecast=field)
    b = ss.simulate(mission, field, policy, off, P, forecast=field)
    assert_same_trajectory(a, b)
    flags = np.array([info.skipped for info in on.infos])
    # these seeds mix inactive and active steps, so skipped steps hand over to solves
    assert on.inner.skipped_steps == flags.sum() > 0 and on.inner.solved_steps > 0
    assert np.any(flags[:-1] & ~flags[1:])  # a solve right after a skipped step
    assert off.skipped_steps == 0


def test_activity_that_comes_and_goes_matches_with_and_without_the_shortcut():
    mission, field, policy = breathing_case()
    on = Recorder(CBFQP(P))
    a = ss.simulate(mission, field, policy, on, P, forecast=field)
    b = ss.simulate(mission, field, policy, CBFQP(P, skip_inactive=False), P, forecast=field)
    assert_same_trajectory(a, b)
    flags = np.array([info.skipped for info in on.infos])
    assert np.any(flags[:-1] & ~flags[1:]) and np.any(~flags[:-1] & flags[1:])  # both ways


def test_demo_mission_matches_and_is_mostly_skipped_before_the_separatrix():
    """The existing demo scenario (9 vessels, 48 h): benign first, then the CBF acts."""
    m = demo_mission(n_agents=9, hours=48.0)
    field = DoubleGyre()
    policy = ss.policies.StraightToTarget(P.u_max)
    on, off = CBFQP(P), CBFQP(P, skip_inactive=False)
    a = ss.simulate(m, field, policy, on, P, forecast=field)
    b = ss.simulate(m, field, policy, off, P, forecast=field)
    assert_same_trajectory(a, b)
    assert on.skipped_steps > 100 and on.solved_steps > 20
    assert on.skipped_steps + on.solved_steps == a.sizes["time"]


def test_benign_mission_skips_every_step_and_counts_them():
    m = demo_mission(n_agents=30, hours=6.0)
    field = DoubleGyre()
    policy = ss.policies.StraightToTarget(P.u_max)
    rec = Recorder(CBFQP(P))
    traj = ss.simulate(m, field, policy, rec, P, forecast=field)
    steps = traj.sizes["time"]
    assert rec.inner.skipped_steps == steps and rec.inner.solved_steps == 0
    assert [info.skipped_steps for info in rec.infos] == list(range(1, steps + 1))
    assert np.all(traj.status.values == FilterStatus.OK)
    # full thrust lies outside the inscribed polygon: the answer is its projection, not u_perf
    assert np.all(np.hypot(*np.moveaxis(traj.u.values, -1, 0)) < P.u_max)
    rec.inner.reset(Observation(0.0, m.starts, field))
    assert rec.inner.skipped_steps == 0


def test_an_active_collision_row_is_solved_not_skipped():
    q = np.array([[0.0, 0.0], [300.0, 0.0]])
    u_perf = np.array([[0.05, 0.0], [-0.05, 0.0]])  # head-on, inside the polygon
    on, off, obs = _pair(q)
    out = on(obs, u_perf)
    assert not out.info.skipped and on.solved_steps == 1 and on.skipped_steps == 0
    assert np.abs(out.u - u_perf).max() > 1e-3  # the filter intervenes
    np.testing.assert_allclose(out.u, off(obs, u_perf).u, atol=1e-9)


def test_only_protected_links_matter_and_the_tree_is_built_only_when_needed(monkeypatch):
    real = cbf_qp.connectivity_pairs
    calls = count_calls(monkeypatch, cbf_qp, "connectivity_pairs")
    # a line 0 - 4 km - 8.4 km: the outer pair (8.4 km) is an edge, but the triangle with
    # the middle vessel keeps it out of every spanning tree
    q = np.array([[0.0, 0.0], [4000.0, 0.0], [8400.0, 0.0]])
    on, off, obs = _pair(q, prune=False)  # the all-pairs formulation's tree test
    apart = np.array([[-0.05, 0.0], [0.0, 0.0], [0.05, 0.0]])
    calls.clear()
    out = on(obs, apart)  # breaks the outer pair's row, which nobody protects
    assert out.info.skipped and calls == []
    np.testing.assert_allclose(out.u, off(obs, apart).u, atol=1e-9)
    # the pentagon's stretched side fails its row; only the tree itself shows it unprotected
    q5 = pentagon()
    assert not real(q5, P.r_com, "mst")[0]  # pair (0, 1) is not a tree link
    on5, off5, obs5 = _pair(q5, prune=False)
    calls.clear()
    out5 = on5(obs5, np.zeros((5, 2)))
    assert out5.info.skipped and len(calls) == 1
    np.testing.assert_allclose(out5.u, off5(obs5, np.zeros((5, 2))).u, atol=1e-9)
    # with edges="all" that side is protected: solved
    on_all, off_all, _ = _pair(q5, edges="all", prune=False)
    out_all = on_all(obs5, np.zeros((5, 2)))
    assert not out_all.info.skipped
    np.testing.assert_allclose(out_all.u, off_all(obs5, np.zeros((5, 2))).u, atol=1e-9)
    # a protected link torn apart: solved
    q2 = np.array([[0.0, 0.0], [8400.0, 0.0]])
    on2, off2, obs2 = _pair(q2, prune=False)
    tear = np.array([[-0.05, 0.0], [0.05, 0.0]])
    out2 = on2(obs2, tear)
    assert not out2.info.skipped
    np.testing.assert_allclose(out2.u, off2(obs2, tear).u, atol=1e-9)


def test_outside_every_tree_is_never_wrong_about_a_tree_link():
    rng = np.random.default_rng(5)
    found = 0
    for _ in range(200):
        n = int(rng.integers(3, 12))
        q = random_chain(rng, n, 2000.0, 8900.0)
        q[rng.integers(n)] = q[rng.integers(n)]  # now and then two coincident vessels
        iu, ju = barriers.all_pairs(n)
        out = barriers.outside_every_tree(q, iu, ju)
        tree = barriers.connectivity_pairs(q, P.r_com, "mst")
        assert not np.any(out & tree)
        found += int(out.sum())
    assert found > 100
    # ties: on a triangular lattice every triangle is equilateral, so no edge is out
    tri = np.array([[x + 0.5 * (y % 2), y * np.sqrt(0.75)] for y in range(4) for x in range(4)])
    iu, ju = barriers.all_pairs(16)
    out = barriers.outside_every_tree(5000.0 * tri, iu, ju)
    tree = barriers.connectivity_pairs(5000.0 * tri, P.r_com, "mst")
    assert not np.any(out & tree) and tree.sum() == 15


def test_a_skipped_step_warm_starts_osqp_at_the_solvers_own_optimum():
    q = np.array([[0.0, 0.0], [4000.0, 0.0], [0.0, 4500.0], [4200.0, 4100.0]])
    ang = np.array([np.pi / 8, 0.3, 2.0, -1.0])  # the first one at a polygon corner
    u_perf = 0.1 * np.column_stack([np.cos(ang), np.sin(ang)])
    on, off, obs = _pair(q, field=UniformFlow(0.02, -0.01), prune=False)  # all-pairs QP
    started = []
    real = on._solver.warm_start
    on._solver.warm_start = lambda **kw: (started.append(kw), real(**kw))[1]
    assert on(obs, u_perf).info.skipped
    off(obs, u_perf)
    res = off._solver.solve(raise_error=False)  # the solved step's primal and dual
    np.testing.assert_allclose(started[0]["x"], res.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(started[0]["y"], res.y, rtol=0, atol=1e-9)
    assert np.abs(res.y).max() > 1.0  # non-trivial duals (slack rows, polygon sides)


def test_invalid_inputs_are_refused_before_the_shortcut():
    q = np.array([[0.0, 0.0], [4000.0, 0.0]])
    f, _, obs = _pair(q)
    with pytest.raises(ValueError, match="vessel 0: non-finite u_perf"):
        f(obs, np.array([[np.nan, 0.0], [0.0, 0.0]]))
    assert f.skipped_steps == 0 and f.solved_steps == 0
