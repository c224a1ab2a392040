"""A decentralised CBF-QP: each vessel solves its own small QP from the neighbours it hears.

The centralised :class:`~safeswarm.filters.cbf.CBFQP` solves one QP over the whole fleet.
Here vessel i solves, every step and on its own,

    min  |u_i - u_perf,i|^2 + w sum_k s_k
    s.t. g_k . u_i + s_k >= beta_k,  s_k >= 0      (its shares of the pair rows)
         n_m . u_i <= U_max,i cos(pi / M)           (the inscribed M-gon of |u_i| <= U_max,i)

over its own control u_i (2 values) and one slack per row, from what it knows: its own
position, the positions of the vessels it hears (within R_com, minus dropped links; as it
believes them under stale positions) and the forecast there. The rows are CBFQP's barrier
rows (:func:`~safeswarm.filters.cbf_qp.pair_bounds`: the same barriers, one-step predictions
and margins), each pair row a . (u_i - u_j) >= b split between its two vessels (Wang, Ames
and Egerstedt, IEEE T-RO 2017): vessel i asks a . u_i >= sigma_ij b and trusts vessel j to
do its own share sigma_ji = 1 - sigma_ij, so that both shares met add up to the pair row;
with an even split, a symmetric pair gets the centralised optimum. The connectivity rows
sit on the links of the relative neighbourhood graph (by default): each vessel decides its
own from its neighbours, they contain every minimum spanning tree of the threshold graph,
and without faults both ends of a link agree. :mod:`~safeswarm.filters.dcbf_rows` states
the rows, the split and its assumption, the links and when the two ends agree;
:mod:`~safeswarm.filters.dcbf_qp` how one vessel's QP is solved.

A vessel whose rows all hold at the projection u^_i = Pi_i(u_perf,i) onto its polygon
(:func:`~safeswarm.filters.barriers.polygon_projection`) takes u^_i, its QP's unique optimum
(the argument of :meth:`~safeswarm.filters.cbf.CBFQP.nominal_optimum`); the others solve
their QP (:func:`~safeswarm.filters.dcbf_qp.solve_vessel_qp`). The cost per step is linear in
N for a bounded neighbour count K (O(N K^2) for the rows and links, a QP of at most 2 K rows
per vessel that needs one), never an N x N problem.

Status per vessel: ok; relaxed where a slack of its own QP exceeds
:data:`~safeswarm.filters.cbf_qp.SLACK_TOL`; failed where OSQP, needed for its slack
problem, does not report "solved" (or its data are not finite): that vessel's control is
then the fallback filter's (LISIC by default, started afresh at the observation, as CBFQP's
fallback), its row of the fallback's output, clipped to |u_i| <= U_max,i, with weight 1.
LISIC is itself decentralised (vessel i's control uses what i sees), so the fallback needs
no coordinator either. The other vessels keep their own solutions. ``weight`` is the
intervention min(|u_i - u_perf,i| / (2 U_max,i), 1), as in the other optimising layers.

The layer keeps no per-fleet state (each step's QPs are set up afresh): it runs on any fleet
size without :meth:`~DecentralisedCBF.reset`, which only zeroes its counters and resets the
fallback; a rerun of the same observations gives the same controls bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from safeswarm.config import SwarmParams
from safeswarm.filters.barriers import input_polygon, polygon_projection
from safeswarm.filters.base import FilterOutput, Observation, SafetyFilter, SolverInfo, check_inputs
from safeswarm.filters.cbf_qp import SLACK_TOL
from safeswarm.filters.dcbf_qp import solve_vessel_qp
from safeswarm.filters.dcbf_rows import LocalEdges, LocalRows, Split, local_rows
from safeswarm.filters.lisic import LISIC
from safeswarm.filters.optimising import SKIPPED, barrier_radii, clip_speed
from safeswarm.trajectory import FilterStatus

__all__ = ["DecentralisedCBF", "DecentralisedInfo"]


@dataclass(frozen=True, eq=False)
class DecentralisedInfo(SolverInfo):
    """Diagnostics of one :class:`DecentralisedCBF` call: the fleet's summary, then per vessel.

    The :class:`~safeswarm.filters.base.SolverInfo` fields sum up the vessels' solves:
    ``solver_status`` ``"skipped"`` (every vessel's rows held at u^_i), ``"solved"`` (every
    vessel QP solved) or ``"failed on F of S vessel QPs; first, vessel i: STATUS"``;
    ``skipped`` no vessel QP was solved; ``iterations`` the OSQP iterations of all vessels;
    ``max_slack`` the largest slack of the solved QPs [m/s]; ``fallback`` the fallback's name
    where a vessel failed.

    Attributes
    ----------
    neighbours : int array (N,)
        |N_i|, the vessels each hears.
    protected : int array (N,)
        The links each protects.
    rows : int array (N,)
        R_i, the barrier rows of each vessel's QP (<= 2 |N_i|).
    solved : array (N,) of bool
        The vessels whose QP was solved (or tried): their rows failed at u^_i.
    vessel_status : tuple of str
        Per vessel: ``"skipped"`` (its rows hold at u^_i), else its
        :attr:`~safeswarm.filters.dcbf_qp.VesselSolution.status` (``"exact"``, OSQP's status
        text or the data check's reason).
    """

    neighbours: np.ndarray | None = None
    protected: np.ndarray | None = None
    rows: np.ndarray | None = None
    solved: np.ndarray | None = None
    vessel_status: tuple[str, ...] = ()


class DecentralisedCBF(SafetyFilter):
    """Decentralised CBF-QP: each vessel solves its own QP with its share of each pair row.

    Parameters
    ----------
    params : SwarmParams
        R_com, R_coll and U_max (each vessel knows its neighbours' U_max: fleet parameters).
    dt : float
        Prediction step [s] of the discrete-time barriers (the control period).
    gamma : float
        Barrier decay rate in (0, 1]: h_{k+1} >= (1 - gamma) h_k.
    collision_margin, connectivity_margin : float
        Margins [m]: r_c = R_coll + collision_margin, R_c = R_com - connectivity_margin,
        with 0 <= connectivity_margin < R_com - r_c.
    edges : {"rng", "all"}
        Which held links each vessel protects (:mod:`~safeswarm.filters.dcbf_rows`).
    split : {"even", "thrust"}
        The shares sigma_ij of each pair row: 1/2, or U_max,i / (U_max,i + U_max,j).
    slack_weight : float
        Linear penalty w > 0 on each slack [per m/s], as in CBFQP.
    polygon_sides : int
        Sides M >= 8 of the inscribed input polygon.
    fallback : SafetyFilter, optional
        Gives a failed vessel's control (default: LISIC with the same parameters).
    eps, max_iter : float, int
        OSQP absolute and relative tolerances and iteration limit, where a vessel's QP
        needs slack.
    skip_inactive : bool
        Answer a vessel whose rows all hold at u^_i = Pi_i(u_perf,i) without solving (exact).
        Default True; False solves every vessel's QP (a check of the shortcut).

    Attributes
    ----------
    skipped_steps, solved_steps : int
        Calls since the last :meth:`reset` in which no vessel / some vessel solved its QP.
    vessel_solves : int
        Vessel QPs solved (:func:`~safeswarm.filters.dcbf_qp.solve_vessel_qp`) since the
        last :meth:`reset`.

    Notes
    -----
    ``info`` is a :class:`DecentralisedInfo`. Invalid inputs raise ``ValueError`` naming the
    vessel (:func:`~safeswarm.filters.base.check_inputs`), and so does an observation
    without a forecast or with a non-finite forecast current.

    Examples
    --------
    Two linked vessels d = 8.3 km apart in still water, pulled apart at full thrust (CBFQP's
    example). The centralised QP lets them separate at the connectivity row's bound,

        (gamma (R_c^2 - d^2) - dt^2 (U_i + U_j)^2) / (2 dt d) = 0.1672 m/s;

    here each vessel takes half of it, so each moves outward at 0.0836 m/s and together they
    separate at the same 0.1672 m/s, the centralised optimum of this symmetric pair.

    >>> import numpy as np
    >>> from safeswarm import SwarmParams
    >>> from safeswarm.filters import DecentralisedCBF, Observation
    >>> from safeswarm.ocean import UniformFlow
    >>> f = DecentralisedCBF(SwarmParams())  # dt = 600 s, gamma = 0.5, even split
    >>> obs = Observation(t=0.0, positions=np.array([[0.0, 0.0], [8300.0, 0.0]]),
    ...                   forecast=UniformFlow())
    >>> out = f(obs, np.array([[-0.1, 0.0], [0.1, 0.0]]))
    >>> out.info.vessel_status, out.status.tolist(), out.info.rows.tolist()
    (('exact', 'exact'), [0, 0], [1, 1])
    >>> np.round(out.u[:, 0], 4).tolist()
    [-0.0836, 0.0836]
    >>> round(float(out.u[1, 0] - out.u[0, 0]), 4)
    0.1672

    A vessel far from every other hears no one and keeps its performance control:

    >>> obs = Observation(t=0.0, positions=np.array([[0.0, 0.0], [50e3, 0.0]]),
    ...                   forecast=UniformFlow())
    >>> out = f(obs, np.array([[0.05, 0.0], [0.0, 0.05]]))
    >>> out.u.tolist(), out.info.neighbours.tolist(), out.info.solver_status
    ([[0.05, 0.0], [0.0, 0.05]], [0, 0], 'skipped')
    """

    name = "dcbf"

    def __init__(
        self,
        params: SwarmParams,
        dt: float = 600.0,  # [s]
        gamma: float = 0.5,
        collision_margin: float = 100.0,  # [m]
        connectivity_margin: float = 500.0,  # [m]
        edges: LocalEdges = "rng",
        split: Split = "even",
        slack_weight: float = 10.0,
        polygon_sides: int = 8,
        fallback: SafetyFilter | None = None,
        eps: float = 1e-6,
        max_iter: int = 20000,
        skip_inactive: bool = True,
    ) -> None:
        if not 0 < gamma <= 1:
            raise ValueError(f"gamma: must be in (0, 1], got {gamma!r}")
        if edges not in ("rng", "all"):
            raise ValueError(f"edges: expected 'rng' or 'all', got {edges!r}")
        if split not in ("even", "thrust"):
            raise ValueError(f"split: expected 'even' or 'thrust', got {split!r}")
        self.r_coll, self.r_conn = barrier_radii(
            params, dt, collision_margin, connectivity_margin, slack_weight
        )
        self.params = params
        self.dt, self.gamma, self.edges, self.split = float(dt), float(gamma), edges, split
        self.slack_weight = float(slack_weight)
        self.normals, self.apothem = input_polygon(polygon_sides)
        self.fallback = fallback if fallback is not None else LISIC(params)
        self.eps, self.max_iter = float(eps), int(max_iter)
        self.skip_inactive = bool(skip_inactive)
        self.skipped_steps = self.solved_steps = self.vessel_solves = 0

    def reset(self, obs: Observation) -> None:
        """Zero the counters and reset the fallback (there is no per-fleet structure)."""
        self.skipped_steps = self.solved_steps = self.vessel_solves = 0
        self.fallback.reset(obs)

    # ---- the rows -------------------------------------------------------------------------
    def local_rows(self, obs: Observation) -> LocalRows:
        """Every vessel's switched-on rows at ``obs``; inputs unchecked.

        :func:`~safeswarm.filters.dcbf_rows.local_rows` with this filter's dt, gamma,
        margins, ``edges`` and ``split``.
        """
        return local_rows(obs, self.params, dt=self.dt, gamma=self.gamma, r_coll=self.r_coll,
                          r_conn=self.r_conn, edges=self.edges, split=self.split,
                          name=self.name)  # fmt: skip

    # ---- the filter -----------------------------------------------------------------------
    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
        """Each vessel's control: its projection where its rows hold, else its QP's optimum."""
        _, u_perf = check_inputs(obs, u_perf, self.params.u_max, self.name,
                                 handles=("links", "views"))  # fmt: skip
        rows = self.local_rows(obs)
        n = rows.n
        u_max = self.params.u_max_array(n)
        u_hat = polygon_projection(u_perf, self.normals, u_max * self.apothem)[0]
        at = u_hat[rows.owner]
        held = rows.normal[:, 0] * at[:, 0] + rows.normal[:, 1] * at[:, 1] >= rows.bound
        if self.skip_inactive:
            to_solve = np.unique(rows.owner[~held])
        else:
            to_solve = np.arange(n)
        u = u_hat.copy()
        relaxed, failed = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        status = [SKIPPED] * n
        iterations, max_slack = 0, 0.0
        for i in to_solve.tolist():
            normal, bound = rows.of(i)
            sol = solve_vessel_qp(normal, bound, u_perf[i], float(u_max[i]), normals=self.normals,
                                  apothem=self.apothem, slack_weight=self.slack_weight,
                                  eps=self.eps, max_iter=self.max_iter)  # fmt: skip
            status[i], iterations = sol.status, iterations + sol.iterations
            if sol.u is None:
                failed[i] = True
                continue
            u[i] = sol.u
            relaxed[i] = bool(sol.slack.max(initial=0.0) > SLACK_TOL)
            max_slack = max(max_slack, float(sol.slack.max(initial=0.0)))
        u = clip_speed(u, u_max)
        fallback = self._fallback(obs, u_perf, u, failed, status) if failed.any() else None
        self.vessel_solves += to_solve.size
        if to_solve.size:
            self.solved_steps += 1
        else:
            self.skipped_steps += 1
        weight = np.minimum(np.hypot(*(u - u_perf).T) / (2.0 * u_max), 1.0)
        weight[failed] = 1.0
        code = np.where(relaxed, FilterStatus.RELAXED, FilterStatus.OK)
        code = np.where(failed, FilterStatus.FAILED, code).astype(np.int8)
        if failed.any():
            i = int(np.flatnonzero(failed)[0])
            summary = (f"failed on {int(failed.sum())} of {to_solve.size} vessel QPs; first, "
                       f"vessel {i}: {status[i]}")  # fmt: skip
        else:
            summary = "solved" if to_solve.size else SKIPPED
        info = DecentralisedInfo(
            solver_status=summary,
            skipped=to_solve.size == 0,
            skipped_steps=self.skipped_steps,
            iterations=iterations,
            max_slack=max_slack,
            fallback=fallback,
            neighbours=rows.neighbours(),
            protected=np.bincount(rows.src[rows.protected], minlength=n),
            rows=rows.rows_per_vessel(),
            solved=np.isin(np.arange(n), to_solve),
            vessel_status=tuple(status),
        )
        return FilterOutput(u=u, weight=weight, status=code, info=info)

    def _fallback(
        self,
        obs: Observation,
        u_perf: np.ndarray,
        u: np.ndarray,
        failed: np.ndarray,
        status: list[str],
    ) -> str:
        """Write the fallback's controls into ``u`` (in place) where ``failed``; its name.

        The fallback filter, started afresh at ``obs``, gives the fleet's controls; the failed
        vessels take their rows of it, clipped to |u_i| <= U_max,i. Controls of the wrong
        shape or non-finite where they are needed cannot be repaired: ``RuntimeError``
        naming the vessel, the fallback and the solver's failure.
        """
        n = u.shape[0]
        self.fallback.reset(obs)
        given = np.asarray(self.fallback(obs, u_perf).u, dtype=float)
        i = int(np.flatnonzero(failed)[0])
        where = (f"{self.name} at t={obs.t}: vessel {i}'s QP failed ({status[i]}) and the "
                 f"fallback {self.fallback.name}")  # fmt: skip
        if given.shape != (n, 2):
            raise RuntimeError(f"{where} returned controls of shape {given.shape}, expected "
                               f"({n}, 2)")  # fmt: skip
        bad = failed & ~np.isfinite(given).all(axis=1)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise RuntimeError(f"{where} returned the non-finite control {given[k].tolist()} "
                               f"for vessel {k}")  # fmt: skip
        u[failed] = clip_speed(given[failed], self.params.u_max_array(n)[failed])
        return self.fallback.name
