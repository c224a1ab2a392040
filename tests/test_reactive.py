import numpy as np
import pytest

import safeswarm as ss
from safeswarm.config import SwarmParams
from safeswarm.filters import Observation, RCGains, ReactiveConnectivity
from safeswarm.filters.reactive import ACHIEVE, GO_TO_GOAL, MAINTAIN

P = SwarmParams()
U = P.u_max


def _call(q, u_perf, weighting="original"):
    return ReactiveConnectivity(P, weighting=weighting)(
        Observation(0.0, np.asarray(q, float)), np.asarray(u_perf, float)
    )


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def test_go_to_goal_when_both_neighbours_are_comfortable():
    q = [[0.0, 0.0], [5000.0, 0.0], [0.0, 6000.0], [5000.0, 6000.0]]
    u_perf = np.array([[0.1, 0.0], [0.0, 0.05], [-0.03, 0.04], [0.0, 0.0]])
    out = _call(q, u_perf)
    np.testing.assert_array_equal(out.mode, GO_TO_GOAL)
    np.testing.assert_array_equal(out.u, u_perf)
    np.testing.assert_array_equal(out.weight, 0.0)


def test_maintain_mode_attracts_and_keeps_full_thrust():
    # vessel 0's nearest neighbours at 8.8 km (attract: >= 8.775) and 8.85 km; not > 8.986
    q = np.array([[0.0, 0.0], [8800.0, 0.0], [0.0, 8850.0]])
    u_perf = np.array([[0.0, -0.1], [0.0, 0.0], [0.0, 0.0]])
    out = _call(q, u_perf)
    assert out.mode[0] == MAINTAIN and out.weight[0] == 1.0
    # the original's weighting: |u_pot| = k1 / U_max per neighbour in units of U_max (2.5 U_max)
    towards_both = np.array([1.0, 0.0]) + np.array([0.0, 1.0])
    u_pot = 0.25 / U * towards_both * U
    np.testing.assert_allclose(out.u[0], U * _unit(u_pot + u_perf[0]), rtol=1e-12)
    # ours before: k1 U_max (0.25 U_max), ten times weaker
    weak = _call(q, u_perf, weighting="u_max")
    np.testing.assert_allclose(weak.u[0], U * _unit(0.25 * U * towards_both + u_perf[0]),
                               rtol=1e-12)  # fmt: skip
    assert np.dot(out.u[0], [1.0, 0.0]) > 2 * np.dot(weak.u[0], [1.0, 0.0]) > 0
    with pytest.raises(ValueError, match="weighting"):
        ReactiveConnectivity(P, weighting="U_max")


def test_maintain_mode_repels_a_close_neighbour():
    # nearest at 1 km (repel: d <= 1.887 km), second at 5 km (neutral)
    q = np.array([[0.0, 0.0], [1000.0, 0.0], [0.0, 5000.0], [4000.0, 5000.0]])
    u_perf = np.tile([0.0, 0.1], (4, 1))
    out = _call(q, u_perf)
    assert out.mode[0] == MAINTAIN
    np.testing.assert_allclose(out.u[0], U * _unit([-0.25, 0.1]), rtol=1e-12)
    assert np.hypot(*out.u[0]) == pytest.approx(U)


def test_achieve_mode_ignores_the_performance_control():
    # vessel 3 is 9.5 km from its nearest neighbour: beyond 8.986 km
    q = np.array([[0.0, 0.0], [4000.0, 0.0], [2000.0, 3000.0], [0.0, -9500.0]])
    u_perf = np.tile([0.1, 0.0], (4, 1))
    out = _call(q, u_perf)
    assert out.mode[3] == ACHIEVE and out.weight[3] == 1.0
    a, b = q[0] - q[3], q[1] - q[3]
    np.testing.assert_allclose(out.u[3], U * _unit(_unit(a) + _unit(b)), rtol=1e-12)


def test_thresholds_compare_squared_deltas():
    g = RCGains()
    r = P.r_com
    d_attract = np.sqrt(r**2 - g.delta2**2)  # 8774.96 m
    d_repel = np.sqrt(r**2 - g.delta3**2)  # 1886.8 m
    d_achieve = np.sqrt(r**2 - g.delta1**2)  # 8986.1 m
    assert d_attract == pytest.approx(8774.96, abs=0.01)
    base = np.array([[0.0, 0.0], [0.0, 5000.0], [0.0, -5000.0]])
    cases = [  # (threshold distance, mode just below it, mode just above it)
        (d_repel, MAINTAIN, GO_TO_GOAL),
        (d_attract, GO_TO_GOAL, MAINTAIN),
        (d_achieve, MAINTAIN, ACHIEVE),
    ]
    for d, below, above in cases:
        for offset, expected in ((-0.01, below), (0.01, above)):
            # vessel 3 at d from vessel 0; its other nearest neighbour (4) at a neutral 5 km
            q = np.vstack([base, [[d + offset, 0.0], [d + offset, 5000.0]]])
            assert _call(q, np.zeros((5, 2))).mode[3] == expected, (d, offset)


def test_modes_are_recorded_by_the_simulator_and_counted():
    from safeswarm.missions import demo_mission

    m = demo_mission(hours=24.0)
    traj = ss.simulate(
        m, ss.ocean.DoubleGyre(), ss.policies.StraightToTarget(U), ReactiveConnectivity(P), P
    )
    assert traj["mode"].attrs["flag_meanings"] == "go_to_goal maintain achieve"
    met = ss.metrics.evaluate(traj)
    fractions = [met[f"mode_fraction_{n}"] for n in ReactiveConnectivity.modes]
    assert sum(fractions) == pytest.approx(1.0)
    np.testing.assert_allclose(met["mean_weight"], 1.0 - met["mode_fraction_go_to_goal"])


def test_bad_input():
    with pytest.raises(ValueError, match="at least 3"):
        _call([[0.0, 0.0], [1.0, 0.0]], np.zeros((2, 2)))
    with pytest.raises(ValueError, match="increase"):
        RCGains(delta1=3000.0)


def _vectorised_reference(q, u_perf, params, gn, weighting):
    """The module's formulas as whole-fleet numpy operations (the pre-compiled code)."""
    from safeswarm.filters.reactive import _two_nearest

    r2, u_max = params.r_com**2, params.u_max_array(q.shape[0])
    s = np.ones_like(u_max) if weighting == "original" else u_max
    rel = q[:, None, :] - q[_two_nearest(q)]
    dist = np.hypot(rel[..., 0], rel[..., 1])
    g = dist**2 - r2
    coeff = np.where(g <= -(gn.delta3**2), -1.0, np.where(g >= -(gn.delta2**2), 1.0, 0.0))
    unit = np.divide(rel, dist[..., None], out=np.zeros_like(rel), where=dist[..., None] > 0)
    u_pot = -gn.k1 * s[:, None] * np.einsum("nk,nkc->nc", coeff, unit)
    mode = np.where(np.any(g > -(gn.delta1**2), axis=1), ACHIEVE, MAINTAIN)
    mode = np.where(np.all(coeff == 0.0, axis=1), GO_TO_GOAL, mode).astype(np.int8)
    raw = np.where((mode == ACHIEVE)[:, None], u_pot, u_pot + gn.k2 * u_perf)
    norm = np.hypot(raw[:, 0], raw[:, 1])
    scale = np.divide(u_max, norm, out=np.zeros_like(norm), where=norm > 0)
    return np.where((mode == GO_TO_GOAL)[:, None], u_perf, raw * scale[:, None]), mode


def test_compiled_controls_equal_the_vectorised_formulas_bit_for_bit():
    rng = np.random.default_rng(8)
    params = SwarmParams(u_max=0.1)
    rcs = [ReactiveConnectivity(params, weighting=w) for w in ("original", "u_max")]
    modes_seen = set()
    for trial in range(300):
        rc = rcs[trial % 2]
        n = int(rng.integers(3, 40))
        q = rng.uniform(0.0, rng.choice([3e3, 1e4, 3e4]), (n, 2))
        if trial % 7 == 0:
            q[1] = q[0]  # coincident vessels: unit vector 0
        ang = rng.uniform(0, 2 * np.pi, n)
        u_perf = 0.1 * rng.uniform(0, 1, n)[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
        out = rc(Observation(0.0, q), u_perf)
        u, mode = _vectorised_reference(q, u_perf, params, rc.gains, rc.weighting)
        np.testing.assert_array_equal(out.u, u)
        np.testing.assert_array_equal(np.signbit(out.u), np.signbit(u))
        np.testing.assert_array_equal(out.mode, mode)
        modes_seen |= set(mode.tolist())
    assert modes_seen == {GO_TO_GOAL, MAINTAIN, ACHIEVE}
