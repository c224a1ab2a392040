"""The CBF-QP prototyped in cvxpy
==============================

The CBF-QP safety filter prototyped in cvxpy on :mod:`safeswarm.filters.prototype`.

``CvxpyCBF`` writes the problem of :class:`safeswarm.filters.CBFQP` once per fleet
size, over the controls u (N, 2) and one slack per barrier row, for every pair (i, j)::

    min  sum_i |u_i - u_perf,i|^2 + w sum_k s_k
    s.t. a_ij . u + s_k >= b_coll,ij,   -a_ij . u + s_k' >= b_conn,ij,   s >= 0,
         n_m . u_i <= U_max,i cos(pi / M)                       (inscribed M-gon),

a_ij . u = p^_ij . (u_i - u_j) / sqrt 2 with p^ the unit vector of the one-step prediction
p_ij = q_ij + dt (v^_i - v^_j) under the forecast v^, and the normalised lower bounds of
h_{k+1} >= (1 - gamma) h_k (collision: h = |q_ij|^2 - r_c^2; connectivity on the links of a
minimum spanning tree of the communication graph: h = R_c^2 - |q_ij|^2), capped at 10 m/s.
A row that no admissible control can violate (b <= -(U_i + U_j) / sqrt 2, or p = 0) gets
the bound -10 m/s, which |a . u| <= sqrt 2 U_max never reaches: it is off, as CBFQP's -inf.
This is CBFQP's all-pairs formulation (``prune=False``), whose optimum the pruned default
shares; the step data are the cvxpy parameters u_perf, p^ and b.

Run it::

    python examples/cbf_cvxpy.py      # both filters on the demo mission: metrics, ms/step
"""

import time

import cvxpy as cp
import numpy as np

import safeswarm as ss
from safeswarm.filters.barriers import all_pairs, connectivity_pairs, input_polygon
from safeswarm.filters.prototype import CvxpyFilter, CvxpyProblem

OFF = 10.0  # [m/s] the bound magnitude of a row that is off; the demand cap of CBFQP


class CvxpyCBF(CvxpyFilter):
    name = "cbf-cvxpy"

    def __init__(self, params: ss.SwarmParams, dt: float = 600.0, gamma: float = 0.5,
                 collision_margin: float = 100.0, connectivity_margin: float = 500.0,
                 slack_weight: float = 10.0, polygon_sides: int = 8,
                 solver: str = "CLARABEL") -> None:  # fmt: skip
        super().__init__(params, solver=solver)
        self.dt, self.gamma, self.w = dt, gamma, slack_weight
        self.r_c, self.big_r = params.r_coll + collision_margin, params.r_com - connectivity_margin
        self.normals, self.apothem = input_polygon(polygon_sides)

    def formulate(self, n: int) -> CvxpyProblem:
        iu, ju = all_pairs(n)
        k = iu.size
        diff = np.zeros((k, n))  # (u_i - u_j) = diff @ u for every pair
        diff[np.arange(k), iu], diff[np.arange(k), ju] = 1.0, -1.0
        u, s = cp.Variable((n, 2)), cp.Variable(2 * k, nonneg=True)
        u_perf, unit, b = cp.Parameter((n, 2)), cp.Parameter((k, 2)), cp.Parameter(2 * k)
        a_u = cp.sum(cp.multiply(unit, diff @ u), axis=1) / np.sqrt(2.0)
        bound = self.params.u_max_array(n) * self.apothem
        rows = [a_u + s[:k] >= b[:k], -a_u + s[k:] >= b[k:], u @ self.normals.T <= bound[:, None]]
        problem = cp.Problem(cp.Minimize(cp.sum_squares(u - u_perf) + self.w * cp.sum(s)), rows)
        parameters = {"u_perf": u_perf, "unit": unit, "b": b}
        return CvxpyProblem(problem, u, parameters, s, np.vstack([diff != 0, diff != 0]))

    def parameter_values(self, obs, q, u_perf):
        if obs.forecast is None:
            raise ValueError(f"{self.name}: the observation carries no forecast field")
        (iu, ju), u_max = all_pairs(len(q)), self.params.u_max_array(len(q))
        dt, g = self.dt, self.gamma
        v = obs.forecast.velocity(obs.t, q)
        qij = q[iu] - q[ju]
        p = qij + dt * (v[iu] - v[ju])
        q2, pn = np.sum(qij**2, axis=1), np.hypot(p[:, 0], p[:, 1])
        norm = 2.0 * dt * np.maximum(pn, 1e-300) * np.sqrt(2.0)
        b_coll = (self.r_c**2 + (1 - g) * (q2 - self.r_c**2) - pn**2) / norm
        b_conn = ((1 - g) * (self.big_r**2 - q2) - self.big_r**2 + pn**2
                  + (dt * (u_max[iu] + u_max[ju])) ** 2) / norm  # fmt: skip
        reach = np.tile((u_max[iu] + u_max[ju]) / np.sqrt(2.0), 2)
        links = connectivity_pairs(q, self.params.r_com, "mst")
        b = np.concatenate([b_coll, np.where(links, b_conn, -OFF)])
        on = (b > -reach) & np.tile(pn > 0, 2)
        unit = p / np.maximum(pn, 1e-300)[:, None]
        return {"u_perf": u_perf, "unit": unit, "b": np.where(on, np.minimum(b, OFF), -OFF)}


if __name__ == "__main__":
    params, field = ss.SwarmParams(), ss.ocean.DoubleGyre()
    mission = ss.missions.demo_mission(hours=24.0)
    keys = ("collision", "disconnection", "ipm", "lambda2_min", "mean_weight")
    print(f"{'filter':<12}" + "".join(f"{k:>15}" for k in keys) + f"{'ms/step':>10}")
    for f in (ss.filters.CBFQP(params), CvxpyCBF(params)):
        start = time.perf_counter()
        traj = ss.simulate(mission, field, ss.policies.StraightToTarget(params.u_max), f, params,
                           forecast=field)  # fmt: skip
        ms = 1e3 * (time.perf_counter() - start) / traj.sizes["time"]
        m = ss.metrics.evaluate(traj, params)
        print(f"{f.name:<12}" + "".join(f"{float(m[k]):>15.4g}" for k in keys) + f"{ms:>10.2f}")
