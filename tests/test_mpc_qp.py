"""The MPC fast path's directly assembled QP (safeswarm.filters.mpc_qp) against the CasADi
formulation: the same matrices, and the same optimum once the rows that cannot bind and the
vessels they leave uncoupled are taken out."""

from functools import partial

import numpy as np
import pytest
from fleet_cases import Divergent, P, converging_controls, lattice_fleet, reset_filter

from safeswarm.filters import Observation
from safeswarm.filters.mpc import MPCFilter
from safeswarm.filters.mpc_casadi import formulation_parameters
from safeswarm.filters.mpc_qp import QPSettings, assemble_qp, binding_rows
from safeswarm.filters.mpc_rows import bind_slots
from safeswarm.ocean import DoubleGyre, UniformFlow

#: Three vessels closing head-on (the pair 0-1 crosses within the horizon, its nominal
#: direction flips), a pair 400 m apart, a stretched tree link, and vessel 6 beyond R_com
#: (a disconnected fleet: a link slot stays unused, and so do collision slots).
CROWD = np.array(
    [[0.0, 0.0], [150.0, 0.0], [0.0, 3000.0], [400.0, 3000.0], [5000.0, 0.0],
     [13300.0, 0.0], [40000.0, 40000.0]]
)  # fmt: skip
CROWD_U = np.array(
    [[0.1, 0.0], [-0.1, 0.0], [0.05, 0.0], [-0.05, 0.0], [0.0, 0.1], [0.1, 0.0], [0.0, 0.0]]
)


def _step_data(f: MPCFilter, obs: Observation, u_perf: np.ndarray):
    """What a solved step of ``f`` poses: nominal, slots and geometry."""
    q = obs.positions
    u_max = P.u_max_array(q.shape[0])
    u_nom, q_nom = f._nominal(obs, u_perf)
    near, _ = f._near_pairs(q_nom, u_max)
    slots, active = bind_slots(f._pairs, near, f._protected_links(q), f._k_coll, f._k_conn)
    return q, q_nom, u_nom, u_max, slots, active


def _cases():
    rng = np.random.default_rng(11)
    yield "crowd", CROWD, CROWD_U, UniformFlow(0.03, -0.02)
    q = lattice_fleet(rng, 3, 4, spacing=1200.0)
    yield "lattice", q, converging_controls(rng, q, P.u_max), DoubleGyre(u0=0.5, width=100e3)


@pytest.mark.parametrize(("name", "q", "u_perf", "field"), list(_cases()))
def test_the_direct_qp_is_the_casadi_qp(name, q, u_perf, field):
    f, obs = reset_filter(MPCFilter, q, field=field)
    ref, _ = reset_filter(MPCFilter, q, field=field, solver="casadi-osqp")
    n, h = q.shape[0], f.horizon
    q, q_nom, u_nom, u_max, slots, active = _step_data(f, obs, u_perf)
    k = slots.shape[0]
    used = np.flatnonzero(active)
    _, normal, offset = f._geometry(q, q_nom, slots, active, f._k_coll)
    if name == "crowd":  # unused slots, and the crossed pair: its normal is the current
        # direction, not the flipped nominal one
        assert used.size < k
        crossed = np.einsum("hc,c->h", q_nom[:, 0] - q_nom[:, 1], q[0] - q[1]) <= 0
        assert crossed.any() and np.all(normal[:, 0] == [-1.0, 0.0])
    every = np.ones((h, used.size), dtype=bool)
    qp = assemble_qp(
        np.arange(n), slots[used], normal[:, used], offset[:, used], every, u_perf, u_nom, u_max,
        QPSettings(f._step_weights(), f.slack_weight, f.normals, f.apothem),
    )  # fmt: skip
    _, ref_normal, ref_offset = ref._geometry(q, q_nom, slots, active, ref._k_coll)
    p = formulation_parameters(u_perf, u_nom, slots, active, (ref_normal, ref_offset), u_max)
    hess, lin, jac, off = (np.asarray(x.full()) for x in ref._qp_data(p))
    lin, off = lin.ravel(), off.ravel()
    n_u, m = 2 * n * h, f.normals.shape[0]
    cols = np.r_[np.arange(2 * n_u), 2 * n_u + used]  # u, e, the used slots' slacks
    pair_rows = n_u + (np.arange(h)[:, None] * k + used[None, :]).ravel()  # step-major
    rows = np.r_[np.arange(n_u), pair_rows, n_u + h * k + np.arange(h * m * n)]
    a = qp.A.toarray()
    n_rows = rows.size
    np.testing.assert_allclose(qp.P.toarray(), hess[np.ix_(cols, cols)], rtol=0, atol=1e-12)
    np.testing.assert_allclose(qp.q, lin[cols], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a[:n_rows], jac[np.ix_(rows, cols)], rtol=0, atol=1e-12)
    # the bounds: l <= A z <= u with l, u the CasADi ones less the rows' values at z = 0
    n_pair = pair_rows.size
    np.testing.assert_allclose(qp.lower[:n_u], -off[:n_u], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(qp.upper[:n_u], qp.lower[:n_u])
    np.testing.assert_allclose(qp.lower[n_u : n_u + n_pair], -off[pair_rows], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(qp.upper[n_u : n_u + n_pair], np.inf)
    inputs = slice(n_u + n_pair, n_rows)
    np.testing.assert_allclose(qp.upper[inputs], -off[rows[inputs]], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(qp.lower[inputs], -np.inf)
    # the direct QP's last rows are the slacks' bounds s >= 0 (CasADi's lbx)
    np.testing.assert_array_equal(a[n_rows:], np.eye(cols.size)[2 * n_u :])
    np.testing.assert_array_equal(qp.lower[n_rows:], 0.0)
    # what the direct QP leaves out is free: the unused slots' rows hold nothing but their own
    # slack (open bounds in CasADi), and those slacks appear nowhere else
    unused = np.setdiff1d(np.arange(k), used)
    free_rows = n_u + (np.arange(h)[:, None] * k + unused[None, :]).ravel()
    others = np.setdiff1d(np.arange(jac.shape[0]), free_rows)
    assert not jac[np.ix_(free_rows, np.arange(2 * n_u))].any()
    assert not jac[np.ix_(others, 2 * n_u + unused)].any()
    # the u box that CasADi adds holds inside the polygon: its vertices are on the circle
    assert np.abs(f.normals).max() <= 1.0 and f.apothem <= 1.0


def test_rows_left_out_hold_for_every_feasible_plan():
    """binding_rows drops a row only where no plan inside the polygons can break it."""
    rng = np.random.default_rng(12)
    f, obs = reset_filter(MPCFilter, CROWD, field=UniformFlow(0.03, -0.02))
    h, n = f.horizon, CROWD.shape[0]
    q, q_nom, _, u_max, slots, active = _step_data(f, obs, CROWD_U)
    _, normal, offset = f._geometry(q, q_nom, slots, active, f._k_coll)
    pairs = slots[active]
    normal, offset = normal[:, active], offset[:, active]
    keep = binding_rows(normal, offset, u_max[pairs[:, 0]] + u_max[pairs[:, 1]])
    assert keep.any() and (~keep).any()
    worst = np.inf
    for _ in range(200):
        # extreme plans: full thrust on the polygon's vertices, the nominal at full thrust
        ang = rng.choice(2 * np.pi * np.arange(8) / 8 + np.pi / 8, (h, n))
        u = np.stack([np.cos(ang), np.sin(ang)], -1) * P.u_max
        nom_ang = rng.uniform(0, 2 * np.pi, (h, n))
        u_nominal = np.stack([np.cos(nom_ang), np.sin(nom_ang)], -1) * P.u_max
        e = np.cumsum(u - u_nominal, axis=0)
        value = np.einsum("hkc,hkc->hk", normal, e[:, pairs[:, 0]] - e[:, pairs[:, 1]]) + offset
        worst = min(worst, float(value[~keep].min()))
    assert worst >= 0.0
    # and the bound is tight enough to drop the rows of pairs that are far from binding
    dist = np.hypot(*(q[pairs[:, 0]] - q[pairs[:, 1]]).T)
    assert not keep[:, dist < 6000.0].all()


def _closed_loop(q, field, controls, steps, **kw):
    """Largest plan difference between the fast path and the CasADi-OSQP reference, stepped
    together on the fast path's trajectory (u_perf = controls(q)); and per step the fast
    path's status, iterations and largest slack."""
    fast, obs = reset_filter(MPCFilter, q, field=field, eps=1e-8, skip_inactive=False, **kw)
    ref, _ = reset_filter(
        MPCFilter, q, field=field, solver="casadi-osqp", eps=1e-8, skip_inactive=False, **kw
    )
    worst, statuses = 0.0, []
    for k in range(steps):
        obs = Observation(600.0 * k, q, field)
        u_perf = controls(q)
        a, b = fast(obs, u_perf), ref(obs, u_perf)
        statuses.append((a.info.solver_status, a.info.iterations, a.info.max_slack))
        np.testing.assert_array_equal(a.status, b.status)
        worst = max(worst, float(np.abs(a.info.plan - b.info.plan).max()))
        ref._plan = fast._plan  # the same nominal next step
        q = q + 600.0 * (field.velocity(obs.t, q) + a.u)
    return worst, statuses


@pytest.mark.parametrize("spacing", [1200.0, 3000.0])
def test_the_fast_path_finds_the_reference_optimum(spacing):
    rng = np.random.default_rng(13)
    q = lattice_fleet(rng, 3, 4, spacing=spacing)
    controls = partial(converging_controls, rng, u_max=P.u_max)
    worst, statuses = _closed_loop(q, DoubleGyre(u0=0.5, width=100e3), controls, steps=4)
    print(f"spacing {spacing:g} m: max |plan - CasADi-OSQP plan| = {worst:.1e} m/s; {statuses}")
    assert any(it for _, it, _ in statuses)  # OSQP ran
    assert worst < 1e-6


def test_the_fast_path_matches_the_reference_when_rows_are_relaxed():
    q = np.array([[-4400.0, 0.0], [4400.0, 0.0], [-4400.0, 3000.0], [-4250.0, 3000.0]])
    worst, statuses = _closed_loop(q, Divergent(), np.zeros_like, steps=3)
    assert max(slack for *_, slack in statuses) > 1e-3  # slacks in use
    assert worst < 1e-6


def _stressed_qps(steps: int = 3):
    """The QPs of the stressed fleet's steps (a 5 x 6 lattice 8.2 km apart, R_com 9 km, its
    rows pulled apart north and south: every link row binds), with the warm start they got."""
    from safeswarm.filters.mpc_qp import OSQPConic

    rng = np.random.default_rng(14)
    g = np.stack(np.meshgrid(np.arange(6), np.arange(5)), -1).reshape(-1, 2) * 8200.0
    q = g + rng.uniform(-300.0, 300.0, g.shape) + 40e3
    field = DoubleGyre(u0=0.3, epsilon=0.1, width=200e3)
    f, _ = reset_filter(MPCFilter, q, field=field)
    caught = []

    class Recording(OSQPConic):
        def __call__(self, *, qp, x0, y0):
            out = super().__call__(qp=qp, x0=x0, y0=y0)
            caught.append((qp, out["x"], self.stats()))
            return out

    f._conic = Recording(f.eps)
    row = np.round((g[:, 1] - g[:, 1].min()) / 8200.0).astype(int)
    u_perf = np.zeros_like(q)
    u_perf[:, 1] = np.where(row % 2 == 0, -0.9, 0.9) * P.u_max
    for k in range(steps):
        obs = Observation(600.0 * k, q, field)
        q = q + 600.0 * (field.velocity(obs.t, q) + f(obs, u_perf).u)
    return caught


def test_the_filters_osqp_solves_stressed_steps_to_its_tolerance():
    """With the filter's settings (eps 1e-4, mpc_qp.RHO and ALPHA) OSQP's first-step
    controls are those of the optimum that Clarabel (through cvxpy, an independent
    interior-point solver, at 1e-10) finds on every step of a stressed fleet, to 1e-3 U_max,
    and its objective to 1e-6 of the optimum's scale, feasible to 1e-5."""
    import cvxpy as cp
    import scipy.sparse as sp

    caught = _stressed_qps()
    assert len(caught) == 3
    for qp, x, stats in caught:
        assert stats["success"], stats
        z = cp.Variable(qp.q.size)
        hessian = sp.csc_matrix(qp.P + sp.triu(qp.P, 1).T)
        finite_l, finite_u = np.isfinite(qp.lower), np.isfinite(qp.upper)
        problem = cp.Problem(
            cp.Minimize(0.5 * cp.quad_form(z, cp.psd_wrap(hessian)) + qp.q @ z),
            [qp.A[finite_l] @ z >= qp.lower[finite_l], qp.A[finite_u] @ z <= qp.upper[finite_u]],
        )
        problem.solve(solver="CLARABEL", tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
        assert problem.status == "optimal"
        first = slice(0, 2 * qp.vessels.size)  # u_0 of the QP's vessels: unique (weight 1)
        assert np.abs(x[first] - z.value[first]).max() < 1e-3 * P.u_max
        objective = 0.5 * x @ (hessian @ x) + qp.q @ x
        scale = 0.5 * np.sum(hessian.diagonal() * z.value**2) + np.abs(qp.q @ z.value)
        assert abs(objective - problem.value) < 1e-6 * scale
        ax = qp.A @ x
        assert np.all(ax >= qp.lower - 1e-5) and np.all(ax <= qp.upper + 1e-5)
