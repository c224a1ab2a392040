"""A base for prototyping a safety layer as a parametrised cvxpy problem.

A subclass of :class:`CvxpyFilter` writes its problem once, for a fleet of N vessels, as a
cvxpy problem whose step data are ``cp.Parameter`` objects (disciplined parametrised
programming, DPP), and fills those parameters each step::

    class Nudge(CvxpyFilter):
        name = "nudge"

        def formulate(self, n):                     # once per fleet size (in reset)
            u, u_perf = cp.Variable((n, 2)), cp.Parameter((n, 2))
            bound = self.params.u_max_array(n) * np.cos(np.pi / 8)
            normals = input_polygon(8)[0]
            problem = cp.Problem(cp.Minimize(cp.sum_squares(u - u_perf)),
                                 [u @ normals.T <= bound[:, None]])
            return CvxpyProblem(problem, u, {"u_perf": u_perf})

        def parameter_values(self, obs, q, u_perf):  # every call
            return {"u_perf": u_perf}

The base does the rest, as the registered optimising filters do
(:class:`~safeswarm.filters.optimising.OptimisingFilter`):

- :meth:`CvxpyFilter.reset` calls ``formulate(N)`` when the fleet size changes, checks the
  problem (DPP, ``u`` of shape (N, 2), the slack bookkeeping, a problem the solver takes)
  and compiles it for the solver (``problem.get_problem_data``); each call then only
  substitutes the parameters into the compiled problem. A call on a fleet size that
  ``reset`` did not see raises ``RuntimeError``.
- every call first checks its inputs (:func:`~safeswarm.filters.base.check_inputs`: finite
  positions and controls, |u_perf,i| <= U_max,i; else ``ValueError`` naming the vessel),
  then sets the parameters and solves with the filter's ``solver`` (``"CLARABEL"`` by
  default, or ``"OSQP"``) through cvxpy.
- the cvxpy status is mapped to :class:`~safeswarm.filters.base.FilterStatus` by
  :data:`STATUS`: ``"optimal"`` is ok per vessel (relaxed where a slack of a row involving
  the vessel exceeds :data:`SLACK_TOL`, if the problem names its slack); every other status
  (``"optimal_inaccurate"``, ``"infeasible"``, ``"unbounded"``, their ``_inaccurate``
  variants, ``"user_limit"``), a ``cvxpy.error.SolverError``, a solution with non-finite
  entries and non-finite parameter values are a failure: status failed for every vessel,
  weight 1, and the control of the fallback filter (LISIC by default, started afresh at the
  observation), clipped to |u_i| <= U_max,i; ``info.solver_status`` says why and
  ``info.fallback`` which filter answered. Nothing is hidden: a failure is in the status.
- the output: u = the solution, clipped to |u_i| <= U_max,i (a guard against the solver's
  tolerance), weight min(|u_i - u_perf,i| / (2 U_max,i), 1), info a
  :class:`~safeswarm.filters.base.SolverInfo` (status, iterations, largest slack).

cvxpy is not a dependency of safeswarm: install it with the ``prototype`` extra
(``pip install 'safeswarm[prototype]'``); importing this module without it raises an
``ImportError`` that says so. ``examples/cbf_cvxpy.py`` re-implements the CBF-QP
(:class:`~safeswarm.filters.CBFQP`) on this base in about 30 lines.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

try:
    import cvxpy as cp
except ModuleNotFoundError as err:  # pragma: no cover - the test environment has cvxpy
    raise ImportError(
        "safeswarm.filters.prototype needs cvxpy, which safeswarm does not install by "
        "default: pip install 'safeswarm[prototype]' (or pip install 'cvxpy>=1.5')"
    ) from err

from safeswarm.config import SwarmParams
from safeswarm.filters.base import FilterOutput, Observation, SafetyFilter, SolverInfo, check_inputs
from safeswarm.filters.lisic import LISIC
from safeswarm.filters.optimising import clip_speed
from safeswarm.trajectory import FilterStatus

__all__ = ["SLACK_TOL", "SOLVERS", "STATUS", "CvxpyFilter", "CvxpyProblem"]

#: The cvxpy statuses that give a control, and the per-vessel status they report; every
#: other status is a failure (:attr:`FilterStatus.FAILED`, the fallback's control).
STATUS: dict[str, FilterStatus] = {cp.OPTIMAL: FilterStatus.OK}

#: The solvers a :class:`CvxpyFilter` may use (through cvxpy).
SOLVERS: tuple[str, ...] = ("CLARABEL", "OSQP")

#: [m/s] a slack larger than this marks the vessels of its row relaxed (as the CBF-QP's).
SLACK_TOL = 1e-5


@dataclass(frozen=True, eq=False)
class CvxpyProblem:
    """A filter's problem for one fleet size, as :meth:`CvxpyFilter.formulate` returns it.

    Attributes
    ----------
    problem : cvxpy.Problem
        The problem, DPP (``problem.is_dpp()``): the step data enter only through
        ``parameters``.
    u : cvxpy.Variable (N, 2)
        The fleet's controls [m/s]; its solution value is the filter's output.
    parameters : mapping of str to cvxpy.Parameter
        The parameters by the names that :meth:`CvxpyFilter.parameter_values` fills.
    slack : cvxpy.Variable (K,) or None
        The slacks of the relaxed rows, if any: the vessels of a row whose slack exceeds
        :data:`SLACK_TOL` are reported relaxed.
    slack_vessels : array (K, N) of bool or None
        Which vessels each slack's row involves (given with ``slack``).
    """

    problem: cp.Problem
    u: cp.Variable
    parameters: Mapping[str, cp.Parameter]
    slack: cp.Variable | None = None
    slack_vessels: np.ndarray | None = None


class CvxpyFilter(SafetyFilter):
    """Base of a safety layer written as a parametrised cvxpy problem (see the module notes).

    Parameters
    ----------
    params : SwarmParams
        U_max (and whatever the subclass's problem reads: R_com, R_coll).
    solver : {"CLARABEL", "OSQP"}
        The solver cvxpy calls.
    fallback : SafetyFilter, optional
        Gives the control when the solve fails (default: LISIC with the same parameters).
    solver_options : mapping, optional
        Keyword arguments of ``problem.solve`` for the solver (tolerances, iteration
        limits), e.g. ``{"eps_abs": 1e-7}`` for OSQP.

    Notes
    -----
    A subclass implements :meth:`formulate` and :meth:`parameter_values`. Its ``__init__``
    takes ``params`` (and its own options, annotated: a study spec's arguments are checked
    against them) and calls ``super().__init__(params, ...)``.
    """

    name = "cvxpy"

    def __init__(
        self,
        params: SwarmParams,
        solver: str = "CLARABEL",
        fallback: SafetyFilter | None = None,
        solver_options: Mapping[str, Any] | None = None,
    ) -> None:
        if solver not in SOLVERS:
            raise ValueError(f"solver: expected one of {list(SOLVERS)}, got {solver!r}")
        if solver not in cp.installed_solvers():
            raise ValueError(f"solver: {solver} is not installed for cvxpy")
        self.params = params
        self.solver = solver
        self.fallback = fallback if fallback is not None else LISIC(params)
        self.solver_options = dict(solver_options or {})
        self._n: int | None = None
        self._qp: CvxpyProblem | None = None

    @abc.abstractmethod
    def formulate(self, n: int) -> CvxpyProblem:
        """The problem for a fleet of ``n`` vessels (called by :meth:`reset`)."""

    @abc.abstractmethod
    def parameter_values(
        self, obs: Observation, q: np.ndarray, u_perf: np.ndarray
    ) -> Mapping[str, ArrayLike]:
        """The value of every parameter of the problem at ``obs``, by name.

        ``q`` (N, 2) are the checked positions [m], ``u_perf`` (N, 2) the checked
        performance controls [m/s]. Non-finite values are reported as a failed step.
        """

    def reset(self, obs: Observation) -> None:
        """Formulate, check and compile the problem for a new fleet size; reset the fallback."""
        n = np.asarray(obs.positions).shape[0]
        if self._n != n:
            qp = self.formulate(n)
            self._check_problem(qp, n)
            try:  # compile once: cvxpy keeps the parametrised program for the solves
                qp.problem.get_problem_data(self.solver)
            except cp.error.SolverError as err:
                raise ValueError(
                    f"{type(self).__name__}.formulate({n}): {self.solver} cannot solve this "
                    f"problem ({err}); CLARABEL takes second-order cones, OSQP only QPs"
                ) from err
            self._qp, self._n = qp, n
        self.fallback.reset(obs)

    def _check_problem(self, qp: CvxpyProblem, n: int) -> None:
        """Refuse a problem the base cannot solve or read.

        Refused: not DPP, ``u`` of another shape than (n, 2), a slack without its vessels (or
        of other shapes).
        """
        where = f"{type(self).__name__}.formulate({n})"
        if not isinstance(qp, CvxpyProblem):
            raise TypeError(f"{where}: expected a CvxpyProblem, got {type(qp).__name__}")
        if not qp.problem.is_dpp():
            raise ValueError(
                f"{where}: the problem is not DPP (disciplined parametrised programming), so "
                "cvxpy would compile it again at every step: let the parameters enter "
                "affinely, e.g. multiply(param, affine), param @ variable, sum_squares(u - "
                "param), never param * param (https://www.cvxpy.org/tutorial/dpp/)"
            )
        if qp.u.shape != (n, 2):
            raise ValueError(f"{where}: u has shape {qp.u.shape}, expected ({n}, 2)")
        if (qp.slack is None) != (qp.slack_vessels is None):
            raise ValueError(f"{where}: give both slack and slack_vessels, or neither")
        if qp.slack is not None and qp.slack_vessels is not None:
            k = qp.slack.size
            if np.shape(qp.slack_vessels) != (k, n):
                raise ValueError(
                    f"{where}: slack_vessels has shape {np.shape(qp.slack_vessels)}, "
                    f"expected ({k}, {n}) (one row per slack)"
                )

    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
        """Solve the problem at ``obs`` (:meth:`parameter_values`); the fallback on failure."""
        q, u_perf = check_inputs(obs, u_perf, self.params.u_max, self.name)
        n = q.shape[0]
        if self._n != n or self._qp is None:
            raise RuntimeError(
                f"{type(self).__name__}: call reset(obs) for this {n}-vessel fleet first"
            )
        qp = self._qp
        values = self.parameter_values(obs, q, u_perf)
        if set(values) != set(qp.parameters):
            raise ValueError(
                f"{type(self).__name__}.parameter_values: gave {sorted(values)}, the problem "
                f"has the parameters {sorted(qp.parameters)}"
            )
        bad = [key for key, value in values.items() if not np.all(np.isfinite(value))]
        if bad:
            return self._fail(
                obs, u_perf, f"invalid problem data: parameter {bad[0]!r} is not finite"
            )
        for key, value in values.items():
            qp.parameters[key].value = value
        try:
            qp.problem.solve(solver=self.solver, **self.solver_options)
        except cp.error.SolverError as err:
            return self._fail(obs, u_perf, f"solver error: {err}")
        status = qp.problem.status
        u = qp.u.value
        if status not in STATUS or u is None or not np.all(np.isfinite(u)):
            return self._fail(obs, u_perf, str(status))
        u_max = self.params.u_max_array(n)
        u = clip_speed(np.asarray(u, dtype=float), u_max)
        relaxed = np.zeros(n, dtype=bool)
        max_slack = None
        if qp.slack is not None:
            slack = np.asarray(qp.slack.value, dtype=float).ravel()
            max_slack = float(slack.max(initial=0.0))
            relaxed = np.any(np.asarray(qp.slack_vessels, dtype=bool)[slack > SLACK_TOL], axis=0)
        per_vessel = np.where(relaxed, FilterStatus.RELAXED, STATUS[status]).astype(np.int8)
        stats = qp.problem.solver_stats
        info = SolverInfo(
            solver_status=status,
            iterations=None if stats is None else stats.num_iters,
            max_slack=max_slack,
        )
        du = np.hypot(*(u - u_perf).T)
        return FilterOutput(
            u=u, weight=np.minimum(du / (2.0 * u_max), 1.0), status=per_vessel, info=info
        )

    def _fail(self, obs: Observation, u_perf: np.ndarray, reason: str) -> FilterOutput:
        """Status failed and weight 1 for every vessel, the fallback filter's control.

        The fallback is started afresh at ``obs``, its control clipped to |u_i| <= U_max,i;
        ``reason`` as the solver status. A fallback control of the wrong shape or non-finite
        is a ``RuntimeError``.
        """
        n = np.asarray(obs.positions).shape[0]
        self.fallback.reset(obs)
        u = np.asarray(self.fallback(obs, u_perf).u, dtype=float)
        used = self.fallback.name
        where = f"{self.name} at t={obs.t}: the solve failed ({reason}) and the fallback {used}"
        if u.shape != (n, 2) or not np.all(np.isfinite(u)):
            raise RuntimeError(f"{where} returned no finite ({n}, 2) controls: {u.tolist()}")
        return FilterOutput(
            u=clip_speed(u, self.params.u_max_array(n)),
            weight=np.ones(n),
            status=np.full(n, FilterStatus.FAILED, np.int8),
            info=SolverInfo(solver_status=reason, fallback=used),
        )
