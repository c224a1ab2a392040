import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from safeswarm.config import SwarmParams
from safeswarm.filters import LISIC, Observation, lisic_blend
from safeswarm.filters.lisic import full_thrust, tangent_performance
from safeswarm.graph import initial_edges

P = SwarmParams()


def _run(q, u_perf, params=P, **kw):
    f = LISIC(params, **kw)
    obs = Observation(t=0.0, positions=q)
    f.reset(obs)
    return f, f(obs, u_perf)


def _brute_force_gradient(q, params, length_scale=1000.0):
    """Tension gradients g (N, 2) by a per-vessel loop (threshold-graph edges)."""
    n = q.shape[0]
    r, e, k = params.r_com, params.epsilon, params.kappa
    grads = np.zeros((n, 2))
    for i in range(n):
        for j in range(n):
            if j == i:
                continue
            diff = q[i] - q[j]
            dist = math.hypot(*diff)
            d, rr, ee = dist / length_scale, r / length_scale, e / length_scale
            if dist < r:  # connected (initial edges = threshold graph)
                dpsi = k * rr * (2 * d - rr) / (d**2 * (rr - d) ** 2)
            else:
                dpsi = 1 / (2 * math.sqrt(d - rr + ee))
            grads[i] += dpsi * diff / dist
    return grads


def _brute_force_lisic(q, u_perf, params, length_scale=1000.0):
    """A per-vessel loop straight from the paper's equations (threshold-graph edges)."""
    n = q.shape[0]
    rho = params.rho
    u_max = params.u_max_array(n)
    out, weights = np.zeros((n, 2)), np.zeros(n)
    for i, g in enumerate(_brute_force_gradient(q, params, length_scale)):
        norm = math.hypot(*g)
        # softmax written as in the paper, in a form that cannot overflow
        c1 = 1.0 / (1.0 + math.exp(rho - norm)) if norm - rho < 700 else 1.0
        u_safe = -g / norm * u_max[i] if norm > 0 else np.zeros(2)
        out[i] = c1 * u_safe + (1 - c1) * u_perf[i]
        weights[i] = c1
    return out, weights


def _random_heading(rng, n, u_max):
    a = rng.uniform(0, 2 * np.pi, n)
    return np.column_stack([np.cos(a), np.sin(a)]) * np.reshape(u_max, (-1, 1))


def test_equals_brute_force_loop_on_random_fleets():
    rng = np.random.default_rng(0)
    for n, spread in ((2, 8e3), (10, 15e3), (30, 25e3), (30, 60e3)):
        q = rng.uniform(0, spread, (n, 2))
        u_perf = _random_heading(rng, n, P.u_max) * rng.uniform(0, 1, (n, 1))
        _, out = _run(q, u_perf)
        ref_u, ref_c1 = _brute_force_lisic(q, u_perf, P)
        np.testing.assert_allclose(out.u, ref_u, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(out.weight, ref_c1, rtol=1e-12)


def test_heterogeneous_thrust_and_another_length_scale():
    rng = np.random.default_rng(1)
    params = SwarmParams(u_max=rng.uniform(0.05, 0.2, 12), kappa=3.0, rho=2.0)
    q = rng.uniform(0, 20e3, (12, 2))
    u_perf = _random_heading(rng, 12, params.u_max)
    _, out = _run(q, u_perf, params, length_scale=500.0)
    ref_u, ref_c1 = _brute_force_lisic(q, u_perf, params, length_scale=500.0)
    np.testing.assert_allclose(out.u, ref_u, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(out.weight, ref_c1, rtol=1e-12)
    assert np.all(np.hypot(*out.u.T) <= params.u_max * (1 + 1e-12))


fleets = arrays(
    np.float64,
    st.tuples(st.integers(2, 12), st.just(2)),
    elements=st.floats(-30e3, 30e3, allow_nan=False),
)


@settings(max_examples=150, deadline=None)
@given(q=fleets, seed=st.integers(0, 2**32 - 1))
def test_properties_never_nan_bounded_and_weights_in_unit_interval(q, seed):
    if np.unique(q, axis=0).shape[0] < q.shape[0]:
        q = q + np.arange(q.shape[0])[:, None] * 1.0  # no exactly coincident vessels
    rng = np.random.default_rng(seed)
    u_perf = _random_heading(rng, q.shape[0], P.u_max) * rng.uniform(0, 1, (q.shape[0], 1))
    with np.errstate(over="raise", invalid="raise"):
        _, out = _run(q, u_perf)
    assert np.all(np.isfinite(out.u))
    assert np.all(np.hypot(*out.u.T) <= P.u_max * (1 + 1e-12))
    assert np.all((out.weight >= 0) & (out.weight <= 1))


def test_symmetric_pair_gets_opposite_safety_controls():
    for d in (50.0, 3000.0, 8000.0, 12000.0):
        q = np.array([[0.0, 0.0], [d * 0.6, d * 0.8]])
        _, out = _run(q, np.zeros((2, 2)))
        np.testing.assert_allclose(out.u[0], -out.u[1], atol=1e-15)
        assert out.weight[0] == out.weight[1]


def test_near_collision_saturates_the_weight_and_points_away():
    q = np.array([[0.0, 0.0], [50.0, 0.0], [4000.0, 3000.0]])
    u_perf = np.tile([P.u_max, 0.0], (3, 1))  # vessel 0 is pushed straight at vessel 1
    _, out = _run(q, u_perf)
    assert out.weight[0] > 0.999999 and out.weight[1] > 0.999999
    assert out.u[0, 0] < -0.99 * P.u_max  # vessel 0 now moves away from vessel 1 (west)
    assert out.u[1, 0] > 0.99 * P.u_max
    assert out.info.grad_norm[0] > 500.0  # |psi'(0.05 km)| = 800


def test_huge_gradients_are_stable():
    q = np.array([[0.0, 0.0], [1e-3, 0.0]])  # 1 mm apart: |g| ~ 2e12
    with np.errstate(all="raise"):
        _, out = _run(q, np.zeros((2, 2)))
    np.testing.assert_allclose(out.u, [[-P.u_max, 0.0], [P.u_max, 0.0]])
    np.testing.assert_array_equal(out.weight, [1.0, 1.0])


def test_zero_gradient_gives_zero_safety_control_and_the_floor_weight():
    u_perf = np.array([[0.06, 0.08], [0.0, -0.1]])
    # a pair exactly at the ideal distance R/2 has psi' = 0, so g = 0 for both
    q = np.array([[0.0, 0.0], [P.r_com / 2, 0.0]])
    _, out = _run(q, u_perf)
    floor = 1.0 / (1.0 + math.e**P.rho)
    np.testing.assert_allclose(out.weight, floor, rtol=1e-12)
    np.testing.assert_allclose(out.u, (1 - floor) * u_perf, rtol=1e-12)
    _, single = _run(np.array([[5.0, 5.0]]), u_perf[:1])  # a fleet of one: no pairs
    np.testing.assert_allclose(single.u, (1 - floor) * u_perf[:1], rtol=1e-12)


def test_hysteresis_state_persists_between_calls():
    """A pair starting apart uses the weak disconnected term until it is closer than R - eps."""
    u_perf = np.zeros((2, 2))
    f = LISIC(P)
    f.reset(Observation(0.0, np.array([[0.0, 0.0], [9500.0, 0.0]])))
    inside_band = np.array([[0.0, 0.0], [P.r_com - P.epsilon / 2, 0.0]])
    weak = f(Observation(600.0, inside_band), u_perf)
    assert not f.edges[0, 1]
    assert weak.info.grad_norm[0] == pytest.approx(0.5 / math.sqrt(0.15))
    f(Observation(1200.0, np.array([[0.0, 0.0], [P.r_com - P.epsilon - 1.0, 0.0]])), u_perf)
    assert f.edges[0, 1]
    strong = f(Observation(1800.0, inside_band), u_perf)  # same geometry, now connected
    assert strong.info.grad_norm[0] > 50 * weak.info.grad_norm[0]
    f.reset(Observation(0.0, inside_band))
    assert f.edges[0, 1]  # a fresh start uses the threshold graph


def test_bad_use_is_rejected():
    f = LISIC(P)
    with pytest.raises(RuntimeError, match="reset"):
        f(Observation(0.0, np.zeros((2, 2))), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="length_scale"):
        LISIC(P, length_scale=0.0)
    with pytest.raises(ValueError, match="clip_distance"):
        LISIC(P, clip_distance=5000.0)


def test_full_thrust_applies_u_max_in_the_direction_of_the_blend():
    rng = np.random.default_rng(7)
    params = SwarmParams(u_max=rng.uniform(0.05, 0.2, 20))
    q = rng.uniform(0, 40e3, (20, 2))  # sparse: c1 between 0.3 and 1
    u_perf = _random_heading(rng, 20, params.u_max) * rng.uniform(0, 1, (20, 1))
    _, blend = _run(q, u_perf, params)
    _, full = _run(q, u_perf, params, thrust="full")
    w = blend.u
    assert np.all(np.hypot(*w.T) > 0)
    np.testing.assert_allclose(np.hypot(*full.u.T), params.u_max, rtol=1e-15)
    cross = w[:, 0] * full.u[:, 1] - w[:, 1] * full.u[:, 0]
    np.testing.assert_allclose(cross, 0.0, atol=1e-16)
    assert np.all(np.einsum("nc,nc->n", w, full.u) > 0)
    np.testing.assert_array_equal(full.weight, blend.weight)  # c1 recorded in both modes
    np.testing.assert_allclose(full.info.thrust_scale, params.u_max / np.hypot(*w.T), rtol=1e-15)
    np.testing.assert_array_equal(blend.info.thrust_scale, 1.0)
    assert np.min(np.hypot(*w.T) / params.u_max) < 0.6  # the blend shrank somewhere


def test_blend_is_the_default_and_unchanged_bit_for_bit():
    """The default applies the blend formula itself (as before the thrust option)."""
    rng = np.random.default_rng(8)
    q = rng.uniform(0, 15e3, (10, 2))
    u_perf = _random_heading(rng, 10, P.u_max)
    f, default = _run(q, u_perf)
    _, blend = _run(q, u_perf, thrust="blend")
    g = f.potential.tension_gradient(q, initial_edges(q, P.r_com))
    formula_u, formula_c1 = lisic_blend(g, u_perf, P.u_max_array(10), P.rho)
    np.testing.assert_array_equal(default.u, formula_u)
    np.testing.assert_array_equal(default.weight, formula_c1)
    np.testing.assert_array_equal(blend.u, default.u)
    np.testing.assert_array_equal(blend.weight, default.weight)
    assert f.thrust == "blend"


def test_full_thrust_drifts_where_the_blend_vanishes():
    # a pair at R/2 has g = 0; with u_perf = 0 the blend is exactly 0: no direction
    q = np.array([[0.0, 0.0], [P.r_com / 2, 0.0]])
    u_perf = np.array([[0.0, 0.0], [0.0, -0.1]])
    _, out = _run(q, u_perf, thrust="full")
    np.testing.assert_array_equal(out.u[0], [0.0, 0.0])
    assert out.info.thrust_scale[0] == 0.0
    np.testing.assert_allclose(out.u[1], [0.0, -P.u_max], rtol=1e-15)
    tiny = np.array([[1e-320, 0.0], [0.0, 0.0], [3e-310, -4e-310]])  # the direction first
    u, _ = full_thrust(tiny, np.full(3, 0.1))
    np.testing.assert_allclose(u, [[0.1, 0.0], [0.0, 0.0], [0.06, -0.08]], rtol=1e-15)


def test_unknown_thrust_mode_is_refused():
    with pytest.raises(ValueError, match="thrust"):
        LISIC(P, thrust="max")
    from safeswarm.filters.registry import build

    with pytest.raises((ValueError, TypeError), match="thrust"):
        build("lisic", P, thrust="max")
    assert build("lisic", P, thrust="full").thrust == "full"


def test_tangent_performance_removes_only_the_uphill_part():
    rng = np.random.default_rng(7)
    g = rng.normal(size=(400, 2)) * rng.uniform(0, 50, (400, 1))
    g[:20] = 0.0  # no gradient: u_perf kept
    u = _random_heading(rng, 400, 0.1) * rng.uniform(0, 1, (400, 1))
    t = tangent_performance(g, u)
    along = np.einsum("ij,ij->i", u, g)
    downhill = along <= 0
    assert 100 < downhill.sum() < 300
    np.testing.assert_array_equal(t[downhill], u[downhill])  # g = 0 rows among them
    uphill = ~downhill
    scale = np.hypot(*g[uphill].T) * np.hypot(*u[uphill].T)
    assert np.all(np.abs(np.einsum("ij,ij->i", t[uphill], g[uphill])) <= 1e-15 * scale)
    np.testing.assert_allclose(  # t is the projection: t + (u . g^) g^ = u
        t[uphill] + (along[uphill] / np.hypot(*g[uphill].T) ** 2)[:, None] * g[uphill],
        u[uphill], rtol=0, atol=1e-15,
    )  # fmt: skip
    assert np.all(np.hypot(*t.T) <= np.hypot(*u.T) * (1 + 1e-15))


def test_tangent_lisic_is_the_blend_of_the_projected_term():
    rng = np.random.default_rng(8)
    q = rng.uniform(0, 25e3, (30, 2))
    u_perf = _random_heading(rng, 30, P.u_max)
    _, out = _run(q, u_perf, performance="tangent")
    term = tangent_performance(_brute_force_gradient(q, P), u_perf)
    ref_u, ref_c1 = _brute_force_lisic(q, term, P)
    np.testing.assert_allclose(out.u, ref_u, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(out.weight, ref_c1, rtol=1e-12)


@pytest.mark.parametrize("thrust", ["blend", "full"])
def test_tangent_lisic_never_climbs_the_energy_whatever_rho(thrust):
    """g_i . u_i <= 0 for every vessel with ``performance="tangent"``; Eq. 10's blend climbs
    where c1 is small (large rho), which is what makes the check able to fail."""
    rng = np.random.default_rng(9)
    climbs = 0
    for rho in (1.0, 5.0, 20.0):
        params = SwarmParams(rho=rho)
        for _ in range(5):
            q = rng.uniform(0, 30e3, (20, 2))
            u_perf = _random_heading(rng, 20, params.u_max)
            g = _brute_force_gradient(q, params)
            scale = np.hypot(*g.T) * params.u_max
            _, out = _run(q, u_perf, params, thrust=thrust, performance="tangent")
            assert np.all(np.einsum("ij,ij->i", out.u, g) <= 1e-12 * scale)
            _, eq10 = _run(q, u_perf, params, thrust=thrust)
            climbs += int(np.sum(np.einsum("ij,ij->i", eq10.u, g) > 1e-12 * scale))
    assert climbs > 0


def test_unknown_performance_term_is_refused():
    with pytest.raises(ValueError, match="performance: must be one of"):
        LISIC(P, performance="projected")
