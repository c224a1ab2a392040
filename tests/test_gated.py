"""The forecast-gated layer: the CBF-QP while the measured forecast error is small."""

import dataclasses

import numpy as np
import pytest
from fleet_cases import P

from safeswarm.filters import Observation
from safeswarm.filters.cbf import CBFQP
from safeswarm.filters.gated import ForecastGated, forecast_error
from safeswarm.filters.lisic import LISIC
from safeswarm.ocean import UniformFlow

DT = 600.0
FLEET = np.array([[0.0, 0.0], [4000.0, 0.0], [0.0, 4500.0], [4200.0, 4100.0], [8300.0, 200.0]])
U_PERF = np.array([[-0.06, 0.0], [0.05, 0.03], [0.0, 0.08], [0.07, 0.0], [0.09, 0.0]])


def test_forecast_error_is_the_rms_of_the_vessels_estimates():
    b = np.array([[0.3, 0.4], [0.0, 0.0], [0.0, -0.1]])
    assert forecast_error(b) == pytest.approx(np.sqrt((0.25 + 0.0 + 0.01) / 3), rel=1e-15)
    assert forecast_error(None) == 0.0


def _fly(truth: UniformFlow, forecast: UniformFlow, filters, steps: int = 8):
    """Step every filter on the same fleet, which moves under the first filter's controls
    in the uniform ``truth``: q_{k+1} = q_k + dt (v + u_k). Returns the outputs per step."""
    q = FLEET.copy()
    for f in filters:
        f.reset(Observation(0.0, q, forecast))
    history = []
    for k in range(steps):
        obs = Observation(k * DT, q, forecast)
        outs = [f(obs, U_PERF) for f in filters]
        history.append(outs)
        q = q + DT * (np.array([truth.u, truth.v]) + outs[0].u)
    return history


def test_a_right_forecast_keeps_the_cbf_in_charge_number_for_number():
    flow = UniformFlow(0.4, -0.2)
    history = _fly(flow, flow, [ForecastGated(P), CBFQP(P)])
    for gated, cbf in history:
        assert gated.info.layer == "cbf"
        assert gated.info.forecast_error < 1e-12
        np.testing.assert_allclose(gated.u, cbf.u, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(gated.status, cbf.status)


def test_a_wrong_forecast_hands_over_to_lisic_once_measured():
    """Forecast wrong by 0.3 m/s everywhere: E_1 = beta 0.3 = 0.15 > 0.05 after the first
    step, so from the second call on the controls are LISIC's (rho 3, full thrust), equal to
    those of a LISIC flown beside it (its edges followed the fleet from the start)."""
    truth, forecast = UniformFlow(0.3, 0.0), UniformFlow(0.0, 0.0)
    lisic = LISIC(dataclasses.replace(P, rho=3.0), thrust="full")
    gated = ForecastGated(P, threshold=0.05, gain=0.5, rho=3.0, thrust="full")
    history = _fly(truth, forecast, [gated, lisic])
    assert history[0][0].info.layer == "cbf"  # nothing measured yet
    for k, (g, ref) in enumerate(history[1:], start=1):
        assert g.info.layer == "lisic"
        assert g.info.forecast_error == pytest.approx(0.3 * (1 - 0.5**k), rel=1e-9)
        np.testing.assert_array_equal(g.u, ref.u)
        np.testing.assert_array_equal(g.weight, ref.weight)


def test_the_gate_refuses_faults_it_does_not_model_and_bad_thresholds():
    f = ForecastGated(P)
    obs = Observation(0.0, FLEET, UniformFlow())
    f.reset(obs)
    links = np.ones((5, 5), bool) & ~np.eye(5, dtype=bool)
    with pytest.raises(ValueError, match="links"):
        f(Observation(0.0, FLEET, UniformFlow(), links=links), U_PERF)
    with pytest.raises(ValueError, match="no forecast"):
        f(Observation(0.0, FLEET), U_PERF)

    class Broken(UniformFlow):
        def velocity(self, t, xy):
            v = super().velocity(t, xy)
            v[2] = np.nan
            return v

    with pytest.raises(
        ValueError, match=r"gated at t=0\.0: vessel 2: the forecast gives the non-finite"
    ):
        f(Observation(0.0, FLEET, Broken()), U_PERF)
    with pytest.raises(ValueError, match="threshold"):
        ForecastGated(P, threshold=-0.1)
