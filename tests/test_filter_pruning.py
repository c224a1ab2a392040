"""Pruned optimising filters (``prune=True``) against the all-pairs formulation.

A pruned row is one that cannot bind: the pruned CBF-QP has the same optimum (its controls
agree to OSQP's tolerance; the skipped-step shortcut stays exact), the pruned MPC poses the
very same problem (the same slots in the same order, so the same numbers).
"""

import numpy as np
import pytest
from fleet_cases import P, converging_controls, lattice_fleet
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components, minimum_spanning_tree

from safeswarm.filters import CBFQP, MPCFilter, Observation
from safeswarm.filters.barriers import (
    all_pairs,
    collision_reach,
    connectivity_pairs,
    in_sorted,
    pair_links,
    pairs_within,
    spanning_forest,
)
from safeswarm.graph import pairwise_distances
from safeswarm.ocean import DoubleGyre, UniformFlow


def _fields(rng):
    return [
        UniformFlow(*rng.normal(0.0, 0.3, 2)),
        DoubleGyre(u0=0.5, epsilon=0.2, width=100e3),
    ]


def test_pairs_within_and_pair_links_match_brute_force():
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = lattice_fleet(rng, 5, 7)
        d = pairwise_distances(q)
        iu, ju = all_pairs(q.shape[0])
        i, j = pairs_within(q, P.r_com * (1 + 1e-9))
        brute = np.flatnonzero(d[iu, ju] <= P.r_com * (1 + 1e-9))
        np.testing.assert_array_equal(np.c_[i, j], np.c_[iu[brute], ju[brute]])
        for edges in ("mst", "all"):
            full = connectivity_pairs(q, P.r_com, edges)
            np.testing.assert_array_equal(pair_links(q, i, j, P.r_com, edges), full[brute])
            assert not full[np.setdiff1d(np.arange(iu.size), brute)].any()


def _scipy_forest(i, j, w, n):
    """The edges (i, j) in scipy's minimum spanning forest of the dense upper triangle."""
    dense = np.zeros((n, n))
    dense[i, j] = w
    tree = minimum_spanning_tree(dense).toarray() > 0
    return tree[i, j] | tree[j, i]


@pytest.mark.parametrize("tied", [False, True])
def test_spanning_forest_is_scipys(tied):
    """The compiled Kruskal pass (distinct weights) and the scipy path (ties) against scipy."""
    rng = np.random.default_rng(8)
    ties = 0
    for trial in range(40):
        n = int(rng.integers(2, 60))
        # a lattice has equal distances (ties); uniform positions none (with probability 1)
        q = (
            lattice_fleet(rng, 4, n // 4 + 1, jitter=0.0)[:n]
            if tied
            else rng.uniform(0, 40e3, (n, 2))
        )
        i, j = pairs_within(q, 9000.0 if trial % 3 else 4000.0)  # some graphs disconnected
        w = np.hypot(*(q[i] - q[j]).T) + 1.0
        ties += bool(np.any(np.diff(np.sort(w)) == 0))
        forest = spanning_forest(i, j, w, n)
        np.testing.assert_array_equal(forest, _scipy_forest(i, j, w, n))
        components = connected_components(csr_matrix((w, (i, j)), shape=(n, n)), directed=False)[0]
        assert forest.sum() == n - components  # a spanning forest: one tree per component
    assert (ties > 20) if tied else (ties == 0)  # the lattices had ties, the uniform fleets none


def test_in_sorted_is_isin():
    rng = np.random.default_rng(9)
    for size in (0, 1, 5, 200):
        keys = np.unique(rng.integers(0, 400, size))
        x = rng.integers(-5, 405, 300)
        np.testing.assert_array_equal(in_sorted(x, keys), np.isin(x, keys))


@pytest.mark.parametrize("gamma", [0.2, 0.5, 1.0])
def test_collision_rows_beyond_the_reach_are_off(gamma):
    rng = np.random.default_rng(4)
    f = CBFQP(P, gamma=gamma)
    n = 400
    q = rng.uniform(0, 40e3, (n, 2))
    v = rng.normal(0, 0.4, (n, 2))
    u_max = P.u_max_array(n)
    v_max = np.hypot(*v.T).max()
    d_c = collision_reach(f.r_coll, gamma, f.dt, P.u_max, v_max)
    iu, ju = all_pairs(n)
    b = f._pair_bounds(q, v, u_max, iu, ju)
    far = np.sqrt(b["q2"]) >= d_c
    assert far.any() and (~far).any()
    assert not b["active_coll"][far].any()


@pytest.mark.parametrize("skip", [True, False])
@pytest.mark.parametrize("edges", ["mst", "all"])
def test_pruned_cbf_matches_all_pairs(edges, skip):
    rng = np.random.default_rng(5)
    worst, solved = 0.0, 0
    for trial in range(6):
        # N = 60: 3 km spacing (few rows bind) and 1.2 km (many collision rows bind)
        q = lattice_fleet(rng, 6, 10, spacing=3000.0 if trial % 2 else 1200.0)
        u = converging_controls(rng, q, P.u_max)
        for field in _fields(rng):
            kw = {"edges": edges, "skip_inactive": skip}
            full, pruned = CBFQP(P, prune=False, **kw), CBFQP(P, prune=True, **kw)
            obs = Observation(0.0, q, field)
            full.reset(obs)
            pruned.reset(obs)
            a, b = full(obs, u), pruned(obs, u)
            assert a.info.skipped == b.info.skipped
            solved += not a.info.skipped
            np.testing.assert_array_equal(a.status, b.status)
            worst = max(worst, float(np.abs(a.u - b.u).max()))
            if a.info.skipped:  # the shortcut is exact either way
                np.testing.assert_array_equal(a.u, b.u)
            assert pruned._n_pairs < full._n_pairs
    print(f"CBF {edges} skip={skip}: max |du| pruned vs full = {worst:.2e} m/s, {solved} solved")
    assert solved > 0
    assert worst < 1e-6


def test_pruned_cbf_over_steps_rebuilds_rarely():
    rng = np.random.default_rng(6)
    q = lattice_fleet(rng, 5, 8)
    field = UniformFlow(0.2, 0.1)
    full, pruned = CBFQP(P, prune=False), CBFQP(P, prune=True)
    obs = Observation(0.0, q, field)
    full.reset(obs)
    pruned.reset(obs)
    worst = 0.0
    for k in range(12):
        obs = Observation(600.0 * k, q, field)
        u = converging_controls(rng, q, P.u_max)
        a, b = full(obs, u), pruned(obs, u)
        worst = max(worst, float(np.abs(a.u - b.u).max()))
        q = q + 600.0 * (field.velocity(0.0, q) + a.u)
    assert worst < 1e-6
    assert pruned.rebuilds <= 3


@pytest.mark.parametrize(("rows", "cols"), [(4, 6), (6, 10)])
def test_pruned_mpc_poses_the_same_problem(rows, cols):
    rng = np.random.default_rng(7)
    worst, solved = 0.0, 0
    for trial in range(2):
        q = lattice_fleet(rng, rows, cols)  # N = 24, 60
        field = _fields(rng)[trial]
        full, pruned = MPCFilter(P, prune=False), MPCFilter(P, prune=True)
        obs = Observation(0.0, q, field)
        full.reset(obs)
        pruned.reset(obs)
        for k in range(3):
            obs = Observation(600.0 * k, q, field)
            u = converging_controls(rng, q, P.u_max)
            a, b = full(obs, u), pruned(obs, u)
            assert a.info.skipped == b.info.skipped
            assert a.info.collision_pairs_dropped == b.info.collision_pairs_dropped
            solved += not a.info.skipped
            np.testing.assert_array_equal(a.status, b.status)
            worst = max(worst, float(np.abs(a.u - b.u).max()))
            q = q + 600.0 * (field.velocity(obs.t, q) + a.u)
    print(f"MPC N={rows * cols}: max |du| pruned vs all pairs = {worst:.2e} m/s, {solved} solved")
    assert solved > 0
    assert worst <= 1e-9
