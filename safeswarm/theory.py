"""The paper's energy analysis (Sec. V), checked at every recorded step of a trajectory.

Tension energy, with the hysteresis edges sigma replayed along the recorded positions:

    H = 1/2 sum_i sum_{j != i} psi(|q_ij|) = sum_{i<j} psi(|q_ij|).

With g_i the tension gradient (:mod:`safeswarm.potential`, per unit q / L) and sum_i g_i = 0,

    dH/dt = sum_i qdot_i . g_i / L,   dH_i/dt = (qdot_i - qdot_c) . g_i / L,

where qdot_i = v(q_i) + u_i are the recorded velocities and qdot_c their mean. For LISIC,
qdot_i - qdot_c = (N-1)/N (qdot_i - mean_{j != i} qdot_j) and qdot_i = v_i + c1 u_safe + c2 u_perf,
which gives the sufficient condition (Eq. 10)

    |c2_i u_perf,i + v(q_i) - mean_{j != i} qdot_j| <= c1_i U_max,i   ==>   dH_i/dt <= 0.

The implication is exact at each instant for LISIC, so it must hold in every vessel-step up
to rounding; how often the condition itself holds is a finding about the currents. Edge
additions make H jump by psi(R - eps) each. c1 is taken from the recorded weights, so the
check runs on any filter's trajectory (for non-LISIC filters the implication may fail).
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from matplotlib.figure import Figure
from numba import njit

from safeswarm.config import SwarmParams
from safeswarm.graph import initial_edges, pairwise_distances
from safeswarm.potential import DEFAULT_LENGTH_SCALE, PairPotential
from safeswarm.sim import trajectory_params

__all__ = ["energy_check", "plot_energy", "tension_energy"]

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
    """Along positions q (T, N, 2) [m] from edges sigma at q[0]: per instant the hysteresis
    update (paper Eq. 8, distances compared in metres; none at the first instant), H, the
    tension gradient g (as :meth:`safeswarm.potential.PairPotential.tension_gradient`) and
    the edges added and removed. ``sigma`` is updated in place."""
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


def energy_check(
    traj: xr.Dataset,
    params: SwarmParams | None = None,
    length_scale: float = DEFAULT_LENGTH_SCALE,
) -> xr.Dataset:
    """Check the energy-decrease inequality at every recorded step of ``traj``.

    Returns
    -------
    xarray.Dataset
        On ``time``: ``H`` [-], ``dHdt`` [1/s] (exact, from the recorded velocities),
        ``edges_added``, ``edges_removed`` (hysteresis switches at that step; H jumps there),
        ``fraction_holds`` (per step). On (time, agent): ``lhs`` and ``rhs`` [m/s] of Eq. 10,
        ``holds`` (lhs <= rhs), ``dHi_dt`` [1/s] and ``implication_ok``
        (not holds or dHi_dt <= 0, both up to a relative rounding tolerance of 1e-9).
        attrs: ``fraction_holds``, ``fraction_implication_ok``, ``n_edges_added``,
        ``length_scale``.
    """
    params = trajectory_params(traj) if params is None else params
    dims = ("time", "agent", "component")
    q = traj["position"].transpose(*dims).values
    qdot = traj["current"].transpose(*dims).values + traj["u"].transpose(*dims).values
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

    mean_others = (qdot.sum(axis=1, keepdims=True) - qdot) / max(n - 1, 1)
    w = (1.0 - c1)[..., None] * u_perf + traj["current"].transpose(*dims).values - mean_others
    lhs = np.hypot(w[..., 0], w[..., 1])
    rhs = c1 * u_max
    holds = lhs <= rhs * (1 + _REL_TOL) + 1e-15
    ok = ~holds | (dhi <= _REL_TOL * scale + 1e-300)
    rep = xr.Dataset(
        {
            "H": ("time", energy),
            "dHdt": ("time", dhdt, {"units": "s-1"}),
            "edges_added": ("time", added),
            "edges_removed": ("time", removed),
            "fraction_holds": ("time", holds.mean(axis=1)),
            "lhs": (("time", "agent"), lhs, {"units": "m s-1"}),
            "rhs": (("time", "agent"), rhs, {"units": "m s-1"}),
            "holds": (("time", "agent"), holds),
            "dHi_dt": (("time", "agent"), dhi, {"units": "s-1"}),
            "implication_ok": (("time", "agent"), ok),
        },
        coords={"time": traj["time"].values, "agent": traj["agent"].values},
        attrs={
            "fraction_holds": float(holds.mean()),
            "fraction_implication_ok": float(ok.mean()),
            "n_edges_added": int(added.sum()),
            "length_scale": length_scale,
            "filter": traj.attrs.get("filter", ""),
        },
    )
    return rep


def plot_energy(rep: xr.Dataset) -> Figure:
    """H(t) (edge additions marked) and the fraction of vessels meeting Eq. 10 over time."""
    hours = (rep["time"].values - rep["time"].values[0]) / 3600.0
    fig = Figure(figsize=(8, 6), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.semilogy(hours, rep["H"].values, color="k", lw=1.2, label="H (tension energy)")
    jumps = rep["edges_added"].values > 0
    ax1.scatter(
        hours[jumps], rep["H"].values[jumps], color="crimson", s=14, zorder=3, label="edge added"
    )
    ax1.set_ylabel("H [-]")
    ax1.legend(fontsize=8)
    ax2.plot(hours, rep["fraction_holds"].values, color="tab:blue", lw=1.0)
    ax2.set(
        ylim=(-0.02, 1.02),
        xlabel="time [h]",
        ylabel="fraction meeting Eq. 10",
        title=f"overall {rep.attrs['fraction_holds']:.1%} of vessel-steps; implication "
        f"held in {rep.attrs['fraction_implication_ok']:.2%}",
    )
    fig.suptitle(f"energy check: {rep.attrs.get('filter', '')}")
    return fig
