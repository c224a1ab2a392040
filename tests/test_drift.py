"""The drift observer (forecast correction) of the optimising filters."""

import numpy as np
import pytest
from fleet_cases import STILL, P

from safeswarm.filters import Observation
from safeswarm.filters.cbf import CBFQP
from safeswarm.filters.drift import DriftObserver
from safeswarm.filters.mpc import MPCFilter
from safeswarm.ocean import UniformFlow

DT = 600.0


class Apart:
    """Eastward ``speed`` for x > 0, westward for x < 0: a pair across x = 0 is pulled apart
    at 2 ``speed``, and each vessel's current is constant along its path."""

    domain = UniformFlow().domain

    def __init__(self, speed: float) -> None:
        self.speed = speed

    def velocity(self, t, xy):
        return np.column_stack([self.speed * np.sign(xy[:, 0]), np.zeros(len(xy))])

    def is_land(self, xy):
        return np.zeros(len(xy), bool)


class Offset:
    """A forecast plus fixed per-vessel offsets (N, 2): what the observer should predict."""

    domain = UniformFlow().domain

    def __init__(self, base, offsets: np.ndarray) -> None:
        self.base, self.offsets = base, offsets

    def velocity(self, t, xy):
        return self.base.velocity(t, xy) + self.offsets

    def is_land(self, xy):
        return np.zeros(len(xy), bool)


def test_observer_learns_a_constant_error_geometrically():
    rng = np.random.default_rng(3)
    truth, forecast = np.array([0.3, -0.1]), np.array([0.1, 0.05])
    q = rng.uniform(-5e3, 5e3, (4, 2))
    beta = 0.4
    obs = DriftObserver(beta)
    for k in range(6):
        obs.observe(k * DT, q, np.tile(forecast, (4, 1)))
        if k == 0:
            assert obs.bias is None  # no step seen yet
        else:
            # b_k = (1 - (1 - beta)^k) (v - v^) for a constant error from b_0 = 0
            expected = (1 - (1 - beta) ** k) * (truth - forecast)
            np.testing.assert_allclose(obs.bias, np.tile(expected, (4, 1)), atol=1e-12)
        u = rng.uniform(-0.07, 0.07, (4, 2))
        obs.applied(u)
        q = q + DT * (truth + u)


def test_observer_needs_a_control_and_time_between_observations():
    obs = DriftObserver(1.0)
    q = np.zeros((2, 2))
    obs.observe(0.0, q, np.zeros((2, 2)))
    obs.observe(DT, q + 5.0, np.zeros((2, 2)))  # no control given in between
    assert obs.bias is None
    obs.applied(np.zeros((2, 2)))
    obs.observe(DT, q + 9.0, np.zeros((2, 2)))  # time did not move on
    assert obs.bias is None
    obs.applied(np.zeros((2, 2)))
    obs.observe(2 * DT, q + 9.0 + DT * 0.2, np.zeros((2, 2)))
    np.testing.assert_allclose(obs.bias, np.full((2, 2), 0.2), atol=1e-12)
    obs.applied(np.zeros((2, 2)))
    obs.observe(3 * DT, np.zeros((3, 2)), np.zeros((3, 2)))  # another fleet: start afresh
    assert obs.bias is None
    with pytest.raises(ValueError, match="drift gain"):
        DriftObserver(0.0)
    with pytest.raises(ValueError, match="drift gain"):
        DriftObserver(1.5)


def test_cbf_predicts_with_the_forecast_plus_the_measured_error():
    """After one step the corrected filter's rows are those of a plain filter whose forecast
    is v^ + b, b computed by hand from the positions; before it, those of the plain one."""
    truth = Apart(0.07)
    q0 = np.array([[-4000.0, 0.0], [4100.0, 300.0], [300.0, 8000.0]])
    u_perf = np.array([[-0.05, 0.0], [0.05, 0.02], [0.0, 0.06]])
    f = CBFQP(P, dt=DT, drift_gain=1.0)
    plain = CBFQP(P, dt=DT)
    obs0 = Observation(0.0, q0, STILL)
    f.reset(obs0)
    plain.reset(obs0)
    np.testing.assert_array_equal(f.rows(obs0)[1], plain.rows(obs0)[1])
    u0 = f(obs0, u_perf).u
    q1 = q0 + DT * (truth.velocity(0.0, q0) + u0)
    obs1 = Observation(DT, q1, STILL)
    f(obs1, u_perf)  # takes in the step: b = (q1 - q0) / dt - u0 - v^(q0)
    b = (q1 - q0) / DT - u0
    np.testing.assert_allclose(b, truth.velocity(0.0, q0), atol=1e-12)
    rows, lower = f.rows(obs1)
    ref = CBFQP(P, dt=DT)
    ref_obs = Observation(DT, q1, Offset(STILL, b))
    ref.reset(ref_obs)
    ref_rows, ref_lower = ref.rows(ref_obs)
    np.testing.assert_allclose(rows, ref_rows, atol=1e-12)
    np.testing.assert_allclose(lower, ref_lower, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("cls", [CBFQP, MPCFilter])
def test_correction_keeps_a_link_the_wrong_forecast_loses(cls):
    """Two vessels pulled apart at 0.18 m/s (< 2 U_max) while the forecast says still water,
    the link protected at R_c = R_com - 100 m: the plain filter lets the pair drift past
    R_com and loses it, the corrected one holds it within R_c (to solver tolerance) once it
    has measured the drift."""

    def farthest(filt) -> float:
        truth = Apart(0.09)
        q = np.array([[-4000.0, 0.0], [4000.0, 0.0]])
        u_perf = np.zeros((2, 2))
        obs = Observation(0.0, q, STILL)
        filt.reset(obs)
        worst = 0.0
        for k in range(60):
            obs = Observation(k * DT, q, STILL)
            u = filt(obs, u_perf).u
            q = q + DT * (truth.velocity(k * DT, q) + u)
            worst = max(worst, float(np.linalg.norm(q[0] - q[1])))
        return worst

    margin = 100.0
    plain = farthest(cls(P, dt=DT, connectivity_margin=margin))
    corrected = farthest(cls(P, dt=DT, connectivity_margin=margin, drift_gain=1.0))
    assert plain > P.r_com
    assert corrected <= P.r_com - margin + 1.0
