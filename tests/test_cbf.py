import math
from functools import partial

import cvxpy as cp
import numpy as np
import pytest
from fleet_cases import COMFORTABLE_FLEET, COMFORTABLE_U, Divergent, P, links_lost, reset_filter
from scipy.sparse.csgraph import connected_components

import safeswarm as ss
from safeswarm.filters import FilterStatus, Passthrough
from safeswarm.filters.barriers import connectivity_pairs, smooth_fiedler
from safeswarm.filters.cbf import CBFQP
from safeswarm.filters.optimising import clip_speed
from safeswarm.graph import adjacency
from safeswarm.missions import demo_mission
from safeswarm.ocean import UniformFlow

_filter = partial(reset_filter, CBFQP)


def test_safe_input_passes_unchanged():
    f, obs = _filter(COMFORTABLE_FLEET)
    out = f(obs, COMFORTABLE_U)
    np.testing.assert_allclose(out.u, COMFORTABLE_U, atol=1e-6)
    assert np.all(out.status == FilterStatus.OK)


def test_one_active_collision_row_gives_the_halfspace_projection():
    d, dt, gam, rc = 300.0, 600.0, 0.5, P.r_coll + 100.0
    q = np.array([[0.0, 0.0], [d, 0.0]])
    u_perf = np.array([[0.05, 0.0], [-0.05, 0.0]])  # head-on
    f, obs = _filter(q, dt=dt, gamma=gam)
    rows, lower = f.rows(obs)
    active = np.isfinite(lower)
    assert active.sum() == 1  # only the collision row of the single pair
    a, b = rows[active][0], lower[active][0]
    # closed form: a = (p^, -p^) / sqrt 2 with p^ = (q_0 - q_1) / |q_0 - q_1|,
    # b = -gam (d^2 - rc^2) / (2 sqrt 2 dt d)
    np.testing.assert_allclose(a, np.array([-1.0, 0.0, 1.0, 0.0]) / math.sqrt(2), atol=1e-15)
    assert b == pytest.approx(-gam * (d**2 - rc**2) / (2 * math.sqrt(2) * dt * d), rel=1e-12)
    x = u_perf.ravel()
    assert a @ x < b  # the performance input violates the barrier
    projected = x + (b - a @ x) * a
    out = f(obs, u_perf)
    np.testing.assert_allclose(out.u.ravel(), projected, atol=1e-6)
    assert a @ out.u.ravel() == pytest.approx(b, abs=1e-6)  # on the boundary
    assert np.all(out.status == FilterStatus.OK)
    # the predicted next distance respects the discrete barrier (linearisation is conservative)
    nxt = q + dt * out.u
    h0, h1 = d**2 - rc**2, np.sum((nxt[0] - nxt[1]) ** 2) - rc**2
    assert h1 >= (1 - gam) * h0 - 1e-3


def test_osqp_agrees_with_a_cvxpy_reference_with_exact_input_discs():
    rng = np.random.default_rng(0)
    compared = 0
    for _ in range(40):
        n = int(rng.integers(3, 6))
        q = rng.uniform(0, 2500.0, (n, 2))
        if adjacency(q, 250.0).any():
            continue
        flow = UniformFlow(*rng.normal(0, 0.05, 2))
        u_perf = clip_speed(rng.normal(0, 0.03, (n, 2)), np.full(n, P.u_max))  # |u| <= U_max
        f, obs = _filter(q, field=flow)
        out = f(obs, u_perf)
        rows, lower = f.rows(obs)
        act = np.isfinite(lower)
        u = cp.Variable(2 * n)
        s = cp.Variable(int(act.sum()), nonneg=True)
        cons = [rows[act] @ u + s >= lower[act]]
        cons += [cp.norm(u[2 * i : 2 * i + 2]) <= P.u_max for i in range(n)]
        prob = cp.Problem(cp.Minimize(cp.sum_squares(u - u_perf.ravel()) + 10 * cp.sum(s)), cons)
        prob.solve(solver=cp.CLARABEL)
        ref = u.value.reshape(n, 2)
        if np.hypot(*ref.T).max() > P.u_max * math.cos(math.pi / 8) - 1e-3:
            continue  # the polygon and the disc differ only where the input bound is active
        np.testing.assert_allclose(out.u, ref, atol=1e-4)
        compared += 1
    assert compared >= 10


def test_infeasible_divergence_is_relaxed_not_an_error():
    q = np.array([[-4400.0, 0.0], [4400.0, 0.0], [-4400.0, 3000.0]])
    f, obs = _filter(q, field=Divergent())
    out = f(obs, np.zeros((3, 2)))
    assert np.all(np.isfinite(out.u)) and np.all(np.hypot(*out.u.T) <= P.u_max)
    assert out.status[0] == FilterStatus.RELAXED and out.status[1] == FilterStatus.RELAXED
    assert out.info.max_slack > 1e-3


def test_solver_failure_falls_back_to_lisic_and_says_so():
    q = np.array([[0.0, 0.0], [300.0, 0.0], [0.0, 4000.0]])
    f, obs = _filter(q, max_iter=1)
    out = f(obs, np.array([[0.05, 0.0], [-0.05, 0.0], [0.0, 0.0]]))
    assert np.all(out.status == FilterStatus.FAILED)
    assert out.info.fallback == "lisic" and out.info.solver_status != "solved"
    lisic = ss.filters.LISIC(P)
    lisic.reset(obs)
    np.testing.assert_allclose(out.u, lisic(obs, np.array([[0.05, 0.0], [-0.05, 0.0], [0, 0]])).u)


def test_mst_edges_and_smooth_fiedler_gradient():
    rng = np.random.default_rng(1)
    q = rng.uniform(0, 15e3, (12, 2))
    mst = connectivity_pairs(q, P.r_com, "mst")
    n_comp = connected_components(adjacency(q, P.r_com))[0]
    assert mst.sum() == 12 - n_comp  # a spanning forest
    assert np.all(connectivity_pairs(q, P.r_com, "all")[mst])
    lam, grad = smooth_fiedler(q, P.r_com)
    w = np.zeros((12, 12))
    for i in range(12):
        for j in range(12):
            d2 = np.sum((q[i] - q[j]) ** 2)
            if i != j and d2 < P.r_com**2:
                w[i, j] = np.exp((1 - d2 / P.r_com**2) ** 2) - 1
    assert lam == pytest.approx(np.linalg.eigvalsh(np.diag(w.sum(1)) - w)[1], rel=1e-10)
    h = 0.5
    for i, c in [(0, 0), (3, 1), (7, 0)]:
        qp, qm = q.copy(), q.copy()
        qp[i, c] += h
        qm[i, c] -= h
        fd = (smooth_fiedler(qp, P.r_com)[0] - smooth_fiedler(qm, P.r_com)[0]) / (2 * h)
        assert grad[i, c] == pytest.approx(fd, rel=1e-5, abs=1e-12)


@pytest.mark.parametrize("edges", ["mst", pytest.param("lambda2", marks=pytest.mark.slow)])
def test_simulated_mission_bounded_and_loses_fewer_links_than_passthrough(edges):
    """Demo fleet astride the double-gyre separatrix, 72 h: B disconnects, the CBF does not."""
    m = demo_mission(hours=72.0)
    field = ss.ocean.DoubleGyre()
    policy = ss.policies.StraightToTarget(P.u_max)
    base = ss.simulate(m, field, policy, Passthrough(), P)
    traj = ss.simulate(m, field, policy, CBFQP(P, edges=edges), P, forecast=field)
    u = traj.u.values
    assert np.all(np.isfinite(u)) and np.all(np.hypot(u[..., 0], u[..., 1]) <= P.u_max + 1e-12)
    assert links_lost(traj, P.r_com) < links_lost(base, P.r_com)
    ours, theirs = ss.metrics.evaluate(traj), ss.metrics.evaluate(base)
    assert theirs["disconnection"] and not ours["disconnection"]
    assert ours["steps_failed"] == 0


@pytest.mark.parametrize(
    ("option", "value"), [("gamma", 0.0), ("edges", "tree"), ("polygon_sides", 6)]
)
def test_bad_options_are_named(option, value):
    with pytest.raises(ValueError, match=option):
        CBFQP(P, **{option: value})
