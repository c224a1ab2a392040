"""Per-mission metrics of a trajectory (paper Sec. II-D) plus performance and solver counts.

:func:`evaluate` reduces a trajectory (the Dataset of :func:`safeswarm.sim.trajectory_dataset`)
to one flat ``dict`` -- one row of a results table. :func:`time_series` gives the per-instant
quantities it reduces (for plots). Every quantity is evaluated at the recorded instants
t_0 < ... < t_K only; what happens between two instants (600 s apart in the simulator) is not
seen, so e.g. two vessels that cross between samples do not count as a collision.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from safeswarm.config import SwarmParams
from safeswarm.filters.base import FilterStatus
from safeswarm.graph import (
    algebraic_connectivity,
    connectivity_tol,
    isolated_count,
    pairwise_distances,
)
from safeswarm.sim import trajectory_mission, trajectory_params

__all__ = ["UNITS", "evaluate", "time_series"]

#: Units of the fields returned by :func:`evaluate` (``"-"``: dimensionless).
UNITS: dict[str, str] = {
    "n_agents": "vessels",
    "duration": "s",
    "collision": "bool",
    "min_pair_distance": "m",
    "disconnection": "bool",
    "lambda2_min": "-",
    "ipm": "vessels",
    "dmin_target": "m",
    "reached_fraction": "-",
    "mean_time_to_target": "s",
    "mean_interference": "-",
    "mean_weight": "-",
    "stranded_count": "vessels",
    "steps_relaxed": "vessel-steps",
    "steps_failed": "vessel-steps",
    "failure_rate": "-",
}


def time_series(traj: xr.Dataset, params: SwarmParams | None = None) -> xr.Dataset:
    """Per-instant graph and target quantities of a trajectory.

    Returns a Dataset on the trajectory's ``time`` coordinate with ``lambda2`` [-] (Fiedler
    value of the threshold graph G(q(t), R_com)), ``isolated`` [vessels] (vertices of degree
    0), ``min_pair_distance`` [m] (min_{i<j} |q_i - q_j|, +inf for one vessel) and
    ``target_distance`` [m] (max(|centroid(t) - target| - target_radius, 0)).
    """
    params = trajectory_params(traj) if params is None else params
    mission = trajectory_mission(traj)
    q = np.asarray(traj["position"].transpose("time", "agent", "component").values, float)
    n = q.shape[1]
    d = pairwise_distances(q)
    adj = (d < params.r_com) & ~np.eye(n, dtype=bool)  # graph.adjacency, from the same d
    iu = np.triu_indices(n, k=1)
    dmin = d[:, iu[0], iu[1]].min(axis=1) if n > 1 else np.full(q.shape[0], np.inf)
    centroid = q.mean(axis=1)
    gap = np.linalg.norm(centroid - mission.target_xy, axis=1) - mission.target_radius
    return xr.Dataset(
        {
            "lambda2": ("time", np.atleast_1d(algebraic_connectivity(adj))),
            "isolated": ("time", np.atleast_1d(isolated_count(adj))),
            "min_pair_distance": ("time", dmin, {"units": "m"}),
            "target_distance": ("time", np.maximum(gap, 0.0), {"units": "m"}),
        },
        coords={"time": traj["time"]},
    )


def evaluate(traj: xr.Dataset, params: SwarmParams | None = None) -> dict[str, float | int | bool]:
    """Metrics of one mission, as a flat dict (one row of a results table).

    Notation: recorded instants t_0 < ... < t_K (``traj.time`` [s]), positions q_i(t_k),
    N vessels, target disk (c, r) of the stored mission. ``params`` defaults to the
    trajectory's own (``attrs["params"]``). Plain Python ``bool``/``int``/``float`` values:

    ``n_agents`` [vessels]
        N.
    ``duration`` [s]
        T = t_K - t_0.
    ``collision`` [bool], ``min_pair_distance`` [m]
        d_min = min_k min_{i<j} |q_i - q_j|; collision iff d_min <= R_coll (the paper's
        constraint d > R_coll is violated). For N = 1: d_min = inf, no collision.
    ``disconnection`` [bool], ``lambda2_min`` [-]
        lambda2_min = min_k lambda_2(L(G(q(t_k), R_com))) (paper Eq. 6); disconnection iff
        lambda2_min <= tau(N) = 1e-9 N (:func:`safeswarm.graph.connectivity_tol`).
    ``ipm`` [vessels]
        Isolated platform metric (paper Eq. 7), (1/T) int M(t) dt with M the number of
        degree-0 vertices of the threshold graph. M is held constant from t_k to t_{k+1}
        (left rectangles, like the simulator's sample-and-hold control), so
        IPM = sum_{k<K} M(t_k) (t_{k+1} - t_k) / T; M(t_K) carries no weight. For K = 0,
        IPM = M(t_0).
    ``dmin_target`` [m]
        min_k max(|centroid(t_k) - c| - r, 0), centroid = mean_i q_i.
    ``reached_fraction`` [-], ``mean_time_to_target`` [s]
        Fraction of vessels with |q_i(t_k) - c| <= r at some instant; mean over those vessels
        of (first such t_k) - t_0, NaN if none reached.
    ``mean_interference`` [-]
        mean over all vessel-instants of |u_i - u_perf,i| / U_max,i.
    ``mean_weight`` [-]
        mean over all vessel-instants of the safety weight.
    ``stranded_count`` [vessels]
        Vessels stranded at t_K.
    ``steps_relaxed``, ``steps_failed`` [vessel-steps], ``failure_rate`` [-]
        Number of vessel-instants with filter status RELAXED / FAILED, and the fraction of
        vessel-instants FAILED.
    ``mode_fraction_<name>`` [-]
        Only for filters with modes (e.g. the reactive baseline): fraction of vessel-instants
        spent in each mode.
    """
    params = trajectory_params(traj) if params is None else params
    mission = trajectory_mission(traj)
    dims = ("time", "agent", "component")
    q = np.asarray(traj["position"].transpose(*dims).values, float)
    t = np.asarray(traj["time"].values, float)
    nt, n = q.shape[:2]
    series = time_series(traj, params)

    duration = float(t[-1] - t[0])
    isolated = series["isolated"].values.astype(float)
    ipm = float(isolated[:-1] @ np.diff(t) / duration) if nt > 1 else float(isolated[0])

    lam2_min = float(series["lambda2"].min())
    d_min = float(series["min_pair_distance"].min())

    inside = np.linalg.norm(q - mission.target_xy, axis=2) <= mission.target_radius
    reached = inside.any(axis=0)
    first = t[np.argmax(inside, axis=0)] - t[0]
    mean_ttt = float(first[reached].mean()) if reached.any() else float("nan")

    du = traj["u"].transpose(*dims).values - traj["u_perf"].transpose(*dims).values
    interference = np.hypot(du[..., 0], du[..., 1]) / params.u_max_array(n)
    status = traj["status"].transpose("time", "agent").values
    n_failed = int(np.count_nonzero(status == FilterStatus.FAILED))

    metrics: dict[str, float | int | bool] = {
        "n_agents": int(n),
        "duration": duration,
        "collision": bool(d_min <= params.r_coll),
        "min_pair_distance": d_min,
        "disconnection": bool(lam2_min <= connectivity_tol(n)),
        "lambda2_min": lam2_min,
        "ipm": ipm,
        "dmin_target": float(series["target_distance"].min()),
        "reached_fraction": float(reached.mean()),
        "mean_time_to_target": mean_ttt,
        "mean_interference": float(interference.mean()),
        "mean_weight": float(traj["weight"].mean()),
        "stranded_count": int(np.count_nonzero(traj["stranded"].isel(time=-1).values)),
        "steps_relaxed": int(np.count_nonzero(status == FilterStatus.RELAXED)),
        "steps_failed": n_failed,
        "failure_rate": n_failed / status.size,
    }
    if "mode" in traj:
        mode = traj["mode"].values
        for index, name in enumerate(traj["mode"].attrs["flag_meanings"].split()):
            metrics[f"mode_fraction_{name}"] = float(np.mean(mode == index))
    return metrics
