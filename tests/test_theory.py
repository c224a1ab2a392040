import numpy as np
import pytest

import safeswarm as ss
from safeswarm.config import SwarmParams
from safeswarm.evaluation.theory import energy_check, tension_energy
from safeswarm.filters import LISIC, Passthrough
from safeswarm.filters.lisic import full_thrust
from safeswarm.graph import initial_edges
from safeswarm.missions import demo_mission
from safeswarm.policies import Drift
from safeswarm.potential import PairPotential
from safeswarm.trajectory import trajectory_dataset
from safeswarm.viz import plot_energy, save_figure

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
    from safeswarm.evaluation.theory import _replay_edges
    from safeswarm.graph import update_edges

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


# --- the condition for u = lambda w (full thrust) and the measured change of H over steps ---


def _lisic_pair(d, delta=0.0, thrust="blend", u_perf=None, weight=None):
    """Two vessels on the x axis at distances ``d`` (T,), in diverging currents -/+ delta
    [m/s] along x, with LISIC's controls recorded at every instant (the positions are
    prescribed, not integrated). ``weight`` (T, 2) overrides the recorded c1 (and the
    applied control with it)."""
    d = np.asarray(d, dtype=float)
    t = np.arange(d.size) * 600.0
    pos = np.zeros((d.size, 2, 2))
    pos[:, 1, 0] = d
    current = np.zeros_like(pos)
    current[:, 0, 0], current[:, 1, 0] = -delta, delta
    u_perf = np.zeros_like(pos) if u_perf is None else u_perf
    f = LISIC(P, thrust=thrust)
    f.reset(ss.filters.Observation(0.0, pos[0]))
    u, c1 = np.zeros_like(pos), np.zeros((d.size, 2))
    for k in range(d.size):
        out = f(ss.filters.Observation(t[k], pos[k]), u_perf[k])
        u[k], c1[k] = out.u, out.weight
        if weight is not None:
            g = f.potential.tension_gradient(pos[k], f.edges)
            w = _blend(g, weight[k], u_perf[k])
            u[k] = w if thrust == "blend" else full_thrust(w, P.u_max_array(2))[0]
            c1[k] = weight[k]
    m = ss.Mission(t0=0.0, starts=pos[0], target=(0.0, 0.0), duration=max(t[-1], 1.0))
    traj = trajectory_dataset(
        t, pos, params=P, mission=m, u_perf=u_perf, u=u, current=current, weight=c1
    )
    return traj


def _blend(g, c1, u_perf, u_max=P.u_max):
    norm = np.hypot(g[:, 0], g[:, 1])
    safe = -g * np.divide(u_max, norm, out=np.zeros_like(norm), where=norm > 0)[:, None]
    return c1[:, None] * safe + (1 - c1)[:, None] * u_perf


def test_pair_closing_on_the_ideal_distance_decreases_h_as_predicted():
    # connected, d > R/2: psi decreases as d falls towards R/2; diverging currents of
    # 5 mm/s are within what the safety term (c1 U ~ 0.03 m/s) compensates
    for thrust in ("blend", "full"):
        rep = energy_check(_lisic_pair(np.linspace(6000.0, 4700.0, 14), 0.005, thrust))
        assert rep["holds"].all() and rep["predicted_decrease"].all()
        assert rep.attrs["fraction_implication_ok"] == 1.0
        assert np.all(rep["dHdt"].values < 0)
        assert np.all(rep["dH_step"].values[:-1] < 0) and np.isnan(rep["dH_step"].values[-1])
        np.testing.assert_array_equal(rep["step_comparable"].values, [True] * 13 + [False])
        assert rep.attrs["n_steps_comparable"] == rep.attrs["n_steps_decrease_predicted"] == 13
        assert rep.attrs["fraction_steps_decrease_predicted"] == 1.0
        assert rep.attrs["fraction_predicted_steps_decreased"] == 1.0
        assert rep.attrs["fraction_comparable_steps_decreased"] == 1.0
        assert np.isnan(rep.attrs["fraction_unpredicted_steps_decreased"])
        assert rep.attrs["max_predicted_step_increase"] < 0


def test_a_predicted_step_can_still_increase_h_over_a_finite_step():
    # at t_0 the pair closes on R/2 (dH/dt < 0, condition held), but the step overshoots:
    # psi is symmetric about R/2 and |4410 - 4500| > |4530 - 4500|
    rep = energy_check(_lisic_pair([4530.0, 4410.0], 0.005))
    assert bool(rep["predicted_decrease"][0]) and float(rep["dHdt"][0]) < 0
    assert float(rep["dH_step"][0]) > 0 and not bool(rep["step_decreased"][0])
    assert rep.attrs["fraction_predicted_steps_decreased"] == 0.0
    assert rep.attrs["fraction_nonpositive_dhdt_steps_decreased"] == 0.0
    assert rep.attrs["max_predicted_step_increase"] > 0


def test_strongly_diverging_currents_are_not_predicted_and_increase_h():
    rep = energy_check(_lisic_pair(np.linspace(6000.0, 7000.0, 6), 0.2))
    assert not rep["holds"].any() and not rep["predicted_decrease"].any()
    assert np.all(rep["dHdt"].values > 0) and np.all(rep["dH_step"].values[:-1] > 0)
    assert rep.attrs["fraction_steps_decrease_predicted"] == 0.0
    assert np.isnan(rep.attrs["fraction_predicted_steps_decreased"])
    assert rep.attrs["fraction_unpredicted_steps_decreased"] == 0.0
    assert rep.attrs["fraction_comparable_steps_decreased"] == 0.0


def test_steps_with_edge_switches_are_not_compared():
    # connected; removed at 9100 >= R (H drops); added again at 8600 < R - eps (H jumps)
    rep = energy_check(_lisic_pair([8000.0, 8900.0, 9100.0, 8600.0, 8500.0]))
    np.testing.assert_array_equal(rep["edges_removed"].values, [0, 0, 1, 0, 0])
    np.testing.assert_array_equal(rep["edges_added"].values, [0, 0, 0, 1, 0])
    dh = rep["dH_step"].values
    assert dh[0] > 0 and dh[1] < 0 and dh[2] > 0 and dh[3] < 0  # the drop at the removal
    np.testing.assert_array_equal(rep["step_comparable"].values, [True, False, False, True, False])
    assert rep.attrs["n_steps_comparable"] == 2
    assert rep.attrs["fraction_comparable_steps_decreased"] == 0.5
    assert rep.attrs["n_edges_removed"] == 1


def test_derived_condition_for_full_thrust_implies_energy_decrease():
    """For random fleets, weights, performance controls and currents with u = U w / |w|:
    wherever |lambda c2 u_perf + v_i - mean_{j != i} qdot_j| <= lambda c1 U, the exact
    dH_i/dt = (qdot_i - qdot_c) . g_i / L is <= 0, while the un-scaled Eq. 10 misjudges."""
    from safeswarm.potential import PairPotential

    rng = np.random.default_rng(11)
    held = misjudged = 0
    for _ in range(400):
        n = int(rng.integers(2, 8))
        params = SwarmParams(u_max=rng.uniform(0.05, 0.2, n))
        u_max = params.u_max
        q = rng.uniform(0, 12e3, (n, 2))
        g = PairPotential(params).tension_gradient(q, initial_edges(q, params.r_com))
        c1 = rng.uniform(0, 1, n)
        angle = rng.uniform(0, 2 * np.pi, n)
        u_perf = (
            np.column_stack([np.cos(angle), np.sin(angle)])
            * (u_max * rng.uniform(0, 1, n))[:, None]
        )
        v = rng.normal(0, 1, 2) + rng.normal(0, 0.05, (n, 2))  # similar currents
        w = _blend(g, c1, u_perf, u_max)
        u, lam = full_thrust(w, u_max)
        qdot = v + u
        dhi = np.einsum("nc,nc->n", qdot - qdot.mean(axis=0), g) / 1000.0
        others = (qdot.sum(axis=0) - qdot) / (n - 1)
        lhs = np.hypot(*((lam * (1 - c1))[:, None] * u_perf + v - others).T)
        cond = lhs <= lam * c1 * u_max
        tol = 1e-12 * np.hypot(*g.T) * (np.hypot(*(qdot - qdot.mean(axis=0)).T) + 1.0) / 1000.0
        assert np.all(dhi[cond] <= tol[cond])
        held += np.count_nonzero(cond)
        old = np.hypot(*((1 - c1)[:, None] * u_perf + v - others).T) <= c1 * u_max
        misjudged += np.count_nonzero(old & (dhi > tol))
    assert held > 100 and misjudged > 0


def test_unscaled_condition_misjudges_full_thrust_and_energy_check_does_not():
    """Vessel 0 at c1 = 0.3 with its performance control pointing up the gradient (away
    from vessel 1, at d > R/2): w = (0.03 - 0.07) toward vessel 1 ... i.e. 0.04 m/s away,
    full thrust scales it by 2.5 to 0.1 m/s away; a 45 mm/s current toward vessel 1 makes
    the un-scaled Eq. 10 hold (|-0.07 + 0.045| <= 0.03) while H_0 increases."""
    d = [6000.0, 6000.0]
    u_perf = np.zeros((2, 2, 2))
    u_perf[:, 0, 0] = -P.u_max
    weight = np.array([[0.3, 1.0], [0.3, 1.0]])
    traj = _lisic_pair(d, 0.0, "full", u_perf=u_perf, weight=weight)
    # vessel 0 drifts toward vessel 1; vessel 1's current cancels its thrust (qdot_1 = 0)
    traj["current"][:, 0, 0] = 0.045
    traj["current"][:, 1, 0] = -traj["u"][:, 1, 0]
    rep = energy_check(traj)
    np.testing.assert_allclose(rep["thrust_scale"][:, 0], 2.5, rtol=1e-12)
    assert rep["control_form_ok"].all()
    assert np.all(rep["dHi_dt"][:, 0] > 0)
    assert not rep["holds"][:, 0].any()  # |-0.175 + 0.045| > 0.075
    assert rep.attrs["fraction_implication_ok"] == 1.0
    np.testing.assert_allclose(rep["lhs"][:, 0], 0.13, rtol=1e-12)
    np.testing.assert_allclose(rep["rhs"][:, 0], 0.075, rtol=1e-12)
    unscaled = abs(-0.7 * P.u_max + 0.045)  # |c2 u_perf + v_0 - qdot_1|
    assert unscaled <= 0.3 * P.u_max  # the paper's Eq. 10 would predict a decrease


@pytest.fixture(scope="module")
def lisic_full_thrust_report():
    m = demo_mission(hours=24.0)
    policy = ss.policies.StraightToTarget(P.u_max)
    traj = ss.simulate(m, ss.ocean.DoubleGyre(), policy, LISIC(P, thrust="full"), P)
    return traj, energy_check(traj)


def test_full_thrust_simulation_meets_the_implication_everywhere(lisic_full_thrust_report):
    traj, rep = lisic_full_thrust_report
    np.testing.assert_allclose(np.hypot(*traj["u"].values.transpose(2, 0, 1)), P.u_max, rtol=1e-12)
    assert rep.attrs["fraction_implication_ok"] == 1.0
    assert rep.attrs["fraction_control_form_ok"] == 1.0
    lam = rep["thrust_scale"].values
    assert lam.min() >= 1 - 1e-12 and lam.max() > 2  # |w| <= U_max, often much less
    assert 0.0 < rep.attrs["fraction_holds"] < 1.0
    # the paper's un-scaled Eq. 10 on the same trajectory holds where H_i increases
    dims = ("time", "agent", "component")
    c1, v = traj["weight"].values, traj["current"].transpose(*dims).values
    qdot = v + traj["u"].transpose(*dims).values
    others = (qdot.sum(axis=1, keepdims=True) - qdot) / (qdot.shape[1] - 1)
    a = (1 - c1)[..., None] * traj["u_perf"].transpose(*dims).values + v - others
    unscaled = np.hypot(a[..., 0], a[..., 1]) <= c1 * P.u_max
    dhi = rep["dHi_dt"].values
    assert np.count_nonzero(unscaled & (dhi > 1e-9 * np.abs(dhi).max())) > 0


def test_blend_report_is_unchanged_and_consistent(lisic_gyre_report):
    traj, rep = lisic_gyre_report
    np.testing.assert_array_equal(rep["thrust_scale"].values, 1.0)
    assert rep.attrs["fraction_control_form_ok"] == 1.0
    # the paper's Eq. 10, evaluated as before the thrust option (bit for bit)
    dims = ("time", "agent", "component")
    c1, v = traj["weight"].values, traj["current"].transpose(*dims).values
    qdot = v + traj["u"].transpose(*dims).values
    others = (qdot.sum(axis=1, keepdims=True) - qdot) / (qdot.shape[1] - 1)
    a = (1.0 - c1)[..., None] * traj["u_perf"].transpose(*dims).values + v - others
    np.testing.assert_array_equal(rep["lhs"].values, np.hypot(a[..., 0], a[..., 1]))
    np.testing.assert_array_equal(rep["rhs"].values, c1 * P.u_max)
    comparable = rep["step_comparable"].values
    assert comparable.sum() == rep.attrs["n_steps_comparable"]
    assert not np.any(comparable & (rep["edges_added"].shift(time=-1).values > 0))


def test_stranded_vessels_do_not_move():
    """A stranded vessel's velocity is 0 (the simulator stops it), whatever the current."""
    t = np.arange(3) * 600.0
    pos = np.zeros((3, 2, 2))
    pos[:, 1, 0] = 6000.0 + np.array([0.0, 60.0, 120.0])  # vessel 1 moves away at 0.1 m/s
    current = np.zeros_like(pos)
    current[:, 0, 0] = -1.0  # vessel 0 sits on land in a strong current
    current[:, 1, 0] = 0.1
    stranded = np.array([[True, False]] * 3)
    m = ss.Mission(t0=0.0, starts=pos[0], target=(0.0, 0.0), duration=t[-1])
    traj = trajectory_dataset(t, pos, params=P, mission=m, current=current, stranded=stranded)
    rep = energy_check(traj)
    g = PP.tension_gradient(pos[0], initial_edges(pos[0], P.r_com))
    assert float(rep["dHdt"][0]) == pytest.approx(0.1 * g[1, 0] / 1000.0, rel=1e-12)
    np.testing.assert_array_equal(rep["control_form_ok"].values, True)
