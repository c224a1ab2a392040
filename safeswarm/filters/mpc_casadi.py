"""The MPC filter's CasADi formulation: the exact NLP (IPOPT) and its linearised QP.

:class:`~safeswarm.filters.mpc.MPCFilter` solves with this formulation for
``solver="ipopt"`` (the exact problem) and ``solver="casadi-osqp"`` (the linearised QP
through CasADi's OSQP plugin, the independent reference of the direct QP of
:mod:`~safeswarm.filters.mpc_qp`). The structure is fixed per fleet size N: the pair
constraints live in K = K_coll + K_conn slots, bound to pairs at each call through a
selection parameter sel (K x N, +1 at i and -1 at j) and the nominal relative positions, so
the sparsity never changes. Variables z = (u, e, s) with u, e step-major
(u[(k N + i) 2 + c]) and one slack per slot; the rows are the dynamics
e_k - e_{k-1} - (u_k - u^_k) = 0, the pair rows of every slot and step, and the input rows
(|u_k,i|^2 <= U_i^2 for IPOPT, the inscribed polygon n_m . u_k,i <= U_i cos(pi / M) for the
QP); see :mod:`~safeswarm.filters.mpc` for the problem itself.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from safeswarm.filters.mpc_qp import ALPHA, RHO

if TYPE_CHECKING:  # CasADi loads only where an MPC layer builds its problem
    import casadi as ca

__all__ = [
    "CallBounds",
    "CasadiFormulation",
    "call_bounds",
    "casadi_formulation",
    "formulation_parameters",
    "solve_formulation",
    "solve_linearised",
    "solve_nlp",
]

_BIG = 1e20  # CasADi's "infinite" bound


class CasadiFormulation(NamedTuple):
    """The built problem for one fleet size.

    Attributes
    ----------
    exact : bool
        True: ``solver`` is IPOPT's NLP; False: the linearised QP.
    solver : casadi.Function
        ``nlpsol`` (exact) or ``conic`` (OSQP plugin) with the problem's sparsity.
    qp_data : casadi.Function or None
        Parameters -> (Hessian, gradient, Jacobian, row values) of the QP at z = 0.
    n_input_rows : int
        Number of input rows (after the dynamics and the pair rows).
    """

    exact: bool
    solver: ca.Function
    qp_data: ca.Function | None
    n_input_rows: int


def casadi_formulation(
    n: int,
    horizon: int,
    dt: float,
    k_coll: int,
    k_conn: int,
    r_coll: float,
    r_conn: float,
    later_weight: float,
    slack_weight: float,
    normals: np.ndarray,
    apothem: float,
    eps: float,
    *,
    exact: bool,
) -> CasadiFormulation:
    """The symbolic problem for N = ``n`` vessels and K = ``k_coll`` + ``k_conn`` slots.

    Cost sum_k w_k |u_k - u_perf|^2 + w_s sum s + |s|^2 (w_0 = 1, w_k = ``later_weight``).
    Pair rows: exact, side (|n_k + dt (e_i,k - e_j,k)|^2 - r^2) / (2 dt |n_k|) + s >= 0 (side
    +1 and r = ``r_coll`` for collision slots, -1 and ``r_conn`` for links, n_k the nominal
    relative position); linearised, normal . (e_i,k - e_j,k) + offset + s >= 0 with the
    normals and offsets of :func:`~safeswarm.filters.mpc_rows.slot_geometry`.
    ``normals`` (M, 2) and ``apothem`` describe the input polygon; ``eps`` is OSQP's
    tolerance.
    """
    import casadi as ca

    h = horizon
    n_slots = k_coll + k_conn
    u = ca.SX.sym("u", 2 * n * h)  # step-major: u[(k n + i) 2 + c]
    # deviations of the positions from the nominal ones, in m/s: e_k = (q_k - q^_k) / dt.
    # Scaled like u, they keep the QP well conditioned (metres would not).
    e = ca.SX.sym("e", 2 * n * h)
    s = ca.SX.sym("s", n_slots)
    u_perf, u_nom = ca.SX.sym("u_perf", 2 * n), ca.SX.sym("u_nom", 2 * n * h)
    sel = ca.SX.sym("sel", n_slots, n)
    # per slot and step: nominal q_i - q_j (2) and, for the linear rows, a unit normal (2)
    # and an offset (1)
    rel_nom = ca.SX.sym("rel_nom", 2 * n_slots * h)
    normal, offset = ca.SX.sym("normal", 2 * n_slots * h), ca.SX.sym("offset", n_slots * h)
    umax = ca.SX.sym("umax", n)
    side = ca.DM(np.r_[np.ones(k_coll), -np.ones(k_conn)])  # +1: collision, -1: link
    radius2 = ca.DM(np.r_[np.full(k_coll, r_coll**2), np.full(k_conn, r_conn**2)])

    cost: ca.SX | float = 0
    rows_dyn, rows_pair, rows_input = [], [], []
    e_prev = ca.SX.zeros(2 * n)
    for k in range(h):
        block = slice(2 * n * k, 2 * n * (k + 1))
        uk, ek = u[block], e[block]
        cost += (1.0 if k == 0 else later_weight) * ca.sumsqr(uk - u_perf)
        # q_{k+1} = q_k + dt (v^_k + u_k) with the nominal obeying the same currents:
        # e_{k+1} = e_k + u_k - u^_k
        rows_dyn.append(ek - e_prev - (uk - u_nom[block]))
        e_prev = ek
        dex, dey = ca.mtimes(sel, ek[0::2]), ca.mtimes(sel, ek[1::2])
        if exact:  # |q_ij|^2 itself, scaled by the nominal distance
            rn = rel_nom[2 * n_slots * k : 2 * n_slots * (k + 1)]
            nx, ny = rn[0::2], rn[1::2]
            dn = ca.sqrt(nx**2 + ny**2 + 1.0)  # +1 m: never 0
            d2 = (nx + dt * dex) ** 2 + (ny + dt * dey) ** 2
            rows_pair.append(side * (d2 - radius2) / (2 * dt * dn) + s)
        else:  # a halfspace in the deviations
            nk = normal[2 * n_slots * k : 2 * n_slots * (k + 1)]
            rows_pair.append(
                nk[0::2] * dex + nk[1::2] * dey + offset[n_slots * k : n_slots * (k + 1)] + s
            )
        ux, uy = uk[0::2], uk[1::2]
        if exact:
            rows_input.append(ux**2 + uy**2 - umax**2)
        else:
            for nxm, nym in normals:
                rows_input.append(nxm * ux + nym * uy - umax * apothem)
    # linear exact penalty plus a unit quadratic that regularises OSQP's ADMM iterations
    cost += slack_weight * ca.sum1(s) + ca.sumsqr(s)
    g = ca.vertcat(*rows_dyn, *rows_pair, *rows_input)
    z = ca.vertcat(u, e, s)
    geometry = rel_nom if exact else ca.vertcat(normal, offset)
    p = ca.vertcat(u_perf, u_nom, ca.vec(sel), geometry, umax)
    n_input_rows = g.size1() - n_slots * h - 2 * n * h
    if exact:
        nlp = {"x": z, "p": p, "f": cost, "g": g}
        opts: dict[str, Any] = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.max_iter": 200}  # fmt: skip
        return CasadiFormulation(True, ca.nlpsol("mpc_nlp", "ipopt", nlp, opts), None,
                                 n_input_rows)  # fmt: skip
    hess = ca.hessian(cost, z)[0]
    jac = ca.jacobian(g, z)
    zero = ca.DM.zeros(z.size1())
    # the cost's linear part and the rows' offsets are their values at z = 0
    data = [hess, ca.gradient(cost, z), jac, g]
    qp_data = ca.Function("mpc_qp_data", [p], [ca.substitute(x, z, zero) for x in data])
    osqp_opts = {"verbose": False, "eps_abs": eps, "eps_rel": eps, "rho": RHO, "alpha": ALPHA,
                 "polish": True,
                 "max_iter": 20000}  # fmt: skip
    opts = {"print_time": False, "error_on_fail": False, "osqp": osqp_opts}
    conic = ca.conic("mpc_qp", "osqp", {"h": hess.sparsity(), "a": jac.sparsity()}, opts)
    return CasadiFormulation(False, conic, qp_data, n_input_rows)


def formulation_parameters(
    u_perf: np.ndarray,
    u_nom: np.ndarray,
    slots: np.ndarray,
    active: np.ndarray,
    geometry: np.ndarray | tuple[np.ndarray, np.ndarray],
    u_max: np.ndarray,
) -> np.ndarray:
    """The parameter vector (u_perf, u^, sel column-major, geometry, U_max) of a call.

    ``slots`` (K, 2) are the slots' pairs and ``active`` (K,) the slots in use (the others
    get a zero selection row); ``geometry`` is the slot geometry of
    :func:`~safeswarm.filters.mpc_rows.slot_geometry`: the nominal relative positions
    (H, K, 2) for the exact NLP, or the linear rows' ``(normal, offset)`` for its
    linearisation, flattened here as the CasADi function expects it.
    """
    if isinstance(geometry, tuple):
        geometry = np.concatenate([part.ravel() for part in geometry])
    n_slots, n = slots.shape[0], u_perf.shape[0]
    sel = np.zeros((n_slots, n))
    rows = np.arange(n_slots)
    sel[rows, slots[:, 0]] = 1.0
    sel[rows, slots[:, 1]] = -1.0
    sel[~active] = 0.0
    return np.concatenate(
        [u_perf.ravel(), u_nom.ravel(), sel.ravel(order="F"), np.ravel(geometry), u_max]
    )


class CallBounds(NamedTuple):
    """Bounds and start of the problem for one call.

    Row bounds (dynamics = 0, used pair rows >= 0, input rows <= 0), variable bounds
    (|u_x|, |u_y| <= U_max, e free, s >= 0) and the start (the nominal plan, e = s = 0).

    Attributes
    ----------
    lbg, ubg : arrays
        Lower and upper row bounds.
    lbx, ubx : arrays
        Lower and upper variable bounds.
    x0 : array
        The start.
    """

    lbg: np.ndarray
    ubg: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    x0: np.ndarray


def call_bounds(
    n_input_rows: int, active: np.ndarray, u_nom: np.ndarray, u_max: np.ndarray
) -> CallBounds:
    """The :class:`CallBounds` of a formulation with ``n_input_rows`` input rows.

    ``active`` (K,) are the slots in use, ``u_nom`` (H, N, 2) the nominal plan (the start)
    and ``u_max`` (N,) the speed bounds [m/s].
    """
    horizon, n = u_nom.shape[:2]
    n_dyn, n_slots = 2 * n * horizon, active.size
    pair_lb = np.where(np.tile(active, horizon), 0.0, -_BIG)
    lbg = np.concatenate([np.zeros(n_dyn), pair_lb, np.full(n_input_rows, -_BIG)])
    ubg = np.concatenate([np.zeros(n_dyn), np.full(pair_lb.size, _BIG), np.zeros(n_input_rows)])
    u_box = np.repeat(np.tile(u_max, horizon), 2)
    lbx = np.concatenate([-u_box, np.full(n_dyn, -_BIG), np.zeros(n_slots)])
    ubx = np.concatenate([u_box, np.full(n_dyn, _BIG), np.full(n_slots, _BIG)])
    x0 = np.concatenate([u_nom.ravel(), np.zeros(n_dyn), np.zeros(n_slots)])
    return CallBounds(lbg, ubg, lbx, ubx, x0)


def solve_nlp(nlp: ca.Function, p: np.ndarray, b: CallBounds) -> tuple[np.ndarray, dict[str, Any]]:
    """IPOPT on the exact problem at parameters ``p`` (:func:`formulation_parameters`).

    Returns (z, solver stats).
    """
    sol = nlp(x0=b.x0, p=p, lbg=b.lbg, ubg=b.ubg, lbx=b.lbx, ubx=b.ubx)
    return np.asarray(sol["x"]).ravel(), nlp.stats()


def solve_linearised(
    qp_data: ca.Function, conic: ca.Function, p: np.ndarray, b: CallBounds
) -> tuple[np.ndarray, dict[str, Any]]:
    """CasADi's OSQP on the linearised QP (rows offset by their values at z = 0): (z, stats).

    ``qp_data`` gives the QP's data at ``p``, ``conic`` solves it within the bounds ``b``.
    """
    hess, lin, jac, offset = qp_data(p)
    off = np.asarray(offset).ravel()
    lba, uba = b.lbg - off, b.ubg - off
    sol = conic(h=hess, g=lin, a=jac, lba=lba, uba=uba, lbx=b.lbx, ubx=b.ubx, x0=b.x0)
    return np.asarray(sol["x"]).ravel(), conic.stats()


def solve_formulation(
    problem: CasadiFormulation,
    p: np.ndarray,
    active: np.ndarray,
    u_nom: np.ndarray,
    u_max: np.ndarray,
) -> tuple[np.ndarray, dict[str, Any]]:
    """IPOPT on ``problem``'s exact NLP or CasADi's OSQP on its linearised QP: (z, stats).

    :func:`solve_nlp` or :func:`solve_linearised` with the problem's functions, within the
    :func:`call_bounds` of its input rows, the slots in use ``active`` (K,), the nominal
    plan ``u_nom`` (H, N, 2) and the speed bounds ``u_max`` (N,) [m/s].
    """
    b = call_bounds(problem.n_input_rows, active, u_nom, u_max)
    if problem.qp_data is None:  # exact
        return solve_nlp(problem.solver, p, b)
    return solve_linearised(problem.qp_data, problem.solver, p, b)
