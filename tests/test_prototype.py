"""The cvxpy prototyping base (safeswarm.filters.prototype) and its example CBF-QP.

The example (examples/cbf_cvxpy.py) re-implements CBFQP on the base; on the contract fleets
and lattices with a collision-close pair and a stretched link, over a few closed-loop steps,
its controls equal CBFQP's to solver tolerance (1e-4 m/s; up to 3e-6 seen, OSQP's eps
is 1e-6). The base reports a
failed solve in the status and answers with its fallback; it refuses a problem that is not
DPP and a call on a fleet size it was not reset for.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

cp = pytest.importorskip("cvxpy")

from fleet_cases import converging_controls, lattice_fleet  # noqa: E402

from safeswarm.config import SwarmParams  # noqa: E402
from safeswarm.filters import CBFQP, LISIC, FilterStatus, Observation, SolverInfo  # noqa: E402
from safeswarm.filters.contract import contract_cases  # noqa: E402
from safeswarm.filters.prototype import CvxpyFilter, CvxpyProblem  # noqa: E402
from safeswarm.ocean import DoubleGyre, UniformFlow  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
sys.path.insert(0, str(EXAMPLES))
from cbf_cvxpy import CvxpyCBF  # noqa: E402

sys.path.remove(str(EXAMPLES))

TOL = 1e-4  # [m/s] the agreement asked of the two formulations
STEPS = 4
DT = 600.0


def _fleets():
    """(name, positions, u_perf, params, forecast): the contract fleets (a head-on pair,
    a stretched chain with per-vessel U_max) and two lattices with a 150-300 m pair and a
    link at 8.7 km driven apart (tests/fleet_cases.py)."""
    out = [(c.name, c.positions, c.u_perf, c.params, c.forecast) for c in contract_cases()]
    rng = np.random.default_rng(7)
    for rows, cols in ((3, 4), (4, 5)):
        q = lattice_fleet(rng, rows, cols)
        out.append((f"lattice_{rows}x{cols}", q, converging_controls(rng, q, 0.1), SwarmParams(),
                    DoubleGyre()))  # fmt: skip
    return out


@pytest.mark.parametrize("prune", [True, False])
@pytest.mark.parametrize("fleet", _fleets(), ids=lambda f: f[0])
def test_the_cvxpy_cbf_matches_cbfqp_over_closed_loop_steps(fleet, prune):
    _, q, u_perf, params, forecast = fleet
    reference, proto = CBFQP(params, prune=prune), CvxpyCBF(params)
    obs = Observation(0.0, q, forecast)
    reference.reset(obs)
    proto.reset(obs)
    solved = 0
    for k in range(STEPS):
        obs = Observation(k * DT, q, forecast)
        want, got = reference(obs, u_perf), proto(obs, u_perf)
        np.testing.assert_allclose(got.u, want.u, rtol=0, atol=TOL, err_msg=f"step {k}")
        np.testing.assert_allclose(got.weight, want.weight, rtol=0, atol=TOL)
        np.testing.assert_array_equal(got.status, want.status)
        assert got.info.solver_status == "optimal" and got.info.max_slack >= 0.0
        solved += not want.info.skipped
        q = q + DT * (forecast.velocity(obs.t, q) + want.u)
    assert solved > 0  # the barrier rows bind: CBFQP had to solve


def test_the_head_on_pair_is_turned_away_and_a_relaxed_row_is_reported():
    """Vessels 0 and 1 at 50 m, closing at full thrust: h = |q|^2 - r_c^2 < 0 (r_c = 200 m)
    and h_{k+1} >= h_k / 2 asks them to part at 0.31 m/s, more than 2 U_max: their
    collision row needs slack, and both filters report the two relaxed."""
    params, still = SwarmParams(), UniformFlow()
    q = np.array([[0.0, 0.0], [50.0, 0.0], [0.0, 5000.0]])
    u_perf = np.array([[0.1, 0.0], [-0.1, 0.0], [0.0, 0.0]])
    outs = []
    for f in (CBFQP(params), CvxpyCBF(params)):
        f.reset(Observation(0.0, q, still))
        outs.append(f(Observation(0.0, q, still), u_perf))
    want, got = outs
    np.testing.assert_allclose(got.u, want.u, rtol=0, atol=TOL)
    assert got.status.tolist() == want.status.tolist() == [1, 1, 0]
    assert got.info.max_slack > 1e-5 and got.weight[:2].min() > 0.2


class Infeasible(CvxpyFilter):
    """Asks every vessel for an eastward control of at least ``demand`` m/s (hard), inside
    the box |u_x|, |u_y| <= U_max / sqrt 2 (a QP: OSQP solves it)."""

    name = "infeasible"

    def __init__(self, params: SwarmParams, solver: str = "CLARABEL", **options) -> None:
        super().__init__(params, solver=solver, solver_options=options)

    def formulate(self, n):
        u, u_perf, demand = cp.Variable((n, 2)), cp.Parameter((n, 2)), cp.Parameter(n)
        box = self.params.u_max / np.sqrt(2.0)
        rows = [u[:, 0] >= demand, u <= box, u >= -box]
        problem = cp.Problem(cp.Minimize(cp.sum_squares(u - u_perf)), rows)
        return CvxpyProblem(problem, u, {"u_perf": u_perf, "demand": demand})

    def parameter_values(self, obs, q, u_perf):
        return {"u_perf": u_perf, "demand": np.full(len(q), self.demand)}


def _observation():
    q = np.array([[0.0, 0.0], [3000.0, 0.0], [0.0, 3000.0]])
    return Observation(0.0, q, UniformFlow()), np.array([[0.05, 0.0], [0.0, 0.05], [0.0, 0.0]])


class Conic(Infeasible):
    """The disk |u_i| <= U_max instead of the box: a second-order cone, no QP."""

    def formulate(self, n):
        u, u_perf, demand = cp.Variable((n, 2)), cp.Parameter((n, 2)), cp.Parameter(n)
        rows = [u[:, 0] >= demand, cp.norm(u, axis=1) <= self.params.u_max]
        problem = cp.Problem(cp.Minimize(cp.sum_squares(u - u_perf)), rows)
        return CvxpyProblem(problem, u, {"u_perf": u_perf, "demand": demand})


@pytest.mark.parametrize(
    ("cls", "solver", "demand", "reason"),
    [
        (Infeasible, "CLARABEL", 0.5, "infeasible"),  # more than U_max = 0.1 m/s
        (Infeasible, "OSQP", 0.5, "infeasible"),
        (Infeasible, "CLARABEL", np.nan, "invalid problem data: parameter 'demand' is not finite"),
        (Conic, "CLARABEL", 0.5, "infeasible"),
    ],
)
def test_a_failed_solve_is_reported_failed_with_the_fallback(cls, solver, demand, reason):
    params = SwarmParams()
    f = cls(params, solver=solver)
    f.demand = demand
    obs, u_perf = _observation()
    f.reset(obs)
    out = f(obs, u_perf)
    _assert_fallback(out, obs, u_perf, params, reason)


def _assert_fallback(out, obs, u_perf, params, reason):
    """Every vessel failed, weight 1, the reason and LISIC's control."""
    assert out.status.tolist() == [FilterStatus.FAILED] * 3
    assert out.weight.tolist() == [1.0] * 3
    assert isinstance(out.info, SolverInfo)
    assert out.info.solver_status == reason and out.info.fallback == "lisic"
    lisic = LISIC(params)
    lisic.reset(obs)
    np.testing.assert_array_equal(out.u, lisic(obs, u_perf).u)


def test_a_solver_error_is_a_failure_and_a_solver_that_cannot_is_refused(monkeypatch):
    params = SwarmParams()
    f = Infeasible(params)
    f.demand = 0.0
    obs, u_perf = _observation()
    f.reset(obs)

    def broken(**options):
        raise cp.error.SolverError("Solver 'CLARABEL' failed.")

    monkeypatch.setattr(f._qp.problem, "solve", broken)
    _assert_fallback(f(obs, u_perf), obs, u_perf, params, "solver error: Solver 'CLARABEL' failed.")
    with pytest.raises(ValueError, match=r"Conic.formulate\(3\): OSQP cannot solve this problem"):
        Conic(params, solver="OSQP").reset(obs)


@pytest.mark.filterwarnings("ignore:Solution may be inaccurate")  # cvxpy's, for the first
def test_a_solver_that_stops_early_is_a_failure_not_an_answer():
    f = Infeasible(SwarmParams(), solver="OSQP", max_iter=1, polishing=False)
    f.demand = 0.0  # feasible, but OSQP gets one iteration
    obs, u_perf = _observation()
    f.reset(obs)
    out = f(obs, u_perf)
    assert out.info.solver_status in {"user_limit", "optimal_inaccurate"}
    assert (out.status == FilterStatus.FAILED).all() and out.info.fallback == "lisic"
    f = Infeasible(SwarmParams(), solver="OSQP")
    f.demand = 0.0
    f.reset(obs)
    out = f(obs, u_perf)
    assert out.info.solver_status == "optimal" and (out.status == FilterStatus.OK).all()
    assert np.all(out.u[:, 0] >= -1e-6)


class NotDPP(Infeasible):
    def formulate(self, n):
        u, scale = cp.Variable((n, 2)), cp.Parameter(nonneg=True)
        problem = cp.Problem(cp.Minimize(cp.sum_squares(scale * scale * u)))
        return CvxpyProblem(problem, u, {"scale": scale})


def test_a_problem_that_is_not_dpp_is_refused_at_reset():
    obs, _ = _observation()
    with pytest.raises(ValueError, match=r"NotDPP.formulate\(3\): the problem is not DPP"):
        NotDPP(SwarmParams()).reset(obs)


def test_the_base_checks_its_fleet_size_parameters_and_solver():
    obs, u_perf = _observation()
    f = Infeasible(SwarmParams())
    f.demand = 0.0
    with pytest.raises(RuntimeError, match="call reset"):
        f(obs, u_perf)
    f.reset(obs)
    with pytest.raises(ValueError, match="vessel 1"):
        f(obs, np.array([[0.0, 0.0], [0.5, 0.0], [0.0, 0.0]]))
    f.parameter_values = lambda obs, q, u: {"u_perf": u}
    with pytest.raises(ValueError, match=r"gave \['u_perf'\].*\['demand', 'u_perf'\]"):
        f(obs, u_perf)
    with pytest.raises(ValueError, match="solver: expected one of"):
        Infeasible(SwarmParams(), solver="ECOS")


def test_without_cvxpy_the_module_names_the_extra():
    code = "import sys; sys.modules['cvxpy'] = None; import safeswarm.filters.prototype"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=False)  # fmt: skip
    assert done.returncode != 0
    assert "ImportError: safeswarm.filters.prototype needs cvxpy" in done.stderr
    assert "safeswarm[prototype]" in done.stderr
