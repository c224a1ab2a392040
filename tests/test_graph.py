"""Communication graph: threshold graph, hysteresis (Eq. 8), Laplacian spectra, isolation."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import connected_components

from safeswarm import graph

R = 9000.0
EPS = 300.0


def pair(d: float) -> np.ndarray:
    """Two vessels a distance d apart (along a diagonal, so both coordinates matter)."""
    return np.array([[1000.0, 2000.0], [1000.0 + d * 0.6, 2000.0 + d * 0.8]])


def line(xs) -> np.ndarray:
    xs = np.asarray(xs, float)
    return np.stack([xs, np.zeros_like(xs)], axis=1)


def brute_distances(xy: np.ndarray) -> np.ndarray:
    n = len(xy)
    d = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            d[i, j] = math.sqrt((xy[i, 0] - xy[j, 0]) ** 2 + (xy[i, 1] - xy[j, 1]) ** 2)
    return d


def brute_adjacency(xy: np.ndarray, r: float) -> np.ndarray:
    n = len(xy)
    a = np.zeros((n, n), bool)
    for i in range(n):
        for j in range(n):
            a[i, j] = i != j and math.dist(xy[i], xy[j]) < r
    return a


def path_adj(n: int) -> np.ndarray:
    a = np.zeros((n, n), bool)
    i = np.arange(n - 1)
    a[i, i + 1] = a[i + 1, i] = True
    return a


def random_fleet(rng: np.random.Generator, n: int, spread: float) -> np.ndarray:
    return rng.uniform(0.0, spread, size=(n, 2))


# --- distances and threshold graph ---------------------------------------------------------


def test_pairwise_distances_match_double_loop():
    rng = np.random.default_rng(1)
    xy = rng.normal(scale=5000.0, size=(12, 2))
    d = graph.pairwise_distances(xy)
    np.testing.assert_allclose(d, brute_distances(xy), rtol=1e-14, atol=1e-9)
    assert np.all(np.diag(d) == 0.0)
    np.testing.assert_array_equal(d, d.T)


@pytest.mark.parametrize("scale", [1.0, 5e4, 1e-300, 1e300])
def test_pairwise_distances_equal_numpy_hypot_of_the_differences(scale):
    """The compiled triangle equals np.hypot of the broadcast differences bit for bit (the
    committed rows depend on it), NaN and infinite positions included."""
    rng = np.random.default_rng(7)
    xy = rng.normal(scale=scale, size=(40, 30, 2))
    xy[3, 4, 0], xy[5, 6, 1] = np.nan, np.inf
    with np.errstate(invalid="ignore"):
        diff = xy[:, :, None, :] - xy[:, None, :, :]
        expected = np.hypot(diff[..., 0], diff[..., 1])
        got = graph.pairwise_distances(xy)
    np.testing.assert_array_equal(got, expected)
    assert got.shape == (40, 30, 30) and graph.pairwise_distances(xy[0]).shape == (30, 30)


def test_pairwise_distances_known_values():
    d = graph.pairwise_distances(np.array([[0.0, 0.0], [3.0, 4.0], [-6.0, -8.0]]))
    np.testing.assert_allclose(d, [[0, 5, 10], [5, 0, 15], [10, 15, 0]])


def test_batched_forms_equal_per_instant():
    rng = np.random.default_rng(2)
    xy = random_fleet(rng, 8, 25_000.0)[None] + rng.normal(scale=3000.0, size=(5, 8, 2))
    d = graph.pairwise_distances(xy)
    a = graph.adjacency(xy, R)
    lam = graph.fiedler_value(xy, R)
    iso = graph.isolated_count(a)
    assert d.shape == (5, 8, 8) and a.shape == (5, 8, 8) and lam.shape == (5,)
    for k in range(5):
        np.testing.assert_allclose(d[k], brute_distances(xy[k]), atol=1e-9)
        np.testing.assert_array_equal(a[k], brute_adjacency(xy[k], R))
        assert lam[k] == pytest.approx(graph.fiedler_value(xy[k], R), abs=1e-12)
        assert iso[k] == graph.isolated_count(a[k])


@pytest.mark.parametrize(("d", "linked"), [(R - 1e-6, True), (R, False), (R + 1e-6, False)])
def test_adjacency_threshold_is_strict(d, linked):
    a = graph.adjacency(line([0.0, d]), R)
    np.testing.assert_array_equal(a, [[False, linked], [linked, False]])


def test_adjacency_matches_double_loop_on_random_fleets():
    rng = np.random.default_rng(3)
    for _ in range(20):
        xy = random_fleet(rng, int(rng.integers(1, 15)), 30_000.0)
        np.testing.assert_array_equal(graph.adjacency(xy, R), brute_adjacency(xy, R))


# --- hysteresis (Eq. 8) --------------------------------------------------------------------

ON = np.array([[False, True], [True, False]])
OFF = np.zeros((2, 2), bool)


@pytest.mark.parametrize(
    ("prev", "d", "expected"),
    [
        (ON, R - 1e-6, True),  # existing edge just inside R stays
        (ON, R, False),  # dropped at d = R
        (ON, R - EPS, True),  # inside the band: kept
        (ON, R - EPS - 1e-6, True),
        (OFF, R - EPS, False),  # missing edge at d = R - eps is not added
        (OFF, R - EPS - 1e-6, True),  # added just below R - eps
        (OFF, R - 1e-6, False),  # inside the band: stays missing
        (OFF, R, False),
    ],
)
def test_hysteresis_switching_points(prev, d, expected):
    # keep a fixed decimal geometry so the distance is exactly d
    new = graph.update_edges(prev, line([0.0, d]), R, EPS)
    np.testing.assert_array_equal(new, [[False, expected], [expected, False]])


def test_hysteresis_sequence_in_the_band():
    """Moving out through the band and back: the edge state depends on history."""
    edges = graph.initial_edges(pair(8000.0), R)
    states = []
    for d in [8800.0, 9100.0, 8800.0, 8600.0, 8800.0]:
        edges = graph.update_edges(edges, pair(d), R, EPS)
        states.append(bool(edges[0, 1]))
    assert states == [True, False, False, True, True]


def test_hysteresis_fleet_matches_rule_per_pair():
    rng = np.random.default_rng(4)
    xy0 = random_fleet(rng, 10, 20_000.0)
    prev = graph.adjacency(xy0 + rng.normal(scale=400.0, size=xy0.shape), R)
    new = graph.update_edges(prev, xy0, R, EPS)
    d = brute_distances(xy0)
    for i in range(10):
        for j in range(10):
            want = i != j and (d[i, j] < R if prev[i, j] else d[i, j] < R - EPS)
            assert new[i, j] == want
    np.testing.assert_array_equal(new, new.T)


def test_initial_edges_are_threshold_graph_and_asymmetric_edges_rejected():
    xy = line([0.0, 8900.0, 20_000.0])
    np.testing.assert_array_equal(graph.initial_edges(xy, R), graph.adjacency(xy, R))
    with pytest.raises(ValueError, match="symmetric"):
        graph.update_edges(np.array([[False, True], [False, False]]), pair(100.0), R, EPS)


# --- Laplacian and Fiedler value ------------------------------------------------------------


def test_laplacian_is_degree_minus_adjacency():
    a = np.array([[0, 1, 1, 0], [1, 0, 0, 0], [1, 0, 0, 1], [0, 0, 1, 0]], bool)
    lap = graph.laplacian(a)
    want = np.array([[2, -1, -1, 0], [-1, 1, 0, 0], [-1, 0, 2, -1], [0, 0, -1, 1]], float)
    np.testing.assert_array_equal(lap, want)
    np.testing.assert_array_equal(graph.laplacian(np.stack([a, a | a.T])), np.stack([want, want]))
    np.testing.assert_array_equal(graph.laplacian(a | np.eye(4, dtype=bool)), want)  # no loops


@pytest.mark.parametrize("n", [2, 3, 4, 7, 12])
def test_path_graph_fiedler_value(n):
    want = 2.0 * (1.0 - math.cos(math.pi / n))
    assert graph.algebraic_connectivity(path_adj(n)) == pytest.approx(want, rel=1e-12)
    # the same path as a fleet in a line with spacing 5 km
    assert graph.fiedler_value(line(5000.0 * np.arange(n)), R) == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("n", [2, 3, 5, 9])
def test_complete_graph_fiedler_value(n):
    a = ~np.eye(n, dtype=bool)
    assert graph.algebraic_connectivity(a) == pytest.approx(n, rel=1e-12)
    ring = 3000.0 * np.stack([np.cos(np.arange(n)), np.sin(np.arange(n))], 1)
    assert graph.fiedler_value(ring, R) == pytest.approx(n, rel=1e-12)  # all within 6 km


@pytest.mark.parametrize("n", [3, 4, 6])
def test_star_graph_spectrum(n):
    """Star with n vertices: spectrum {0, 1 (n-2 times), n}, so lambda_2 = 1."""
    a = np.zeros((n, n), bool)
    a[0, 1:] = a[1:, 0] = True
    eig = np.linalg.eigvalsh(graph.laplacian(a))
    np.testing.assert_allclose(eig, [0.0] + [1.0] * (n - 2) + [n], atol=1e-12)
    assert graph.algebraic_connectivity(a) == pytest.approx(1.0, rel=1e-12)
    assert graph.isolated_count(a) == 0


def test_disconnected_graph_has_zero_fiedler_value():
    a = np.zeros((5, 5), bool)
    a[0, 1] = a[1, 0] = a[2, 3] = a[3, 2] = a[3, 4] = a[4, 3] = True
    assert graph.algebraic_connectivity(a) == pytest.approx(0.0, abs=1e-12)
    assert graph.algebraic_connectivity(a) >= 0.0
    xy = line([0.0, 5000.0, 20_000.0, 25_000.0])
    assert graph.fiedler_value(xy, R) == pytest.approx(0.0, abs=1e-12)
    assert not graph.is_connected(xy, R)
    assert graph.is_connected(line([0.0, 5000.0, 10_000.0, 15_000.0]), R)


def test_single_vessel_convention():
    xy = np.array([[0.0, 0.0]])
    assert graph.fiedler_value(xy, R) == 0.0
    assert graph.is_connected(xy, R) is False
    assert graph.isolated_count(graph.adjacency(xy, R)) == 1
    np.testing.assert_array_equal(graph.fiedler_value(np.zeros((3, 1, 2)), R), np.zeros(3))


def test_asymmetric_adjacency_rejected():
    with pytest.raises(ValueError, match="symmetric"):
        graph.algebraic_connectivity(np.array([[False, True], [False, False]]))


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(2, 14),
    spread=st.floats(3000.0, 60_000.0),
    seed=st.integers(0, 2**32 - 1),
)
def test_fiedler_and_connectivity_match_networkx_and_scipy(n, spread, seed):
    xy = random_fleet(np.random.default_rng(seed), n, spread)
    a = graph.adjacency(xy, R)
    n_comp, _ = connected_components(a.astype(int), directed=False)
    assert graph.is_connected(xy, R) == (n_comp == 1)
    g = nx.from_numpy_array(a.astype(int))
    lam_nx = nx.algebraic_connectivity(g, method="tracemin_lu", tol=1e-12) if n_comp == 1 else 0.0
    assert graph.fiedler_value(xy, R) == pytest.approx(lam_nx, rel=1e-6, abs=1e-9)
    if n_comp > 1:
        assert graph.fiedler_value(xy, R) <= graph.connectivity_tol(n)
    else:
        assert graph.fiedler_value(xy, R) > 4.0 / n**2 - 1e-12  # the documented margin


def test_fiedler_matches_networkx_laplacian_spectrum_seeded():
    rng = np.random.default_rng(5)
    for _ in range(30):
        n = int(rng.integers(2, 25))
        xy = random_fleet(rng, n, float(rng.uniform(5000.0, 50_000.0)))
        g = nx.from_numpy_array(graph.adjacency(xy, R).astype(int))
        eig = np.sort(nx.laplacian_spectrum(g))
        assert graph.fiedler_value(xy, R) == pytest.approx(max(eig[1], 0.0), abs=1e-9)
        n_comp, _ = connected_components(graph.adjacency(xy, R), directed=False)
        assert graph.is_connected(xy, R) == (n_comp == 1) == nx.is_connected(g)


# --- isolated vertices ----------------------------------------------------------------------


def test_isolated_count_known_fleets():
    xy = line([0.0, 5000.0, 30_000.0, 50_000.0, 55_000.0, 90_000.0])
    a = graph.adjacency(xy, R)
    assert graph.isolated_count(a) == 2  # 30 km and 90 km
    np.testing.assert_array_equal(graph.degree(a), [1, 1, 0, 1, 1, 0])
    far = line(20_000.0 * np.arange(6))
    near = line(1000.0 * np.arange(6))
    counts = graph.isolated_count(graph.adjacency(np.stack([xy, far, near]), R))
    np.testing.assert_array_equal(counts, [2, 6, 0])
    assert graph.isolated_count(np.eye(3, dtype=bool)) == 3  # self-loops are not links


# --- neighbour queries and sparse Laplacians (issue 14) ------------------------------------


def test_threshold_pairs_equal_the_dense_adjacency():
    rng = np.random.default_rng(14)
    for _ in range(30):
        n = int(rng.integers(1, 80))
        xy = random_fleet(rng, n, float(rng.uniform(3000.0, 80_000.0)))
        i, j, d = graph.threshold_pairs(xy, R)
        a = np.zeros((n, n), bool)
        a[i, j] = a[j, i] = True
        np.testing.assert_array_equal(a, graph.adjacency(xy, R))
        assert np.all(i < j)
        np.testing.assert_array_equal(d, graph.pairwise_distances(xy)[i, j])


@pytest.mark.parametrize(("d", "linked"), [(R - 1e-6, True), (R, False), (R + 1e-6, False)])
def test_threshold_pairs_threshold_is_strict(d, linked):
    i, _, _ = graph.threshold_pairs(line([0.0, d]), R)
    assert (i.size == 1) is linked


def test_min_pair_distance_equals_all_pairs_minimum():
    rng = np.random.default_rng(15)
    for _ in range(30):
        n = int(rng.integers(2, 80))
        xy = random_fleet(rng, n, float(rng.uniform(100.0, 80_000.0)))
        d = graph.pairwise_distances(xy)[np.triu_indices(n, 1)]
        assert graph.min_pair_distance(xy) == d.min()
    assert graph.min_pair_distance(np.zeros((1, 2))) == math.inf
    coincident = line([0.0, 5000.0, 5000.0, 5000.0, 9000.0])
    assert graph.min_pair_distance(coincident) == 0.0
    assert graph.min_pair_distance(line([0.0, 100.0, 5000.0])) == 100.0


def test_sparse_laplacian_equals_dense():
    rng = np.random.default_rng(16)
    xy = random_fleet(rng, 30, 30_000.0)
    i, j, _ = graph.threshold_pairs(xy, R)
    lap = graph.sparse_laplacian(30, i, j)
    np.testing.assert_array_equal(lap.toarray(), graph.laplacian(graph.adjacency(xy, R)))


@pytest.mark.parametrize("dense_max", [0, None])
def test_sparse_algebraic_connectivity_equals_dense(dense_max):
    """Lanczos (dense_max=0) to 1e-9 relative; the dense branch exactly; 0 if disconnected."""
    rng = np.random.default_rng(17)
    kinds = {"connected": 0, "disconnected": 0}
    for _ in range(25):
        n = int(rng.integers(2, 200))
        xy = random_fleet(rng, n, float(rng.uniform(0.5, 3.0)) * 4000.0 * math.sqrt(n))
        i, j, _ = graph.threshold_pairs(xy, R)
        lam = graph.sparse_algebraic_connectivity(
            graph.sparse_laplacian(n, i, j), dense_max=dense_max
        )
        want = graph.fiedler_value(xy, R)
        if graph.is_connected(xy, R):
            kinds["connected"] += 1
            if dense_max is None and n <= graph.DENSE_EIGEN_MAX_VERTICES:
                assert lam == want  # the same dense computation
            else:
                assert lam == pytest.approx(want, rel=1e-9, abs=0.0)
        else:
            kinds["disconnected"] += 1
            assert lam == 0.0 and want <= graph.connectivity_tol(n)
    assert min(kinds.values()) >= 3, kinds


@pytest.mark.parametrize("n", [200, 1000])
def test_sparse_algebraic_connectivity_of_a_long_path(n):
    """The hardest case for Lanczos: lambda_2 = 2 (1 - cos(pi / n)) ~ 1e-5 next to lambda_3."""
    i = np.arange(n - 1)
    lam = graph.sparse_algebraic_connectivity(graph.sparse_laplacian(n, i, i + 1), dense_max=0)
    assert lam == pytest.approx(2.0 * (1.0 - math.cos(math.pi / n)), rel=1e-9)
    again = graph.sparse_algebraic_connectivity(graph.sparse_laplacian(n, i, i + 1), dense_max=0)
    assert again == lam  # fixed start vector: reproducible


def test_sparse_algebraic_connectivity_small_graphs():
    assert graph.sparse_algebraic_connectivity(graph.sparse_laplacian(1, [], [])) == 0.0
    assert graph.sparse_algebraic_connectivity(graph.sparse_laplacian(2, [0], [1])) == 2.0
    assert graph.sparse_algebraic_connectivity(graph.sparse_laplacian(3, [0], [1])) == 0.0
