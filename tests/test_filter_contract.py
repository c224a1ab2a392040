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
  a stateless filter works on any size;
- invalid inputs (:func:`bad_inputs`): a NaN, an infinite or a 1000 m/s performance
  control, one just over its own vessel's U_max, a non-finite position, and ``u_perf`` of
  the wrong shape, each for one vessel, right after ``reset`` and after a first step of a
  closed loop. Each call either
  raises ``ValueError`` whose message names that vessel (``"vessel k"``; the shape error
  need name none) or returns an output that keeps the contract above (finite, |u_i| <=
  U_max,i): a filter may project instead of refusing. The registered filters all refuse
  (the rule of :func:`safeswarm.filters.base.check_inputs`). A refused call leaves the
  filter as it was: the loop's later outputs equal those of a loop without the bad calls.
"""

from __future__ import annotations

import re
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


#: The vessel of each contract fleet that the invalid inputs of :func:`bad_inputs` hit
#: (head_on: one of the pair on collision course; stretched: U_max = 0.08 m/s, below the
#: fleet's largest).
BAD_VESSEL = 1


def bad_inputs(
    case: ContractCase, obs: Observation
) -> list[tuple[str, Observation, np.ndarray, int | None]]:
    """Invalid calls at ``obs``: (what, observation, u_perf, the vessel to name or None).

    Vessel k = :data:`BAD_VESSEL` gets a NaN, an infinite and a 1000 m/s control, one at
    U_max,k (1 + 1e-6), and a NaN position; then ``u_perf`` without its last row.
    """
    k = BAD_VESSEL
    u_max = case.params.u_max_array(obs.positions.shape[0])
    calls = []
    for what, row in (
        ("NaN u_perf", [np.nan, 0.0]),
        ("infinite u_perf", [0.0, -np.inf]),
        ("1000 m/s u_perf", [1000.0, 0.0]),
        ("u_perf just over U_max", [0.0, u_max[k] * (1.0 + 1e-6)]),
    ):
        u = case.u_perf.copy()
        u[k] = row
        calls.append((what, obs, u, k))
    q_bad = obs.positions.copy()
    q_bad[k, 1] = np.nan
    calls.append(("NaN position", Observation(obs.t, q_bad, obs.forecast), case.u_perf, k))
    calls.append(("u_perf of shape (N-1, 2)", obs, case.u_perf[:-1], None))
    return calls


def check_bad_inputs(cls: type[SafetyFilter], case: ContractCase, repeat_atol: float) -> None:
    """Each of :func:`bad_inputs` is refused naming the vessel, or answered within the
    contract; the refused calls leave the closed loop's outputs as without them."""
    u_max = case.params.u_max_array(case.positions.shape[0])
    f = build(cls, case.params)
    observations, expected = run_steps(build(cls, case.params), case)
    f.reset(observations[0])
    outputs = []
    for step, obs in enumerate(observations):
        if step < 2:  # right after reset, and after a first (state-changing) call
            for what, bad_obs, u, vessel in bad_inputs(case, obs):
                try:
                    out = f(bad_obs, u)
                except ValueError as err:
                    if vessel is not None:
                        assert re.search(rf"\bvessel {vessel}\b", str(err)), (
                            f"{cls.__name__}, {what}: the error does not name vessel "
                            f"{vessel}: {err}"
                        )
                else:
                    check_output(out, f, u_max)
                    f.reset(observations[0])  # it answered: its state may have moved
                    for earlier in observations[:step]:
                        f(earlier, case.u_perf)
        outputs.append(f(obs, case.u_perf))
    assert_same_outputs(outputs, expected, repeat_atol)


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
        check_bad_inputs(cls, case, repeat_atol)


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


class Echo(SafetyFilter):
    """Applies u_perf as given, unchecked (the passthrough before issue 13)."""

    name = "echo"

    def __call__(self, obs, u_perf):
        n = len(u_perf)
        return FilterOutput(
            u=np.array(u_perf, float), weight=np.zeros(n), status=np.zeros(n, np.int8)
        )


class Projecting(Echo):
    """Projects invalid controls onto |u_i| <= U_max,i (0 for a non-finite one): allowed."""

    name = "projecting"

    def __init__(self, params: SwarmParams) -> None:
        self.params = params

    def __call__(self, obs, u_perf):
        u_max = self.params.u_max_array(len(obs.positions))
        u = np.asarray(u_perf, float)
        if u.shape != (u_max.size, 2):
            raise ValueError(f"u_perf of shape {u.shape}")
        u = np.where(np.isfinite(u), u, 0.0)
        speed = np.hypot(u[:, 0], u[:, 1])
        u = u * np.minimum(1.0, u_max / np.maximum(speed, 1e-300))[:, None]
        return super().__call__(obs, u)


class VagueRefusal(Projecting):
    """Refuses the inputs that :class:`Projecting` would project, without naming a vessel."""

    name = "vague"

    def __call__(self, obs, u_perf):
        out = super().__call__(obs, u_perf)
        if not np.array_equal(out.u, u_perf) or not np.all(np.isfinite(obs.positions)):
            raise ValueError("invalid input")
        return out


@pytest.mark.parametrize("cls", [Echo, VagueRefusal])
def test_the_contract_catches_a_filter_that_takes_invalid_inputs(cls):
    """Passing NaN, inf or over-limit controls on, or refusing them without naming the
    vessel, fails the contract."""
    with pytest.raises(AssertionError):
        check_filter_contract(cls)


def test_the_contract_allows_a_filter_that_projects_invalid_inputs():
    check_filter_contract(Projecting, needs_reset=False)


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
