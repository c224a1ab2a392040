"""Issue 13: the safety filters' inputs are checked, and the optimising filters' fallback is
bounded.

The rule (:func:`safeswarm.filters.base.check_inputs`, called first by every registered
filter): finite positions, ``u_perf`` of shape (N, 2), finite, with |u_perf,i| <= U_max,i
(1 + 1e-9) + 1e-15 (the simulator's rule for a policy's controls); anything else is a
``ValueError`` that names the first offending vessel and why. When the CBF or MPC solver
fails, the fallback's control is clipped to |u_i| <= U_max,i (status still failed); a
fallback control that cannot be clipped (non-finite, wrong shape) is a ``RuntimeError``.
The contract test (tests/test_filter_contract.py) holds every registered filter to the rule
on its two fleets; here are the exact texts, the tolerance and the fallbacks.
"""

import re

import numpy as np
import pytest
from fleet_cases import STILL, FailingConic, FixedFallback, NonFiniteAt, P, reset_filter

from safeswarm.config import SwarmParams
from safeswarm.filters import (
    FILTERS,
    LISIC,
    FilterStatus,
    MPCFilter,
    Observation,
    Passthrough,
    build,
)
from safeswarm.filters.base import THRUST_TOL, check_inputs
from safeswarm.filters.cbf import CBFQP
from safeswarm.ocean import UniformFlow
from safeswarm.sim import _check_controls

#: Four vessels, 0 and 1 300 m apart head-on (the optimising filters must solve).
FLEET = np.array([[0.0, 0.0], [300.0, 0.0], [0.0, 4000.0], [4000.0, 4000.0]])
U = np.array([[0.1, 0.0], [-0.1, 0.0], [0.0, 0.05], [0.03, -0.04]])
OBS = Observation(600.0, FLEET, UniformFlow(0.05, -0.02))


def with_row(u: np.ndarray, i: int, row) -> np.ndarray:
    out = np.array(u, float)
    out[i] = row
    return out


# ---- the rule --------------------------------------------------------------------------
def test_valid_inputs_come_back_as_they_are():
    q, u = check_inputs(OBS, U, P.u_max, "f")
    assert q is FLEET and u is U  # float64 arrays: no copy, the filters read the same data
    q, u = check_inputs(Observation(0.0, FLEET.tolist()), U.tolist(), None)
    np.testing.assert_array_equal(q, FLEET)
    np.testing.assert_array_equal(u, U)


@pytest.mark.parametrize(
    ("obs", "u_perf", "message"),
    [
        (OBS, with_row(U, 2, [np.nan, 0.05]), "vessel 2: non-finite u_perf [nan, 0.05]"),
        (OBS, with_row(U, 3, [0.0, -np.inf]), "vessel 3: non-finite u_perf [0.0, -inf]"),
        (
            OBS,
            with_row(U, 2, [1000.0, 0.0]),
            "vessel 2: |u_perf| = 1000 m/s exceeds U_max = 0.1 m/s (the performance "
            "controls must respect the thrust bound)",
        ),
        (
            OBS,
            U[:3],
            "u_perf of shape (3, 2), expected (4, 2) for the 4 vessels of the observation",
        ),
        (
            OBS,
            U.ravel(),
            "u_perf of shape (8,), expected (4, 2) for the 4 vessels of the observation",
        ),
        (
            Observation(600.0, with_row(FLEET, 1, [np.inf, 0.0])),
            U,
            "vessel 1: non-finite position [inf, 0.0]",
        ),
        (Observation(600.0, FLEET.ravel()), U, "positions of shape (8,), expected (N, 2)"),
    ],
    ids=["nan", "inf", "1000 m/s", "rows", "flat", "position", "flat positions"],
)
def test_each_refusal_names_the_vessel_and_why(obs, u_perf, message):
    with pytest.raises(ValueError, match=re.escape(f"lisic at t=600.0: {message}")) as err:
        check_inputs(obs, u_perf, P.u_max, "lisic")
    assert str(err.value) == f"lisic at t=600.0: {message}"


def test_the_first_bad_vessel_is_named_and_positions_come_first():
    u = with_row(with_row(U, 1, [np.nan, 0.0]), 3, [np.nan, 0.0])
    with pytest.raises(ValueError, match=r": vessel 1: non-finite u_perf"):
        check_inputs(OBS, u, P.u_max)
    q = with_row(FLEET, 2, [np.nan, 0.0])
    with pytest.raises(ValueError, match=r": vessel 2: non-finite position"):
        check_inputs(Observation(0.0, q), u, P.u_max)


def test_per_vessel_bounds_name_the_vessel_over_its_own():
    u_max = np.array([0.1, 0.08, 0.12, 0.1])
    slow = 0.5 * U
    u = with_row(slow, 1, [0.0, 0.09])  # under the fleet's largest U_max, over its own
    with pytest.raises(ValueError, match=r"vessel 1: \|u_perf\| = 0\.09 m/s exceeds U_max = 0\.08"):
        check_inputs(OBS, u, u_max)
    check_inputs(OBS, with_row(slow, 2, [0.0, 0.12]), u_max)
    with pytest.raises(ValueError, match=r"U_max has 3 entries but the fleet has 4"):
        check_inputs(OBS, slow, u_max[:3])


def test_without_a_bound_only_shape_and_finiteness_are_checked():
    check_inputs(OBS, with_row(U, 2, [1000.0, 0.0]), None)
    with pytest.raises(ValueError, match="vessel 2: non-finite"):
        check_inputs(OBS, with_row(U, 2, [np.nan, 0.0]), None)


@pytest.mark.parametrize(
    ("u_max", "speed", "refused"),
    [
        (0.1, 0.1, False),
        (0.1, 0.1 * (1.0 + 0.5 * THRUST_TOL), False),
        (0.1, 0.1 * (1.0 + 2.0 * THRUST_TOL), True),
        (0.1, 1000.0, True),
        (0.0, 0.5e-15, False),
        (0.0, 2e-15, True),
    ],
)
def test_the_bound_is_the_simulators(u_max, speed, refused):
    """check_inputs refuses exactly the controls that the simulator refuses from a policy:
    |u_i| > U_max,i (1 + 1e-9) + 1e-15."""
    u = np.array([[0.0, 0.0], [speed * np.cos(0.3), speed * np.sin(0.3)]])
    obs = Observation(0.0, np.array([[0.0, 0.0], [1e3, 0.0]]))
    if refused:
        with pytest.raises(ValueError, match="vessel 1"):
            _check_controls("policy", u, 2, np.full(2, u_max), 0.0)
        with pytest.raises(ValueError, match="vessel 1: "):
            check_inputs(obs, u, u_max)
    else:
        _check_controls("policy", u, 2, np.full(2, u_max), 0.0)
        check_inputs(obs, u, u_max)


# ---- every registered filter -----------------------------------------------------------
@pytest.mark.parametrize("name", sorted(FILTERS))
@pytest.mark.parametrize(
    ("row", "message"),
    [
        ([np.nan, 0.05], "vessel 2: non-finite u_perf [nan, 0.05]"),
        ([np.inf, 0.05], "vessel 2: non-finite u_perf [inf, 0.05]"),
        (
            [1000.0, 0.0],
            "vessel 2: |u_perf| = 1000 m/s exceeds U_max = 0.1 m/s (the performance "
            "controls must respect the thrust bound)",
        ),
    ],
    ids=["nan", "inf", "1000 m/s"],
)
def test_every_filter_refuses_with_the_same_text(name, row, message):
    f = build(name, P)
    f.reset(OBS)
    with pytest.raises(ValueError) as err:
        f(OBS, with_row(U, 2, row))
    assert str(err.value) == f"{name} at t=600.0: {message}"


@pytest.mark.parametrize("name", sorted(FILTERS))
def test_every_filter_refuses_a_non_finite_position(name):
    f = build(name, P)
    f.reset(OBS)
    q = with_row(FLEET, 3, [0.0, np.nan])
    with pytest.raises(ValueError) as err:
        f(Observation(600.0, q, OBS.forecast), U)
    assert str(err.value) == f"{name} at t=600.0: vessel 3: non-finite position [0.0, nan]"


def test_the_passthrough_checks_the_bound_of_its_parameters():
    """build passes the study's params (per-vessel U_max here); a fleet with a larger bound
    passes its own, and a finite u_perf within the bound comes back as given."""
    f = build("passthrough", SwarmParams(u_max=np.array([0.1, 0.08, 0.12, 0.1])))
    assert isinstance(f, Passthrough) and f.params is not None
    with pytest.raises(ValueError, match=r"vessel 1: \|u_perf\| = 0\.09 m/s exceeds U_max = 0\.08"):
        f(OBS, with_row(U, 1, [0.09, 0.0]))
    fast = with_row(U, 1, [0.5, 0.0])
    np.testing.assert_array_equal(Passthrough(SwarmParams(u_max=0.5))(OBS, fast).u, fast)
    np.testing.assert_array_equal(Passthrough()(OBS, U).u, U)
    with pytest.raises(ValueError, match=r"passthrough at t=600\.0: vessel 0: non-finite"):
        Passthrough()(OBS, with_row(U, 0, [np.nan, 0.0]))


def test_the_passthrough_without_parameters_refuses_u_perf_over_the_fleet_default():
    """Passthrough() bounds u_perf by SwarmParams()'s U_max = 0.1 m/s, with the text of
    every other layer (it used to return 1000 m/s unchanged)."""
    assert Passthrough().params == SwarmParams()
    with pytest.raises(ValueError) as err:
        Passthrough()(OBS, with_row(U, 2, [1000.0, 0.0]))
    assert str(err.value) == (
        "passthrough at t=600.0: vessel 2: |u_perf| = 1000 m/s exceeds U_max = 0.1 m/s (the "
        "performance controls must respect the thrust bound)"
    )
    with pytest.raises(ValueError, match=r"vessel 1: \|u_perf\| = 0\.11 m/s exceeds U_max = 0\.1 "):
        Passthrough()(OBS, with_row(U, 1, [0.0, 0.11]))


# ---- the predictive filters' forecast --------------------------------------------------
@pytest.mark.parametrize("cls", [CBFQP, MPCFilter])
def test_a_non_finite_forecast_current_is_refused_naming_the_vessel(cls):
    """A NaN current switched every barrier row of the vessel off (CBF: no constraint, no
    failure reported) or broke the solver (MPC)."""
    field = NonFiniteAt(UniformFlow(0.05, -0.02), vessel=1)
    f, obs = reset_filter(cls, FLEET, field=field, t=600.0)
    with pytest.raises(
        ValueError, match=r"at t=600\.0: vessel 1: the forecast gives the non-finite"
    ):
        f(obs, U)


# ---- the fallback of the optimising filters --------------------------------------------
def failing_filter(cls, fallback):
    """``cls`` reset on FLEET whose solver fails at the next call (OSQP: one iteration;
    MPC: a conic that always fails)."""
    if cls is CBFQP:
        f, obs = reset_filter(cls, FLEET, max_iter=1, fallback=fallback)
    else:
        f, obs = reset_filter(cls, FLEET, fallback=fallback)
        f._conic = FailingConic()
    return f, obs


OVER = np.array([[620.0, 0.0], [0.0, -3.0], [0.3, 0.4], [0.06, 0.08]])  # |u| 620, 3, 0.5, 0.1


@pytest.mark.parametrize("cls", [CBFQP, MPCFilter])
def test_an_overshooting_fallback_is_clipped_to_the_bound(cls):
    f, obs = failing_filter(cls, FixedFallback(OVER))
    out = f(obs, U)
    assert np.all(out.status == FilterStatus.FAILED) and out.info.fallback == "fixed"
    speed = np.hypot(out.u[:, 0], out.u[:, 1])
    np.testing.assert_allclose(speed, P.u_max, rtol=1e-15)  # every one at or over the bound
    assert np.all(speed <= P.u_max * (1.0 + 1e-15))
    np.testing.assert_allclose(out.u / speed[:, None], OVER / np.hypot(*OVER.T)[:, None])
    np.testing.assert_array_equal(out.weight, 1.0)


@pytest.mark.parametrize("cls", [CBFQP, MPCFilter])
def test_a_fallback_inside_the_bound_is_applied_as_it_is(cls):
    f, obs = failing_filter(cls, None)
    out = f(obs, U)
    assert np.all(out.status == FilterStatus.FAILED) and out.info.fallback == "lisic"
    lisic = LISIC(P)
    lisic.reset(obs)
    np.testing.assert_array_equal(out.u, lisic(obs, U).u)


def test_the_shifted_plan_stays_inside_the_bound():
    """The MPC's first fallback, its shifted previous plan, was clipped already; it still
    is, and the status is failed."""
    f, obs = reset_filter(MPCFilter, FLEET, fallback=FixedFallback(OVER))
    good = f(obs, U)
    f._conic = FailingConic()
    out = f(Observation(600.0, FLEET, STILL), U)
    assert out.info.fallback == "shifted previous plan"
    assert np.all(out.status == FilterStatus.FAILED)
    np.testing.assert_array_equal(out.u, good.info.plan[1])
    assert np.all(np.hypot(out.u[:, 0], out.u[:, 1]) <= P.u_max * (1.0 + 1e-15))


@pytest.mark.parametrize("cls", [CBFQP, MPCFilter])
def test_a_fallback_that_cannot_be_clipped_is_an_error(cls):
    f, obs = failing_filter(cls, FixedFallback(with_row(U, 2, [np.nan, 0.0])))
    with pytest.raises(RuntimeError) as err:
        f(obs, U)
    text = str(err.value)
    assert text.startswith(f"{f.name} at t=0.0: the solver failed (")
    assert text.endswith(
        ") and the fallback fixed returned the non-finite control [nan, 0.0] for vessel 2"
    )
    f, obs = failing_filter(cls, FixedFallback(U[:3]))
    with pytest.raises(
        RuntimeError, match=r"fallback fixed returned controls of shape \(3, 2\), expected \(4, 2\)"
    ):
        f(obs, U)
