"""numba kernels of safeswarm.hjr against plain numpy references written from the formulas."""

import numpy as np
import pytest

from safeswarm.hjr._stage import GHOST, fill_ghosts, finish_stage, store_sample
from safeswarm.hjr.schemes import (
    ENO2,
    UPWIND1,
    WENO5,
    WENO5_SHARED,
    eno2_pair,
    lax_friedrichs,
    upwind1_pair,
    weno5,
    weno5_pair,
    weno5_window,
)
from safeswarm.hjr.time_integration import advance, substeps

G = GHOST
NO_INT = np.zeros(0, dtype=np.int64)
NO_FLOAT = np.zeros(0)


def no_pins(ny: int, nx: int) -> tuple:
    """Pins of a grid without land, target or walls, all cells at the scheme's order."""
    return (NO_INT, NO_INT, 0.0, NO_INT, NO_INT, NO_FLOAT, NO_FLOAT, NO_FLOAT, 0.2, False,
            np.zeros((ny, nx), dtype=np.uint8))  # fmt: skip


# --- numpy references --------------------------------------------------------------------------


def ref_weno5(v1, v2, v3, v4, v5):
    """Jiang & Peng WENO5 (Osher & Fedkiw, Eqs. 3.25-3.35), float64."""
    q1 = v1 / 3 - 7 * v2 / 6 + 11 * v3 / 6
    q2 = -v2 / 6 + 5 * v3 / 6 + v4 / 3
    q3 = v3 / 3 + 5 * v4 / 6 - v5 / 6
    s1 = 13 / 12 * (v1 - 2 * v2 + v3) ** 2 + 1 / 4 * (v1 - 4 * v2 + 3 * v3) ** 2
    s2 = 13 / 12 * (v2 - 2 * v3 + v4) ** 2 + 1 / 4 * (v2 - v4) ** 2
    s3 = 13 / 12 * (v3 - 2 * v4 + v5) ** 2 + 1 / 4 * (3 * v3 - 4 * v4 + v5) ** 2
    eps = 1e-6 * np.max(np.stack([v1, v2, v3, v4, v5]) ** 2, axis=0) + 1e-12
    a = np.stack([0.1 / (s1 + eps) ** 2, 0.6 / (s2 + eps) ** 2, 0.3 / (s3 + eps) ** 2])
    w = a / a.sum(axis=0)
    return w[0] * q1 + w[1] * q2 + w[2] * q3


def ref_one_sided(phi: np.ndarray, scheme: int, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """(p^-, p^+) undivided one-sided differences on the interior of a padded array."""
    ny, nx = phi.shape[0] - 2 * G, phi.shape[1] - 2 * G

    def at(k):  # phi at offset k along ``axis`` for every interior cell
        if axis == 1:
            return phi[G : G + ny, G + k : G + k + nx].astype(float)
        return phi[G + k : G + k + ny, G : G + nx].astype(float)

    d = {k: at(k + 1) - at(k) for k in range(-3, 3)}  # d_k = phi_{i+k+1} - phi_{i+k}
    if scheme == UPWIND1:
        return d[-1], d[0]
    if scheme == ENO2:

        def smaller(a, b):
            return np.where(np.abs(a) <= np.abs(b), a, b)

        minus = d[-1] + 0.5 * smaller(d[-1] - d[-2], d[0] - d[-1])
        plus = d[0] - 0.5 * smaller(d[1] - d[0], d[0] - d[-1])
        return minus, plus
    minus = ref_weno5(d[-3], d[-2], d[-1], d[0], d[1])
    plus = ref_weno5(d[2], d[1], d[0], d[-1], d[-2])
    return minus, plus


def ref_hamiltonian(phi, scheme, vx, vy, umax):
    """Lax–Friedrichs H^LF of H(p) = p . v - u_max |p| on the interior."""
    pxm, pxp = ref_one_sided(phi, scheme, axis=1)
    pym, pyp = ref_one_sided(phi, scheme, axis=0)
    px, py = (pxm + pxp) / 2, (pym + pyp) / 2
    ham = px * vx + py * vy - umax * np.hypot(px, py)
    return ham + (np.abs(vx) + umax) * (pxp - pxm) / 2 + (np.abs(vy) + umax) * (pyp - pym) / 2


def ref_pad(interior: np.ndarray) -> np.ndarray:
    """Linear extrapolation into G ghost layers, x first, then y."""
    out = np.pad(interior.astype(float), G)
    k = np.arange(1, G + 1)
    rows = slice(G, -G)
    out[rows, G - k] = out[rows, G][:, None] - k * (out[rows, G + 1] - out[rows, G])[:, None]
    last = out.shape[1] - G - 1
    out[rows, last + k] = (
        out[rows, last][:, None] + k * (out[rows, last] - out[rows, last - 1])[:, None]
    )
    out[G - k, :] = out[G, :][None] - k[:, None] * (out[G + 1, :] - out[G, :])[None]
    last = out.shape[0] - G - 1
    out[last + k, :] = out[last, :][None] + k[:, None] * (out[last, :] - out[last - 1, :])[None]
    return out


def ref_tvd_rk(phi, scheme, order, dt, tau0, tau_s, u, v, umax):
    """One TVD-RK step (Shu & Osher) with ghosts refilled after every stage (no pins)."""

    def flow(tau):
        w = np.clip((tau - tau_s[0]) / (tau_s[1] - tau_s[0]), 0, 1)
        return (1 - w) * u[0] + w * u[1], (1 - w) * v[0] + w * v[1]

    def euler(p, tau):
        vx, vy = flow(tau)
        return ref_pad(p[G:-G, G:-G] + dt * ref_hamiltonian(p, scheme, vx, vy, umax))

    p1 = euler(phi, tau0)
    if order == 1:
        return p1
    if order == 2:
        return ref_pad(0.5 * phi[G:-G, G:-G] + 0.5 * euler(p1, tau0 + dt)[G:-G, G:-G])
    p2 = ref_pad(0.75 * phi[G:-G, G:-G] + 0.25 * euler(p1, tau0 + dt)[G:-G, G:-G])
    return ref_pad(phi[G:-G, G:-G] / 3 + 2 / 3 * euler(p2, tau0 + dt / 2)[G:-G, G:-G])


# --- point functions ---------------------------------------------------------------------------


def _stencils(rng, n=200):
    smooth = np.sin(0.3 * np.arange(7) + rng.uniform(0, 6, (n, 1))) * rng.uniform(0.1, 5, (n, 1))
    kink = np.abs(np.arange(7) - rng.uniform(1, 5, (n, 1)))
    jump = np.where(np.arange(7) > rng.integers(1, 6, (n, 1)), 300.0, 0.0) + np.arange(7)
    return np.concatenate([smooth, kink, jump, rng.normal(size=(n, 7))]).astype(np.float32)


@pytest.mark.parametrize("scheme", [UPWIND1, ENO2, WENO5], ids=["upwind1", "eno2", "weno5"])
def test_one_sided_point_functions_match_numpy(scheme):
    rows = _stencils(np.random.default_rng(0))
    got = []
    for r in rows:
        if scheme == WENO5:
            got.append(weno5_pair(*r))
        elif scheme == ENO2:
            got.append(eno2_pair(*r[1:6]))
        else:
            got.append(upwind1_pair(*r[2:5]))
    got = np.array(got, dtype=float)
    # reference along x on a padded block whose single interior column is x_3
    phi = np.zeros((rows.shape[0] + 2 * G, 7), dtype=np.float32)
    phi[G:-G] = rows
    want = np.column_stack(ref_one_sided(phi, scheme, axis=1))
    scale = np.abs(rows).max(axis=1, keepdims=True) + 1.0
    np.testing.assert_allclose(got / scale, want / scale, atol=2e-6)


def test_weno5_is_fifth_order_on_smooth_data_and_picks_the_smooth_side_at_a_jump():
    hs = np.array([0.4, 0.2, 0.1, 0.05])
    errs = []
    for h in hs:
        x = (np.arange(7) - 3) * h + 0.4
        minus, plus = weno5_pair(*np.sin(x))
        errs.append(max(abs(minus / h - np.cos(0.4)), abs(plus / h - np.cos(0.4))))
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]  # pointwise orders fluctuate with eps
    assert slope > 4.0, (slope, errs)
    step = np.array([0, 1, 2, 3, 4, 104, 105], dtype=np.float32)  # jump right of x_i+1
    minus, _ = weno5_pair(*step)
    assert minus == pytest.approx(1.0, abs=1e-3)


def test_weno5_window_gives_both_derivatives_of_its_window():
    """(p^-(x_{m+1}), p^+(x_m)) of the window on d_{m-2..m+2}: weno5 forward and reversed, up to
    float32 rounding (the weights are formed from shared reciprocals)."""
    rows = _stencils(np.random.default_rng(5))
    d = np.diff(rows, axis=1)[:, :5]  # five consecutive differences per row
    for v in d:
        minus, plus = weno5_window(*v)
        want_minus, want_plus = weno5(*v), weno5(*v[::-1])
        scale = np.abs(v).max() + 1e-30
        assert abs(minus - want_minus) <= 2e-6 * scale, (v, minus, want_minus)
        assert abs(plus - want_plus) <= 2e-6 * scale, (v, plus, want_plus)
    # against the float64 formulas too
    want = ref_weno5(*d.T.astype(float)), ref_weno5(*d.T[::-1].astype(float))
    got = np.array([weno5_window(*v) for v in d], dtype=float).T
    scale = np.abs(d).max(axis=1) + 1.0
    np.testing.assert_allclose(got[0] / scale, want[0] / scale, atol=2e-6)
    np.testing.assert_allclose(got[1] / scale, want[1] / scale, atol=2e-6)


def test_weno5_shared_stage_equals_weno5_up_to_float32_rounding():
    """Three TVD-RK3 steps of "weno5-shared" against "weno5" on a rough random field."""
    rng = np.random.default_rng(6)
    ny, nx = 23, 31
    interior = np.cumsum(rng.normal(size=(ny, nx)), axis=1) + rng.normal(size=(ny, nx))
    phi = np.zeros((3, ny + 2 * G, nx + 2 * G), dtype=np.float32)
    phi[0] = ref_pad(interior).astype(np.float32)
    other = phi.copy()
    u = (0.05 * rng.normal(size=(2, ny, nx))).astype(np.float32)
    v = (0.05 * rng.normal(size=(2, ny, nx))).astype(np.float32)
    tau_s = np.array([0.0, 100.0])
    tau0, dt, n_steps, order = 0.0, 2.0, 3, 3
    pins = no_pins(ny, nx)
    a = advance(phi, 0, tau0, dt, n_steps, order, WENO5, tau_s, u, v, 0.05, pins)
    b = advance(other, 0, tau0, dt, n_steps, order, WENO5_SHARED, tau_s, u, v, 0.05, pins)
    got, want = other[b][G:-G, G:-G], phi[a][G:-G, G:-G]
    assert not np.array_equal(got, phi[0][G:-G, G:-G])  # it moved
    np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-5 * np.abs(want).max())


def test_lax_friedrichs_matches_formula_and_is_monotone():
    rng = np.random.default_rng(1)
    for pxm, pxp, pym, pyp, vx, vy in rng.normal(size=(50, 6)):
        umax = 0.3
        got = lax_friedrichs(pxm, pxp, pym, pyp, vx, vy, umax)
        px, py = (pxm + pxp) / 2, (pym + pyp) / 2
        want = px * vx + py * vy - umax * np.hypot(px, py)
        want += (abs(vx) + umax) * (pxp - pxm) / 2 + (abs(vy) + umax) * (pyp - pym) / 2
        assert got == pytest.approx(want, rel=1e-6, abs=1e-6)
        # monotone: non-increasing in p^-, non-decreasing in p^+
        h = 1e-3
        assert lax_friedrichs(pxm + h, pxp, pym, pyp, vx, vy, umax) <= got + 1e-6
        assert lax_friedrichs(pxm, pxp + h, pym, pyp, vx, vy, umax) >= got - 1e-6


# --- grid sweeps -------------------------------------------------------------------------------


def test_fill_ghosts_matches_numpy_linear_extrapolation():
    interior = np.random.default_rng(2).normal(size=(9, 11)).astype(np.float32)
    phi = np.zeros((9 + 2 * G, 11 + 2 * G), dtype=np.float32)
    phi[G:-G, G:-G] = interior
    fill_ghosts(phi)
    want = ref_pad(interior)
    np.testing.assert_allclose(phi[G:-G], want[G:-G], rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(phi[:, G:-G], want[:, G:-G], rtol=1e-6, atol=1e-5)


@pytest.mark.parametrize(
    "scheme", [UPWIND1, ENO2, WENO5, WENO5_SHARED], ids=["upwind1", "eno2", "weno5", "shared"]
)
@pytest.mark.parametrize("order", [1, 2, 3])
def test_one_tvd_rk_step_matches_numpy(scheme, order):
    rng = np.random.default_rng(3)
    ny, nx = 13, 17
    gy, gx = np.mgrid[0:ny, 0:nx]
    interior = np.hypot(gx - 7.3, gy - 5.1) + 0.3 * np.sin(gx) * np.cos(0.7 * gy)
    interior[4:6, 10:12] += 30.0  # a jump, where the stencils choose
    phi = np.zeros((3, ny + 2 * G, nx + 2 * G), dtype=np.float32)
    phi[0] = ref_pad(interior).astype(np.float32)
    u = (0.02 * rng.normal(size=(2, ny, nx))).astype(np.float32)
    v = (0.02 * rng.normal(size=(2, ny, nx))).astype(np.float32)
    tau_s = np.array([100.0, 200.0])
    umax, dt, tau0 = 0.01, 9.0, 120.0
    slot = advance(phi, 0, tau0, dt, 1, order, scheme, tau_s, u, v, umax, no_pins(ny, nx))
    want = ref_tvd_rk(phi[0].astype(float), scheme, order, dt, tau0, tau_s, u, v, umax)
    np.testing.assert_allclose(phi[slot][G:-G, G:-G], want[G:-G, G:-G], rtol=2e-6, atol=2e-5)


def test_finish_stage_pins_target_profile_and_land():
    ny, nx = 6, 7
    phi = np.zeros((ny + 2 * G, nx + 2 * G), dtype=np.float32)
    ua = np.full((ny, nx), 0.05, np.float32)
    va = np.zeros((ny, nx), np.float32)
    ub, vb = -ua, va
    rows, cols = np.array([2, 3]), np.array([3, 4])
    sd = np.array([-0.5, -1.0])
    nrm_x, nrm_y = np.array([1.0, -1.0]), np.array([0.0, 0.0])
    land_r, land_c = np.array([0]), np.array([0])
    umax, w, tau, floor = 0.1, 0.25, 50.0, 0.2
    finish_stage(phi, ua, va, ub, vb, w, umax, land_r, land_c, 99.0, rows, cols, sd, nrm_x,
                 nrm_y, floor, False, tau)  # fmt: skip
    vx = (1 - w) * 0.05 + w * -0.05
    speed = np.maximum(umax - vx * nrm_x, floor * umax)
    want = sd * umax / speed - umax * tau
    np.testing.assert_allclose(phi[rows + G, cols + G], want, rtol=1e-6)
    assert phi[G, G] == 99.0
    # extrapolated ghosts: linear continuation of the edge (here of the pinned values)
    inner = phi[G:-G, G:-G].copy()
    np.testing.assert_allclose(phi[G:-G, G - 1], 2 * inner[:, 0] - inner[:, 1], rtol=1e-6)
    # walls: every ghost cell holds the obstacle value, the interior is the same
    walled = phi.copy()
    finish_stage(walled, ua, va, ub, vb, w, umax, land_r, land_c, 99.0, rows, cols, sd, nrm_x,
                 nrm_y, floor, True, tau)  # fmt: skip
    np.testing.assert_array_equal(walled[G:-G, G:-G], inner)
    ghost = np.ones_like(walled, dtype=bool)
    ghost[G:-G, G:-G] = False
    assert np.all(walled[ghost] == 99.0)


def test_store_sample_scales_zeroes_land_counts_bad_cells_and_finds_the_top_speed():
    rng = np.random.default_rng(4)
    vel = rng.normal(size=(5, 6, 2))
    land = np.zeros((5, 6), bool)
    land[1, 2] = land[4, 0] = True
    vel[1, 2] = np.nan  # NaN on land is allowed
    vel[4, 0] = 50.0  # land does not count towards the top speed
    u = np.empty((5, 6), np.float32)
    v = np.empty_like(u)
    bad, top = store_sample(vel, land, 1000.0, u, v)
    want_u = np.where(land, 0.0, vel[..., 0] / 1000.0).astype(np.float32)
    want_v = np.where(land, 0.0, vel[..., 1] / 1000.0).astype(np.float32)
    np.testing.assert_array_equal(u, want_u)  # bit-identical to numpy's divide and cast
    np.testing.assert_array_equal(v, want_v)
    assert bad == 0
    assert np.float32(top) == np.max(np.abs(want_u) + np.abs(want_v))
    vel[0, 3, 1] = np.inf
    vel[2, 2, 0] = np.nan
    assert store_sample(vel, land, 1000.0, u, v)[0] == 2


def test_cfl_substeps_land_on_the_interval_and_respect_the_bound():
    rate = np.array([1.5, 3.5, 1.0])
    tau_s = np.array([0.0, 10.0, 20.0])
    n, dt = substeps(0.0, 10.0, tau_s, rate, 0.75)  # samples 0 and 1 bracket [0, 10]
    assert n * dt == pytest.approx(10.0) and dt <= 0.75 / 3.5
    n, dt = substeps(12.0, 20.0, tau_s, rate, 0.75)
    assert n * dt == pytest.approx(8.0) and dt <= 0.75 / 3.5
