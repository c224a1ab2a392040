import numpy as np
import pytest

import safeswarm as ss
from safeswarm.config import SwarmParams
from safeswarm.filters import LISIC, Passthrough
from safeswarm.graph import initial_edges
from safeswarm.missions import demo_mission
from safeswarm.plotting import save_figure
from safeswarm.policies import Drift
from safeswarm.potential import PairPotential
from safeswarm.sim import trajectory_dataset
from safeswarm.theory import energy_check, plot_energy, tension_energy

P = SwarmParams()
PP = PairPotential(P)


_zero = Drift()


@pytest.fixture(scope="module")
def lisic_gyre_report():
    m = demo_mission(hours=48.0)
    traj = ss.simulate(m, ss.ocean.DoubleGyre(), ss.policies.StraightToTarget(P.u_max), LISIC(P), P)
    return traj, energy_check(traj)


def test_implication_holds_in_every_vessel_step_for_lisic(lisic_gyre_report):
    _, rep = lisic_gyre_report
    assert rep.attrs["fraction_implication_ok"] == 1.0
    # the condition itself holds only sometimes: a finding about the currents, not 0 or 1
    assert 0.0 < rep.attrs["fraction_holds"] < 1.0
    holds = rep["holds"].values
    dhi = rep["dHi_dt"].values
    assert np.all(dhi[holds] <= 1e-9 * np.abs(dhi).max())


def test_energy_never_increases_in_a_uniform_current_without_performance_control():
    rng = np.random.default_rng(0)
    starts = rng.uniform(0, 15e3, (12, 2))
    m = ss.Mission(t0=0.0, starts=starts, target=(0.0, 0.0), duration=24 * 3600.0)
    traj = ss.simulate(m, ss.ocean.UniformFlow(0.8, -0.5), _zero, LISIC(P), P)
    rep = energy_check(traj)
    dhdt = rep["dHdt"].values
    assert np.all(dhdt <= 1e-12 * np.abs(dhdt).max())
    assert np.any(dhdt < 0)
    h = rep["H"].values
    increases = np.flatnonzero(np.diff(h) > 1e-9 * h[:-1]) + 1
    assert np.all(rep["edges_added"].values[increases] > 0), increases
    assert rep.attrs["fraction_implication_ok"] == 1.0


def test_dhdt_is_the_time_derivative_of_h():
    """On a smooth hand-made trajectory (no edge switches), dH/dt matches finite differences."""
    rng = np.random.default_rng(1)
    n = 6
    q0 = rng.uniform(0, 8e3, (n, 2))
    amp = rng.normal(0, 300.0, (n, 2))
    omega = 2 * np.pi / 86400.0
    t = np.linspace(0.0, 6 * 3600.0, 3601)
    pos = q0 + amp * np.sin(omega * t)[:, None, None]
    vel = amp * omega * np.cos(omega * t)[:, None, None]
    m = ss.Mission(t0=0.0, starts=q0, target=(0.0, 0.0), duration=t[-1])
    traj = trajectory_dataset(t, pos, params=P, mission=m, current=vel)
    rep = energy_check(traj)
    assert rep["edges_added"].sum() == 0 and rep["edges_removed"].sum() == 0
    h = rep["H"].values
    fd = (h[2:] - h[:-2]) / (t[2:] - t[:-2])
    np.testing.assert_allclose(rep["dHdt"].values[1:-1], fd, rtol=1e-5, atol=1e-12)
    np.testing.assert_allclose(rep["dHi_dt"].sum("agent"), rep["dHdt"], rtol=1e-9, atol=1e-15)


def test_tension_energy_equals_the_double_sum():
    rng = np.random.default_rng(2)
    q = rng.uniform(0, 20e3, (9, 2))
    sigma = initial_edges(q, P.r_com)
    total = 0.0
    for i in range(9):
        for j in range(9):
            if i != j:
                total += 0.5 * PP.value(np.linalg.norm(q[i] - q[j]), sigma[i, j])
    assert tension_energy(q, sigma, P) == pytest.approx(total, rel=1e-12)


def test_edge_additions_are_counted_and_make_h_jump():
    d = np.array([9500.0, 9000.0, 8800.0, 8600.0, 8400.0])  # R - eps = 8700
    t = np.arange(d.size) * 600.0
    pos = np.zeros((d.size, 2, 2))
    pos[:, 1, 0] = d
    m = ss.Mission(t0=0.0, starts=pos[0], target=(0.0, 0.0), duration=t[-1])
    rep = energy_check(trajectory_dataset(t, pos, params=P, mission=m))
    np.testing.assert_array_equal(rep["edges_added"].values, [0, 0, 0, 1, 0])
    assert rep.attrs["n_edges_added"] == 1
    h = rep["H"].values
    assert h[3] > 10 * h[2]  # disconnected sqrt term -> connected barrier term
    assert h[3] == pytest.approx(float(PP.value(8600.0, True)))


def test_plot_and_other_filters(lisic_gyre_report, tmp_path):
    _, rep = lisic_gyre_report
    fig = plot_energy(rep)
    assert len(fig.axes) == 2
    assert save_figure(fig, tmp_path / "energy.png").stat().st_size > 10_000
    m = demo_mission(hours=12.0)
    traj = ss.simulate(
        m, ss.ocean.DoubleGyre(), ss.policies.StraightToTarget(P.u_max), Passthrough(), P
    )
    other = energy_check(traj)  # c1 = 0: the condition can only hold where lhs = 0
    assert other.attrs["fraction_holds"] == 0.0


def test_replayed_edges_energy_and_gradient_match_the_numpy_reference():
    """The fused kernel of energy_check against graph.update_edges, PairPotential.tension_gradient
    and tension_energy step by step, on a random walk that adds and drops edges."""
    from safeswarm.graph import update_edges
    from safeswarm.theory import _replay_edges

    rng = np.random.default_rng(5)
    q = rng.uniform(0, 15e3, (1, 8, 2)) + np.cumsum(rng.normal(0, 400.0, (40, 8, 2)), axis=0)
    sigma = initial_edges(q[0], P.r_com)
    energy, g, added, removed = _replay_edges(q, sigma.copy(), P.r_com, P.epsilon, P.kappa, 1e3)
    assert added.sum() > 0 and removed.sum() > 0
    for k in range(q.shape[0]):
        if k > 0:
            new = update_edges(sigma, q[k], P.r_com, P.epsilon)
            assert added[k] == np.count_nonzero(new & ~sigma) // 2
            assert removed[k] == np.count_nonzero(sigma & ~new) // 2
            sigma = new
        assert energy[k] == pytest.approx(tension_energy(q[k], sigma, P), rel=1e-12)
        np.testing.assert_allclose(g[k], PP.tension_gradient(q[k], sigma), rtol=1e-12, atol=1e-12)
