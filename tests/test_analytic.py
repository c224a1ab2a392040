import numpy as np
import pytest

from safeswarm.ocean import DoubleGyre, Highway, MovingEddy, SteadyVortex, UniformFlow

FLOWS = [
    UniformFlow(0.3, -0.2),
    SteadyVortex(x0=5e3, y0=-3e3, omega=8e-5, radius=15e3),
    MovingEddy(x0=0.0, y0=0.0, drift_u=0.2, drift_v=0.1, omega=6e-5, radius=20e3),
    DoubleGyre(),
    Highway(y0=1e3, width=4e3, speed=1.2),
]


def _divergence(field, t, xy, h=1.0):
    ex, ey = np.array([h, 0.0]), np.array([0.0, h])
    dudx = (field.velocity(t, xy + ex)[:, 0] - field.velocity(t, xy - ex)[:, 0]) / (2 * h)
    dvdy = (field.velocity(t, xy + ey)[:, 1] - field.velocity(t, xy - ey)[:, 1]) / (2 * h)
    return dudx + dvdy, np.abs(dudx) + np.abs(dvdy)


@pytest.mark.parametrize("field", FLOWS, ids=lambda f: type(f).__name__)
def test_flows_are_divergence_free(field):
    rng = np.random.default_rng(0)
    xy = (
        rng.uniform(1e3, 199e3, (500, 2))
        if isinstance(field, DoubleGyre)
        else rng.normal(0, 20e3, (500, 2))
    )
    for t in (0.0, 5000.0, 31000.0):
        div, scale = _divergence(field, t, xy)
        assert np.all(np.abs(div) <= 1e-6 * np.maximum(scale, 1e-12) + 1e-13)


@pytest.mark.parametrize(
    "field", [f for f in FLOWS if hasattr(f, "flow_map")], ids=lambda f: type(f).__name__
)
def test_flow_map_solves_the_ode(field):
    """d/dt1 flow_map(t0, xy, t1) = v(t1, flow_map(...)) and flow_map(t0, xy, t0) = xy."""
    rng = np.random.default_rng(1)
    xy = rng.normal(0, 20e3, (100, 2))
    np.testing.assert_allclose(field.flow_map(100.0, xy, 100.0), xy, atol=1e-9)
    t0, t1, h = 100.0, 7300.0, 1.0
    deriv = (field.flow_map(t0, xy, t1 + h) - field.flow_map(t0, xy, t1 - h)) / (2 * h)
    np.testing.assert_allclose(deriv, field.velocity(t1, field.flow_map(t0, xy, t1)), atol=1e-7)


def test_double_gyre_constants_and_walls():
    g = DoubleGyre()
    # peak speed 2 U0 (1 + 2 eps) at the moment s = eps, on the east wall mid-height
    v = g.velocity(g.period / 4, np.array([[g.width, g.width / 2]]))
    assert np.hypot(*v[0]) == pytest.approx(2 * g.u0 * (1 + 2 * g.epsilon), rel=1e-12)
    # no flow through the walls of the square
    s = np.linspace(0, g.width, 50)
    zeros, ones = np.zeros_like(s), np.full_like(s, g.width)
    for t in (0.0, 3e4):
        np.testing.assert_allclose(g.velocity(t, np.column_stack([zeros, s]))[:, 0], 0, atol=1e-12)
        np.testing.assert_allclose(g.velocity(t, np.column_stack([ones, s]))[:, 0], 0, atol=1e-12)
        np.testing.assert_allclose(g.velocity(t, np.column_stack([s, zeros]))[:, 1], 0, atol=1e-12)
        np.testing.assert_allclose(g.velocity(t, np.column_stack([s, ones]))[:, 1], 0, atol=1e-12)
    assert g.domain.x == (0.0, g.width)


def test_vortex_peak_speed_and_highway_profile():
    vx = SteadyVortex(omega=5e-5, radius=20e3)
    r = np.linspace(0, 80e3, 4001)
    speed = np.hypot(*vx.velocity(0.0, np.column_stack([r, np.zeros_like(r)])).T)
    assert r[np.argmax(speed)] == pytest.approx(20e3 / np.sqrt(2), abs=20.0)
    assert speed.max() == pytest.approx(5e-5 * 20e3 * np.exp(-0.5) / np.sqrt(2), rel=1e-6)
    hw = Highway(y0=0.0, width=5e3, speed=1.0)
    u = hw.velocity(0.0, np.array([[0.0, 0.0], [0.0, 5e3 * np.arccosh(np.sqrt(2))]]))[:, 0]
    np.testing.assert_allclose(u, [1.0, 0.5], rtol=1e-12)


def test_double_gyre_kernel_matches_the_numpy_formula():
    g = DoubleGyre(width=150e3, u0=0.7, epsilon=0.2, period=20 * 3600.0)
    xy = np.random.default_rng(2).uniform(0, 150e3, (300, 2))
    for t in (0.0, 7777.0, 40000.0):
        xn, yn = 2 * xy[:, 0] / g.width, xy[:, 1] / g.width
        s = g.epsilon * np.sin(2 * np.pi * t / g.period)
        f = s * xn**2 + (1 - 2 * s) * xn
        u = -g.u0 * np.sin(np.pi * f) * np.cos(np.pi * yn)
        v = 2 * g.u0 * np.cos(np.pi * f) * np.sin(np.pi * yn) * (2 * s * xn + 1 - 2 * s)
        np.testing.assert_allclose(
            g.velocity(t, xy), np.column_stack([u, v]), rtol=1e-13, atol=1e-15
        )
