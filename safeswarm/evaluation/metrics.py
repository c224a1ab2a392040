"""Per-mission metrics of a trajectory (paper Sec. II-D) plus performance and solver counts.

:func:`evaluate` reduces a trajectory (the Dataset of
:func:`safeswarm.trajectory.trajectory_dataset`) to one flat ``dict`` -- one row of a results
table. :func:`time_series` gives the per-instant quantities it reduces (for plots). Every
quantity is evaluated at the recorded instants t_0 < ... < t_K only; what happens between two
instants (600 s apart in the simulator) is not seen, so e.g. two vessels that cross between
samples do not count as a collision.

The columns of a results row are declared in :mod:`safeswarm.evaluation.registry`
(:data:`METRICS`, re-exported here).
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from safeswarm.config import SwarmParams
from safeswarm.evaluation.registry import METRICS, UNITS, Metric
from safeswarm.graph import (
    algebraic_connectivity,
    connectivity_tol,
    isolated_count,
    min_pair_distance,
    pairwise_distances,
    sparse_algebraic_connectivity,
    sparse_laplacian,
    threshold_pairs,
)
from safeswarm.trajectory import FilterStatus, trajectory_mission, trajectory_params

__all__ = ["METRICS", "UNITS", "Metric", "evaluate", "time_series"]


#: Fleets up to this size take the dense path (all pairs, batched over chunks of instants);
#: larger ones the neighbour-query path (one k-d tree and sparse Laplacian per instant).
DENSE_MAX_AGENTS = 100

#: Dense path: instants per chunk so that a chunk's (chunk, N, N) arrays hold at most this
#: many entries (2**19 float64 = 4 MiB; the distance step holds about 4 such arrays).
CHUNK_ENTRIES = 2**19


def _graph_series_dense(
    q: np.ndarray, r_com: float, only_min: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lambda_2, isolated, d_min) per instant from all pairwise distances, chunk by chunk.

    With ``only_min``, once an instant with an isolated vessel (lambda_2 = 0) is seen the
    eigensolver is skipped (lambda_2 NaN) for the instants without one: the minimum is 0.
    An instant whose graph equals the previous instant's takes its lambda_2 (the same
    Laplacian gives the same eigenvalues, bit for bit): links change rarely between
    control steps, so the eigensolver runs on a few instants of each chunk.
    """
    nt, n = q.shape[:2]
    lam2, isolated, dmin = np.zeros(nt), np.zeros(nt, dtype=np.int64), np.full(nt, np.inf)
    step = max(1, CHUNK_ENTRIES // max(n * n, 1))
    iu = np.triu_indices(n, k=1)
    off = ~np.eye(n, dtype=bool)
    seen_isolated = False
    previous = None  # the last instant's adjacency and lambda_2
    for k0 in range(0, nt, step):
        chunk = slice(k0, k0 + step)
        d = pairwise_distances(q[chunk])
        adj = (d < r_com) & off  # graph.adjacency, from the same d
        isolated[chunk] = isolated_count(adj)
        seen_isolated |= bool(np.any(isolated[chunk] > 0))
        if only_min and seen_isolated:
            lam2[chunk] = np.where(isolated[chunk] > 0, 0.0, np.nan)
            previous = None
        else:
            lam2[chunk] = _fiedler_of_changes(adj, previous)
            previous = (adj[-1], lam2[chunk][-1])
        if n > 1:
            dmin[chunk] = d[:, iu[0], iu[1]].min(axis=1)
    # a disconnected graph's eigenvalue is rounding noise below tau(N): exactly 0 instead
    lam2[lam2 <= connectivity_tol(n)] = 0.0  # (NaN compares False: left NaN)
    return lam2, isolated, dmin


def _fiedler_of_changes(adj: np.ndarray, previous: tuple | None) -> np.ndarray:
    """lambda_2 of a stack of adjacencies (T, N, N), solved only where the graph changes.

    Solved where the graph differs from the one before (``previous``: the adjacency and lambda_2 of
    the instant before the stack, or None); the others repeat the last solved value.
    """
    changed = np.empty(adj.shape[0], dtype=bool)
    changed[1:] = np.any(adj[1:] != adj[:-1], axis=(1, 2))
    changed[0] = previous is None or not np.array_equal(adj[0], previous[0])
    solved = np.flatnonzero(changed)
    values = np.empty(adj.shape[0])
    values[solved] = algebraic_connectivity(adj[solved]) if solved.size else 0.0
    # each instant takes the value of the last changed instant at or before it
    last = np.maximum.accumulate(np.where(changed, np.arange(adj.shape[0]), -1))
    out = np.where(last >= 0, values[np.maximum(last, 0)], np.nan)
    if previous is not None:
        out[last < 0] = previous[1]
    return out


def _contains(keys: np.ndarray, sub: np.ndarray) -> bool:
    """Whether the sorted int array ``keys`` contains every element of the sorted ``sub``."""
    if sub.size > keys.size:
        return False
    pos = np.minimum(np.searchsorted(keys, sub), max(keys.size - 1, 0))
    return bool(keys.size and np.array_equal(keys[pos], sub)) or sub.size == 0


def _graph_series_sparse(
    q: np.ndarray, r_com: float, only_min: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lambda_2, isolated, d_min) per instant from neighbour queries, one instant at a time.

    Pass 1 builds each instant's graph (k-d tree, edges, degrees, connected components);
    pass 2 runs the eigensolver only where lambda_2 is needed. A disconnected instant has
    lambda_2 = 0 exactly; an instant whose edge set equals the previous one's gets its value.
    With ``only_min`` lambda_2 is computed only where it can be the minimum over instants and
    left NaN elsewhere: nowhere if some instant is disconnected (the minimum is 0), and not
    where the edge set contains the previous instant's (adding edges adds a positive
    semi-definite Laplacian, so lambda_2 does not decrease: by induction every skipped value
    is >= a computed one).
    """
    nt, n = q.shape[:2]
    lam2, isolated, dmin = np.full(nt, np.nan), np.zeros(nt, dtype=np.int64), np.full(nt, np.inf)
    todo = np.zeros(nt, dtype=bool)  # connected, lambda_2 not known otherwise
    same = np.zeros(nt, dtype=bool)  # same edge set as at t_{k-1}
    prev_keys = None
    for k in range(nt):
        xy = q[k]
        tree = cKDTree(xy)
        i, j, d = threshold_pairs(xy, r_com, tree)
        deg = np.bincount(i, minlength=n) + np.bincount(j, minlength=n)
        isolated[k] = np.count_nonzero(deg == 0)
        # pairs within R_com are listed exhaustively, so their minimum is the global one
        dmin[k] = d.min() if d.size else min_pair_distance(xy, tree)
        keys = i.astype(np.int64) * n + j  # ascending: (i, j) in lexicographic order
        if prev_keys is not None and np.array_equal(keys, prev_keys):
            same[k] = True
            continue
        superset = prev_keys is not None and _contains(keys, prev_keys)
        prev_keys = keys
        if n < 2 or isolated[k] > 0:
            lam2[k] = 0.0
            continue
        n_comp, _ = connected_components(sparse_laplacian(n, i, j), directed=False)
        if n_comp > 1:
            lam2[k] = 0.0
        elif not (only_min and superset):  # else lambda_2(t_k) >= lambda_2(t_{k-1})
            todo[k] = True
    if only_min and np.any(lam2 == 0.0):
        todo[:] = False
    for step in np.flatnonzero(todo):
        i, j, _ = threshold_pairs(q[step], r_com)
        lam2[step] = sparse_algebraic_connectivity(sparse_laplacian(n, i, j))
    for step in np.flatnonzero(same):  # ascending, so chains of equal graphs resolve
        lam2[step] = lam2[step - 1]
    return lam2, isolated, dmin


def _graph_series(
    q: np.ndarray, r_com: float, *, only_min: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lambda_2, isolated, d_min) per instant of positions (T, N, 2).

    Memory O(N^2) per chunk (dense path, N <= DENSE_MAX_AGENTS) or O(N + edges) (neighbour queries).
    """
    if q.shape[1] <= DENSE_MAX_AGENTS:
        return _graph_series_dense(q, r_com, only_min)
    return _graph_series_sparse(q, r_com, only_min)


def time_series(traj: xr.Dataset, params: SwarmParams | None = None) -> xr.Dataset:
    """Per-instant graph and target quantities of a trajectory.

    Returns a Dataset on the trajectory's ``time`` coordinate with ``lambda2`` [-] (Fiedler
    value of the threshold graph G(q(t), R_com), exactly 0 where the graph is disconnected),
    ``isolated`` [vessels] (vertices of degree 0), ``min_pair_distance`` [m]
    (min_{i<j} |q_i - q_j|, +inf for one vessel) and ``target_distance`` [m]
    (max(|centroid(t) - target| - target_radius, 0)).

    Streamed over time: all pairs per chunk of instants for small fleets, neighbour queries
    and sparse Laplacians per instant for large ones (see
    :func:`safeswarm.graph.sparse_algebraic_connectivity`); no (T, N, N) array is built.
    """
    params = trajectory_params(traj) if params is None else params
    mission = trajectory_mission(traj)
    q = np.asarray(traj["position"].transpose("time", "agent", "component").values, float)
    lam2, isolated, dmin = _graph_series(q, params.r_com)
    centroid = q.mean(axis=1)
    gap = np.linalg.norm(centroid - mission.target_xy, axis=1) - mission.target_radius
    return xr.Dataset(
        {
            "lambda2": ("time", lam2),
            "isolated": ("time", isolated),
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
        lambda2_min <= tau(N) = 1e-9 N (:func:`safeswarm.graph.connectivity_tol`). A
        disconnected instant has lambda_2 = 0 exactly; lambda_2 is computed only at the
        instants that can attain the minimum (see :func:`time_series` for the cost).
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

    Examples
    --------
    A trajectory built by hand: one vessel still at the origin, another passing it 400 m to
    the north at 1 m/s, recorded every 600 s. The closest recorded approach is 400 m (at
    t = 3000 s), far from a collision; the pair stays linked (R_com = 9 km), and the
    Laplacian of one link has the eigenvalues 0 and 2. The centroid (x, 200 m) comes within
    4800 m of the target's centre (0, 5 km), 3800 m from its 1 km disk.

    >>> import numpy as np
    >>> import safeswarm as ss
    >>> from safeswarm.evaluation.metrics import evaluate
    >>> from safeswarm.trajectory import trajectory_dataset
    >>> t = 600.0 * np.arange(7)
    >>> passing = np.column_stack([3000.0 - t, np.full(7, 400.0)])
    >>> position = np.stack([np.zeros((7, 2)), passing], axis=1)  # (time, agent, component)
    >>> mission = ss.Mission(t0=0.0, starts=position[0], target=(0.0, 5000.0),
    ...                      target_radius=1000.0, duration=float(t[-1]))
    >>> traj = trajectory_dataset(t, position, params=ss.SwarmParams(), mission=mission)
    >>> m = evaluate(traj)
    >>> m["min_pair_distance"], m["collision"], m["disconnection"]
    (400.0, False, False)
    >>> round(m["lambda2_min"], 9), m["ipm"], m["dmin_target"]
    (2.0, 0.0, 3800.0)
    """
    params = trajectory_params(traj) if params is None else params
    mission = trajectory_mission(traj)
    dims = ("time", "agent", "component")
    q = np.asarray(traj["position"].transpose(*dims).values, float)
    t = np.asarray(traj["time"].values, float)
    nt, n = q.shape[:2]
    lam2, isolated_n, dmin = _graph_series(q, params.r_com, only_min=True)

    duration = float(t[-1] - t[0])
    isolated = isolated_n.astype(float)
    ipm = float(np.sum(isolated[:-1] * np.diff(t)) / duration) if nt > 1 else float(isolated[0])

    lam2_min = float(np.nanmin(lam2))
    d_min = float(dmin.min())
    centroid = q.mean(axis=1)
    gap = np.linalg.norm(centroid - mission.target_xy, axis=1) - mission.target_radius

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
        "dmin_target": float(np.maximum(gap, 0.0).min()),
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
