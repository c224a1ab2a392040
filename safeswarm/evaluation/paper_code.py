"""Table I metrics as the original research code computed them (a second, labelled variant).

:func:`evaluate_paper_code` reduces a trajectory to the Table I metrics the way the authors'
scripts and notebooks did, from the same trajectory that
:func:`safeswarm.evaluation.metrics.evaluate` reads; the paper's text definitions there stay the
default. Study rows carry these values with the prefix :data:`PREFIX` (``paper_code_disconnection``,
...), and :mod:`safeswarm.analysis.paper_code` builds the matching summary (with the notebook's
mission filter).

Every definition below is taken from the public repository MariusWiggert/OceanPlatformControl,
branch ``multi_agent`` (paths relative to its root; "the run notebook" is
``scripts/nicolas/scripts_for_exp_runs/c3_multi_ag/multi_ag_running_on_c3.ipynb``, "the
inspect notebook"
``scripts/nicolas/scripts_for_exp_runs/c3_multi_ag/inspect_metrics_from_csv.ipynb``).

Degrees and kilometres
    ``ocean_navigation_simulator/utils/units.py``: a ``Distance`` is stored in degrees and
    1 degree = 111 120 m (``_METERS_PER_DEG_LAT_LON``, :data:`METERS_PER_DEGREE`), whatever
    the direction.
Simulator graph distance (collisions, IPM)
    ``PlatformStateSet.get_distance_btw_platforms`` (``environment/PlatformState.py``) is
    ``SpatialPoint.haversine``: the central angle of ``units.haversine_rad_from_deg`` in
    degrees, i.e. d = (180/pi) 2 asin(sqrt(sin^2(dphi/2) + cos phi_i cos phi_j sin^2(dlambda/2)))
    x 111 120 m (:func:`haversine_distances`; a sphere of radius 111 120 x 180/pi m).
Hysteresis graph (collisions, IPM)
    ``MultiAgent.set_graph`` / ``MultiAgent.update_graph`` (``environment/MultiAgent.py``),
    run config ``communication_thrsld`` 9 km, ``epsilon_margin`` 0.3 km,
    ``collision_thrsld`` 0.1 km (the run notebook): at t_0 the edge {i, j} exists iff
    d_ij < R_com; afterwards an existing edge is removed iff d_ij >= R_com and a missing one
    added iff d_ij < R_com - eps (:func:`hysteresis_adjacency`).
Collision
    ``MultiAgent.get_collisions`` + ``log_metrics``: Number_of_collision = sum over every
    recorded instant of the hysteresis-graph edges with d_ij < R_coll; the inspect notebook's
    collision rate counts missions with Number_of_collision > 0. (A pair closer than
    R_coll < R_com - eps is always an edge, so this is "min pair distance < R_coll", strict.)
IPM
    ``MultiAgent.get_isolate_nodes`` + ``log_metrics``: M(t_k) = number of degree-0
    vertices of the hysteresis graph at every recorded instant, IPM =
    simpson(M, t - t_0) / (t_K - t_0), with scipy 1.9.3 (``setup/multi_agent_req.txt``),
    whose ``simpson`` averages two Simpson + trapezoid splits for an even number of samples
    (``even='avg'``; :func:`simpson_avg`).
lambda2 and disconnection
    The run notebook, ``norm_2``, ``compute_fiedler_val`` and
    ``get_metrics_as_df_laplacian``, recomputed from the saved trajectories: every 6th state
    (``range(0, T, 6)`` at ``dt_in_s`` 600 s, i.e. the instants t_0 + 3600 s k,
    :func:`hourly_mask`); a directed 0/1 adjacency A_ij = [d_nb(i, j) < R_com - eps] (r_km =
    9 - 0.3) with the notebook distance (:func:`notebook_distances`)

        d_nb(i, j) = 111 120 m x sqrt(((lon_i - lon_j) cos(lat_i) pi/180)^2 + (lat_i - lat_j)^2),

    lon, lat in degrees and ``np.cos`` applied to the latitude *in degrees* (as radians), so
    an east-west gap is scaled by cos(lat_i [rad]) pi/180 (about 0.017 at lat 25: nearly
    invisible) and A need not be symmetric (row i uses lat_i). L = diag(sum_j A_ij) - A;
    lambda_2 = Re(second element of ``np.unique(np.linalg.eigvals(L))``), the second
    smallest *distinct* computed eigenvalue (:func:`distinct_lambda2`); fiedler_min is its
    minimum over the sampled instants (:func:`fiedler_min`, stored signed as ``lambda2_min``).
    The inspect notebook (``get_metrics_summary``) calls a mission disconnected iff
    fiedler_min < 1e-20 (:data:`DISCONNECTION_THRESHOLD`) and reports the mean of |fiedler_min|.
    Consequence: with exactly repeated zero eigenvalues a disconnected graph gets the
    smallest *positive* eigenvalue (an isolated vessel beside a linked pair: lambda_2 = 2,
    "connected"), while rounding noise (two distinct values ~1e-17) can give ~0; a graph
    with a single distinct eigenvalue (all vessels isolated) raised ``IndexError`` there and
    the mission was skipped: here lambda2_min and disconnection are then NaN.
d_min(T) and reaching the target
    The run notebook's step loop with ``Arena.final_distance_to_target`` and
    ``Arena.problem_status`` (``environment/Arena.py``) and ``NavigationProblem.distance`` /
    ``is_done`` (``environment/NavigationProblem.py``, ``SpatialPoint.distance``): the
    target distance is Euclidean in degrees, g_i(t) = max(sqrt(dlon^2 + dlat^2) - r_deg, 0)
    (no cos(lat) at all), taken after each step (t_1, ..., t_K; not t_0);
    d_min(T) = mean_i min_k g_i(t_k) x 111 120 m (``Arena.save_metrics_to_log``:
    ``np.mean(min_distances_to_target)``). Vessel i reached the target iff
    sqrt(dlon^2 + dlat^2) <= r_deg at some step k >= 1 at which it is neither timed out
    (t_k - t_0 >= T_timeout, here the mission duration) nor stranded (the order of
    ``problem_status``); ``reached_fraction`` is "Reaching_target".
End of the run
    The step loop stops as soon as one vessel has a negative status (timed out, stranded,
    outside the arena): here the trajectory is cut at the first instant at which a vessel
    is stranded (the arena-boundary check has no counterpart here).

Without a geographic frame (analytic worlds) there are no degrees: the plane's Euclidean
distance replaces the haversine, the notebook and the degree distances (radius in metres);
every other convention above applies.
"""

from __future__ import annotations

import math

import numpy as np
import xarray as xr
from scipy.integrate import simpson

from safeswarm import _libm as libm
from safeswarm.config import SwarmParams
from safeswarm.evaluation._paper_kernels import (
    haversine_graph,
    hysteresis_steps,
    mirrored,
    triangle_terms,
)
from safeswarm.evaluation._paper_lambda2 import distinct_lambda2, fiedler_min
from safeswarm.geo import m_to_deg
from safeswarm.trajectory import trajectory_mission, trajectory_params

__all__ = [
    "DISCONNECTION_THRESHOLD",
    "KEYS",
    "METERS_PER_DEGREE",
    "PREFIX",
    "SAMPLE_INTERVAL",
    "distinct_lambda2",
    "evaluate_paper_code",
    "fiedler_min",
    "haversine_distances",
    "hourly_mask",
    "hysteresis_adjacency",
    "hysteresis_series",
    "notebook_distances",
    "simpson_avg",
]

#: Prefix of the study-row columns of :func:`evaluate_paper_code`.
PREFIX = "paper_code_"
#: The keys of :func:`evaluate_paper_code` (those of :func:`safeswarm.evaluation.metrics.evaluate`).
KEYS: tuple[str, ...] = (
    "collision",
    "min_pair_distance",
    "disconnection",
    "lambda2_min",
    "ipm",
    "dmin_target",
    "reached_fraction",
)
#: Metres per degree of the original ``units.Distance`` (111.12 km, any direction).
METERS_PER_DEGREE = 111_120.0
#: A mission is disconnected iff its fiedler_min is below this (the inspect notebook).
DISCONNECTION_THRESHOLD = 1e-20
#: lambda2 is sampled at the instants t_0 + k x this [s] (every 6th 600 s state).
SAMPLE_INTERVAL = 3600.0
#: Pair distances are computed for as many instants at once as fit this many entries.
_BLOCK_ENTRIES = 1_000_000


def haversine_distances(lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
    """Pairwise haversine distances [m] in the original's units, shape (N, N).

    d_ij = (180/pi) * 2 asin(sqrt(sin^2((phi_j - phi_i)/2)
    + cos(phi_i) cos(phi_j) sin^2((lambda_j - lambda_i)/2))) * 111 120 m,
    with lambda, phi the longitudes and latitudes in radians.

    Parameters
    ----------
    lon, lat : array (..., N)
        Positions in degrees; leading axes (instants) give one (N, N) matrix each.
    """
    lam, phi = np.radians(np.asarray(lon, float)), np.radians(np.asarray(lat, float))
    shape, n = lam.shape, lam.shape[-1]
    lam, phi = lam.reshape(-1, n), phi.reshape(-1, n)
    # the formula is symmetric bit for bit: one triangle (i < j), mirrored
    dlam, dphi, cos_cos = triangle_terms(lam, phi, np.cos(phi))
    a = np.sin(dphi / 2) ** 2 + cos_cos * np.sin(dlam / 2) ** 2
    pairs = np.degrees(2 * libm.arcsin(np.sqrt(np.clip(a, 0.0, 1.0)))) * METERS_PER_DEGREE
    return mirrored(pairs, n).reshape(*shape, n)


def notebook_distances(lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
    """The run notebook's ``norm_2`` distances [m], shape (N, N), row i using lat_i.

    d_ij = 111 120 m * sqrt(((lon_i - lon_j) cos(lat_i) pi / 180)^2 + (lat_i - lat_j)^2),
    lon, lat in degrees and cos taking the latitude in degrees as radians (as
    ``np.cos(x_i[1])`` did). Not symmetric when the latitudes differ.

    Parameters
    ----------
    lon, lat : array (..., N)
        Positions in degrees; leading axes (instants) give one (N, N) matrix each.
    """
    lon, lat = np.asarray(lon, float), np.asarray(lat, float)
    east = (lon[..., :, None] - lon[..., None, :]) * np.cos(lat)[..., :, None] * np.pi / 180
    north = lat[..., :, None] - lat[..., None, :]
    return np.sqrt(east**2 + north**2) * METERS_PER_DEGREE


def _planar_distances(xy: np.ndarray) -> np.ndarray:
    """Euclidean pairwise distances [m] of positions (..., N, 2), shape (..., N, N)."""
    diff = xy[..., :, None, :] - xy[..., None, :, :]
    return np.hypot(diff[..., 0], diff[..., 1])


def _planar_graph(q: np.ndarray, params: SwarmParams) -> tuple[np.ndarray, int, float]:
    """(isolated counts, collisions, least pair distance) of the hysteresis graph in the plane.

    :func:`hysteresis_series` over the Euclidean distances of positions q (K, N, 2), a block of
    instants at a time, with the R_com, epsilon and R_coll of ``params``.
    """
    nt, n = q.shape[:2]
    isolated = np.zeros(nt)
    n_collisions, pair_min = 0, math.inf
    adj = None
    iu = np.triu_indices(n, k=1)
    block = max(1, _BLOCK_ENTRIES // (n * n))
    for k0 in range(0, nt, block):
        distances = _planar_distances(q[k0 : k0 + block])
        adj, isolated[k0 : k0 + len(distances)], collisions = hysteresis_series(
            distances, params.r_com, params.epsilon, params.r_coll, adj
        )
        n_collisions += collisions
        if n > 1:
            pair_min = min(pair_min, float(distances[:, iu[0], iu[1]].min()))
    return isolated, n_collisions, pair_min


def hysteresis_adjacency(
    distances: np.ndarray, r_com: float, epsilon: float, previous: np.ndarray | None
) -> np.ndarray:
    """The communication graph after one update of ``MultiAgent.update_graph``.

    With no ``previous`` graph (``set_graph``, at t_0): A_ij = [d_ij < R_com]. Otherwise
    A_ij = [d_ij < R_com] where the edge existed and [d_ij < R_com - eps] where it did not.
    The diagonal is False.

    Parameters
    ----------
    distances : array (N, N)
        Symmetric pair distances [m].
    r_com, epsilon : float
        Communication range and hysteresis margin [m].
    previous : bool array (N, N) or None
        The graph at the instant before.
    """
    keep = distances < r_com
    if previous is None:
        adj = keep
    else:
        adj = np.where(previous, keep, distances < r_com - epsilon)
    np.fill_diagonal(adj, False)
    return adj


def hysteresis_series(
    distances: np.ndarray,
    r_com: float,
    epsilon: float,
    r_coll: float,
    previous: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray, int]:
    """:func:`hysteresis_adjacency` instant after instant, with what the notebook counted.

    For distances (K, N, N) and the graph before them (``previous``, or None at t_0): the
    graph after the last instant, the isolated count #{i : no edge of i} at each instant (K,)
    and the collisions sum_k #{i < j : A_ij(t_k) and d_ij(t_k) < R_coll}. One compiled pass,
    the same comparisons as the per-instant updates.
    """
    distances = np.ascontiguousarray(distances, dtype=float)
    k, n = distances.shape[0], distances.shape[-1]
    if distances.shape != (k, n, n):
        raise ValueError(f"distances: expected (K, N, N), got {distances.shape}")
    start = np.zeros((n, n), dtype=bool) if previous is None else np.asarray(previous, bool)
    return hysteresis_steps(distances, r_com, epsilon, r_coll, start, previous is not None)


def simpson_avg(y: np.ndarray, x: np.ndarray) -> float:
    """Composite Simpson integral of samples ``y`` at ``x``, as scipy 1.9.3's default.

    For an odd number of samples, Simpson's rule on unevenly spaced x
    (:func:`scipy.integrate.simpson`). For an even number n (``even='avg'``): the mean of
    [Simpson on samples 0..n-2 + trapezoid on the last interval] and [trapezoid on the
    first interval + Simpson on samples 1..n-1]. Two samples: the trapezoid; one: 0.
    """
    y, x = np.asarray(y, float), np.asarray(x, float)
    n = y.size
    if n < 2:
        return 0.0
    if n == 2:
        return float(0.5 * (x[1] - x[0]) * (y[0] + y[1]))
    if n % 2 == 1:
        return float(simpson(y, x=x))
    last = 0.5 * (x[-1] - x[-2]) * (y[-1] + y[-2]) + simpson(y[:-1], x=x[:-1])
    first = 0.5 * (x[1] - x[0]) * (y[0] + y[1]) + simpson(y[1:], x=x[1:])
    return float(0.5 * (last + first))


def hourly_mask(t: np.ndarray, interval: float = SAMPLE_INTERVAL) -> np.ndarray:
    """True at the instants whose offset from t_0 is a multiple of ``interval`` [s] (to 1e-6 s).

    These are the states the notebook sampled with ``range(0, T, 6)`` at 600 s steps.
    """
    offset = np.asarray(t, float) - t[0]
    return np.abs(offset - interval * np.round(offset / interval)) <= 1e-6


def _end_index(stranded: np.ndarray) -> int:
    """Index of the last instant the original step loop recorded.

    The first instant at which a vessel is stranded, else the last one.
    """
    hit = np.flatnonzero(stranded.any(axis=1))
    return int(hit[0]) if hit.size else stranded.shape[0] - 1


def evaluate_paper_code(
    traj: xr.Dataset, params: SwarmParams | None = None
) -> dict[str, float | bool]:
    """Table I metrics of one mission as the original code computed them (module doc).

    Notation: recorded instants t_0 < ... < t_K (cut at the first stranding), positions
    converted to lon/lat with the mission frame. Keys (those of
    :func:`safeswarm.evaluation.metrics.evaluate`, plain Python values):

    ``collision`` [bool], ``min_pair_distance`` [m]
        sum_k #{hysteresis edges with d_ij(t_k) < R_coll} > 0; the minimum haversine pair
        distance over all instants (inf for one vessel).
    ``disconnection`` [bool or NaN], ``lambda2_min`` [-]
        fiedler_min = min over hourly instants of :func:`distinct_lambda2` of the graph
        A_ij = [d_nb(i, j) < R_com - eps]; disconnection iff fiedler_min < 1e-20. Both NaN
        when an instant has a single distinct eigenvalue.
    ``ipm`` [vessels]
        :func:`simpson_avg` of the isolated count of the hysteresis graph over t - t_0,
        divided by t_K - t_0 (M(t_0) when K = 0).
    ``dmin_target`` [m]
        ``mean_i min_{k >= 1} max(|p_i(t_k) - c|_deg - r_deg, 0) x 111 120 m``.
    ``reached_fraction`` [-]
        Fraction of vessels with ``|p_i(t_k) - c|_deg <= r_deg`` at a step k >= 1 with
        t_k - t_0 < T and not stranded.

    Parameters
    ----------
    traj : xarray.Dataset
        A trajectory (:func:`safeswarm.trajectory.trajectory_dataset`).
    params : SwarmParams, optional
        R_com, epsilon, R_coll (default: the trajectory's own).
    """
    params = trajectory_params(traj) if params is None else params
    mission = trajectory_mission(traj)
    q = np.asarray(traj["position"].transpose("time", "agent", "component").values, float)
    t = np.asarray(traj["time"].values, float)
    stranded = np.asarray(traj["stranded"].transpose("time", "agent").values, bool)
    end = _end_index(stranded)
    q, t, stranded = q[: end + 1], t[: end + 1], stranded[: end + 1]
    nt, n = q.shape[:2]

    frame = mission.frame
    target = np.asarray(mission.target_xy, float)
    radii = (params.r_com, params.r_com - params.epsilon, params.r_coll)
    if frame is not None:
        lon, lat = frame.to_lonlat(q[..., 0], q[..., 1])
        target_lon, target_lat = frame.to_lonlat(target[0], target[1])
        gap = np.hypot(lon - float(target_lon), lat - float(target_lat))  # degrees
        radius, to_m = m_to_deg(mission.target_radius), METERS_PER_DEGREE
        phi = np.radians(lat)  # the haversine distances of every instant, as needed
        isolated, n_collisions, pair_min = haversine_graph(
            np.radians(lon), phi, np.cos(phi), np.array(radii), METERS_PER_DEGREE
        )

        def sampled_distances(k: np.ndarray) -> np.ndarray:
            return notebook_distances(lon[k], lat[k])

    else:  # no degrees: the plane's distances for all three
        gap = np.linalg.norm(q - target, axis=2)
        radius, to_m = mission.target_radius, 1.0
        isolated, n_collisions, pair_min = _planar_graph(q, params)

        def sampled_distances(k: np.ndarray) -> np.ndarray:
            return _planar_distances(q[k])

    hourly = np.flatnonzero(hourly_mask(t))
    graphs = []
    block = max(1, _BLOCK_ENTRIES // (n * n))  # instants whose (N, N) distances go at once
    for k0 in range(0, hourly.size, block):
        for a in sampled_distances(hourly[k0 : k0 + block]) < radii[1]:
            np.fill_diagonal(a, False)
            graphs.append(a)
    lowest = fiedler_min(graphs)

    duration = float(t[-1] - t[0])
    ipm = simpson_avg(isolated, t - t[0]) / duration if nt > 1 else float(isolated[0])

    steps = slice(1, None) if nt > 1 else slice(None)
    dmin = np.maximum(gap[steps] - radius, 0.0).min(axis=0).mean() * to_m
    live = ((t - t[0]) < mission.duration)[:, None] & ~stranded
    reached = ((gap <= radius) & live)[steps].any(axis=0)

    return {
        "collision": n_collisions > 0,
        "min_pair_distance": pair_min,
        "disconnection": math.nan if math.isnan(lowest) else lowest < DISCONNECTION_THRESHOLD,
        "lambda2_min": lowest,
        "ipm": float(ipm),
        "dmin_target": float(dmin),
        "reached_fraction": float(reached.mean()),
    }
