"""A centralised predictive safety filter (CasADi): minimal intervention over a horizon.

Over H steps of dt (default 6 x 600 s) with controls u_k (N, 2) and positions

    q_{k+1} = q_k + dt (v^_k + u_k),   v^_k = forecast current along the nominal trajectory,

the filter solves (Wabersich & Zeilinger's predictive safety filter, soft constraints)

    min  |u_0 - u_perf|^2 + w_later sum_{k>=1} |u_k - u_perf|^2 + sum_p (w_s s_p + s_p^2)
    s.t. (|q_ij,k|^2 - r_c^2) / (2 dt |q^_ij,k|) + s_p^coll >= 0    every pair, k = 1..H
         (R_c^2 - |q_ij,k|^2) / (2 dt |q^_ij,k|) + s_p^conn >= 0    protected links, k = 1..H
         |u_k,i| <= U_max,i,   s >= 0,

with one slack per pair and constraint type (shared over the horizon), rows normalised by the
nominal distance |q^_ij,k| so that slacks are in m/s, and the same link choice as the CBF
filter (a minimum spanning tree of the communication graph by default). The nominal
trajectory q^ is the shifted previous plan rolled out on the forecast (u_perf at the first
step); the currents are frozen along it.

Two solvers share one CasADi formulation, built once per fleet size:
- ``solver="osqp"`` (fast path, SQP-RTI style): |q_ij,k|^2 linearised around q^ and the
  input disc replaced by an inscribed polygon -> one QP per step through CasADi's conic
  interface (OSQP plugin), warm-started from the shifted plan;
- ``solver="ipopt"``: the exact nonlinear problem (distances and input discs) with IPOPT.
A pair whose constraint cannot bind within the horizon (too far for a collision; not a
protected link) has its bounds opened. On solver failure the filter applies the first step
of the shifted previous plan (clipped to U_max) and, if there is none, the fallback filter
(LISIC by default); status "failed" either way, and ``info`` says which was used.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from safeswarm.config import SwarmParams
from safeswarm.filters.barriers import all_pairs, connectivity_pairs, input_polygon
from safeswarm.filters.base import FilterOutput, FilterStatus, Observation, SafetyFilter
from safeswarm.filters.lisic import LISIC

__all__ = ["MPCFilter"]

_BIG = 1e20  # CasADi's "infinite" bound


class MPCFilter(SafetyFilter):
    """Predictive safety filter (centralised, soft constraints).

    Parameters
    ----------
    params : SwarmParams
        R_com, R_coll, U_max.
    horizon : int
        Number of predicted control steps H.
    dt : float
        Step length [s] (the control period).
    later_weight : float
        Weight of |u_k - u_perf|^2 for k >= 1 relative to the first step.
    collision_margin, connectivity_margin : float
        Margins [m] added to R_coll and taken from R_com.
    edges : {"mst"}
        Protected links: a minimum spanning tree of the communication graph (the N - 1 link
        slots of the fixed structure hold at most a spanning tree).
    slack_weight : float
        Linear penalty on each slack [per m/s].
    solver : {"osqp", "qpoases", "ipopt"}
        Linearised QP through CasADi's conic interface (OSQP or qpOASES), or the exact NLP.
    collision_slots : int, optional
        How many pairs the collision constraints can hold (default max(4, N // 3)); extra
        close pairs are left out, closest kept, and counted in ``info``.
    fallback : SafetyFilter, optional
        Backup when the solver fails and there is no previous plan (default: LISIC).
    eps : float
        OSQP absolute and relative tolerance.
    """

    name = "mpc"

    def __init__(
        self,
        params: SwarmParams,
        horizon: int = 6,
        dt: float = 600.0,
        later_weight: float = 0.1,
        collision_margin: float = 100.0,
        connectivity_margin: float = 500.0,
        edges: str = "mst",
        slack_weight: float = 10.0,
        solver: str = "osqp",
        polygon_sides: int = 8,
        collision_slots: int | None = None,
        fallback: SafetyFilter | None = None,
        eps: float = 1e-4,
    ) -> None:
        if horizon < 1:
            raise ValueError(f"horizon: must be >= 1, got {horizon!r}")
        if not dt > 0:
            raise ValueError(f"dt: must be positive, got {dt!r}")
        if edges != "mst":
            raise ValueError(
                f"edges: the MPC filter protects a spanning tree ('mst'), got {edges!r}"
            )
        if solver not in ("osqp", "qpoases", "ipopt"):
            raise ValueError(f"solver: expected 'osqp', 'qpoases' or 'ipopt', got {solver!r}")
        if later_weight < 0 or slack_weight <= 0:
            raise ValueError("later_weight must be >= 0 and slack_weight > 0")
        self.params = params
        self.horizon, self.dt, self.later_weight = int(horizon), float(dt), float(later_weight)
        self.r_coll = params.r_coll + collision_margin
        self.r_conn = params.r_com - connectivity_margin
        self.edges, self.slack_weight, self.solver = edges, float(slack_weight), solver
        self.normals, self.apothem = input_polygon(polygon_sides)
        self.fallback = fallback if fallback is not None else LISIC(params)
        if collision_slots is not None and collision_slots < 1:
            raise ValueError(f"collision_slots: must be >= 1, got {collision_slots!r}")
        self.collision_slots, self.eps = collision_slots, float(eps)
        self._n: int | None = None
        self._plan: np.ndarray | None = None
        self._duals: tuple | None = None

    # ---- the CasADi formulation, once per fleet size --------------------------------------
    def _build(self, n: int) -> None:
        """Symbolic problem with a fixed structure: pair constraints live in K "slots".

        K = ``collision_slots`` collision slots (default max(4, N // 3)) + (N - 1) link slots
        (a spanning tree has N - 1 edges). A slot
        is bound to a pair at each call through a selection row sel (+1 at i, -1 at j) and
        the nominal relative positions, both parameters, so the sparsity never changes.
        """
        h, dt = self.horizon, self.dt
        k_coll = self.collision_slots or max(4, n // 3)
        k_conn = n - 1
        n_slots = k_coll + k_conn
        u = ca.SX.sym("u", 2 * n * h)  # step-major: u[(k n + i) 2 + c]
        # deviations of the positions from the nominal ones, in m/s: e_k = (q_k - q^_k) / dt.
        # Scaled like u, they keep the QP well conditioned (metres would not).
        e = ca.SX.sym("e", 2 * n * h)
        s = ca.SX.sym("s", n_slots)
        u_perf, u_nom = ca.SX.sym("u_perf", 2 * n), ca.SX.sym("u_nom", 2 * n * h)
        sel = ca.SX.sym("sel", n_slots, n)
        # per slot and step: nominal q_i - q_j (2) and, for the linear rows, a unit normal (2)
        # and an offset (1): see _pair_geometry
        rel_nom = ca.SX.sym("rel_nom", 2 * n_slots * h)
        normal, offset = ca.SX.sym("normal", 2 * n_slots * h), ca.SX.sym("offset", n_slots * h)
        umax = ca.SX.sym("umax", n)
        exact = self.solver == "ipopt"
        side = ca.DM(np.r_[np.ones(k_coll), -np.ones(k_conn)])  # +1: collision, -1: link
        radius2 = ca.DM(np.r_[np.full(k_coll, self.r_coll**2), np.full(k_conn, self.r_conn**2)])

        cost = 0
        rows_dyn, rows_pair, rows_input = [], [], []
        e_prev = ca.SX.zeros(2 * n)
        for k in range(h):
            block = slice(2 * n * k, 2 * n * (k + 1))
            uk, ek = u[block], e[block]
            cost += (1.0 if k == 0 else self.later_weight) * ca.sumsqr(uk - u_perf)
            # q_{k+1} = q_k + dt (v^_k + u_k) with the nominal obeying the same currents:
            # e_{k+1} = e_k + u_k - u^_k
            rows_dyn.append(ek - e_prev - (uk - u_nom[block]))
            e_prev = ek
            dex, dey = ca.mtimes(sel, ek[0::2]), ca.mtimes(sel, ek[1::2])
            if exact:  # |q_ij|^2 itself, scaled by the nominal distance
                rn = rel_nom[2 * n_slots * k : 2 * n_slots * (k + 1)]
                nx, ny = rn[0::2], rn[1::2]
                dn = ca.sqrt(nx**2 + ny**2 + 1.0)  # +1 m: never 0
                d2 = (nx + dt * dex) ** 2 + (ny + dt * dey) ** 2
                rows_pair.append(side * (d2 - radius2) / (2 * dt * dn) + s)
            else:  # a halfspace in the deviations, normal and offset from _pair_geometry
                nk = normal[2 * n_slots * k : 2 * n_slots * (k + 1)]
                rows_pair.append(
                    nk[0::2] * dex + nk[1::2] * dey + offset[n_slots * k : n_slots * (k + 1)] + s
                )
            ux, uy = uk[0::2], uk[1::2]
            if exact:
                rows_input.append(ux**2 + uy**2 - umax**2)
            else:
                for nxm, nym in self.normals:
                    rows_input.append(nxm * ux + nym * uy - umax * self.apothem)
        # linear exact penalty plus a unit quadratic that regularises OSQP's ADMM iterations
        cost += self.slack_weight * ca.sum1(s) + ca.sumsqr(s)
        g = ca.vertcat(*rows_dyn, *rows_pair, *rows_input)
        z = ca.vertcat(u, e, s)
        geometry = rel_nom if exact else ca.vertcat(normal, offset)
        p = ca.vertcat(u_perf, u_nom, ca.vec(sel), geometry, umax)
        self._n, self._k_coll, self._k_conn = n, k_coll, k_conn
        self._n_input_rows = g.size1() - n_slots * h - 2 * n * h
        if exact:
            nlp = {"x": z, "p": p, "f": cost, "g": g}
            opts = {
                "ipopt.print_level": 0,
                "print_time": False,
                "ipopt.sb": "yes",
                "ipopt.max_iter": 200,
            }
            self._nlp = ca.nlpsol("mpc_nlp", "ipopt", nlp, opts)
        else:
            hess = ca.hessian(cost, z)[0]
            jac = ca.jacobian(g, z)
            zero = ca.DM.zeros(z.size1())
            # the cost's linear part and the rows' offsets are their values at z = 0
            data = [hess, ca.gradient(cost, z), jac, g]
            self._qp_data = ca.Function(
                "mpc_qp_data", [p], [ca.substitute(x, z, zero) for x in data]
            )
            opts = {"print_time": False, "error_on_fail": False}
            if self.solver == "osqp":
                opts["osqp"] = {
                    "verbose": False,
                    "eps_abs": self.eps,
                    "eps_rel": self.eps,
                    "polish": True,
                    "max_iter": 20000,
                }
            else:
                opts["printLevel"] = "none"
            self._conic = ca.conic(
                "mpc_qp", self.solver, {"h": hess.sparsity(), "a": jac.sparsity()}, opts
            )

    # ---- the filter ----------------------------------------------------------------------
    def reset(self, obs: Observation) -> None:
        n = obs.positions.shape[0]
        if self._n != n:
            self._build(n)
        self._plan = None
        self._duals = None
        self.fallback.reset(obs)

    def _nominal(self, obs: Observation, u_perf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nominal controls (H, N, 2) and positions after each step (H, N, 2).

        The shifted previous plan (u_perf on the first call) rolled out on the forecast,
        q^_{k+1} = q^_k + dt (v^(q^_k, t_k) + u^_k); the currents are frozen along it.
        """
        h, n = self.horizon, self._n
        if self._plan is None:
            u_nom = np.broadcast_to(u_perf, (h, n, 2)).copy()
        else:
            u_nom = np.concatenate([self._plan[1:], self._plan[-1:]])
        q = np.asarray(obs.positions, dtype=float)
        q_nom = np.empty((h, n, 2))
        for k in range(h):
            q = q + self.dt * (obs.forecast.velocity(obs.t + k * self.dt, q) + u_nom[k])
            q_nom[k] = q
        return u_nom, q_nom

    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
        if obs.forecast is None:
            raise ValueError("MPCFilter: the observation carries no forecast field (it predicts)")
        q = np.asarray(obs.positions, dtype=float)
        n = q.shape[0]
        if self._n != n:
            raise RuntimeError(f"MPCFilter: call reset(obs) for this {n}-vessel fleet first")
        u_perf = np.asarray(u_perf, dtype=float)
        u_max = self.params.u_max_array(n)
        u_nom, q_nom = self._nominal(obs, u_perf)
        slots, active, dropped = self._assign_slots(q, q_nom, u_max)
        n_slots = slots.shape[0]
        sel = np.zeros((n_slots, n))
        rows = np.arange(n_slots)
        sel[rows, slots[:, 0]] = 1.0
        sel[rows, slots[:, 1]] = -1.0
        sel[~active] = 0.0
        p = np.concatenate(
            [
                u_perf.ravel(),
                u_nom.ravel(),
                sel.ravel(order="F"),
                self._pair_geometry(q, q_nom, slots, active),
                u_max,
            ]
        )
        n_dyn = 2 * n * self.horizon
        pair_lb = np.where(np.tile(active, self.horizon), 0.0, -_BIG)
        lbg = np.concatenate([np.zeros(n_dyn), pair_lb, np.full(self._n_input_rows, -_BIG)])
        ubg = np.concatenate(
            [np.zeros(n_dyn), np.full(pair_lb.size, _BIG), np.zeros(self._n_input_rows)]
        )
        n_u = n_dyn
        u_box = np.repeat(np.tile(u_max, self.horizon), 2)
        lbx = np.concatenate([-u_box, np.full(n_u, -_BIG), np.zeros(n_slots)])
        ubx = np.concatenate([u_box, np.full(n_u, _BIG), np.full(n_slots, _BIG)])
        x0 = np.concatenate([u_nom.ravel(), np.zeros(n_u), np.zeros(n_slots)])
        if self.solver == "ipopt":
            sol = self._nlp(x0=x0, p=p, lbg=lbg, ubg=ubg, lbx=lbx, ubx=ubx)
            stats = self._nlp.stats()
        else:
            hess, lin, jac, offset = self._qp_data(p)
            off = np.asarray(offset).ravel()
            warm = {} if self._duals is None else {"lam_a0": self._duals[0],
                                                    "lam_x0": self._duals[1]}  # fmt: skip
            sol = self._conic(
                h=hess,
                g=lin,
                a=jac,
                lba=lbg - off,
                uba=ubg - off,
                lbx=lbx,
                ubx=ubx,
                x0=x0,
                **warm,
            )
            stats = self._conic.stats()
            if stats.get("success", False):  # the structure is fixed: reuse the duals
                self._duals = (sol["lam_a"], sol["lam_x"])
        if not stats.get("success", False):
            return self._fail(obs, u_perf, u_max, str(stats.get("return_status", "failed")))
        z = np.asarray(sol["x"]).ravel()
        plan = _clip_speed(z[:n_u].reshape(self.horizon, n, 2), u_max)
        self._plan = plan
        slack = z[2 * n_u :]
        hot = active & (slack > 10.0 * self.eps)  # above the solver's tolerance
        relaxed = np.zeros(n, dtype=bool)
        relaxed[slots[hot].ravel()] = True
        du = np.hypot(*(plan[0] - u_perf).T)
        return FilterOutput(
            u=plan[0].copy(),
            weight=np.minimum(du / (2.0 * u_max), 1.0),
            status=np.where(relaxed, FilterStatus.RELAXED, FilterStatus.OK).astype(np.int8),
            info={
                "solver_status": str(stats.get("return_status", "")),
                "max_slack": float(slack.max(initial=0.0)),
                "collision_pairs_dropped": dropped,
                "plan": plan,
            },
        )

    def _pair_geometry(self, q, q_nom, slots, active) -> np.ndarray:
        """The slot rows' parameters, flattened as the CasADi function expects them.

        Exact solver: the nominal relative positions n_k = q^_i,k - q^_j,k. Linear rows
        ``normal . (e_i - e_j) + offset + s >= 0`` (e in m/s, q = q^ + dt e):
        - collision: the halfspace r . d >= r_c with d the unit nominal direction n_k / |n_k|,
          or the current direction q_ij / |q_ij| where the nominal pair has crossed
          (n_k . q_ij <= 0); the halfspace lies inside |r| >= r_c, so the row is
          conservative and never pulls a pair through itself: normal d, offset
          (n_k . d - r_c) / dt;
        - link: |r|^2 <= R_c^2 linearised at n_k: normal -n_k/|n_k|, offset
          (R_c^2 - |n_k|^2) / (2 dt |n_k|).
        Unused slots get any finite values (their bounds are open).
        """
        rel = q_nom[:, slots[:, 0]] - q_nom[:, slots[:, 1]]  # (H, K, 2)
        rel[:, ~active] = (1.0, 0.0)
        if self.solver == "ipopt":
            return rel.ravel()
        now = q[slots[:, 0]] - q[slots[:, 1]]
        now_unit = now / np.maximum(np.hypot(now[:, 0], now[:, 1]), 1e-9)[:, None]
        dist = np.maximum(np.hypot(rel[..., 0], rel[..., 1]), 1e-9)
        unit = rel / dist[..., None]
        crossed = np.einsum("hkc,kc->hk", rel, now) <= 0
        c = self._k_coll
        d_coll = np.where(crossed[:, :c, None], now_unit[None, :c], unit[:, :c])
        normal = np.concatenate([d_coll, -unit[:, c:]], axis=1)
        offset = np.concatenate(
            [
                (np.einsum("hkc,hkc->hk", rel[:, :c], d_coll) - self.r_coll) / self.dt,
                (self.r_conn**2 - dist[:, c:] ** 2) / (2 * self.dt * dist[:, c:]),
            ],
            axis=1,
        )
        return np.concatenate([normal.ravel(), offset.ravel()])

    def _assign_slots(self, q, q_nom, u_max) -> tuple[np.ndarray, np.ndarray, int]:
        """Bind pairs to slots: (K, 2) vessel indices, (K,) in-use mask, pairs left out.

        Collision slots take the pairs that could come closer than r_c within the horizon
        (nominal distance < r_c + H dt 2 U_max), closest first; if there are more than N,
        the farthest are left out (and counted). Link slots take the protected links.
        """
        n = self._n
        iu, ju = all_pairs(n)
        rel = q_nom[:, iu] - q_nom[:, ju]
        closest = np.hypot(rel[..., 0], rel[..., 1]).min(axis=0)  # (P,)
        reach = self.horizon * self.dt * 2.0 * float(u_max.max())
        near = np.flatnonzero(closest < self.r_coll + reach)
        near = near[np.argsort(closest[near], kind="stable")]
        dropped = max(near.size - self._k_coll, 0)
        near = near[: self._k_coll]
        links = np.flatnonzero(connectivity_pairs(q, self.params.r_com, self.edges))
        links = links[: self._k_conn]
        slots = np.zeros((self._k_coll + self._k_conn, 2), dtype=np.int64)
        slots[:, 1] = 1  # unused slots point at a valid pair
        active = np.zeros(slots.shape[0], dtype=bool)
        slots[: near.size] = np.column_stack([iu[near], ju[near]])
        active[: near.size] = True
        c = self._k_coll
        slots[c : c + links.size] = np.column_stack([iu[links], ju[links]])
        active[c : c + links.size] = True
        return slots, active, int(dropped)

    def _fail(self, obs, u_perf, u_max, reason: str) -> FilterOutput:
        n = self._n
        if self._plan is not None:
            shifted = np.concatenate([self._plan[1:], self._plan[-1:]])
            self._plan = shifted
            u, used = _clip_speed(shifted[:1], u_max)[0], "shifted previous plan"
        else:
            self.fallback.reset(obs)
            u, used = self.fallback(obs, u_perf).u, self.fallback.name
        return FilterOutput(
            u=u,
            weight=np.ones(n),
            status=np.full(n, FilterStatus.FAILED, np.int8),
            info={"solver_status": reason, "fallback": used},
        )


def _clip_speed(plan: np.ndarray, u_max: np.ndarray) -> np.ndarray:
    """Scale each control of ``plan`` (..., N, 2) into |u_i| <= U_max,i (solver tolerance)."""
    speed = np.hypot(plan[..., 0], plan[..., 1])
    return plan * np.minimum(1.0, u_max / np.maximum(speed, 1e-300))[..., None]
