"""A new safety layer in a few lines
=================================

A new safety layer in a few lines: pull each vessel towards the fleet centroid.

The filter blends u = (1 - w) u_perf + w U_max (c - q) / |c - q| with a weight w that grows
from 0 to 1 as the vessel's distance to the centroid c goes from 3 km to 6 km, then runs it
and LISIC on the demo mission (double gyre, straight-to-target) and prints their metrics.

Run it::

    python examples/custom_filter.py
"""

import numpy as np

import safeswarm as ss
from safeswarm.filters import FilterOutput, FilterStatus, SafetyFilter, check_inputs
from safeswarm.missions import demo_mission


class CentroidPull(SafetyFilter):
    name = "centroid_pull"

    def __init__(self, params: ss.SwarmParams, near: float = 3000.0, far: float = 6000.0):
        self.params, self.near, self.far = params, near, far

    def __call__(self, obs, u_perf):
        q, u_perf = check_inputs(obs, u_perf, self.params.u_max, self.name)  # refuse bad input
        to_c = q.mean(axis=0) - q
        dist = np.hypot(to_c[:, 0], to_c[:, 1])
        w = np.clip((dist - self.near) / (self.far - self.near), 0.0, 1.0)
        u_max = self.params.u_max_array(len(q))
        pull = to_c * np.divide(u_max, dist, out=np.zeros_like(dist), where=dist > 0)[:, None]
        u = (1 - w)[:, None] * u_perf + w[:, None] * pull
        return FilterOutput(u=u, weight=w, status=np.full(len(q), FilterStatus.OK, np.int8))


if __name__ == "__main__":
    params, mission = ss.SwarmParams(), demo_mission(hours=72.0)
    keys = ("collision", "disconnection", "ipm", "lambda2_min", "dmin_target", "mean_weight")
    print(f"{'filter':<15}" + "".join(f"{k:>15}" for k in keys))
    for f in (CentroidPull(params), ss.filters.LISIC(params)):
        policy = ss.policies.StraightToTarget(params.u_max)
        traj = ss.simulate(mission, ss.ocean.DoubleGyre(), policy, f, params)
        m = ss.metrics.evaluate(traj, params)
        print(f"{f.name:<15}" + "".join(f"{float(m[k]):>15.4g}" for k in keys))
