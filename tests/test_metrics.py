"""Per-mission metrics on hand-built trajectories with hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from safeswarm import SwarmParams
from safeswarm.evaluation.metrics import UNITS, evaluate, time_series
from safeswarm.filters.base import FilterStatus
from safeswarm.missions import Mission
from safeswarm.trajectory import trajectory_dataset

H = 3600.0
PARAMS = SwarmParams()  # R_com 9 km, R_coll 100 m, u_max 0.1 m/s


def mission_for(position: np.ndarray, target=(500_000.0, 0.0), radius=11_100.0) -> Mission:
    return Mission(t0=0.0, starts=position[0], target=target, target_radius=radius)


def traj_of(times, position, params=PARAMS, mission=None, **arrays):
    position = np.asarray(position, float)
    mission = mission or mission_for(position)
    return trajectory_dataset(
        np.asarray(times, float), position, params=params, mission=mission, **arrays
    )


def on_x_axis(xs) -> np.ndarray:
    """Positions (T, N, 2) on the x axis from x coordinates (T, N)."""
    xs = np.asarray(xs, float)
    return np.stack([xs, np.zeros_like(xs)], axis=-1)


def chain_pulled_apart(times, t_jump):
    """Vessels at x = 0, 5, 10 km; the last jumps to 30 km at t >= t_jump."""
    times = np.asarray(times, float)
    xs = np.tile([0.0, 5000.0, 10_000.0], (len(times), 1))
    xs[times >= t_jump, 2] = 30_000.0
    return traj_of(times, on_x_axis(xs))


# --- connectivity: lambda_2, disconnection, IPM --------------------------------------------


def test_chain_pulled_apart_uniform_steps():
    times = np.arange(7) * H  # 0..6 h, the last vessel leaves at 3 h
    traj = chain_pulled_apart(times, 3 * H)
    ts = time_series(traj, PARAMS)
    # P_3 before: lambda_2 = 2 (1 - cos(pi / 3)) = 1; after: one isolated vertex, 0
    np.testing.assert_allclose(ts["lambda2"].values, [1, 1, 1, 0, 0, 0, 0], atol=1e-12)
    np.testing.assert_array_equal(ts["isolated"].values, [0, 0, 0, 1, 1, 1, 1])
    m = evaluate(traj, PARAMS)
    assert m["disconnection"] is True
    assert m["lambda2_min"] == pytest.approx(0.0, abs=1e-12)
    # M = 1 held on [3 h, 6 h): IPM = 3 h / 6 h
    assert m["ipm"] == pytest.approx(0.5, rel=1e-12)
    assert m["duration"] == 6 * H
    assert m["n_agents"] == 3


def test_ipm_uses_left_rectangles_on_uneven_steps():
    times = np.array([0.0, 1.0, 3.0, 4.0, 10.0]) * H
    traj = chain_pulled_apart(times, 3 * H)  # isolated at the instants 3, 4, 10 h
    # held from 3 h to 4 h and from 4 h to 10 h; the last instant carries no weight
    assert evaluate(traj, PARAMS)["ipm"] == pytest.approx(7.0 / 10.0, rel=1e-12)
    # (the mean of the samples would be 3/5, the trapezoid rule 6.5/10)


def test_ipm_counts_every_isolated_vessel():
    times = np.array([0.0, 2.0, 3.0]) * H
    xs = [[0.0, 5000.0, 10_000.0], [0.0, 20_000.0, 40_000.0], [0.0, 20_000.0, 40_000.0]]
    m = evaluate(traj_of(times, on_x_axis(xs)), PARAMS)
    assert m["ipm"] == pytest.approx(3.0 * 1.0 / 3.0, rel=1e-12)  # 3 vessels for 1 h of 3 h


def test_connected_fleet_lambda2_min_is_the_weakest_graph():
    # 4 vessels: a 2 km square (K_4, lambda_2 = 4), then a line at 5 km spacing (P_4)
    square = np.array([[0.0, 0.0], [2000.0, 0.0], [2000.0, 2000.0], [0.0, 2000.0]])
    path = on_x_axis([[0.0, 5000.0, 10_000.0, 15_000.0]])[0]
    pos = np.stack([square, path, square])
    m = evaluate(traj_of([0.0, H, 2 * H], pos), PARAMS)
    assert m["disconnection"] is False
    assert m["lambda2_min"] == pytest.approx(2.0 - math.sqrt(2.0), rel=1e-12)
    assert m["ipm"] == 0.0
    ts = time_series(traj_of([0.0, H, 2 * H], pos), PARAMS)
    assert ts["lambda2"].values[0] == pytest.approx(4.0, rel=1e-12)


def test_params_default_to_the_trajectory_attributes():
    traj = chain_pulled_apart(np.arange(4) * H, 2 * H)
    wide = SwarmParams(r_com=26_000.0)  # the 30 km vessel is 25 km from the middle one
    own, given = evaluate(traj), evaluate(traj, PARAMS)
    assert math.isnan(own.pop("mean_time_to_target")) and math.isnan(
        given.pop("mean_time_to_target")
    )
    assert own == given
    m = evaluate(traj, wide)
    assert m["disconnection"] is False and m["ipm"] == 0.0


# --- collisions ------------------------------------------------------------------------------


def crossing(offset_y: float, x0: float) -> np.ndarray:
    """Two vessels on the x axis moving toward each other at 1000 m per step (k = 0..4)."""
    k = np.arange(5.0)
    a = np.stack([-x0 + 1000.0 * k, np.zeros(5)], axis=1)
    b = np.stack([x0 - 1000.0 * k, np.full(5, offset_y)], axis=1)
    return np.stack([a, b], axis=1)


def test_head_on_crossing_collides():
    # separations 4040, 2040, 40, 1960, 3960 m
    m = evaluate(traj_of(600.0 * np.arange(5), crossing(0.0, 2020.0)), PARAMS)
    assert m["min_pair_distance"] == pytest.approx(40.0, abs=1e-9)
    assert m["collision"] is True


def test_passing_at_200_m_does_not_collide():
    # x separations 4000, 2000, 0, 2000, 4000 at a lateral offset of 200 m
    m = evaluate(traj_of(600.0 * np.arange(5), crossing(200.0, 2000.0)), PARAMS)
    assert m["min_pair_distance"] == pytest.approx(200.0, abs=1e-9)
    assert m["collision"] is False


def test_collision_threshold_is_inclusive_and_uses_params():
    pos = on_x_axis([[0.0, 100.0, 5000.0]])  # exactly R_coll apart: d > R_coll is violated
    m = evaluate(traj_of([0.0], pos), PARAMS)
    assert m["min_pair_distance"] == 100.0 and m["collision"] is True
    assert evaluate(traj_of([0.0], pos), SwarmParams(r_coll=99.0))["collision"] is False
    assert m["duration"] == 0.0 and m["ipm"] == 0.0  # one instant: IPM = M(t_0)


def test_single_vessel():
    m = evaluate(traj_of([0.0, H], on_x_axis([[0.0], [10.0]])), PARAMS)
    assert m["min_pair_distance"] == math.inf and m["collision"] is False
    assert m["ipm"] == 1.0 and m["lambda2_min"] == 0.0 and m["disconnection"] is True


# --- target ----------------------------------------------------------------------------------


def test_dmin_target_from_the_centroid():
    # two vessels at y = +-3 km moving east, centroid from (0, 0) to (60 km, 0) and back
    cx = np.array([0.0, 30_000.0, 60_000.0, 50_000.0])
    pos = np.stack(
        [np.stack([cx, np.full(4, 3000.0)], 1), np.stack([cx, np.full(4, -3000.0)], 1)], 1
    )
    mission = mission_for(pos, target=(100_000.0, 30_000.0), radius=10_000.0)
    m = evaluate(traj_of(H * np.arange(4), pos, mission=mission), PARAMS)
    assert m["dmin_target"] == pytest.approx(50_000.0 - 10_000.0, rel=1e-12)  # 3-4-5 triangle
    assert m["reached_fraction"] == 0.0
    assert math.isnan(m["mean_time_to_target"])


def test_dmin_target_zero_inside_the_disk():
    pos = on_x_axis([[0.0, 2000.0], [95_000.0, 97_000.0]])  # centroid at 96 km, 4 km off
    mission = mission_for(pos, target=(100_000.0, 0.0), radius=5000.0)
    assert evaluate(traj_of([0.0, H], pos, mission=mission), PARAMS)["dmin_target"] == 0.0


def test_reached_fraction_and_mean_time_to_target():
    target, radius = (100_000.0, 0.0), 11_100.0
    edge = 100_000.0 - radius  # exactly on the disk boundary: counts as reached
    xs = [
        [0.0, 1.0, 2.0],  # apart: a mission refuses coincident starts
        [50_000.0, 0.0, 0.0],
        [100_000.0, 40_000.0, 1000.0],  # vessel 0 inside at 2 h
        [60_000.0, edge, 2000.0],  # vessel 0 has left again; vessel 1 on the boundary at 3 h
        [60_000.0, edge - 1.0, 3000.0],  # vessel 2 never reaches
    ]
    pos = on_x_axis(xs)
    mission = mission_for(pos, target=target, radius=radius)
    m = evaluate(traj_of(H * np.arange(5), pos, mission=mission), PARAMS)
    assert m["reached_fraction"] == pytest.approx(2.0 / 3.0, rel=1e-12)
    assert m["mean_time_to_target"] == pytest.approx((2 * H + 3 * H) / 2.0, rel=1e-12)


def test_time_to_target_is_measured_from_the_first_instant():
    pos = on_x_axis([[0.0], [100_000.0]])
    mission = mission_for(pos, target=(100_000.0, 0.0))
    traj = traj_of([1000.0, 1000.0 + 5 * H], pos, mission=mission)
    assert evaluate(traj, PARAMS)["mean_time_to_target"] == pytest.approx(5 * H, rel=1e-12)


# --- controls, weights, solver status, stranding ---------------------------------------------


def test_mean_interference_with_heterogeneous_u_max():
    params = SwarmParams(u_max=np.array([0.1, 0.2]))
    pos = on_x_axis([[0.0, 1000.0], [0.0, 1000.0]])
    u_perf = np.zeros((2, 2, 2))
    u_perf[:, :, 0] = [0.1, 0.2]
    u = u_perf.copy()
    u[0, 0] = [0.0, 0.0]  # |du| = 0.1 over u_max 0.1 -> 1
    u[0, 1] = [0.2, 0.0] - np.array([0.12, -0.16])  # |du| = 0.2 over 0.2 -> 1
    u[1, 1] = [0.2 - 0.06, 0.08]  # |du| = 0.1 over 0.2 -> 0.5; vessel 0 at t1 untouched: 0
    mission = mission_for(pos)
    traj = trajectory_dataset([0.0, 600.0], pos, params=params, mission=mission, u_perf=u_perf, u=u)
    assert evaluate(traj, params)["mean_interference"] == pytest.approx(2.5 / 4.0, rel=1e-12)


def test_weight_status_and_stranded_counts():
    n, nt = 3, 4
    pos = on_x_axis(np.tile([0.0, 5000.0, 10_000.0], (nt, 1)))
    weight = np.array([[0.2, 0.4, 0.6]] * nt)
    weight[3] = [1.0, 1.0, 1.0]
    status = np.zeros((nt, n), np.int8)
    status[1, 0] = status[2, 0] = status[2, 2] = FilterStatus.RELAXED
    status[3, 1] = FilterStatus.FAILED
    stranded = np.zeros((nt, n), bool)
    stranded[1:, 2] = True  # vessel 2 strands at t1 and stays
    stranded[2, 0] = True  # only at an intermediate instant: not counted at the end
    traj = traj_of(600.0 * np.arange(nt), pos, weight=weight, status=status, stranded=stranded)
    m = evaluate(traj, PARAMS)
    assert m["mean_weight"] == pytest.approx((3 * 1.2 + 3.0) / 12.0, rel=1e-12)
    assert m["steps_relaxed"] == 3
    assert m["steps_failed"] == 1
    assert m["failure_rate"] == pytest.approx(1.0 / 12.0, rel=1e-12)
    assert m["stranded_count"] == 1
    assert m["mean_interference"] == 0.0  # default controls are all zero


def test_result_is_a_flat_row_of_python_scalars():
    m = evaluate(chain_pulled_apart(np.arange(3) * H, H), PARAMS)
    assert set(m) == set(UNITS)
    for key, value in m.items():
        assert type(value) in (bool, int, float), key


# --- streamed evaluation equals the all-pairs reference (issue 14) ---------------------------


def reference_evaluate(traj, params=PARAMS) -> dict:
    """The metrics' graph part as computed before issue 14: all pairwise distances of every
    instant at once, a (T, N, N) array, and the dense eigensolver. Slow, obviously correct."""
    from safeswarm import graph

    q = np.asarray(traj["position"].transpose("time", "agent", "component").values, float)
    t = np.asarray(traj["time"].values, float)
    nt, n = q.shape[:2]
    d = graph.pairwise_distances(q)
    adj = (d < params.r_com) & ~np.eye(n, dtype=bool)
    iu = np.triu_indices(n, k=1)
    dmin = d[:, iu[0], iu[1]].min(axis=1) if n > 1 else np.full(nt, np.inf)
    lam2 = np.atleast_1d(graph.algebraic_connectivity(adj))
    isolated = np.atleast_1d(graph.isolated_count(adj)).astype(float)
    duration = float(t[-1] - t[0])
    ipm = float(isolated[:-1] @ np.diff(t) / duration) if nt > 1 else float(isolated[0])
    return {
        "lambda2": lam2,
        "isolated": isolated,
        "min_pair_distance_series": dmin,
        "collision": bool(dmin.min() <= params.r_coll),
        "min_pair_distance": float(dmin.min()),
        "disconnection": bool(lam2.min() <= graph.connectivity_tol(n)),
        "lambda2_min": float(lam2.min()),
        "ipm": ipm,
    }


def random_walk_fleet(rng, n: int, nt: int, spread: float, kind: str) -> np.ndarray:
    """Positions (nt, n, 2): a random walk of a fleet spread over ``spread`` metres.

    kind: "walk" (independent steps), "static" (the same graph at every instant),
    "contract" (shrinking towards the centroid: edges only added), "collide" (two vessels
    meet at one instant, one pair coincides at another).
    """
    xy0 = rng.uniform(0.0, spread, size=(n, 2))
    if kind == "static":
        return np.repeat(xy0[None], nt, axis=0)
    if kind == "contract":
        scale = np.linspace(1.0, 0.4, nt)[:, None, None]
        c = xy0.mean(axis=0)
        return c + (xy0 - c) * scale
    steps = rng.normal(scale=spread * 0.02, size=(nt, n, 2))
    steps[0] = 0.0
    q = xy0 + np.cumsum(steps, axis=0)
    if kind == "collide" and n >= 2 and nt >= 3:
        q[1, 1] = q[1, 0] + [30.0, 40.0]  # 50 m apart: within R_coll
        q[2, 1] = q[2, 0]  # coincident
    return q


def fleet_cases():
    rng = np.random.default_rng(14)
    cases = []
    for k in range(40):
        n = int(rng.integers(2, 61))
        spread = float(rng.choice([6000.0, 20_000.0, 5000.0 * np.sqrt(n), 60_000.0]))
        kind = ["walk", "static", "contract", "collide"][k % 4]
        cases.append((n, spread, kind, int(rng.integers(2**31))))
    cases += [(1, 1000.0, "walk", 1), (1, 1000.0, "static", 2), (2, 100.0, "collide", 3)]
    return cases


def assert_matches_reference(traj, params=PARAMS):
    n = traj.sizes["agent"]
    ref = reference_evaluate(traj, params)
    got = evaluate(traj, params)
    ts = time_series(traj, params)
    tau = graph_tol(n)
    for key in ("collision", "disconnection"):
        assert got[key] is ref[key], key
    np.testing.assert_array_equal(ts["isolated"].values, ref["isolated"])
    for key in ("min_pair_distance", "ipm"):
        assert got[key] == pytest.approx(ref[key], rel=1e-9, abs=0.0), key
    np.testing.assert_allclose(
        ts["min_pair_distance"].values, ref["min_pair_distance_series"], rtol=1e-9, atol=0.0
    )
    # lambda_2: 1e-9 relative where connected; exactly 0 where the dense value is the
    # rounding noise (<= tau(N)) of a disconnected graph
    lam_ref = ref["lambda2"]
    connected = lam_ref > tau
    lam = ts["lambda2"].values
    np.testing.assert_allclose(lam[connected], lam_ref[connected], rtol=1e-9, atol=0.0)
    assert np.all(lam[~connected] == 0.0)
    if ref["lambda2_min"] > tau:
        assert got["lambda2_min"] == pytest.approx(ref["lambda2_min"], rel=1e-9, abs=0.0)
    else:
        assert got["lambda2_min"] == 0.0
    return ref


def graph_tol(n):
    from safeswarm.graph import connectivity_tol

    return connectivity_tol(n)


@pytest.mark.parametrize("path", ["dense", "sparse", "sparse-lanczos"])
def test_streamed_metrics_equal_the_all_pairs_reference(path, monkeypatch):
    from safeswarm import graph, metrics

    if path != "dense":  # force the neighbour-query path on small fleets
        monkeypatch.setattr(metrics, "DENSE_MAX_AGENTS", 0)
    if path == "sparse-lanczos":  # and the sparse eigensolver
        monkeypatch.setattr(graph, "DENSE_EIGEN_MAX_VERTICES", 0)
    else:
        monkeypatch.setattr(metrics, "CHUNK_ENTRIES", 5000)  # several chunks of instants
    seen = {"connected": 0, "disconnected": 0, "collision": 0}
    for n, spread, kind, seed in fleet_cases():
        pos = random_walk_fleet(np.random.default_rng(seed), n, 12, spread, kind)
        ref = assert_matches_reference(traj_of(600.0 * np.arange(12), pos))
        seen["connected" if not ref["disconnection"] else "disconnected"] += 1
        seen["collision"] += ref["collision"]
    assert min(seen.values()) >= 3, seen  # the cases cover every regime


def test_streamed_metrics_single_instant_and_single_vessel(monkeypatch):
    from safeswarm import metrics

    for dense_max in (64, 0):
        monkeypatch.setattr(metrics, "DENSE_MAX_AGENTS", dense_max)
        assert_matches_reference(traj_of([0.0], on_x_axis([[0.0, 100.0, 5000.0]])))
        assert_matches_reference(traj_of([0.0, H], on_x_axis([[0.0], [10.0]])))
        assert_matches_reference(chain_pulled_apart(np.arange(7) * H, 3 * H))


def test_sparse_path_on_a_larger_fleet():
    """N = 150 > DENSE_MAX_AGENTS: neighbour queries and the Lanczos solver by default."""
    from safeswarm import metrics

    rng = np.random.default_rng(7)
    n = 150
    assert n > metrics.DENSE_MAX_AGENTS
    for kind in ("walk", "contract"):
        pos = random_walk_fleet(rng, n, 6, 4000.0 * np.sqrt(n), kind)
        assert_matches_reference(traj_of(600.0 * np.arange(6), pos))


@pytest.mark.parametrize("chunk_entries", [2**19, 3000])
def test_dense_lambda2_repeats_unchanged_graphs_bit_for_bit(monkeypatch, chunk_entries):
    """The dense path solves lambda_2 only where the graph changed (within and across
    chunks); every instant still equals its own eigensolve exactly."""
    from safeswarm import graph, metrics

    monkeypatch.setattr(metrics, "CHUNK_ENTRIES", chunk_entries)
    rng = np.random.default_rng(21)
    n, nt = 12, 80
    q = rng.uniform(0.0, 14_000.0, (n, 2)) + np.cumsum(rng.normal(0, 40.0, (nt, n, 2)), axis=0)
    q[30:45] = q[30]  # a run of identical instants
    q[20:25, 0] += 30_000.0  # vessel 0 away from t_20 (a chunk's first instant at 3000)
    adj = (graph.pairwise_distances(q) < PARAMS.r_com) & ~np.eye(n, dtype=bool)
    changes = int(np.any(adj[1:] != adj[:-1], axis=(1, 2)).sum())
    assert 3 <= changes <= nt // 2  # some graphs repeat, some change
    expected = graph.algebraic_connectivity(adj)
    expected[expected <= graph.connectivity_tol(n)] = 0.0
    lam2, _, _ = metrics._graph_series_dense(q, PARAMS.r_com, only_min=False)
    np.testing.assert_array_equal(lam2, expected)
