"""The SafetyFilter contract, checked on every registered filter.

:func:`check_filter_contract` runs the contract on any filter class (registered or not)::

    from test_filter_contract import check_filter_contract
    check_filter_contract(MyFilter)

It builds the filter with :func:`safeswarm.filters.build` (default arguments) and, on each
fleet of :func:`contract_cases` (a head-on pair closing on R_coll, links stretched towards
R_com with per-vessel U_max), drives it through a few closed-loop steps and checks:

- output shapes and types: u (N, 2), weight (N,) finite; status (N,) int8 with values in
  :class:`FilterStatus`; ``info`` None or a :class:`FilterInfo` record;
- |u_i| <= U_max,i (1e-12 relative), with per-vessel U_max too;
- ``mode`` None when the filter names no ``modes``, else integers in range(len(modes));
- determinism: after ``reset`` the same observations give identical outputs;
- ``reset``: for a stateful filter a call on a fleet size it was not reset for raises a
  ``RuntimeError`` that says so (before any reset, and after a reset for another size);
  a stateless filter works on any size.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from safeswarm.config import SwarmParams
from safeswarm.filters import (
    FILTERS,
    FilterArgumentError,
    FilterInfo,
    FilterOutput,
    FilterStatus,
    Observation,
    SafetyFilter,
    SolverInfo,
    build,
)
from safeswarm.ocean import DoubleGyre, UniformFlow
from safeswarm.ocean.base import CurrentField

DT = 600.0  # [s] the control period of the closed-loop steps
STEPS = 3
CENTRE = np.array([100e3, 100e3])  # inside the double gyre's 200 km square

#: What each registered filter does today on a fleet size it was not reset for: True, it
#: raises (it keeps per-fleet state: hysteresis edges, solver structure); False, it works
#: (it keeps no state). A filter missing here may do either, but must do one of them.
NEEDS_RESET: dict[str, bool] = {
    "passthrough": False,
    "reactive": False,
    "lisic": True,
    "cbf": True,
    "mpc": True,
}

#: Largest difference [m/s] allowed between two runs of the same observations after
#: ``reset`` (0: bit for bit). The optimising filters build their solver once per fleet size
#: and ``reset`` keeps it, with its internal state (OSQP's last iterate and factorisation;
#: the MPC's CasADi/OSQP workspace), so a rerun agrees with the first run to rounding only
#: (up to ~7e-16 m/s seen); a fresh instance reproduces it bit for bit.
REPEAT_ATOL: dict[str, float] = {"cbf": 1e-12, "mpc": 1e-12}


@dataclass(frozen=True)
class ContractCase:
    """A fleet for the contract: positions, performance controls, parameters, forecast."""

    name: str
    positions: np.ndarray
    u_perf: np.ndarray
    params: SwarmParams
    forecast: CurrentField


def contract_cases() -> list[ContractCase]:
    """Fleets where the filters act.

    ``head_on``: vessels 0 and 1 300 m apart driving at each other at full thrust (a
    collision within the next step), in a uniform current. ``stretched``: a five-vessel
    chain with hops of 8.6 km (links just inside R_c = 8.5 km .. R_com = 9 km) pulled apart
    at each vessel's own full thrust, U_max,i = (0.1, 0.08, 0.12, 0.1, 0.09) m/s, in the
    double gyre.
    """
    head_on = np.array([[0.0, 0.0], [300.0, 0.0], [0.0, 4000.0], [4000.0, 4000.0]])
    hops = 8600.0 * np.column_stack([np.arange(5.0), 0.1 * (np.arange(5.0) % 2)])
    stretched = hops - hops.mean(axis=0)
    u_max = np.array([0.1, 0.08, 0.12, 0.1, 0.09])
    outward = stretched / np.hypot(stretched[:, 0], stretched[:, 1])[:, None]
    return [
        ContractCase(
            "head_on",
            CENTRE + head_on,
            np.array([[0.1, 0.0], [-0.1, 0.0], [0.0, 0.05], [0.03, -0.04]]),
            SwarmParams(),
            UniformFlow(0.05, -0.02),
        ),
        ContractCase(
            "stretched",
            CENTRE + stretched,
            u_max[:, None] * outward,
            SwarmParams(u_max=u_max),
            DoubleGyre(),
        ),
    ]


def check_output(out: FilterOutput, f: SafetyFilter, u_max: np.ndarray) -> None:
    """The shape, type and bound part of the contract for one output on N = len(u_max)."""
    n = u_max.size
    assert isinstance(out, FilterOutput)
    assert out.u.shape == (n, 2) and np.all(np.isfinite(out.u))
    assert out.weight.shape == (n,) and np.all(np.isfinite(out.weight))
    assert out.status.shape == (n,) and out.status.dtype == np.int8
    assert set(out.status.tolist()) <= {int(s) for s in FilterStatus}
    assert np.all(np.hypot(out.u[:, 0], out.u[:, 1]) <= u_max * (1.0 + 1e-12))
    if not f.modes:
        assert out.mode is None
    else:
        assert out.mode.shape == (n,) and np.issubdtype(out.mode.dtype, np.integer)
        assert np.all((out.mode >= 0) & (out.mode < len(f.modes)))
    assert out.info is None or isinstance(out.info, FilterInfo)


def run_steps(f: SafetyFilter, case: ContractCase) -> tuple[list[Observation], list[FilterOutput]]:
    """Reset at the case's start and close the loop for STEPS steps, q += dt (v^ + u)."""
    q = case.positions.copy()
    observations, outputs = [], []
    f.reset(Observation(0.0, q, case.forecast))
    for k in range(STEPS):
        obs = Observation(k * DT, q, case.forecast)
        out = f(obs, case.u_perf)
        observations.append(obs)
        outputs.append(out)
        q = q + DT * (case.forecast.velocity(obs.t, q) + out.u)
    return observations, outputs


def replay_steps(
    f: SafetyFilter, case: ContractCase, observations: list[Observation]
) -> list[FilterOutput]:
    """Reset at the first observation and feed the given observations again."""
    f.reset(observations[0])
    return [f(obs, case.u_perf) for obs in observations]


def assert_same_outputs(a: list[FilterOutput], b: list[FilterOutput], atol: float) -> None:
    """Controls and weights equal to ``atol`` (0: bit for bit), statuses and modes exactly."""
    for x, y in zip(a, b, strict=True):
        if atol == 0.0:
            np.testing.assert_array_equal(x.u, y.u)
            np.testing.assert_array_equal(x.weight, y.weight)
        else:
            np.testing.assert_allclose(x.u, y.u, rtol=0, atol=atol)
            np.testing.assert_allclose(x.weight, y.weight, rtol=0, atol=atol)
        np.testing.assert_array_equal(x.status, y.status)
        np.testing.assert_array_equal(x.mode, y.mode)


def check_reset_rule(cls: type[SafetyFilter], case: ContractCase, needs_reset: bool | None):
    """A call on a fleet size the filter was not reset for raises (stateful) or works."""
    params = SwarmParams()  # scalar U_max: any fleet size
    bigger = np.vstack([case.positions, case.positions[-1] + [3000.0, 3000.0]])
    u_bigger = np.vstack([0.5 * case.u_perf, [[0.0, 0.0]]])  # |u_perf| <= 0.06 m/s
    u_max = params.u_max_array(bigger.shape[0])
    for resets in ([], [Observation(0.0, case.positions, case.forecast)]):
        f = build(cls, params)
        for obs in resets:
            f.reset(obs)
        try:
            out = f(Observation(0.0, bigger, case.forecast), u_bigger)
        except RuntimeError as err:
            assert needs_reset in (True, None), f"{cls.__name__} needs no reset, yet: {err}"
            assert "reset" in str(err)
        else:
            assert needs_reset in (False, None), f"{cls.__name__}: no error without reset"
            check_output(out, f, u_max)
        f.reset(Observation(0.0, bigger, case.forecast))  # reset for this size: it works
        check_output(f(Observation(0.0, bigger, case.forecast), u_bigger), f, u_max)


def check_filter_contract(
    cls: type[SafetyFilter], needs_reset: bool | None = None, repeat_atol: float = 0.0
) -> None:
    """Run the SafetyFilter contract (see the module notes) on ``cls`` built with defaults.

    Parameters
    ----------
    cls : SafetyFilter subclass
        Built with :func:`safeswarm.filters.build` and the case's parameters.
    needs_reset : bool or None
        True: a call on a fleet size it was not reset for must raise ``RuntimeError``;
        False: it must work; None: either.
    repeat_atol : float
        Allowed difference [m/s] of a rerun after ``reset`` (0: bit for bit).
    """
    for case in contract_cases():
        f = build(cls, case.params)
        u_max = case.params.u_max_array(case.positions.shape[0])
        observations, first = run_steps(f, case)
        for out in first:
            check_output(out, f, u_max)
        assert_same_outputs(first, replay_steps(f, case, observations), repeat_atol)
        check_reset_rule(cls, case, needs_reset)


@pytest.mark.parametrize("name", sorted(FILTERS))
def test_every_registered_filter_keeps_the_contract(name):
    check_filter_contract(
        FILTERS[name], needs_reset=NEEDS_RESET.get(name), repeat_atol=REPEAT_ATOL.get(name, 0.0)
    )


@pytest.mark.parametrize("name", ["reactive", "lisic", "cbf", "mpc"])
def test_the_contract_fleets_make_the_filters_act(name):
    """The cases are not trivial: every filter but the passthrough intervenes, and the
    optimising ones solve (no inactive-step shortcut) on both fleets."""
    for case in contract_cases():
        _, outputs = run_steps(build(name, case.params), case)
        assert max(float(out.weight.max()) for out in outputs) > 0.1, case.name
        if isinstance(outputs[0].info, SolverInfo):
            assert not any(out.info.skipped for out in outputs), case.name


def test_the_contract_catches_a_filter_that_breaks_it():
    """A filter that ignores the speed bound fails the contract."""

    class TooFast(SafetyFilter):
        name = "too_fast"

        def __call__(self, obs, u_perf):
            n = u_perf.shape[0]
            return FilterOutput(u=2.0 * u_perf, weight=np.zeros(n), status=np.zeros(n, np.int8))

    with pytest.raises(AssertionError):
        check_filter_contract(TooFast)


def test_build_passes_params_only_to_constructors_that_take_them():
    params = SwarmParams(rho=0.5)
    cbf = build("cbf", params, gamma=0.25)
    assert isinstance(cbf, FILTERS["cbf"]) and cbf.params is params and cbf.gamma == 0.25
    assert build(FILTERS["lisic"], params).params is params
    assert type(build("passthrough", params)) is FILTERS["passthrough"]


def test_build_names_the_filter_when_it_cannot_build_it():
    with pytest.raises(ValueError, match=r"unknown filter 'nope'; known: \['cbf', 'lisic'"):
        build("nope", SwarmParams())
    with pytest.raises(FilterArgumentError, match=r"lisic \(LISIC\).*'gama'"):
        build("lisic", SwarmParams(), gama=1.0)
    assert issubclass(FilterArgumentError, TypeError)
    with pytest.raises(ValueError, match="gamma"):
        build("cbf", SwarmParams(), gamma=0.0)


@pytest.mark.parametrize("name", ["cbf", "mpc"])
@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("dt", 0.0),
        ("collision_margin", -1.0),
        ("connectivity_margin", -1.0),
        ("connectivity_margin", 8800.0),  # R_c would not exceed r_c = 200 m
        ("slack_weight", 0.0),
        ("polygon_sides", 6),
    ],
)
def test_the_optimising_filters_name_a_bad_shared_option(name, option, value):
    with pytest.raises(ValueError, match=option):
        build(name, SwarmParams(), **{option: value})


@pytest.mark.parametrize("name", ["cbf", "mpc"])
def test_the_predictive_filters_need_a_forecast(name):
    case = contract_cases()[0]
    f = build(name, case.params)
    f.reset(Observation(0.0, case.positions, case.forecast))
    with pytest.raises(ValueError, match="forecast"):
        f(Observation(0.0, case.positions), case.u_perf)
