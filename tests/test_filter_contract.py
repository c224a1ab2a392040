"""The SafetyFilter contract (:mod:`safeswarm.filters.contract`), checked on every
registered filter, on the example cvxpy CBF and on a class outside the registry.

The checker lives in the package so that a user runs it on a class of their own::

    from safeswarm.filters.contract import check_filter_contract
    check_filter_contract(MyFilter)            # or check_filter_contract("mypkg:MyFilter")

This file holds what the registered filters do beyond the contract's choices (which of them
keep per-fleet state, how exactly a rerun repeats) and checks that the contract catches the
filters that break it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from safeswarm.config import SwarmParams
from safeswarm.filters import (
    FILTERS,
    FilterArgumentError,
    FilterOutput,
    Observation,
    SafetyFilter,
    SolverInfo,
    build,
)
from safeswarm.filters.contract import check_filter_contract, contract_cases, run_steps

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

#: What each registered filter does today on a fleet size it was not reset for: True, it
#: raises (it keeps per-fleet state: hysteresis edges, solver structure); False, it works
#: (it keeps no state). A filter missing here may do either, but must do one of them.
NEEDS_RESET: dict[str, bool] = {
    "passthrough": False,
    "reactive": False,
    "lisic": True,
    "cbf": True,
    "dcbf": False,
    "mpc": True,
    "gated": True,
}

#: Largest difference [m/s] allowed between two runs of the same observations after
#: ``reset`` (0: bit for bit). The optimising filters build their solver once per fleet size
#: and ``reset`` keeps it, with its internal state (OSQP's last iterate and factorisation;
#: the MPC's CasADi/OSQP workspace), so a rerun agrees with the first run to rounding only
#: (up to ~7e-16 m/s seen); a fresh instance reproduces it bit for bit. The decentralised
#: ``dcbf`` sets each vessel's QP up afresh every step, so it reruns bit for bit (0.0).
REPEAT_ATOL: dict[str, float] = {"cbf": 1e-12, "dcbf": 0.0, "mpc": 1e-12, "gated": 1e-12}


@pytest.mark.parametrize("name", sorted(FILTERS))
def test_every_registered_filter_keeps_the_contract(name):
    check_filter_contract(
        FILTERS[name], needs_reset=NEEDS_RESET.get(name), repeat_atol=REPEAT_ATOL.get(name, 0.0)
    )


@pytest.mark.parametrize("name", ["reactive", "lisic", "cbf", "dcbf", "mpc"])
def test_the_contract_fleets_make_the_filters_act(name):
    """The cases are not trivial: every filter but the passthrough intervenes, and the
    optimising ones solve (no inactive-step shortcut) on both fleets."""
    for case in contract_cases():
        _, outputs = run_steps(build(name, case.params), case)
        assert max(float(out.weight.max()) for out in outputs) > 0.1, case.name
        if isinstance(outputs[0].info, SolverInfo):
            assert not any(out.info.skipped for out in outputs), case.name


def test_the_contract_catches_a_filter_that_breaks_it():
    """A filter that ignores the speed bound fails the contract, and the message says so."""

    class TooFast(SafetyFilter):
        name = "too_fast"

        def __call__(self, obs, u_perf):
            n = u_perf.shape[0]
            return FilterOutput(u=2.0 * u_perf, weight=np.zeros(n), status=np.zeros(n, np.int8))

    with pytest.raises(AssertionError, match=r"too_fast \(TooFast\), fleet head_on, step 0: "
                       r"vessel 0: \|u\| = 0.2 m/s exceeds U_max = 0.1 m/s"):  # fmt: skip
        check_filter_contract(TooFast)


USER_MODULE = """
import numpy as np
from safeswarm.config import SwarmParams
from safeswarm.filters import FilterOutput, FilterStatus, SafetyFilter, check_inputs


class Damped(SafetyFilter):
    name = "damped"

    def __init__(self, params: SwarmParams, factor: float = 0.5) -> None:
        self.params, self.factor = params, factor

    def __call__(self, obs, u_perf):
        q, u = check_inputs(obs, u_perf, self.params.u_max, self.name)
        n = len(q)
        return FilterOutput(u=self.factor * u, weight=np.full(n, 1.0 - self.factor),
                            status=np.full(n, FilterStatus.OK, np.int8))
"""


def test_the_contract_runs_on_a_user_class_outside_the_registry(tmp_path, monkeypatch):
    (tmp_path / "user_layers.py").write_text(USER_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    line = check_filter_contract("user_layers:Damped", needs_reset=False)
    assert line.startswith("filter damped (Damped) keeps the SafetyFilter contract on the fleets")
    from user_layers import Damped

    assert "damped" not in FILTERS
    check_filter_contract(Damped)
    with pytest.raises(AssertionError, match=r"damped \(Damped\).*no RuntimeError"):
        check_filter_contract(Damped, needs_reset=True)


def test_the_example_cvxpy_cbf_keeps_the_contract(monkeypatch):
    pytest.importorskip("cvxpy")
    monkeypatch.syspath_prepend(str(EXAMPLES))
    # a rerun agrees to rounding (~1e-17 m/s seen): cvxpy's cached compilation is reused
    check_filter_contract("cbf_cvxpy:CvxpyCBF", needs_reset=True, repeat_atol=1e-12)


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
    known = r"unknown filter 'nope'; known: \['cbf', 'dcbf', 'gated', 'lisic'"
    with pytest.raises(ValueError, match=known):
        build("nope", SwarmParams())
    with pytest.raises(FilterArgumentError, match=r"lisic \(LISIC\).*'gama'"):
        build("lisic", SwarmParams(), gama=1.0)
    assert issubclass(FilterArgumentError, TypeError)
    with pytest.raises(ValueError, match="gamma"):
        build("cbf", SwarmParams(), gamma=0.0)


@pytest.mark.parametrize("name", ["cbf", "dcbf", "mpc"])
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


@pytest.mark.parametrize("name", ["cbf", "dcbf", "mpc"])
def test_the_predictive_filters_need_a_forecast(name):
    case = contract_cases()[0]
    f = build(name, case.params)
    f.reset(Observation(0.0, case.positions, case.forecast))
    with pytest.raises(ValueError, match="forecast"):
        f(Observation(0.0, case.positions), case.u_perf)
