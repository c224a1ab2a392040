"""Upwind one-sided derivatives and the Lax–Friedrichs numerical Hamiltonian (per grid point).

Each scheme maps the values phi_{i-3..i+3} on a line of the grid to the left- and
right-biased approximations (p^-, p^+) of dphi/dx at x_i, in *undivided* form (times dx,
units of phi per cell). With the first differences d_k = phi_{k+1} - phi_k:

* first-order upwind: p^- = d_{i-1}, p^+ = d_i;
* ENO2 (Osher & Fedkiw 2003, Sec. 3.3): p^- = d_{i-1} + m(d_{i-1} - d_{i-2}, d_i - d_{i-1}) / 2,
  p^+ = d_i - m(d_{i+1} - d_i, d_i - d_{i-1}) / 2, with m(a, b) the argument of smaller |.|;
* WENO5 (Jiang & Peng 2000): a convex combination of the three third-order ENO candidates,
  weighted by smoothness (see :func:`weno5`).

The window of five differences (d_{m-2}, ..., d_{m+2}) centred on d_m gives both p^- at x_{m+1}
and, read backwards, p^+ at x_m; the two share their smoothness indicators (mirrored) and
epsilon. ``"weno5-shared"`` evaluates each window once (:func:`weno5_window`): the same
formulas, about a third less arithmetic, equal to ``"weno5"`` up to float32 rounding (the
weights are formed as d_k * (1 / (S_k + eps)^2) instead of d_k / (S_k + eps)^2), so it is a
scheme of its own and a tube records which of the two solved it.

The numerical Hamiltonian of H(x, p, t) = p . v(x, t) - u_max |p| is the Lax–Friedrichs flux

    H^LF = H((p^+ + p^-) / 2) + alpha_x (p_x^+ - p_x^-) / 2 + alpha_y (p_y^+ - p_y^-) / 2,

with alpha = (|v_x| + u_max, |v_y| + u_max) >= max |dH/dp| (per axis), for the backward
equation dV/dtau = H (tau = T - t; the dissipation sign makes the scheme monotone). All
functions are numba ``njit`` device functions, inlined into the per-cell update of
:mod:`safeswarm.hjr._stage` and the grid sweep of :func:`safeswarm.hjr.time_integration.advance`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "ENO2",
    "SCHEMES",
    "UPWIND1",
    "WENO5",
    "WENO5_SHARED",
    "eno2_pair",
    "lax_friedrichs",
    "upwind1_pair",
    "weno5",
    "weno5_pair",
    "weno5_window",
]

UPWIND1 = 1
ENO2 = 2
WENO5 = 5
WENO5_SHARED = 6
#: Scheme names accepted by :func:`safeswarm.hjr.solve` -> (kernel id, default TVD-RK order).
SCHEMES = {
    "upwind1": (UPWIND1, 1),
    "eno2": (ENO2, 2),
    "weno5": (WENO5, 3),
    "weno5-shared": (WENO5_SHARED, 3),
}

# float32 constants keep float32 stencils in single precision (twice the SIMD lanes).
_f = np.float32
_EPS_REL = _f(1e-6)  # WENO epsilon relative to the largest squared difference (Osher & Fedkiw)
_EPS_ABS = _f(1e-12)  # floor in squared phi-units per cell, keeps (S + eps)^2 normal in float32
_ONE, _HALF, _TWO, _THREE, _FOUR = _f(1.0), _f(0.5), _f(2.0), _f(3.0), _f(4.0)
_B1, _B2 = _f(13.0 / 12.0), _f(0.25)
_D1, _D2, _D3 = _f(0.1), _f(0.6), _f(0.3)
_THIRD, _SIXTH, _FIVE6, _SEVEN6, _ELEVEN6 = (
    _f(1.0 / 3.0),
    _f(1.0 / 6.0),
    _f(5.0 / 6.0),
    _f(7.0 / 6.0),
    _f(11.0 / 6.0),
)


@njit(cache=True, inline="always")
def upwind1_pair(p2: np.float32, p3: np.float32, p4: np.float32) -> tuple[np.float32, np.float32]:
    """First-order one-sided differences at x_i from phi_{i-1}, phi_i, phi_{i+1}.

    Returns (p^-, p^+) = (phi_i - phi_{i-1}, phi_{i+1} - phi_i).
    """
    return p3 - p2, p4 - p3


@njit(cache=True, inline="always")
def _smaller(a: np.float32, b: np.float32) -> np.float32:
    """The argument of smaller magnitude (a on ties): the ENO stencil choice."""
    return a if abs(a) <= abs(b) else b


@njit(cache=True, inline="always")
def eno2_pair(
    p1: np.float32, p2: np.float32, p3: np.float32, p4: np.float32, p5: np.float32
) -> tuple[np.float32, np.float32]:
    """Second-order ENO one-sided differences at x_i from phi_{i-2..i+2}.

    p^- = d_{i-1} + m(d_{i-1} - d_{i-2}, d_i - d_{i-1}) / 2 and
    p^+ = d_i - m(d_{i+1} - d_i, d_i - d_{i-1}) / 2, where m picks the second difference of
    smaller magnitude (the smoother of the two quadratic interpolants).
    """
    dm2 = p2 - p1
    dm1 = p3 - p2
    d0 = p4 - p3
    d1 = p5 - p4
    curv = d0 - dm1
    return dm1 + _HALF * _smaller(dm1 - dm2, curv), d0 - _HALF * _smaller(d1 - d0, curv)


@njit(cache=True, inline="always")
def _indicators(
    v1: np.float32, v2: np.float32, v3: np.float32, v4: np.float32, v5: np.float32
) -> tuple[np.float32, np.float32, np.float32]:
    """S_k + eps (k = 1, 2, 3) of the window (v1..v5), the formulas of :func:`weno5`."""
    c1 = v1 - _TWO * v2 + v3
    c2 = v2 - _TWO * v3 + v4
    c3 = v3 - _TWO * v4 + v5
    e1 = v1 - _FOUR * v2 + _THREE * v3
    e2 = v2 - v4
    e3 = _THREE * v3 - _FOUR * v4 + v5
    s1 = _B1 * c1 * c1 + _B2 * e1 * e1
    s2 = _B1 * c2 * c2 + _B2 * e2 * e2
    s3 = _B1 * c3 * c3 + _B2 * e3 * e3
    big = max(max(max(v1 * v1, v2 * v2), max(v3 * v3, v4 * v4)), v5 * v5)
    eps = _EPS_REL * big + _EPS_ABS
    r1 = s1 + eps
    r2 = s2 + eps
    r3 = s3 + eps
    return r1, r2, r3


@njit(cache=True, inline="always")
def _candidates(
    v1: np.float32, v2: np.float32, v3: np.float32, v4: np.float32, v5: np.float32
) -> tuple[np.float32, np.float32, np.float32]:
    """The ENO candidates q1, q2, q3 of the window (v1..v5), the formulas of :func:`weno5`."""
    q1 = _THIRD * v1 - _SEVEN6 * v2 + _ELEVEN6 * v3
    q2 = _FIVE6 * v3 - _SIXTH * v2 + _THIRD * v4
    q3 = _THIRD * v3 + _FIVE6 * v4 - _SIXTH * v5
    return q1, q2, q3


@njit(cache=True, inline="always")
def weno5(
    v1: np.float32, v2: np.float32, v3: np.float32, v4: np.float32, v5: np.float32
) -> np.float32:
    """Fifth-order WENO one-sided derivative from five consecutive differences.

    For p^- at x_i pass (v1..v5) = (d_{i-3}, ..., d_{i+1}); for p^+ pass them mirrored,
    (d_{i+2}, ..., d_{i-2}). With the ENO candidates

        q1 = v1/3 - 7 v2/6 + 11 v3/6,  q2 = -v2/6 + 5 v3/6 + v4/3,  q3 = v3/3 + 5 v4/6 - v5/6,

    the smoothness indicators

        S1 = 13/12 (v1 - 2 v2 + v3)^2 + 1/4 (v1 - 4 v2 + 3 v3)^2,
        S2 = 13/12 (v2 - 2 v3 + v4)^2 + 1/4 (v2 - v4)^2,
        S3 = 13/12 (v3 - 2 v4 + v5)^2 + 1/4 (3 v3 - 4 v4 + v5)^2,

    and a_k = (0.1, 0.6, 0.3)_k / (S_k + eps)^2 with eps = 1e-6 max_k v_k^2 + 1e-12, the
    derivative is sum_k a_k q_k / sum_k a_k (scale-invariant apart from the tiny floor).
    """
    r1, r2, r3 = _indicators(v1, v2, v3, v4, v5)
    a1 = _D1 / (r1 * r1)
    a2 = _D2 / (r2 * r2)
    a3 = _D3 / (r3 * r3)
    q1, q2, q3 = _candidates(v1, v2, v3, v4, v5)
    return (a1 * q1 + a2 * q2 + a3 * q3) / (a1 + a2 + a3)


@njit(cache=True, inline="always")
def weno5_pair(
    p0: np.float32,
    p1: np.float32,
    p2: np.float32,
    p3: np.float32,
    p4: np.float32,
    p5: np.float32,
    p6: np.float32,
) -> tuple[np.float32, np.float32]:
    """WENO5 one-sided differences (p^-, p^+) at x_i from phi_{i-3..i+3}."""
    d0 = p1 - p0
    d1 = p2 - p1
    d2 = p3 - p2
    d3 = p4 - p3
    d4 = p5 - p4
    d5 = p6 - p5
    return weno5(d0, d1, d2, d3, d4), weno5(d5, d4, d3, d2, d1)


@njit(cache=True, inline="always")
def weno5_window(
    v1: np.float32, v2: np.float32, v3: np.float32, v4: np.float32, v5: np.float32
) -> tuple[np.float32, np.float32]:
    """Both WENO5 derivatives of one window (v1..v5) = (d_{m-2}, ..., d_{m+2}).

    Returns (p^-(x_{m+1}), p^+(x_m)), i.e. :func:`weno5` of (v1..v5) and of (v5..v1), from
    one set of smoothness indicators S1, S2, S3 (those of :func:`weno5` for (v1..v5); the
    reversed window has them mirrored, S3, S2, S1) and one epsilon. With
    g_k = 1 / (S_k + eps)^2, the forward weights are (0.1 g1, 0.6 g2, 0.3 g3) and the backward
    ones (0.1 g3, 0.6 g2, 0.3 g1), each normalised by its sum, applied to the ENO candidates of
    the forward window (q1, q2, q3 as in :func:`weno5`) and of the reversed one
    (q1' = v5/3 - 7 v4/6 + 11 v3/6, q2' = -v4/6 + 5 v3/6 + v2/3, q3' = v3/3 + 5 v2/6 - v1/6).
    Three divisions for the weights of both instead of six.
    """
    r1, r2, r3 = _indicators(v1, v2, v3, v4, v5)
    g1 = _ONE / (r1 * r1)
    a2 = _D2 / (r2 * r2)  # 0.6 g2, the middle weight of both
    g3 = _ONE / (r3 * r3)
    a1 = _D1 * g1
    a3 = _D3 * g3
    q1, q2, q3 = _candidates(v1, v2, v3, v4, v5)
    minus = (a1 * q1 + a2 * q2 + a3 * q3) / (a1 + a2 + a3)
    b1 = _D1 * g3
    b3 = _D3 * g1
    p1, p2, p3 = _candidates(v5, v4, v3, v2, v1)
    plus = (b1 * p1 + a2 * p2 + b3 * p3) / (b1 + a2 + b3)
    return minus, plus


@njit(cache=True, inline="always")
def lax_friedrichs(
    pxm: np.float32,
    pxp: np.float32,
    pym: np.float32,
    pyp: np.float32,
    vx: np.float32,
    vy: np.float32,
    umax: np.float32,
) -> np.float32:
    """Lax–Friedrichs numerical Hamiltonian of H(p) = p . v - u_max |p|.

    H^LF = H(pbar) + (|v_x| + u_max) (p_x^+ - p_x^-) / 2 + (|v_y| + u_max) (p_y^+ - p_y^-) / 2,
    pbar = (p^+ + p^-) / 2. Units: with undivided differences (phi per cell) and v, u_max in
    cells per second, H^LF is in phi per second.
    """
    px = _HALF * (pxm + pxp)
    py = _HALF * (pym + pyp)
    ham = px * vx + py * vy - umax * math.sqrt(px * px + py * py)
    return ham + _HALF * ((abs(vx) + umax) * (pxp - pxm) + (abs(vy) + umax) * (pyp - pym))
