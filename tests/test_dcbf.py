"""The decentralised CBF-QP (issue 33): each vessel's own QP from the neighbours it hears.

Checked against the centralised CBFQP on two vessels (the same rows; an even split of a
symmetric pair gives the centralised optimum, the two halves of any pair add up to its row),
against an independent solve of one vessel's QP (scipy's SLSQP) and its optimality
conditions, against the barrier module's triangle test and spanning tree for the protected
links, on the contract, on random fleets with and without dropped links and stale positions,
on the demo mission, and by counting the rows of each vessel's QP on fleets of 10 and 100.
"""

import numpy as np
import pytest
from fleet_cases import FixedFallback
from scipy.optimize import lsq_linear, minimize

import safeswarm as ss
import safeswarm.filters.dcbf as dcbf_module
from safeswarm.config import SwarmParams
from safeswarm.faults import FaultSet, LinkDrop
from safeswarm.filters import (
    CBFQP,
    LISIC,
    DecentralisedCBF,
    FilterStatus,
    Observation,
    Passthrough,
    build,
)
from safeswarm.filters.barriers import connectivity_pairs, input_polygon, outside_every_tree
from safeswarm.filters.contract import check_filter_contract
from safeswarm.filters.dcbf_qp import solve_vessel_qp
from safeswarm.filters.dcbf_rows import heard_pairs
from safeswarm.missions import demo_mission
from safeswarm.ocean import DoubleGyre, UniformFlow

P = SwarmParams()
GYRE = DoubleGyre()
CENTRE = np.array([100e3, 100e3])  # inside the double gyre's 200 km square
NORMALS, APOTHEM = input_polygon(8)


def pair(d: float, angle: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two vessels d apart along the direction ``angle``: positions, axis e and its normal t."""
    e = np.array([np.cos(angle), np.sin(angle)])
    t = np.array([-e[1], e[0]])
    return np.vstack([CENTRE, CENTRE + d * e]), e, t


def centralised(obs: Observation, u_perf: np.ndarray, **kw):
    f = CBFQP(P, **kw)
    f.reset(obs)
    return f, f(obs, u_perf)


# ---- 1. two vessels against the centralised QP -----------------------------------------
@pytest.mark.parametrize("angle", [0.7, 2.0])
@pytest.mark.parametrize(
    ("kw", "d", "along", "case"),
    [
        ({}, 8450.0, 0.08, "link pulled apart"),
        ({}, 400.0, -0.08, "head-on"),
        ({"gamma": 0.25, "connectivity_margin": 1000.0}, 7900.0, 0.07, "link, other margins"),
        ({"gamma": 0.8, "collision_margin": 300.0}, 450.0, -0.09, "head-on, other margins"),
    ],
)
def test_a_symmetric_pair_gets_the_centralised_optimum(kw, d, along, case, angle):
    """Controls mirrored along the predicted relative position p (a . u_perf,0 =
    -a . u_perf,1, a = p / |p|, p = q_0 - q_1 + dt (v^_0 - v^_1) in the double gyre), any
    across it: the even split's two optima are the centralised QP's, whose pair row is
    active (tight at the solution), to 1e-6 m/s (1e-17 seen)."""
    q, _, _ = pair(d, angle)
    v = GYRE.velocity(0.0, q)
    p = q[1] - q[0] + 600.0 * (v[1] - v[0])
    a = p / np.hypot(*p)
    t = np.array([-a[1], a[0]])
    u_perf = np.vstack([-along * a + 0.02 * t, along * a - 0.03 * t])
    obs = Observation(0.0, q, GYRE)
    cbf, central = centralised(obs, u_perf, **kw)
    out = DecentralisedCBF(P, **kw)(obs, u_perf)
    assert central.info.solver_status == "solved" and not central.info.skipped, case
    rows, bounds = cbf.rows(obs)
    tight = np.abs(rows @ central.u.ravel() - bounds) < 1e-7
    assert tight.any(), f"{case}: no pair row is active in the centralised QP"
    assert np.abs(central.u - u_perf).max() > 1e-2, case  # the constraint moves the controls
    np.testing.assert_allclose(out.u, central.u, rtol=0, atol=1e-6, err_msg=case)
    assert out.status.tolist() == [FilterStatus.OK] * 2
    assert out.info.vessel_status == ("exact", "exact") and out.info.rows.tolist() == [1, 1]
    np.testing.assert_allclose(out.weight, central.weight, rtol=0, atol=1e-5)


def test_no_active_row_gives_u_perf_as_the_centralised_qp():
    """Two vessels 5 km apart on parallel courses: no row binds, u = u_perf (bit for bit),
    weight 0, and the shortcut agrees with solving every vessel's QP."""
    q, e, t = pair(5000.0, 0.3)
    u_perf = np.vstack([0.06 * t + 0.01 * e, 0.06 * t])
    obs = Observation(0.0, q, GYRE)
    out = DecentralisedCBF(P)(obs, u_perf)
    np.testing.assert_array_equal(out.u, u_perf)
    assert out.weight.tolist() == [0.0, 0.0] and out.info.skipped
    assert out.info.solver_status == "skipped" and out.info.neighbours.tolist() == [1, 1]
    _, central = centralised(obs, u_perf)
    np.testing.assert_allclose(out.u, central.u, rtol=0, atol=1e-12)
    solved = DecentralisedCBF(P, skip_inactive=False)(obs, u_perf)
    assert solved.info.vessel_status == ("exact", "exact") and not solved.info.skipped
    np.testing.assert_array_equal(solved.u, u_perf)


@pytest.mark.parametrize("split", ["even", "thrust"])
def test_the_two_halves_add_up_to_the_centralised_pair_rows(split):
    """Random pairs (0.3 - 1.5 km and 7.5 - 8.9 km apart, any controls, U_max 0.06 - 0.12
    m/s, in the double gyre): where both
    vessels meet their halves without slack, the decentralised controls satisfy the
    centralised QP's rows (CBFQP.rows, the same margins and gamma)."""
    rng = np.random.default_rng(33)
    acted = 0
    for k in range(80):
        u_max = rng.uniform(0.06, 0.12, 2)
        params = SwarmParams(u_max=u_max)
        d = rng.uniform(300.0, 1500.0) if k % 2 else rng.uniform(7500.0, 8900.0)
        q, _, _ = pair(d, rng.uniform(0, 2 * np.pi))
        ang = rng.uniform(0, 2 * np.pi, 2)
        u_perf = (rng.uniform(0, 1, 2) * u_max)[:, None] * np.column_stack(
            [np.cos(ang), np.sin(ang)]
        )
        obs = Observation(0.0, q, GYRE)
        out = DecentralisedCBF(params, split=split)(obs, u_perf)
        if not np.all(out.status == FilterStatus.OK):
            continue
        acted += bool(np.abs(out.u - u_perf).max() > 1e-4)
        cbf = CBFQP(params)
        cbf.reset(obs)
        rows, bounds = cbf.rows(obs)
        assert np.all(rows @ out.u.ravel() >= bounds - 1e-9)
    assert acted >= 8  # the rows acted on enough of the pairs


def test_the_split_assumes_the_other_vessel_does_its_share():
    """One vessel alone asks half the pair's rate: if the other ignores its row (keeps
    u_perf), the pair row is violated, which the split's assumption rules out."""
    q, e, _ = pair(8300.0, 0.0)
    u_perf = np.vstack([-0.1 * e, 0.1 * e])
    obs = Observation(0.0, q, UniformFlow())
    out = DecentralisedCBF(P)(obs, u_perf)
    cbf = CBFQP(P)
    cbf.reset(obs)
    rows, bounds = cbf.rows(obs)
    together = rows @ out.u.ravel() - bounds
    alone = rows @ np.vstack([out.u[0], u_perf[1]]).ravel() - bounds
    assert together.min() > -1e-9 and alone.min() < -1e-3


# ---- one vessel's QP against OSQP ------------------------------------------------------
def reference_qp(normal, bound, u_perf, u_max) -> np.ndarray:
    """SLSQP (scipy's SQP active-set method) on min |u - u_perf|^2, the rows, the octagon."""
    cons = [{"type": "ineq", "fun": lambda u: normal @ u - bound, "jac": lambda u: normal},
            {"type": "ineq", "fun": lambda u: u_max * APOTHEM - NORMALS @ u,
             "jac": lambda u: -NORMALS}]  # fmt: skip
    res = minimize(lambda u: float(np.sum((u - u_perf) ** 2)), np.zeros(2),
                   jac=lambda u: 2.0 * (u - u_perf), constraints=cons, method="SLSQP",
                   options={"ftol": 1e-15, "maxiter": 1000})  # fmt: skip
    assert res.success, res.message
    return res.x


def optimality_residual(u, normal, bound, u_perf, u_max, w=10.0, tol=1e-6) -> float:
    """The KKT residual of the slack problem at u: the least |2 (u - u_perf) - sum_k
    lambda_k g_k + sum_m mu_m n_m| over lambda_k = w on violated rows, in [0, w] on rows
    at their bound, 0 on the others, and mu_m >= 0 on the active sides (0 on the others),
    a bounded least-squares problem (scipy's lsq_linear)."""
    gap = normal @ u - bound
    side = NORMALS @ u - u_max * APOTHEM
    target = 2.0 * (u - u_perf) - w * normal[gap < -tol].sum(axis=0)
    kink, active = np.abs(gap) <= tol, side >= -tol
    cols = np.vstack([normal[kink], -NORMALS[active]]).T
    if cols.shape[1] == 0:
        return float(np.hypot(*target))
    upper = np.r_[np.full(kink.sum(), w), np.full(active.sum(), np.inf)]
    fit = lsq_linear(cols, target, bounds=(np.zeros(cols.shape[1]), upper))
    return float(np.hypot(*(cols @ fit.x - target)))


def test_one_vessels_qp_is_solved_as_an_independent_check_says():
    """Random rows (|g| = 1/sqrt 2, bounds within reach and beyond): where the problem
    without slack is feasible the exact solve agrees with SLSQP's solution of it to 1e-7
    m/s (SLSQP's own accuracy: 5e-9 seen); where slack is needed, OSQP's solution
    satisfies the slack problem's optimality conditions (residual < 1e-6); both occur."""
    rng = np.random.default_rng(3)
    kinds = {"exact": 0, "solved": 0}
    for _ in range(150):
        r = int(rng.integers(1, 7))
        ang = rng.uniform(0, 2 * np.pi, r)
        normal = np.column_stack([np.cos(ang), np.sin(ang)]) / np.sqrt(2.0)
        bound = rng.uniform(-0.07, 0.06, r)
        u_perf = rng.uniform(-0.07, 0.07, 2)
        sol = solve_vessel_qp(normal, bound, u_perf, 0.1, normals=NORMALS, apothem=APOTHEM,
                              slack_weight=10.0)  # fmt: skip
        kinds[sol.status] += 1
        assert optimality_residual(sol.u, normal, bound, u_perf, 0.1) < 1e-6
        if sol.status == "exact":
            np.testing.assert_allclose(sol.u, reference_qp(normal, bound, u_perf, 0.1),
                                       rtol=0, atol=1e-7)  # fmt: skip
            assert np.all(normal @ sol.u >= bound - 1e-12)
            assert np.all(NORMALS @ sol.u <= 0.1 * APOTHEM + 1e-12)
    assert kinds["exact"] > 30 and kinds["solved"] > 10, kinds
    # the check can fail: a point off the optimum does not pass it
    assert optimality_residual(sol.u + [1e-3, 0.0], normal, bound, u_perf, 0.1) > 1e-4


# ---- 2. the contract -------------------------------------------------------------------
def test_the_filter_contract():
    """Stricter than the 1e-12 the OSQP layers need: each step's QPs are set up afresh, so
    a rerun after reset repeats bit for bit; no per-fleet state, so no reset is needed."""
    line = check_filter_contract("dcbf", needs_reset=False, repeat_atol=0.0)
    assert line.startswith("filter dcbf (DecentralisedCBF) keeps the SafetyFilter contract")
    check_filter_contract("dcbf", repeat_atol=1e-12)


# ---- 3. random fleets ------------------------------------------------------------------
def random_fleet(rng, n: int, faults: str):
    """n vessels in a square of side 3 km sqrt(n), a pair 50 m apart, controls within
    per-vessel U_max; ``faults`` in none, links (30 % of pairs dropped), views (500 m
    errors), both."""
    side = 3000.0 * np.sqrt(n)
    q = CENTRE + rng.uniform(-side / 2, side / 2, (n, 2))
    q[1] = q[0] + [50.0, 0.0]
    u_max = rng.uniform(0.06, 0.12, n)
    ang = rng.uniform(0, 2 * np.pi, n)
    u_perf = (rng.uniform(0, 1, n) * u_max)[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    links = views = None
    if faults in ("links", "both"):
        drop = np.triu(rng.random((n, n)) < 0.3, 1)
        links = ~(drop | drop.T)
        np.fill_diagonal(links, False)
    if faults in ("views", "both"):
        views = q[None, :, :] + rng.normal(0.0, 500.0, (n, n, 2))
        views[np.arange(n), np.arange(n)] = q
    return Observation(600.0, q, GYRE, links, views), u_perf, SwarmParams(u_max=u_max)


@pytest.mark.parametrize("faults", ["none", "links", "views", "both"])
@pytest.mark.parametrize("edges", ["rng", "all"])
def test_controls_are_finite_and_within_thrust_on_random_fleets(faults, edges):
    rng = np.random.default_rng(len(faults) + len(edges))
    for n in (1, 2, 3, 12, 40):
        obs, u_perf, params = random_fleet(rng, n, faults) if n > 1 else (
            Observation(0.0, CENTRE[None], GYRE), np.array([[0.0, 0.1]]), P)  # fmt: skip
        out = DecentralisedCBF(params, edges=edges)(obs, u_perf)
        u_max = params.u_max_array(n)
        assert np.all(np.isfinite(out.u)) and out.u.shape == (n, 2)
        assert np.all(np.hypot(*out.u.T) <= u_max * (1 + 1e-12))
        assert np.all((out.weight >= 0) & (out.weight <= 1))
        assert set(out.status.tolist()) <= {int(s) for s in FilterStatus}
        # the neighbours are those of the definition: within R_com by belief, delivered
        views = np.broadcast_to(obs.positions, (n, n, 2)) if obs.views is None else obs.views
        d = np.hypot(*(obs.positions[:, None, :] - views).transpose(2, 0, 1))
        heard = (d < P.r_com) & ~np.eye(n, dtype=bool)
        if obs.links is not None:
            heard &= obs.links
        assert out.info.neighbours.tolist() == heard.sum(axis=1).tolist()
        assert np.all(out.info.rows <= 2 * out.info.neighbours)


def test_the_collision_pair_is_kept_apart_in_closed_loop():
    """A head-on pair 600 m apart at full thrust in a fleet of 12, 12 steps of
    q <- q + dt (v + u) in the double gyre (the forecast's own one-step model): each keeps
    its half without slack, and the pair never comes closer than r_c = R_coll + 100 m."""
    rng = np.random.default_rng(5)
    obs, _, _ = random_fleet(rng, 12, "none")
    q = obs.positions.copy()
    q[1] = q[0] + [600.0, 0.0]
    f = DecentralisedCBF(P)
    u_perf = np.zeros_like(q)
    u_perf[0], u_perf[1] = [0.1, 0.0], [-0.1, 0.0]
    closest = np.inf
    for k in range(12):
        out = f(Observation(600.0 * k, q, GYRE), u_perf)
        assert out.status[:2].tolist() == [FilterStatus.OK] * 2
        q = q + 600.0 * (GYRE.velocity(600.0 * k, q) + out.u)
        closest = min(closest, float(np.hypot(*(q[0] - q[1]))))
    assert P.r_coll + 100.0 - 1e-6 <= closest < 600.0


# ---- the protected links ---------------------------------------------------------------
def protected_by(rows) -> dict[tuple[int, int], bool]:
    keys = zip(rows.src.tolist(), rows.dst.tolist(), strict=True)
    return dict(zip(keys, rows.protected.tolist(), strict=True))


def test_both_ends_agree_and_the_links_are_the_relative_neighbourhood_graph():
    """Without faults: each held pair is protected by both ends or by neither, exactly where
    the barrier module's triangle test finds no witness; the links hold every minimum
    spanning tree of the threshold graph (connectivity_pairs)."""
    rng = np.random.default_rng(8)
    for n in (5, 20, 60):
        obs, _, _ = random_fleet(rng, n, "none")
        rows = DecentralisedCBF(P).local_rows(obs)
        mine = protected_by(rows)
        assert all(mine[(i, j)] == mine[(j, i)] for i, j in mine)
        i, j = rows.src[rows.src < rows.dst], rows.dst[rows.src < rows.dst]
        expected = ~outside_every_tree(obs.positions, i, j)
        got = [mine[(a, b)] for a, b in zip(i.tolist(), j.tolist(), strict=True)]
        assert got == expected.tolist()
        iu, ju = np.triu_indices(n, 1)
        tree = connectivity_pairs(obs.positions, P.r_com, "mst")
        assert all(mine[(a, b)] for a, b in zip(iu[tree].tolist(), ju[tree].tolist(), strict=True))
        assert 0 < rows.protected.sum() < rows.src.size or n < 20  # RNG is sparser than all


def test_with_dropped_links_the_ends_disagree_only_where_a_witness_was_dropped():
    """With links: vessel i keeps (i, j) unless a vessel it hears is closer to both, and
    the two ends differ exactly where such a witness's message to one end was dropped;
    edges='all' protects every held link at both ends."""
    rng = np.random.default_rng(9)
    disagreements = 0
    for _ in range(5):
        obs, _, _ = random_fleet(rng, 40, "links")
        q, links = obs.positions, obs.links
        rows = DecentralisedCBF(P).local_rows(obs)
        mine = protected_by(rows)
        d = np.hypot(*(q[:, None, :] - q[None, :, :]).transpose(2, 0, 1))
        for (i, j), kept in mine.items():
            limit = d[i, j] * (1 - 1e-9) - 1e-6
            near = (d[i] < limit) & (d[j] < limit)
            assert kept == (not (near & links[i]).any())
            if kept != mine[(j, i)]:
                disagreements += 1
                assert (near & (links[i] != links[j])).any()
        assert all(DecentralisedCBF(P, edges="all").local_rows(obs).protected)
    assert disagreements > 0  # the case the docstring describes does occur


def test_the_neighbour_search_follows_links_and_views():
    q = np.array([[0.0, 0.0], [5000.0, 0.0], [12000.0, 0.0]])
    src, dst, believed = heard_pairs(q, P.r_com)
    assert list(zip(src.tolist(), dst.tolist(), strict=True)) == [(0, 1), (1, 0), (1, 2), (2, 1)]
    np.testing.assert_array_equal(believed, q[dst])
    links = np.array([[False, False, True], [False, False, True], [True, True, False]])
    src, _, _ = heard_pairs(q, P.r_com, links=links)
    assert src.tolist() == [1, 2]  # 0-1 dropped, 0-2 out of range
    views = np.broadcast_to(q, (3, 3, 2)).copy()
    views[0, 2] = [8000.0, 0.0]  # vessel 0 believes vessel 2 within R_com
    src, dst, believed = heard_pairs(q, P.r_com, views=views)
    pairs = list(zip(src.tolist(), dst.tolist(), strict=True))
    assert pairs == [(0, 1), (0, 2), (1, 0), (1, 2), (2, 1)]
    assert believed[1].tolist() == [8000.0, 0.0]


# ---- 4. the demo mission ---------------------------------------------------------------
def test_every_link_delivered_it_keeps_the_demo_fleet_connected_as_the_centralised_qp():
    """examples/custom_filter.py's demo mission (72 h, double gyre, straight to target):
    without a layer the fleet disconnects; CBFQP and the decentralised layer keep it
    connected and collision-free. Every link delivered through the dropped-links fault
    (LinkDrop(p=0): links all True) flies the same trajectory, bit for bit."""
    mission = demo_mission(hours=72.0)
    result, trajectories = {}, {}
    for f in (Passthrough(P), CBFQP(P), DecentralisedCBF(P)):
        policy = ss.policies.StraightToTarget(P.u_max)
        traj = ss.simulate(mission, GYRE, policy, f, P, forecast=GYRE)
        m = ss.metrics.evaluate(traj, P)
        result[f.name] = (float(m["disconnection"]), float(m["collision"]))
        trajectories[f.name] = traj
    assert result == {"passthrough": (1.0, 0.0), "cbf": (0.0, 0.0), "dcbf": (0.0, 0.0)}
    delivered = ss.simulate(mission, GYRE, ss.policies.StraightToTarget(P.u_max),
                            DecentralisedCBF(P), P, forecast=GYRE,
                            faults=FaultSet((LinkDrop(p=0.0),)),
                            fault_rng=np.random.default_rng(0))  # fmt: skip
    np.testing.assert_array_equal(delivered["position"], trajectories["dcbf"]["position"])


# ---- 5. the rows of each vessel's QP: neighbours, not N --------------------------------
def stretched_lattice(n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """A square lattice 8.6 km apart (links beyond R_c = 8.5 km), 200 m jitter, pulled
    apart at 0.9 U_max from the centroid: every link's row is on."""
    cols = int(np.ceil(np.sqrt(n)))
    g = np.stack(np.meshgrid(np.arange(cols), np.arange(cols)), -1).reshape(-1, 2)[:n] * 8600.0
    q = CENTRE + g - g.mean(axis=0) + rng.uniform(-200.0, 200.0, (n, 2))
    out = q - q.mean(axis=0)
    return q, 0.9 * P.u_max * out / np.maximum(np.hypot(*out.T), 1.0)[:, None]


def test_each_vessels_qp_has_rows_bounded_by_its_neighbours_not_by_the_fleet(monkeypatch):
    """Fleets of 10 and 100 at the same density: every vessel hears at most its 4 lattice
    neighbours, its QP gets R_i <= 2 |N_i| rows (here one per link: no pair is near R_coll),
    the largest R_i is the same for both fleets, and the rows handed to the solver are
    those; the centralised QP's rows grow with N."""
    sizes = []
    real = dcbf_module.solve_vessel_qp

    def recording(normal, bound, *args, **kw):
        sizes.append(bound.size)
        return real(normal, bound, *args, **kw)

    monkeypatch.setattr(dcbf_module, "solve_vessel_qp", recording)
    rng = np.random.default_rng(10)
    largest, central_rows = {}, {}
    for n in (10, 100):
        q, u_perf = stretched_lattice(n, rng)
        obs = Observation(0.0, q, UniformFlow())
        sizes.clear()
        out = DecentralisedCBF(P)(obs, u_perf)
        info = out.info
        d = np.hypot(*(q[:, None, :] - q[None, :, :]).transpose(2, 0, 1))
        assert info.neighbours.tolist() == ((d < P.r_com).sum(axis=1) - 1).tolist()
        assert info.neighbours.max() <= 4
        assert np.all(info.rows <= 2 * info.neighbours)
        assert np.all(info.rows == info.protected)
        assert sorted(sizes) == sorted(info.rows[info.solved].tolist())
        assert info.solved.sum() > n / 2
        largest[n] = int(info.rows.max())
        cbf = CBFQP(P)
        cbf.reset(obs)
        _, bounds = cbf.rows(obs)
        central_rows[n] = int(np.isfinite(bounds).sum())
    assert largest == {10: 4, 100: 4}
    assert central_rows[100] > 8 * central_rows[10]


# ---- status, fallback and refusals -----------------------------------------------------
def test_a_vessel_whose_qp_fails_falls_back_alone():
    """A head-on pair 20 m apart (deep inside r_c: its rows need slack, OSQP solves) with one
    OSQP iteration allowed: both fail and take LISIC's controls, started afresh, with
    weight 1; the far vessel keeps its own solution."""
    q = CENTRE + np.array([[0.0, 0.0], [20.0, 0.0], [30e3, 0.0]])
    u_perf = np.array([[0.1, 0.0], [-0.1, 0.0], [0.0, 0.05]])
    obs = Observation(0.0, q, UniformFlow())
    out = DecentralisedCBF(P, max_iter=1)(obs, u_perf)
    assert out.status.tolist() == [FilterStatus.FAILED, FilterStatus.FAILED, FilterStatus.OK]
    assert out.weight[:2].tolist() == [1.0, 1.0] and out.weight[2] == 0.0
    assert out.info.fallback == "lisic"
    assert out.info.solver_status.startswith("failed on 2 of 2 vessel QPs; first, vessel 0: ")
    lisic = LISIC(P)
    lisic.reset(obs)
    np.testing.assert_array_equal(out.u[:2], lisic(obs, u_perf).u[:2])
    np.testing.assert_array_equal(out.u[2], u_perf[2])
    solved = DecentralisedCBF(P)(obs, u_perf)
    assert solved.status[:2].tolist() == [FilterStatus.RELAXED] * 2
    assert solved.info.max_slack > 1e-3 and solved.info.fallback is None


def test_a_fallback_control_over_the_bound_is_clipped_and_a_non_finite_one_refused():
    q = CENTRE + np.array([[0.0, 0.0], [20.0, 0.0], [30e3, 0.0]])
    u_perf = np.array([[0.1, 0.0], [-0.1, 0.0], [0.0, 0.05]])
    obs = Observation(0.0, q, UniformFlow())
    fast = FixedFallback(np.array([[0.3, 0.4], [0.0, -1.0], [5.0, 5.0]]))
    out = DecentralisedCBF(P, max_iter=1, fallback=fast)(obs, u_perf)
    np.testing.assert_allclose(out.u[:2], [[0.06, 0.08], [0.0, -0.1]], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(out.u[2], u_perf[2])  # not failed: the fallback unused
    broken = FixedFallback(np.array([[0.0, 0.0], [np.nan, 0.0], [np.nan, 0.0]]))
    with pytest.raises(RuntimeError, match=r"vessel 0's QP failed .* non-finite control "
                       r"\[nan, 0\.0\] for vessel 1"):  # fmt: skip
        DecentralisedCBF(P, max_iter=1, fallback=broken)(obs, u_perf)


class NaNBeyond(UniformFlow):
    """Still water with NaN currents east of x = 105 km."""

    def velocity(self, t, xy):
        v = super().velocity(t, xy)
        v[np.asarray(xy)[:, 0] > 105e3] = np.nan
        return v


def test_a_non_finite_current_is_refused_naming_the_vessel():
    q = CENTRE + np.array([[0.0, 0.0], [3000.0, 0.0]])
    views = np.broadcast_to(q, (2, 2, 2)).copy()
    views[0, 1] = [106e3, 100e3]  # vessel 0 believes vessel 1 where the current is NaN
    f = DecentralisedCBF(P)
    with pytest.raises(ValueError, match=r"dcbf at t=0\.0: vessel 0: .* vessel 1's position"):
        f(Observation(0.0, q, NaNBeyond(), views=views), np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"vessel 1: the forecast gives the non-finite"):
        f(Observation(0.0, q + [3e3, 0.0], NaNBeyond()), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="no forecast"):
        f(Observation(0.0, q), np.zeros((2, 2)))


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("dt", 0.0),
        ("gamma", 0.0),
        ("gamma", 1.5),
        ("edges", "mst"),
        ("split", "half"),
        ("collision_margin", -1.0),
        ("connectivity_margin", 8800.0),
        ("slack_weight", 0.0),
        ("polygon_sides", 6),
    ],
)
def test_a_bad_option_is_refused_by_name(option, value):
    with pytest.raises((ValueError, TypeError), match=option):
        build("dcbf", P, **{option: value})
