"""The paper's energy analysis (Sec. V), checked at every recorded step of a trajectory.

Tension energy, with the hysteresis edges sigma replayed along the recorded positions:

    H = 1/2 sum_i sum_{j != i} psi(|q_ij|) = sum_{i<j} psi(|q_ij|).

With g_i the tension gradient (:mod:`safeswarm.potential`, per unit q / L) and sum_i g_i = 0,

    dH/dt = sum_i qdot_i . g_i / L,   dH_i/dt = (qdot_i - qdot_c) . g_i / L,

where qdot_i are the recorded velocities at t_k, v(q_i) + u_i (0 for a vessel stranded at
t_k: the simulator stops it), and qdot_c their mean.

The per-vessel condition. Let the applied control have the form u_i = lambda_i w_i with
lambda_i >= 0 and w_i = c1_i u_safe,i + c2_i u_perf,i (c2 = 1 - c1), u_safe,i = -U_max,i g_i /
|g_i| (0 where g_i = 0), so that g_i . u_safe,i = -U_max,i |g_i|. LISIC's ``thrust="blend"``
applies lambda_i = 1, ``thrust="full"`` lambda_i = U_max,i / |w_i|. With
m_i = mean_{j != i} qdot_j, qdot_i - qdot_c = (N-1)/N (qdot_i - m_i) and, writing the drift
v_i = qdot_i - u_i (v(q_i), or 0 when stranded),

    qdot_i - m_i = lambda_i c1_i u_safe,i + a_i,   a_i = lambda_i c2_i u_perf,i + v_i - m_i,

    N L / (N-1) dH_i/dt = -lambda_i c1_i U_max,i |g_i| + a_i . g_i
                        <= |g_i| (|a_i| - lambda_i c1_i U_max,i)        (Cauchy-Schwarz),

hence the sufficient condition (Eq. 10 with c1, c2 scaled by lambda_i; lambda_i = 1 is the
paper's Eq. 10)::

    |lambda_i c2_i u_perf,i + v_i - mean_{j != i} qdot_j| <= lambda_i c1_i U_max,i
                                                            ==>   dH_i/dt <= 0.

For full thrust (lambda_i >= 1, since ``|w_i| <= U_max,i``) the un-scaled Eq. 10 misjudges the
vessel: the applied safety and performance terms are both lambda_i times the blend's, the
drift and the other vessels' motion are not, so Eq. 10 can hold where H_i grows (a
performance term up the gradient that full thrust amplifies; tests/test_theory.py).

lambda_i is rebuilt per vessel-step from the trajectory: w_i from the recorded c1 (``weight``)
and u_perf and the replayed g_i; lambda_i = 1 where u_i = w_i (up to a relative 1e-9), else
the projection ``lambda_i = u_i . w_i / |w_i|^2`` where it is >= 0 and reproduces u_i = lambda_i
w_i (``control_form_ok``). This covers LISIC trajectories of both thrust modes, stranded
vessels (u_i = 0 = 0 w_i) and any filter whose control is a non-negative multiple of the
blend of its recorded weight. Where u_i is no such multiple (the other filters, as a rule),
the paper's Eq. 10 (lambda_i = 1) is evaluated and the implication need not hold.

What the fractions show:

* ``fraction_implication_ok`` (condition => dH_i/dt <= 0 at every vessel-step) is a
  CONSISTENCY CHECK, not evidence for the theory: once u, c1, u_perf and g are consistent
  the implication is the Cauchy-Schwarz step above, so for LISIC it is 1 up to rounding.
  Below 1 it says that the recorded controls are not of the assumed form.
* ``fraction_holds`` (how often the condition holds) is a finding about the currents and the
  fleet, not a test of the theory either.
* ``fraction_predicted_steps_decreased`` is the EVIDENCE: of the recorded steps t_k ->
  t_{k+1} without edge switches where the condition held for every vessel at t_k (so dH/dt
  <= 0 at t_k), the fraction over which the measured energy did not increase,
  H(t_{k+1}) <= H(t_k). The prediction is instantaneous, the step 600 s long, so an increase
  there is possible (the currents and the geometry change within the step) and is reported
  as such; ``fraction_comparable_steps_decreased`` (all steps without switches) is the
  baseline to compare it with. In large fleets the condition rarely holds for every vessel
  at once, and the fraction is NaN when it never does (no step was predicted).

Edge switches are excluded from the step comparison: an addition makes H jump up by
psi(R - eps) (paper Sec. V), and a removal makes it drop although the pair crossed
d = R within the step, where its connected barrier term grows without bound, so the sampled
drop records a lost link, not a decrease the condition predicted.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from numba import njit

from safeswarm.config import SwarmParams
from safeswarm.graph import initial_edges, pairwise_distances
from safeswarm.potential import DEFAULT_LENGTH_SCALE, PairPotential
from safeswarm.trajectory import trajectory_params

__all__ = ["energy_check", "tension_energy"]

_REL_TOL = 1e-9


def tension_energy(
    q: np.ndarray,
    sigma: np.ndarray,
    params: SwarmParams,
    length_scale: float = DEFAULT_LENGTH_SCALE,
) -> float:
    """H = sum_{i<j} psi(|q_ij|; sigma_ij) [-] for positions (N, 2) [m] and edges (N, N)."""
    iu = np.triu_indices(q.shape[0], k=1)
    d = pairwise_distances(q)[iu]
    return float(np.sum(PairPotential(params, length_scale).value(d, sigma[iu])))


@njit(cache=True, error_model="numpy")
def _replay_edges(q, sigma, r_m, e_m, kappa, length_scale):
    """Per instant of positions q (T, N, 2) [m]: hysteresis update, H, g and edges changed.

    Starting from edges sigma at q[0]: the hysteresis update (paper Eq. 8, distances compared in
    metres; none at the first instant), H, the tension gradient g (as
    :meth:`safeswarm.potential.PairPotential.tension_gradient`) and the edges added and removed.
    ``sigma`` is updated in place.
    """
    nt, n = q.shape[0], q.shape[1]
    r = r_m / length_scale
    e = e_m / length_scale
    energy = np.zeros(nt)
    g = np.zeros((nt, n, 2))
    added = np.zeros(nt, dtype=np.int64)
    removed = np.zeros(nt, dtype=np.int64)
    for k in range(nt):
        for i in range(n):
            for j in range(i + 1, n):
                dx = q[k, i, 0] - q[k, j, 0]
                dy = q[k, i, 1] - q[k, j, 1]
                dist = np.sqrt(dx * dx + dy * dy)
                d = dist / length_scale
                if k > 0:
                    was = sigma[i, j]
                    linked = dist < r_m if was else dist < r_m - e_m
                    added[k] += linked and not was
                    removed[k] += was and not linked
                    sigma[i, j] = linked
                    sigma[j, i] = linked
                if sigma[i, j]:
                    energy[k] += kappa * r / (d * (r - d))
                    if dist == 0.0:
                        continue
                    dc = max(d, 1e-9)
                    dpsi = kappa * r * (2.0 * dc - r) / (dc * dc * (r - dc) ** 2)
                else:
                    energy[k] += np.sqrt(max(d - r + e, 0.0))
                    dpsi = 0.5 / np.sqrt(max(d - r + e, 1e-12))
                g[k, i, 0] += dpsi * (dx / dist)
                g[k, i, 1] += dpsi * (dy / dist)
                g[k, j, 0] -= dpsi * (dx / dist)
                g[k, j, 1] -= dpsi * (dy / dist)
    return energy, g, added, removed


def _thrust_scale(u: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lambda (T, N) with u = lambda w per vessel-step, and whether that form holds (T, N).

    lambda = 1 where |u - w| <= tol, else u . w / |w|^2 where that is >= 0 and
    |u - lambda w| <= tol (tol = 1e-9 (|u| + |w|) + 1e-15 m/s); lambda = 1 and form False
    elsewhere.
    """
    norm_u = np.hypot(u[..., 0], u[..., 1])
    norm_w = np.hypot(w[..., 0], w[..., 1])
    tol = _REL_TOL * (norm_u + norm_w) + 1e-15
    diff = u - w
    blend = np.hypot(diff[..., 0], diff[..., 1]) <= tol
    nonzero = norm_w > 0
    unit = np.divide(w, norm_w[..., None], out=np.zeros_like(w), where=nonzero[..., None])
    with np.errstate(over="ignore"):
        proj = np.divide(
            np.einsum("tnc,tnc->tn", u, unit), norm_w, out=np.zeros_like(norm_w), where=nonzero
        )
    res = u - proj[..., None] * w
    scaled = ~blend & nonzero & (proj >= 0) & (np.hypot(res[..., 0], res[..., 1]) <= tol)
    return np.where(scaled, proj, 1.0), blend | scaled


def _fraction(mask: np.ndarray, of: np.ndarray) -> float:
    """Fraction of the True entries of ``of`` where ``mask`` is True (NaN if none)."""
    count = np.count_nonzero(of)
    return float(np.count_nonzero(mask & of) / count) if count else float("nan")


def energy_check(
    traj: xr.Dataset,
    params: SwarmParams | None = None,
    length_scale: float = DEFAULT_LENGTH_SCALE,
) -> xr.Dataset:
    """Check the energy-decrease condition at every vessel-step and H over every step.

    Exact for LISIC trajectories of both thrust modes ("blend": u_i = w_i; "full":
    u_i = U_max,i w_i / |w_i|) and for any control u_i = lambda_i w_i, lambda_i >= 0 (module
    docstring: the condition, its derivation, how lambda_i is rebuilt). ``length_scale`` must
    be the filter's (LISIC with ``clip_distance`` set is not replayed exactly).

    Returns
    -------
    xarray.Dataset
        On (time, agent):

        - ``lhs``, ``rhs`` [m/s]: |lambda c2 u_perf + v_i - mean_{j != i} qdot_j| and
          lambda c1 U_max,i; ``holds``: lhs <= rhs (relative rounding tolerance 1e-9).
        - ``thrust_scale``: lambda_i; ``control_form_ok``: u_i = lambda_i w_i holds.
        - ``dHi_dt`` [1/s]; ``implication_ok``: not holds or dHi_dt <= 0 (both up to a
          relative rounding tolerance of 1e-9).

        On ``time`` (instant t_k):

        - ``H`` [-]; ``dHdt`` [1/s] (exact, from the recorded velocities).
        - ``edges_added``, ``edges_removed``: hysteresis switches at t_k (H jumps there).
        - ``fraction_holds``: fraction of vessels meeting the condition at t_k.
        - ``predicted_decrease``: every vessel meets the condition and has
          ``control_form_ok`` at t_k, so dH/dt(t_k) <= 0.

        On ``time`` (the step t_k -> t_{k+1}; NaN / False at the last instant):

        - ``dH_step`` = H(t_{k+1}) - H(t_k) [-], the measured change over the step.
        - ``step_comparable``: no edge added or removed at t_{k+1}.
        - ``step_decreased``: dH_step <= 0.

        attrs:

        - ``fraction_holds``: of all vessel-steps, the fraction meeting the condition.
        - ``fraction_implication_ok``: of all vessel-steps, the fraction where the implication
          holds (a consistency check: 1 up to rounding where ``control_form_ok``). It counts
          the vessel-steps where the condition does not hold as "ok" (vacuously), so it is 1
          for a filter whose condition never holds: read it with the next three.
        - ``n_vessel_steps``, ``n_holds``: vessel-steps, and those meeting the condition.
        - ``n_implication_failures``: vessel-steps where the condition holds and dH_i/dt > 0.
        - ``fraction_implication_ok_where_holds``: 1 - n_implication_failures / n_holds, the
          implication over the vessel-steps where it has a case (NaN where the condition
          never holds: vacuous).
        - ``fraction_control_form_ok``: of all vessel-steps, the fraction with u = lambda w.
        - ``n_steps_comparable``: steps without edge switches.
        - ``n_steps_decrease_predicted``: comparable steps with ``predicted_decrease``.
        - ``n_steps_comparable_decreased``, ``n_predicted_steps_decreased``: of those two, the
          steps with ``step_decreased`` (the counts behind the fractions below, so that runs
          can be pooled step by step).
        - ``fraction_steps_decrease_predicted``: n_steps_decrease_predicted /
          n_steps_comparable.
        - ``fraction_predicted_steps_decreased``: of the comparable steps with
          ``predicted_decrease``, the fraction with ``step_decreased`` (the evidence).
        - ``fraction_unpredicted_steps_decreased``: the same of the other comparable steps.
        - ``fraction_comparable_steps_decreased``: of all comparable steps, the fraction with
          ``step_decreased``.
        - ``fraction_nonpositive_dhdt_steps_decreased``: of the comparable steps with the
          measured dH/dt(t_k) <= 0, the fraction with ``step_decreased`` (how far the
          instantaneous sign carries over a step, whatever the condition says).
        - ``max_predicted_step_increase``: the largest dH_step / H(t_k) over the comparable
          predicted steps (<= 0 if none increased; NaN if there are none).
        - ``n_edges_added``, ``n_edges_removed``, ``length_scale``, ``filter``.

        Fractions with an empty denominator are NaN.
    """
    params = trajectory_params(traj) if params is None else params
    dims = ("time", "agent", "component")
    q = traj["position"].transpose(*dims).values
    u = traj["u"].transpose(*dims).values
    current = traj["current"].transpose(*dims).values
    if "stranded" in traj:
        stopped = traj["stranded"].transpose("time", "agent").values[..., None]
        drift = np.where(stopped, 0.0, current)
        qdot = np.where(stopped, 0.0, current + u)
    else:
        drift, qdot = current, current + u
    u_perf = traj["u_perf"].transpose(*dims).values
    c1 = traj["weight"].transpose("time", "agent").values
    n = q.shape[1]
    u_max = params.u_max_array(n)

    sigma = np.ascontiguousarray(initial_edges(q[0], params.r_com))
    energy, g, added, removed = _replay_edges(
        np.ascontiguousarray(q, dtype=float), sigma, params.r_com, params.epsilon,
        params.kappa, length_scale,
    )  # fmt: skip
    rel = qdot - qdot.mean(axis=1, keepdims=True)
    dhi = np.einsum("tnc,tnc->tn", rel, g) / length_scale
    dhdt = np.einsum("tnc,tnc->t", qdot, g) / length_scale
    # magnitude of the terms, for the rounding tolerance
    speed = np.hypot(qdot[..., 0], qdot[..., 1]).mean(axis=1, keepdims=True)
    scale = (np.hypot(rel[..., 0], rel[..., 1]) + speed) * np.hypot(g[..., 0], g[..., 1])
    scale /= length_scale

    # the blend w of the recorded weight, and lambda with u = lambda w
    gnorm = np.hypot(g[..., 0], g[..., 1])
    to_safe = np.divide(u_max, gnorm, out=np.zeros_like(gnorm), where=gnorm > 0)
    blend = c1[..., None] * (-g * to_safe[..., None]) + (1.0 - c1)[..., None] * u_perf
    lam, form_ok = _thrust_scale(u, blend)

    mean_others = (qdot.sum(axis=1, keepdims=True) - qdot) / max(n - 1, 1)
    a = ((1.0 - c1) * lam)[..., None] * u_perf + drift - mean_others
    lhs = np.hypot(a[..., 0], a[..., 1])
    rhs = c1 * lam * u_max
    holds = lhs <= rhs * (1 + _REL_TOL) + 1e-15
    ok = ~holds | (dhi <= _REL_TOL * scale + 1e-300)

    # the measured change of H over each step, against the prediction at its start
    nt = energy.size
    dh_step = np.full(nt, np.nan)
    dh_step[:-1] = np.diff(energy)
    comparable = np.zeros(nt, dtype=bool)
    comparable[:-1] = (added[1:] == 0) & (removed[1:] == 0)
    decreased = comparable & (dh_step <= 0)  # NaN compares False
    predicted = np.all(holds & form_ok, axis=1)
    # H is infinite where two vessels (nearly) coincide, the repulsive barrier: dH_step / H is
    # then NaN (inf / inf), which is what the relative increase is there
    with np.errstate(invalid="ignore"):
        rel_step = np.divide(dh_step, energy, out=np.full(nt, np.nan), where=energy > 0)
    pred_steps = comparable & predicted
    rep = xr.Dataset(
        {
            "H": ("time", energy),
            "dHdt": ("time", dhdt, {"units": "s-1"}),
            "edges_added": ("time", added),
            "edges_removed": ("time", removed),
            "fraction_holds": ("time", holds.mean(axis=1)),
            "predicted_decrease": ("time", predicted),
            "dH_step": ("time", dh_step),
            "step_comparable": ("time", comparable),
            "step_decreased": ("time", decreased),
            "lhs": (("time", "agent"), lhs, {"units": "m s-1"}),
            "rhs": (("time", "agent"), rhs, {"units": "m s-1"}),
            "holds": (("time", "agent"), holds),
            "thrust_scale": (("time", "agent"), lam),
            "control_form_ok": (("time", "agent"), form_ok),
            "dHi_dt": (("time", "agent"), dhi, {"units": "s-1"}),
            "implication_ok": (("time", "agent"), ok),
        },
        coords={"time": traj["time"].values, "agent": traj["agent"].values},
        attrs={
            "fraction_holds": float(holds.mean()),
            "fraction_implication_ok": float(ok.mean()),
            "n_vessel_steps": int(holds.size),
            "n_holds": int(np.count_nonzero(holds)),
            "n_implication_failures": int(np.count_nonzero(~ok)),
            "fraction_implication_ok_where_holds": _fraction(ok, holds),
            "fraction_control_form_ok": float(form_ok.mean()),
            "n_steps_comparable": int(np.count_nonzero(comparable)),
            "n_steps_decrease_predicted": int(np.count_nonzero(pred_steps)),
            "n_steps_comparable_decreased": int(np.count_nonzero(decreased)),
            "n_predicted_steps_decreased": int(np.count_nonzero(decreased & pred_steps)),
            "fraction_steps_decrease_predicted": _fraction(predicted, comparable),
            "fraction_predicted_steps_decreased": _fraction(decreased, pred_steps),
            "fraction_unpredicted_steps_decreased": _fraction(decreased, comparable & ~predicted),
            "fraction_comparable_steps_decreased": _fraction(decreased, comparable),
            "fraction_nonpositive_dhdt_steps_decreased": _fraction(
                decreased, comparable & (dhdt <= 0)
            ),
            "max_predicted_step_increase": (
                float(np.max(rel_step[pred_steps])) if pred_steps.any() else float("nan")
            ),
            "n_edges_added": int(added.sum()),
            "n_edges_removed": int(removed.sum()),
            "length_scale": length_scale,
            "filter": traj.attrs.get("filter", ""),
        },
    )
    return rep
