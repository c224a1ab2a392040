r"""The SafetyFilter contract, as a check that runs on any filter class (registered or not).

Run it on a class of your own before a study uses it::

    python -c "from safeswarm.filters.contract import check_filter_contract; \
    from mypkg import MyLayer; print(check_filter_contract(MyLayer))"

which prints one line naming what passed,

or in a test suite, ``def test_my_layer(): check_filter_contract(MyLayer)`` (pytest, or any
runner: a broken contract raises ``AssertionError`` with a message naming the filter, the
fleet and what broke). An import path works too: ``check_filter_contract("mypkg:MyLayer")``.
Every registered filter passes it (``tests/test_filter_contract.py``): bit for bit, except the
optimising ones (``cbf``, ``mpc``, ``gated``), whose solver keeps its last iterate through
``reset`` and so reruns to rounding only; they pass with ``repeat_atol=1e-12``, and a layer of
your own built on OSQP will need the same.

:func:`check_filter_contract` builds the filter with :func:`safeswarm.filters.build`
(default arguments) and, on each fleet of :func:`contract_cases` (a head-on pair closing on
R_coll, links stretched towards R_com with per-vessel U_max), drives it through a few
closed-loop steps and checks:

- output shapes and types: u (N, 2), weight (N,) finite; status (N,) int8 with values in
  :class:`FilterStatus`; ``info`` None or a :class:`FilterInfo` record;
- |u_i| <= U_max,i (1e-12 relative), with per-vessel U_max too;
- ``mode`` None when the filter names no ``modes``, else integers in range(len(modes));
- determinism: after ``reset`` the same observations give identical outputs (to
  ``repeat_atol``);
- ``reset``: for a stateful filter a call on a fleet size it was not reset for raises a
  ``RuntimeError`` that says so (before any reset, and after a reset for another size);
  a stateless filter works on any size;
- invalid inputs (:func:`bad_inputs`): a NaN, an infinite or a 1000 m/s performance
  control, one just over its own vessel's U_max, a non-finite position, and ``u_perf`` of
  the wrong shape, each for one vessel, right after ``reset`` and after a first step of a
  closed loop. Each call either raises ``ValueError`` whose message names that vessel
  (``"vessel k"``; the shape error need name none) or returns an output that keeps the
  contract above (finite, |u_i| <= U_max,i): a filter may project instead of refusing.
  The registered filters all refuse (the rule of
  :func:`safeswarm.filters.base.check_inputs`). A refused call leaves the filter as it
  was: the loop's later outputs equal those of a loop without the bad calls.

The checks raise ``AssertionError`` themselves (not with ``assert``, which ``python -O``
drops); the module needs numpy only, not pytest.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from safeswarm.config import SwarmParams
from safeswarm.filters.base import (
    FilterInfo,
    FilterOutput,
    FilterStatus,
    Observation,
    SafetyFilter,
)
from safeswarm.filters.registry import FilterFactory, build, resolve
from safeswarm.ocean import DoubleGyre, UniformFlow
from safeswarm.ocean.base import CurrentField

__all__ = [
    "BAD_VESSEL",
    "DT",
    "STEPS",
    "ContractCase",
    "assert_same_outputs",
    "bad_inputs",
    "check_filter_contract",
    "check_output",
    "contract_cases",
    "run_steps",
]

DT = 600.0  # [s] the control period of the closed-loop steps
STEPS = 3
CENTRE = np.array([100e3, 100e3])  # inside the double gyre's 200 km square

#: The vessel of each contract fleet that the invalid inputs of :func:`bad_inputs` hit
#: (head_on: one of the pair on collision course; stretched: U_max = 0.08 m/s, below the
#: fleet's largest).
BAD_VESSEL = 1


def _require(condition: bool, message: str) -> None:
    """``AssertionError(message)`` unless ``condition``."""
    if not condition:
        raise AssertionError(message)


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


def check_output(out: FilterOutput, f: SafetyFilter, u_max: np.ndarray, where: str = "") -> None:
    """The shape, type and bound part of the contract for one output on N = len(u_max).

    ``where`` starts the messages.
    """
    n = u_max.size
    at = f"{where or f.name}: "
    _require(isinstance(out, FilterOutput), f"{at}returned {type(out).__name__}, not a "
             "FilterOutput")  # fmt: skip
    u, weight, status = np.asarray(out.u), np.asarray(out.weight), np.asarray(out.status)
    _require(u.shape == (n, 2), f"{at}u has shape {u.shape}, expected ({n}, 2)")
    _require(bool(np.all(np.isfinite(u))), f"{at}u is not finite: {u.tolist()}")
    _require(weight.shape == (n,), f"{at}weight has shape {weight.shape}, expected ({n},)")
    _require(bool(np.all(np.isfinite(weight))), f"{at}weight is not finite: {weight.tolist()}")
    _require(status.shape == (n,) and status.dtype == np.int8,
             f"{at}status must be ({n},) int8, got {status.shape} {status.dtype}")  # fmt: skip
    unknown = set(status.tolist()) - {int(s) for s in FilterStatus}
    _require(not unknown, f"{at}status values {sorted(unknown)} are no FilterStatus")
    speed = np.hypot(u[:, 0], u[:, 1])
    over = speed > u_max * (1.0 + 1e-12)
    if over.any():
        i = int(np.flatnonzero(over)[0])
        raise AssertionError(f"{at}vessel {i}: |u| = {speed[i]:.6g} m/s exceeds U_max = "
                             f"{u_max[i]:.6g} m/s")  # fmt: skip
    if not f.modes:
        _require(out.mode is None, f"{at}mode must be None for a filter without modes")
    else:
        mode = np.asarray(out.mode)
        _require(out.mode is not None and mode.shape == (n,)
                 and np.issubdtype(mode.dtype, np.integer),
                 f"{at}mode must be ({n},) integers, got {out.mode!r}")  # fmt: skip
        _require(bool(np.all((mode >= 0) & (mode < len(f.modes)))),
                 f"{at}mode {mode.tolist()} outside range({len(f.modes)})")  # fmt: skip
    _require(out.info is None or isinstance(out.info, FilterInfo),
             f"{at}info must be None or a FilterInfo, got {type(out.info).__name__}")  # fmt: skip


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


def _replay_steps(
    f: SafetyFilter, case: ContractCase, observations: list[Observation]
) -> list[FilterOutput]:
    """Reset at the first observation and feed the given observations again."""
    f.reset(observations[0])
    return [f(obs, case.u_perf) for obs in observations]


def assert_same_outputs(
    a: list[FilterOutput], b: list[FilterOutput], atol: float, where: str = ""
) -> None:
    """Controls and weights equal to ``atol`` (0: bit for bit), statuses and modes exactly."""
    for step, (x, y) in enumerate(zip(a, b, strict=True)):
        msg = f"{where}: step {step} differs"
        if atol == 0.0:
            np.testing.assert_array_equal(x.u, y.u, err_msg=f"{msg} (u, bit for bit)")
            np.testing.assert_array_equal(x.weight, y.weight, err_msg=f"{msg} (weight)")
        else:
            np.testing.assert_allclose(x.u, y.u, rtol=0, atol=atol, err_msg=f"{msg} (u)")
            np.testing.assert_allclose(x.weight, y.weight, rtol=0, atol=atol,
                                       err_msg=f"{msg} (weight)")  # fmt: skip
        np.testing.assert_array_equal(x.status, y.status, err_msg=f"{msg} (status)")
        np.testing.assert_array_equal(x.mode, y.mode, err_msg=f"{msg} (mode)")


def _check_reset_rule(
    factory: FilterFactory, case: ContractCase, needs_reset: bool | None, where: str
) -> None:
    """A call on a fleet size the filter was not reset for raises (stateful) or works."""
    params = SwarmParams()  # scalar U_max: any fleet size
    bigger = np.vstack([case.positions, case.positions[-1] + [3000.0, 3000.0]])
    u_bigger = np.vstack([0.5 * case.u_perf, [[0.0, 0.0]]])  # |u_perf| <= 0.06 m/s
    u_max = params.u_max_array(bigger.shape[0])
    for resets in ([], [Observation(0.0, case.positions, case.forecast)]):
        f = build(factory, params)
        for obs in resets:
            f.reset(obs)
        when = f"{where}, a {bigger.shape[0]}-vessel call " + (
            "after a reset for another size" if resets else "before any reset"
        )
        try:
            out = f(Observation(0.0, bigger, case.forecast), u_bigger)
        except RuntimeError as err:
            _require(needs_reset in (True, None), f"{when}: it needs no reset, yet: {err}")
            _require("reset" in str(err), f"{when}: the RuntimeError does not say 'reset': {err}")
        else:
            _require(needs_reset in (False, None), f"{when}: no RuntimeError without reset")
            check_output(out, f, u_max, when)
        f.reset(Observation(0.0, bigger, case.forecast))  # reset for this size: it works
        check_output(f(Observation(0.0, bigger, case.forecast), u_bigger), f, u_max,
                     f"{where}, after a reset for {bigger.shape[0]} vessels")  # fmt: skip


def bad_inputs(
    case: ContractCase, obs: Observation
) -> list[tuple[str, Observation, np.ndarray, int | None]]:
    """Invalid calls at ``obs``: (what, observation, u_perf, the vessel to name or None).

    Vessel k = :data:`BAD_VESSEL` gets a NaN, an infinite and a 1000 m/s control, one at
    U_max,k (1 + 1e-6), and a NaN position; then ``u_perf`` without its last row.
    """
    k = BAD_VESSEL
    u_max = case.params.u_max_array(obs.positions.shape[0])
    calls: list[tuple[str, Observation, np.ndarray, int | None]] = []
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


def _check_bad_inputs(
    factory: FilterFactory, case: ContractCase, repeat_atol: float, where: str
) -> None:
    """Each of :func:`bad_inputs` is refused naming the vessel, or answered within the contract.

    The refused calls leave the closed loop's outputs as without them.
    """
    u_max = case.params.u_max_array(case.positions.shape[0])
    f = build(factory, case.params)
    observations, expected = run_steps(build(factory, case.params), case)
    f.reset(observations[0])
    outputs = []
    for step, obs in enumerate(observations):
        if step < 2:  # right after reset, and after a first (state-changing) call
            for what, bad_obs, u, vessel in bad_inputs(case, obs):
                try:
                    out = f(bad_obs, u)
                except ValueError as err:
                    if vessel is not None:
                        _require(bool(re.search(rf"\bvessel {vessel}\b", str(err))),
                                 f"{where}, {what}: the error does not name vessel "
                                 f"{vessel}: {err}")  # fmt: skip
                else:
                    check_output(out, f, u_max, f"{where}, {what} (answered, not refused)")
                    f.reset(observations[0])  # it answered: its state may have moved
                    for earlier in observations[:step]:
                        f(earlier, case.u_perf)
        outputs.append(f(obs, case.u_perf))
    assert_same_outputs(outputs, expected, repeat_atol,
                        f"{where}: the loop after refused calls")  # fmt: skip


def check_filter_contract(
    cls_or_factory: str | FilterFactory,
    needs_reset: bool | None = None,
    repeat_atol: float = 0.0,
) -> str:
    """Run the SafetyFilter contract (see the module notes) on a filter built with defaults.

    Parameters
    ----------
    cls_or_factory : SafetyFilter subclass, factory, or str
        Built with :func:`safeswarm.filters.build` and each case's parameters; a string is
        a registered name or an import path ``"module.path:ClassName"``
        (:func:`safeswarm.filters.registry.resolve`).
    needs_reset : bool or None
        True: a call on a fleet size it was not reset for must raise ``RuntimeError``;
        False: it must work; None: either.
    repeat_atol : float
        Allowed difference [m/s] of a rerun after ``reset`` (0: bit for bit).

    Returns
    -------
    str
        One line saying what passed: the filter, the fleets and the checks.

    Raises
    ------
    AssertionError
        The first broken rule, naming the filter, the fleet (``head_on``, ``stretched``),
        the call and what broke.

    Examples
    --------
    A registered layer keeps the contract (the optimising ones, whose OSQP warm start
    differs after a reset, to 1e-12 m/s):

    >>> from safeswarm.filters import LISIC
    >>> from safeswarm.filters.contract import check_filter_contract
    >>> print(check_filter_contract(LISIC))  # doctest: +NORMALIZE_WHITESPACE
    filter lisic (LISIC) keeps the SafetyFilter contract on the fleets head_on, stretched:
    outputs, thrust bound, modes, determinism after reset, the reset rule and invalid inputs
    >>> check_filter_contract("cbf", repeat_atol=1e-12).startswith("filter cbf (CBFQP) keeps")
    True

    A layer that doubles the performance control breaks the thrust bound at its first call:

    >>> import numpy as np
    >>> from safeswarm.filters import FilterOutput, SafetyFilter
    >>> class Doubler(SafetyFilter):
    ...     name = "doubler"
    ...
    ...     def __call__(self, obs, u_perf):
    ...         n = len(u_perf)
    ...         return FilterOutput(u=2 * np.asarray(u_perf), weight=np.zeros(n),
    ...                             status=np.zeros(n, dtype=np.int8))
    >>> check_filter_contract(Doubler)  # doctest: +NORMALIZE_WHITESPACE
    Traceback (most recent call last):
        ...
    AssertionError: filter doubler (Doubler), fleet head_on, step 0: vessel 0: |u| = 0.2 m/s
    exceeds U_max = 0.1 m/s
    """
    factory = resolve(cls_or_factory) if isinstance(cls_or_factory, str) else cls_or_factory
    names = []
    for case in contract_cases():
        names.append(case.name)
        f = build(factory, case.params)
        where = f"filter {f.name} ({type(f).__name__}), fleet {case.name}"
        u_max = case.params.u_max_array(case.positions.shape[0])
        observations, first = run_steps(f, case)
        for step, out in enumerate(first):
            check_output(out, f, u_max, f"{where}, step {step}")
        assert_same_outputs(first, _replay_steps(f, case, observations), repeat_atol,
                            f"{where}: a rerun after reset")  # fmt: skip
        _check_reset_rule(factory, case, needs_reset, where)
        _check_bad_inputs(factory, case, repeat_atol, where)
    return (
        f"filter {f.name} ({type(f).__name__}) keeps the SafetyFilter contract on the fleets "
        f"{', '.join(names)}: outputs, thrust bound, modes, determinism after reset, the reset "
        "rule and invalid inputs"
    )
