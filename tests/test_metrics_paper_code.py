"""The original code's Table I metrics (safeswarm.evaluation.paper_code) on hand-made
trajectories, each definition against a hand computation."""

from __future__ import annotations

import math

import numpy as np
import pytest

import safeswarm.evaluation.paper_code as pc
from safeswarm import SwarmParams
from safeswarm.evaluation.metrics import evaluate
from safeswarm.evaluation.paper_code import (
    DISCONNECTION_THRESHOLD,
    KEYS,
    METERS_PER_DEGREE,
    distinct_lambda2,
    evaluate_paper_code,
    haversine_distances,
    hourly_mask,
    hysteresis_adjacency,
    hysteresis_series,
    notebook_distances,
    simpson_avg,
)
from safeswarm.filters import Passthrough
from safeswarm.geo import LocalFrame, deg_to_m
from safeswarm.missions import Mission
from safeswarm.ocean import UniformFlow
from safeswarm.policies import StraightToTarget
from safeswarm.sim import simulate
from safeswarm.trajectory import trajectory_dataset

H = 3600.0
PARAMS = SwarmParams()  # R_com 9 km, eps 300 m, R_coll 100 m
FRAME = LocalFrame(-90.0, 25.0)
LON0, LAT0 = -90.0, 25.0
KM_DEG = 1000.0 / METERS_PER_DEGREE  # degrees of 1 km in the original's units


def geo_traj(times, lon, lat, *, target=(-88.0, 25.0), radius_deg=0.1, stranded=None):
    """A trajectory from lon/lat (T, N) [deg] through FRAME; duration = the time span."""
    times = np.asarray(times, float)
    x, y = FRAME.to_xy(np.asarray(lon, float), np.asarray(lat, float))
    pos = np.stack([x, y], axis=-1)
    tx, ty = FRAME.to_xy(target[0], target[1])
    mission = Mission(
        t0=float(times[0]),
        starts=pos[0],
        target=(float(tx), float(ty)),
        target_radius=deg_to_m(radius_deg),
        duration=float(times[-1] - times[0]),
        frame=FRAME,
    )
    extra = {} if stranded is None else {"stranded": np.asarray(stranded, bool)}
    return trajectory_dataset(times, pos, params=PARAMS, mission=mission, **extra)


def meridian(times, gaps_km):
    """Vessels on the meridian LON0, north of LAT0, separated by ``gaps_km`` (T, N - 1):
    their haversine distance in the original's units is exactly the gap sum."""
    gaps = np.atleast_2d(np.asarray(gaps_km, float))
    gaps = np.broadcast_to(gaps, (len(times), gaps.shape[1]))
    lat = LAT0 + KM_DEG * np.concatenate([np.zeros((len(times), 1)), np.cumsum(gaps, 1)], 1)
    return np.full_like(lat, LON0), lat


# --- distances -----------------------------------------------------------------------------


def test_notebook_distance_scales_east_west_gaps_by_cos_of_degrees_as_radians():
    lon, lat = np.array([0.0, 0.1]), np.array([25.0, 25.0])
    d = notebook_distances(lon, lat)
    # 0.1 deg x cos(25 rad) x pi/180 degrees, x 111.12 km
    want = 0.1 * 0.9912028118634736 * math.pi / 180 * 111_120.0
    assert d[0, 1] == pytest.approx(want, rel=1e-12) and want == pytest.approx(192.24, abs=0.01)
    # north-south: plain degrees x 111.12 km
    d = notebook_distances(np.zeros(2), np.array([25.0, 25.1]))
    assert d[0, 1] == pytest.approx(0.1 * 111_120.0, rel=1e-12)
    # row i uses lat_i: not symmetric
    d = notebook_distances(np.array([0.0, 1.0]), np.array([25.0, 26.0]))
    east_0, east_1 = math.cos(25.0) * math.pi / 180, math.cos(26.0) * math.pi / 180
    assert d[0, 1] == pytest.approx(math.hypot(east_0, 1.0) * 111_120.0, rel=1e-12)
    assert d[1, 0] == pytest.approx(math.hypot(east_1, 1.0) * 111_120.0, rel=1e-12)


def test_haversine_in_the_original_units():
    # on a meridian the central angle is the latitude difference
    d = haversine_distances(np.zeros(2), np.array([25.0, 25.1]))
    assert d[0, 1] == pytest.approx(0.1 * 111_120.0, rel=1e-9)
    # on the equator too, along it
    d = haversine_distances(np.array([10.0, 10.2]), np.zeros(2))
    assert d[1, 0] == pytest.approx(0.2 * 111_120.0, rel=1e-9)


@pytest.mark.parametrize("shape", [(865, 30), (30,), (2, 3, 7), (4, 1)])
def test_haversine_equals_the_broadcast_formula_bit_for_bit(shape):
    """The compiled triangle gives the numpy formula's values exactly (the committed rows'
    collision and distance cells depend on them), for any leading axes."""
    from safeswarm import _libm as libm

    rng = np.random.default_rng(4)
    lon, lat = rng.uniform(-98, -80, shape), rng.uniform(18, 31, shape)
    lam, phi = np.radians(lon), np.radians(lat)
    d_lam = lam[..., None, :] - lam[..., :, None]  # [i, j] = lam_j - lam_i
    d_phi = phi[..., None, :] - phi[..., :, None]
    cos = np.cos(phi)
    a = np.sin(d_phi / 2) ** 2 + cos[..., :, None] * cos[..., None, :] * np.sin(d_lam / 2) ** 2
    full = np.degrees(2 * libm.arcsin(np.sqrt(np.clip(a, 0.0, 1.0)))) * 111_120.0
    upper = np.triu(np.ones(shape[-1:] * 2, dtype=bool), 1)
    expected = np.where(upper, full, np.swapaxes(full, -1, -2))
    expected[..., np.arange(shape[-1]), np.arange(shape[-1])] = 0.0
    np.testing.assert_array_equal(haversine_distances(lon, lat), expected)


def test_east_west_pair_at_lat_25_is_linked_in_the_notebook_graph():
    """20 km apart east-west: disconnected and both isolated for the paper's definitions
    (and the simulator's hysteresis graph), one edge for the notebook's lambda2."""
    times = np.arange(3) * H
    dlon = 20.0 / (111.32 * math.cos(math.radians(25.0)))  # about 20 km on the ground
    lon = np.tile([LON0, LON0 + dlon], (3, 1))
    lat = np.full((3, 2), LAT0)
    traj = geo_traj(times, lon, lat)
    got = evaluate_paper_code(traj)
    nb = notebook_distances(lon[0], lat[0])[0, 1]
    assert nb == pytest.approx(dlon * math.cos(25.0) * math.pi / 180 * 111_120.0, rel=1e-6)
    assert nb < 400.0  # nearly invisible
    assert got["lambda2_min"] == pytest.approx(2.0, rel=1e-12)  # K_2
    assert got["disconnection"] is False
    assert got["ipm"] == pytest.approx(2.0, rel=1e-12)  # both isolated all the time
    assert evaluate(traj)["disconnection"] is True


# --- the graph of lambda2: threshold R_com - eps, distinct eigenvalues ------------------------


def test_link_at_8_8_km_exists_under_r_com_but_not_under_r_com_minus_eps():
    times = np.arange(3) * H
    traj = geo_traj(times, *meridian(times, [8.6, 8.6]))
    assert evaluate_paper_code(traj)["lambda2_min"] == pytest.approx(1.0, rel=1e-9)  # P_3
    traj = geo_traj(times, *meridian(times, [8.6, 8.8]))
    got = evaluate_paper_code(traj)
    # the 8.8 km link is dropped: an isolated vessel beside a linked pair, L's eigenvalues
    # {0, 0, 2}: the second *distinct* one is 2, and the mission counts as connected
    assert got["lambda2_min"] == pytest.approx(2.0, rel=1e-12)
    assert got["disconnection"] is False
    # under R_com (the paper's definition and the simulator graph) it is the path P_3
    assert evaluate(traj)["lambda2_min"] == pytest.approx(1.0, rel=1e-9)
    assert got["ipm"] == 0.0


def test_distinct_lambda2_on_hand_graphs():
    def graph(n, edges):
        a = np.zeros((n, n))
        for i, j in edges:
            a[i, j] = a[j, i] = 1
        return a

    star = graph(4, [(0, 1), (0, 2), (0, 3)])  # eigenvalues 0, 1, 1, 4
    assert distinct_lambda2(star) == pytest.approx(1.0, rel=1e-12)
    k4 = np.ones((4, 4)) - np.eye(4)  # 0, 4, 4, 4
    assert distinct_lambda2(k4) == pytest.approx(4.0, rel=1e-12)
    path = graph(3, [(0, 1), (1, 2)])  # 0, 1, 3
    assert distinct_lambda2(path) == pytest.approx(1.0, rel=1e-12)
    # repeated zero eigenvalue: the next distinct value, not 0
    assert distinct_lambda2(graph(3, [(1, 2)])) == pytest.approx(2.0, rel=1e-12)
    assert distinct_lambda2(graph(4, [(0, 1), (2, 3)])) == pytest.approx(2.0, rel=1e-12)
    # one distinct eigenvalue (all isolated): undefined
    assert math.isnan(distinct_lambda2(np.zeros((3, 3))))
    # a directed adjacency (rows: out-edges): L = [[1, -1], [0, 0]], eigenvalues 0, 1
    assert distinct_lambda2(np.array([[0.0, 1.0], [0.0, 0.0]])) == pytest.approx(1.0)


def test_all_isolated_at_a_sample_makes_lambda2_undefined():
    times = np.arange(3) * H
    traj = geo_traj(times, *meridian(times, [[4.0, 4.0], [20.0, 20.0], [4.0, 4.0]]))
    got = evaluate_paper_code(traj)
    assert math.isnan(got["lambda2_min"]) and math.isnan(got["disconnection"])


def test_disconnection_iff_lambda2_min_below_1e_20(monkeypatch):
    times = np.arange(3) * H
    traj = geo_traj(times, *meridian(times, [4.0, 4.0]))
    assert DISCONNECTION_THRESHOLD == 1e-20
    for value, expected in ((1e-21, True), (-1e-17, True), (1e-19, False), (0.5, False)):
        monkeypatch.setattr(pc, "fiedler_min", lambda graphs, v=value: v)
        got = evaluate_paper_code(traj)
        assert got["lambda2_min"] == value and got["disconnection"] is expected


def test_lambda2_is_sampled_hourly():
    """A triangle (lambda2 = 3) that is a path (lambda2 = 1) only at t = 30 min."""
    times = np.arange(13) * 600.0
    gaps = np.full((13, 2), 4.0)
    gaps[3] = 4.5  # A-C 9 km > 8.7 km at 1800 s
    traj = geo_traj(times, *meridian(times, gaps))
    assert evaluate_paper_code(traj)["lambda2_min"] == pytest.approx(3.0, rel=1e-12)
    gaps[6] = 4.5  # at 3600 s: sampled
    traj = geo_traj(times, *meridian(times, gaps))
    assert evaluate_paper_code(traj)["lambda2_min"] == pytest.approx(1.0, rel=1e-9)


def test_hourly_mask():
    t = 1e9 + np.arange(0, 7201, 600.0)
    np.testing.assert_array_equal(np.flatnonzero(hourly_mask(t)), [0, 6, 12])
    np.testing.assert_array_equal(
        hourly_mask(np.array([0.0, 1800.0, 3600.0, 5400.0])), [1, 0, 1, 0]
    )


# --- hysteresis graph, IPM with Simpson's rule, collisions ---------------------------------


def test_hysteresis_adjacency():
    d = np.array([[0.0, 8800.0], [8800.0, 0.0]])
    first = hysteresis_adjacency(d, 9000.0, 300.0, None)
    assert first[0, 1] and not first[0, 0]  # at t_0: d < R_com
    assert hysteresis_adjacency(d, 9000.0, 300.0, first)[0, 1]  # kept below R_com
    off = np.zeros((2, 2), bool)
    assert not hysteresis_adjacency(d, 9000.0, 300.0, off)[0, 1]  # not added above R - eps
    near = np.array([[0.0, 8600.0], [8600.0, 0.0]])
    assert hysteresis_adjacency(near, 9000.0, 300.0, off)[0, 1]
    far = np.array([[0.0, 9000.0], [9000.0, 0.0]])
    assert not hysteresis_adjacency(far, 9000.0, 300.0, first)[0, 1]  # removed at d >= R


def test_simpson_against_closed_forms():
    x = np.linspace(0.0, 2.0, 7)  # odd count: exact for cubics on a uniform grid
    assert simpson_avg(x**3 - x, x) == pytest.approx(2.0**4 / 4 - 2.0, rel=1e-12)
    x = np.array([0.0, 0.5, 1.5, 2.0, 3.0])  # uneven, odd: exact for quadratics
    assert simpson_avg(3 * x**2 + 1, x) == pytest.approx(27.0 + 3.0, rel=1e-12)
    x = np.linspace(0.0, 3.0, 4)  # even count: exact for straight lines
    assert simpson_avg(2 * x + 1, x) == pytest.approx(9.0 + 3.0, rel=1e-12)
    # even count, by hand: y = [0, 2, 2, 0] at h = 1: Simpson on samples 0..2 is
    # (0 + 4 x 2 + 2) / 3 = 10/3, + trapezoid 1; trapezoid 1 + Simpson on 1..3 = 10/3:
    # the mean of the two, 13/3 (scipy >= 1.11's default gives another value)
    y = np.array([0.0, 2.0, 2.0, 0.0])
    assert simpson_avg(y, np.arange(4.0)) == pytest.approx(13 / 3, rel=1e-12)
    assert simpson_avg(np.array([1.0, 3.0]), np.array([0.0, 2.0])) == 4.0


def test_ipm_is_simpson_of_the_isolated_count():
    """Three vessels all isolated at the middle instant only: M = [0, 3, 0]."""
    times = np.arange(3) * H
    traj = geo_traj(times, *meridian(times, [[4.0, 4.0], [20.0, 20.0], [4.0, 4.0]]))
    # Simpson: (h / 3) (0 + 4 x 3 + 0) = 4 h, over 2 h
    assert evaluate_paper_code(traj)["ipm"] == pytest.approx(2.0, rel=1e-12)
    assert evaluate(traj)["ipm"] == pytest.approx(1.5, rel=1e-12)  # left rectangles


def test_ipm_on_the_hysteresis_graph():
    """A pair at 8.8, 9.1, 8.8, 8.6 km: linked, cut, still cut (above R_com - eps), linked."""
    times = np.arange(4) * H
    traj = geo_traj(times, *meridian(times, [[8.8], [9.1], [8.8], [8.6]]))
    # M = [0, 2, 2, 0], an even count: 13/3 vessel-hours (hand computation above) per 3 h
    want = 13 / 3 / 3
    assert evaluate_paper_code(traj)["ipm"] == pytest.approx(want, rel=1e-12)


def test_collision_counts_every_instant():
    times = np.arange(7) * 600.0
    gaps = np.full((7, 1), 0.15)  # 150 m
    traj = geo_traj(times, *meridian(times, gaps))
    got = evaluate_paper_code(traj)
    assert got["collision"] is False
    assert got["min_pair_distance"] == pytest.approx(150.0, rel=1e-6)
    gaps[1] = 0.099  # 99 m at 600 s, between hourly samples
    got = evaluate_paper_code(geo_traj(times, *meridian(times, gaps)))
    assert got["collision"] is True
    assert got["min_pair_distance"] == pytest.approx(99.0, rel=1e-6)


# --- the whole trajectory's graph at once: the same values with fewer distances ------------


def _near_threshold_fleet(seed):
    """(lon, lat) (K, N) [deg]: a random fleet whose pairs 0-1, 2-3, 4-5 sit within a few ulp
    to 1e-7 (relative) of R_com, R_com - eps and R_coll, on either side, changing by instant;
    a pair 6-7 at the same point and vessel 8 far east (|dlam| > 1 rad: no bounds)."""
    rng = np.random.default_rng(seed)
    k, n = 60, 12
    lon = LON0 + rng.uniform(-0.15, 0.15, (k, n))
    lat = LAT0 + rng.uniform(-0.15, 0.15, (k, n))
    radii = (PARAMS.r_com, PARAMS.r_com - PARAMS.epsilon, PARAMS.r_coll)
    for pair, radius in enumerate(radii):
        i, j = 2 * pair, 2 * pair + 1
        lon[:, j] = lon[:, i]
        for t in range(k):
            rel = rng.choice([0.0, 1e-15, 1e-12, 1e-10, 1e-9, 1e-7]) * rng.choice([-1, 1])
            step = radius * (1 + rel) / METERS_PER_DEGREE
            lat[t, j] = lat[t, i] + step
            for _ in range(int(rng.integers(-3, 4)) if rel == 0.0 else 0):
                lat[t, j] = np.nextafter(lat[t, j], np.inf)  # a few ulp either way
    lon[:, 7], lat[:, 7] = lon[:, 6], lat[:, 6]
    lon[:, 8] = LON0 + 70.0
    return lon, lat


@pytest.mark.parametrize("seed", range(4))
def test_the_trajectory_graph_equals_the_per_instant_matrices_bit_for_bit(seed):
    """haversine_graph (distances only where bounds cannot decide) = hysteresis_series over the
    haversine matrices of every instant and their least pair distance, on fleets whose pairs
    straddle R_com, R_com - eps and R_coll by a few ulp to 1e-7, and with no bounds at all."""
    from safeswarm.evaluation._paper_kernels import haversine_graph

    lon, lat = _near_threshold_fleet(seed)
    d = haversine_distances(lon, lat)
    iu = np.triu_indices(lon.shape[1], k=1)
    radii = np.array([PARAMS.r_com, PARAMS.r_com - PARAMS.epsilon, PARAMS.r_coll])
    gaps = np.abs(d[:, [0, 2, 4], [1, 3, 5]] / radii - 1)
    assert (gaps < 1e-12).any() and (gaps > 1e-8).any()  # decided by d and by the bounds
    _, isolated, collisions = hysteresis_series(
        d, PARAMS.r_com, PARAMS.epsilon, PARAMS.r_coll, None
    )
    phi = np.radians(lat)
    got = haversine_graph(np.radians(lon), phi, np.cos(phi), radii, METERS_PER_DEGREE)
    np.testing.assert_array_equal(got[0], isolated)
    assert got[1] == collisions and collisions > 0
    assert got[2] == d[:, iu[0], iu[1]].min() == 0.0
    # the least distance without the coincident pair: decided on the bounds elsewhere
    keep = [c for c in range(lon.shape[1]) if c != 7]
    d = haversine_distances(lon[:, keep], lat[:, keep])
    got = haversine_graph(np.radians(lon[:, keep]), phi[:, keep], np.cos(phi[:, keep]), radii,
                          METERS_PER_DEGREE)  # fmt: skip
    iu = np.triu_indices(len(keep), k=1)
    assert got[2] == d[:, iu[0], iu[1]].min() > 0.0


def _graph(n, edges, directed=()):
    a = np.zeros((n, n), bool)
    for i, j in edges:
        a[i, j] = a[j, i] = True
    for i, j in directed:
        a[i, j] = True
    return a


def test_fiedler_min_is_the_least_value_of_every_graph(monkeypatch):
    """fiedler_min = min over graphs of distinct_lambda2 (NaN if one is NaN) on random geometric
    graphs, connected and not, asymmetric ones and duplicates; on connected graphs it computes
    fewer general eigenvalues than there are graphs."""
    from safeswarm.evaluation import _paper_lambda2
    from safeswarm.evaluation.paper_code import fiedler_min

    rng = np.random.default_rng(3)
    graphs = []
    for _ in range(40):
        xy = rng.uniform(0, 30e3, (15, 2))
        d = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
        a = d < rng.uniform(9e3, 16e3)
        np.fill_diagonal(a, False)
        graphs.append(a)
    connected = [g for g in graphs if distinct_lambda2(g) > 1e-6]
    assert 5 < len(connected) < len(graphs)
    calls = []
    counted = _paper_lambda2.distinct_lambda2

    def counting(a):
        calls.append(1)
        return counted(a)

    monkeypatch.setattr(_paper_lambda2, "distinct_lambda2", counting)
    for chosen in (graphs, connected, connected[::-1] + connected[:3]):
        calls.clear()
        assert fiedler_min(chosen) == min(counted(g) for g in chosen)
    assert len(calls) < len(connected)  # connected graphs: only the candidates computed
    path, star = _graph(4, [(0, 1), (1, 2), (2, 3)]), _graph(4, [(0, 1), (0, 2), (0, 3)])
    one_way = _graph(4, [(0, 1), (1, 2), (2, 3)], directed=[(0, 3)])
    for chosen in ([star, path, one_way], [one_way, star], [star, _graph(4, [(0, 1)])]):
        assert fiedler_min(chosen) == min(counted(g) for g in chosen)
    assert math.isnan(fiedler_min([star, np.zeros((4, 4), bool), path]))
    assert math.isnan(fiedler_min([np.zeros((1, 1), bool)]))  # one vessel: one eigenvalue
    monkeypatch.setattr(_paper_lambda2, "_BLOCK_ENTRIES", 15 * 15 * 3)  # 3 graphs a block
    assert fiedler_min(connected) == min(counted(g) for g in connected)
    with pytest.raises(ValueError, match="no graphs"):
        fiedler_min([])


# --- target distance, reaching the target, end of the run ----------------------------------


def test_dmin_target_is_the_mean_of_per_vessel_minima_in_degrees():
    target = (-88.0, 25.0)
    times = np.arange(3) * H
    # vessel 0 east of the target at 0.5, 0.3, 0.4 deg of longitude (no cos(lat));
    # vessel 1 north at 0.05 (inside, but t_0 is not counted), 0.25, 0.35 deg
    lon = np.array([[-88.5, -88.0], [-88.3, -88.0], [-88.4, -88.0]])
    lat = np.array([[25.0, 25.05], [25.0, 25.25], [25.0, 25.35]])
    got = evaluate_paper_code(geo_traj(times, lon, lat, target=target))
    want = np.mean([0.3 - 0.1, 0.25 - 0.1]) * 111_120.0
    assert got["dmin_target"] == pytest.approx(want, rel=1e-6)
    assert got["reached_fraction"] == 0.0


def test_reached_needs_a_step_before_the_timeout():
    target = (-88.0, 25.0)
    times = np.arange(4) * H
    lon = np.full((4, 2), -88.0)
    lat = np.array([[25.5, 25.6], [25.05, 25.6], [25.5, 25.6], [25.5, 25.02]])
    got = evaluate_paper_code(geo_traj(times, lon, lat, target=target))
    # vessel 0 inside at 1 h; vessel 1 only at t_K = t_0 + T (status: timed out)
    assert got["reached_fraction"] == 0.5
    assert got["dmin_target"] == pytest.approx(0.0, abs=1e-6)  # both inside at some step


def test_run_ends_at_the_first_stranding():
    times = np.arange(5) * H
    gaps = np.array([[4.0], [4.0], [4.0], [20.0], [20.0]])  # isolated from 3 h on
    stranded = np.zeros((5, 2), bool)
    stranded[2:, 1] = True  # vessel 1 stranded at 2 h: the original loop stopped there
    traj = geo_traj(times, *meridian(times, gaps), stranded=stranded)
    assert evaluate_paper_code(traj)["ipm"] == 0.0
    traj = geo_traj(times, *meridian(times, gaps))
    assert evaluate_paper_code(traj)["ipm"] > 0.0


# --- a simulated trajectory (no geographic frame: planar distances) -------------------------


def test_on_a_simulated_trajectory_without_a_frame():
    starts = np.array([[0.0, 0.0], [5000.0, 0.0], [10_000.0, 0.0]])
    mission = Mission(t0=0.0, starts=starts, target=(40_000.0, 0.0), duration=6 * H)
    traj = simulate(
        mission, UniformFlow(u=0.05, v=0.0), StraightToTarget(0.1), Passthrough(PARAMS), PARAMS
    )
    got = evaluate_paper_code(traj)
    assert tuple(got) == KEYS
    base = evaluate(traj)
    assert {k: type(v) for k, v in got.items()} == {k: type(base[k]) for k in KEYS}
    # a rigid chain 5 km apart: P_3 all along, nobody isolated, no collision
    assert got["lambda2_min"] == pytest.approx(1.0, rel=1e-9)
    assert got["disconnection"] is False and got["collision"] is False and got["ipm"] == 0.0
    assert got["min_pair_distance"] == pytest.approx(base["min_pair_distance"], rel=1e-12)
    # the per-vessel minima's mean is at least the centroid's gap
    assert got["dmin_target"] >= base["dmin_target"] - 1e-9


@pytest.mark.parametrize("start", ["none", "graph"])
def test_hysteresis_series_equals_the_per_instant_updates(start):
    """The compiled series = hysteresis_adjacency instant by instant, with the notebook's
    isolated counts and collision sum, on random distances straddling R_com - eps, R_com and
    R_coll (so that every branch is taken)."""
    rng = np.random.default_rng(3)
    n, k, r_com, eps, r_coll = 9, 60, 9000.0, 300.0, 400.0
    values = [100.0, 500.0, 8500.0, 8800.0, 9100.0, 20000.0]
    d = rng.choice(values, size=(k, n, n), p=[0.02, 0.03, 0.05, 0.1, 0.1, 0.7])
    d = np.minimum(d, np.swapaxes(d, 1, 2))  # symmetric
    previous = None if start == "none" else rng.uniform(size=(n, n)) < 0.5
    adj, isolated, collisions = previous, [], 0
    iu = np.triu_indices(n, 1)
    for dk in d:
        adj = hysteresis_adjacency(dk, r_com, eps, adj)
        isolated.append(np.count_nonzero(~adj.any(axis=1)))
        collisions += int(np.count_nonzero(adj[iu] & (dk[iu] < r_coll)))
    got_adj, got_isolated, got_collisions = hysteresis_series(d, r_com, eps, r_coll, previous)
    np.testing.assert_array_equal(got_adj, adj)
    np.testing.assert_array_equal(got_isolated, isolated)
    assert got_collisions == collisions and collisions > 0 and 0 < max(isolated) < n
