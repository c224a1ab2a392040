import numpy as np
import pytest

from safeswarm.config import SwarmParams
from safeswarm.evaluation.theory import tension_energy
from safeswarm.graph import initial_edges, update_edges
from safeswarm.potential import PairPotential

P = SwarmParams()
L = 1000.0
PP = PairPotential(P)


@pytest.mark.parametrize("connected", [True, False])
def test_derivative_matches_finite_differences_at_1000_distances(connected):
    rng = np.random.default_rng(0)
    lo, hi = (50.0, P.r_com - 50.0) if connected else (P.r_com - P.epsilon + 20.0, 5 * P.r_com)
    d = rng.uniform(lo, hi, 1000)
    h = 1e-3  # metres
    fd = (PP.value(d + h, connected) - PP.value(d - h, connected)) / (2 * h / L)
    np.testing.assert_allclose(PP.derivative(d, connected), fd, rtol=1e-6, atol=1e-9)


def test_connected_limits_and_ideal_distance():
    r = P.r_com
    # psi' = kappa R (2d - R) / (d^2 (R - d)^2) in kilometres: zero at R/2, -inf at 0, +inf at R
    assert PP.derivative(r / 2, True) == pytest.approx(0.0, abs=1e-15)
    near0 = PP.derivative(np.array([1.0, 0.1, 0.01]), True)
    nearr = PP.derivative(r - np.array([1.0, 0.1, 0.01]), True)
    assert np.all(np.diff(near0) < 0) and near0[-1] < -1e9
    assert np.all(np.diff(nearr) > 0) and nearr[-1] > 1e9
    # psi -> inf at both ends, minimum 4 kappa / R_km at R / 2
    assert PP.value(r / 2, True) == pytest.approx(4 * P.kappa / (r / L))
    assert PP.value(0.01, True) > 1e5 and PP.value(r - 0.01, True) > 1e5
    # the disconnected term: sqrt(d - R + eps), 0 at R - eps, derivative 1 / (2 sqrt(.))
    assert PP.value(r - P.epsilon, False) == pytest.approx(0.0, abs=1e-12)
    assert PP.derivative(r + 700.0, False) == pytest.approx(0.5)


def _brute_force_gradient(q, sigma, params, length_scale):
    n = q.shape[0]
    g = np.zeros((n, 2))
    r, e, k = params.r_com / length_scale, params.epsilon / length_scale, params.kappa
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            diff = (q[i] - q[j]) / length_scale
            d = np.sqrt(diff @ diff)
            if sigma[i, j]:
                dpsi = k * r * (2 * d - r) / (d**2 * (r - d) ** 2)
            else:
                dpsi = 1.0 / (2.0 * np.sqrt(d - r + e))
            g[i] += dpsi * diff / d
    return g


def _fleet(rng, n, spread=12e3):
    q = rng.uniform(0, spread, (n, 2))
    return q, initial_edges(q, P.r_com)


@pytest.mark.parametrize("length_scale", [1000.0, 250.0])
def test_gradient_kernel_equals_brute_force_loop(length_scale):
    rng = np.random.default_rng(1)
    for n in (2, 5, 30):
        q, sigma = _fleet(rng, n)
        g = PairPotential(P, length_scale).tension_gradient(q, sigma)
        np.testing.assert_allclose(
            g, _brute_force_gradient(q, sigma, P, length_scale), rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(g.sum(axis=0), 0.0, atol=1e-9 * np.abs(g).max())


def test_gradient_is_the_gradient_of_the_tension_energy():
    """g_i / L = dH/dq_i by central differences, for fixed edges."""
    rng = np.random.default_rng(2)
    q, sigma = _fleet(rng, 8)
    g = PP.tension_gradient(q, sigma)
    h = 1e-2
    fd = np.zeros_like(q)
    for i in range(q.shape[0]):
        for c in range(2):
            qp, qm = q.copy(), q.copy()
            qp[i, c] += h
            qm[i, c] -= h
            fd[i, c] = (tension_energy(qp, sigma, P) - tension_energy(qm, sigma, P)) / (2 * h)
    np.testing.assert_allclose(g / L, fd, rtol=1e-6, atol=1e-12)


def test_fused_update_equals_graph_hysteresis():
    rng = np.random.default_rng(3)
    q, sigma = _fleet(rng, 25, spread=20e3)
    state = np.ascontiguousarray(sigma.copy())
    for _ in range(20):
        q = q + rng.normal(0, 400.0, q.shape)
        expected = update_edges(sigma, q, P.r_com, P.epsilon)
        g = PP.update_edges_and_gradient(q, state)
        np.testing.assert_array_equal(state, expected)
        np.testing.assert_allclose(g, PP.tension_gradient(q, expected), rtol=1e-13)
        sigma = expected
    with pytest.raises(ValueError, match="C-contiguous bool"):
        PP.update_edges_and_gradient(q, state.astype(int))


def test_clipping_bounds_the_connected_derivative():
    d = np.array([1.0, 50.0, 100.0, 4500.0, 8950.0, 8999.0])
    clipped = PairPotential(P, clip_distance=100.0).derivative(d, True)
    at_clip = PP.derivative(np.array([100.0, 100.0, 100.0, 4500.0, 8900.0, 8900.0]), True)
    np.testing.assert_allclose(clipped, at_clip)
    q = np.array([[0.0, 0.0], [1.0, 0.0]])
    g = PairPotential(P, clip_distance=100.0).tension_gradient(q, initial_edges(q, P.r_com))
    assert abs(g[0, 0]) == pytest.approx(abs(PP.derivative(100.0, True)))
    for bad in (-1.0, 0.0, P.r_com / 2):
        with pytest.raises(ValueError, match="clip_distance"):
            PairPotential(P, clip_distance=bad)
    with pytest.raises(ValueError, match="length_scale"):
        PairPotential(P, length_scale=0.0)


def test_fused_hysteresis_switches_exactly_at_r_and_r_minus_eps():
    r, e = P.r_com, P.epsilon

    def after(d_before, d_after):
        q0 = np.array([[0.0, 0.0], [d_before, 0.0]])
        sigma = np.ascontiguousarray(initial_edges(q0, r))
        PP.update_edges_and_gradient(np.array([[0.0, 0.0], [d_after, 0.0]]), sigma)
        return bool(sigma[0, 1])

    assert after(5000.0, np.nextafter(r, 0)) and not after(5000.0, r)  # kept below R only
    assert not after(9500.0, r - e) and after(9500.0, np.nextafter(r - e, 0))  # added below R-eps
    assert not after(9500.0, r - e / 2)  # inside the band a missing edge stays missing
