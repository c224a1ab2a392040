"""LISIC: the paper's low-interference safe interaction controller (mt-HJR-LISIC).

Per vessel i, with the tension gradient g_i of :mod:`safeswarm.potential` (hysteresis edges
sigma_ij updated every call, paper Eq. 8):

    u_safe,i = -U_max,i g_i / |g_i|                              (Eq. 9; 0 when g_i = 0)
    c1_i     = e^{|g_i|} / (e^{|g_i|} + e^{rho}) = expit(|g_i| - rho)        (Eq. 11)
    u_i      = c1_i u_safe,i + (1 - c1_i) u_perf,i                          (Eq. 10)

so |u_i| <= U_max,i whenever |u_perf,i| <= U_max,i, which the call checks first
(:func:`~safeswarm.filters.base.check_inputs`: finite positions and controls, the bound, or
a ``ValueError`` naming the vessel). The softmax is evaluated as the logistic
function expit(|g| - rho), which is exact and stable for |g| up to any size (|g| ~ 1e6 near
the boundaries). With g_i = 0 the safety direction is undefined: u_safe,i = 0, so the vessel
follows (1 - c1) u_perf with c1 = 1 / (1 + e^rho) (0.27 for rho = 1), as the formula says.

What is applied (the constructor's ``thrust``). The blend w_i of Eq. 10 shrinks when u_safe,i
and u_perf,i oppose (|w_i| < U_max,i), while the paper's vessels fly a fixed thrust magnitude
|u| = 0.1 m/s (Sec. VI-A) and the original code applies U_max in the blended direction:

    "blend" (default):  u_i = w_i
    "full":             u_i = lambda_i w_i,  lambda_i = U_max,i / |w_i|   (u_i = 0 where w_i = 0)

so "full" gives |u_i| = U_max,i (up to rounding) in the direction of w_i wherever w_i != 0;
where the blend vanishes exactly (g_i = 0 and u_perf,i = 0, or the two terms cancelling) it
has no direction and the vessel drifts, u_i = 0. Either way the filter's ``weight`` is c1_i,
so a trajectory records u, u_perf and c1 per vessel-step, from which
:func:`safeswarm.evaluation.theory.energy_check` rebuilds w_i (with the replayed g_i) and lambda_i.
The performance term (the constructor's ``performance``; beyond the paper). Eq. 10 blends
u_perf,i whole, also its part up the tension gradient, so the blend can raise the energy
where c1_i is small. ``"tangent"`` blends instead u_perf,i without that part,

    t_i = u_perf,i - max(0, u_perf,i . g^_i) g^_i,  g^_i = g_i / |g_i|  (t_i = u_perf,i at g_i = 0),

its projection onto the tangent of the energy's level set where it points uphill, and itself
where it points downhill. Then g_i . t_i = min(0, g_i . u_perf,i) <= 0 and |t_i| <= |u_perf,i|,
so every vessel's control lowers or keeps the energy, g_i . w_i = -c1_i U_max,i |g_i| +
(1 - c1_i) g_i . t_i <= 0, in both thrust modes (lambda_i > 0), whatever rho: rho only sets
how hard a vessel is pushed down the gradient, not whether it may climb it.
:func:`safeswarm.evaluation.theory.energy_check` rebuilds Eq. 10's blend from u_perf, so on
``"tangent"`` trajectories its ``control_form_ok`` is False where t_i != u_perf,i.

Dropped links and stale positions (:attr:`Observation.links`, :attr:`Observation.views`;
beyond the paper). LISIC is decentralised: vessel i's gradient sums over the pairs it sees,
at the positions it believes, q_i - v_ij instead of q_i - q_j
(:meth:`~safeswarm.potential.PairPotential.seen_gradient`; q_i = views[i, i]). Vessel i's
hysteresis edges move on what it sees, an unseen pair keeping its edge state; with stale
views (d_ij != d_ji) the edges may become asymmetric (row i: vessel i's record). Without
links and views the fused pair kernel runs as before, number for number.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.special import expit

from safeswarm._arrays import read_only_view
from safeswarm.config import SwarmParams
from safeswarm.filters.base import FilterInfo, FilterOutput, Observation, SafetyFilter, check_inputs
from safeswarm.graph import initial_edges
from safeswarm.potential import DEFAULT_LENGTH_SCALE, PairPotential
from safeswarm.trajectory import FilterStatus

__all__ = [
    "LISIC",
    "PERFORMANCE_TERMS",
    "THRUST_MODES",
    "LisicInfo",
    "full_thrust",
    "lisic_blend",
    "tangent_performance",
]

#: What LISIC applies: the blend w itself, or U_max in the direction of w (module docstring).
THRUST_MODES = ("blend", "full")
#: What LISIC blends: u_perf whole (Eq. 10), or without its uphill part (module docstring).
PERFORMANCE_TERMS = ("blend", "tangent")


@dataclass(frozen=True, eq=False)
class LisicInfo(FilterInfo):
    """Diagnostics of one LISIC call.

    Attributes
    ----------
    grad_norm : array (N,)
        The tension gradients' |g_i|.
    thrust_scale : array (N,)
        lambda_i with u_i = lambda_i w_i: 1 for ``thrust="blend"``, U_max,i / |w_i| for
        ``"full"`` (0 where w_i = 0).
    """

    grad_norm: np.ndarray
    thrust_scale: np.ndarray


def lisic_blend(
    g: np.ndarray, u_perf: np.ndarray, u_max: np.ndarray, rho: float
) -> tuple[np.ndarray, np.ndarray]:
    """The LISIC blend for tension gradients g (N, 2): returns (u (N, 2), c1 (N,)).

    u = c1 u_safe + (1 - c1) u_perf with u_safe = -U_max g / |g| (0 where g = 0) and
    c1 = expit(|g| - rho).
    """
    norm = np.hypot(g[:, 0], g[:, 1])
    c1 = expit(norm - rho)
    scale = np.divide(u_max, norm, out=np.zeros_like(norm), where=norm > 0)
    u_safe = -g * scale[:, None]
    return c1[:, None] * u_safe + (1.0 - c1)[:, None] * u_perf, c1


def tangent_performance(g: np.ndarray, u_perf: np.ndarray) -> np.ndarray:
    """u_perf (N, 2) without its component up the tension gradients g (N, 2).

    t_i = u_perf,i - max(0, u_perf,i . g^_i) g^_i with g^_i = g_i / |g_i|; t_i = u_perf,i
    where g_i = 0. So g_i . t_i = min(0, g_i . u_perf,i) and |t_i| <= |u_perf,i|.
    """
    norm = np.hypot(g[:, 0], g[:, 1])
    unit = np.divide(g, norm[:, None], out=np.zeros_like(g), where=norm[:, None] > 0)
    uphill = np.maximum(np.einsum("ij,ij->i", u_perf, unit), 0.0)
    return u_perf - uphill[:, None] * unit


def full_thrust(w: np.ndarray, u_max: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """U_max in the direction of w (N, 2): returns (u = U_max w / |w|, lambda = U_max / |w|).

    Both are 0 where w = 0 (no direction). u is formed from the direction w / |w|, so that a
    subnormal |w| cannot overflow it (lambda is then inf).
    """
    norm = np.hypot(w[:, 0], w[:, 1])
    nonzero = norm > 0
    direction = np.divide(w, norm[:, None], out=np.zeros_like(w), where=nonzero[:, None])
    with np.errstate(over="ignore"):  # inf for a subnormal |w|; u stays exact
        scale = np.divide(u_max, norm, out=np.zeros_like(norm), where=nonzero)
    return direction * np.reshape(u_max, (-1, 1)), scale


class LISIC(SafetyFilter):
    """The paper's LISIC safety layer.

    Parameters
    ----------
    params : SwarmParams
        R_com, eps (hysteresis), kappa (potential shape), rho (softmax offset), U_max.
    length_scale : float
        Length scale L [m] in which psi is evaluated (default 1 km, as the original code).
    clip_distance : float or None
        If set [m], connected pairs' gradients are evaluated at distances clipped to
        [c, R_com - c] (the original's clipping; off by default, as in the paper).
    thrust : {"blend", "full"}
        What is applied: the blend u_i = w_i = c1 u_safe + (1 - c1) u_perf of Eq. 10
        ("blend", the default), or full thrust in its direction, u_i = U_max,i w_i / |w_i|
        ("full", the paper's fixed thrust magnitude; u_i = 0 where w_i = 0). See the module
        docstring.
    performance : {"blend", "tangent"}
        The performance term of the blend: u_perf,i itself (Eq. 10, "blend", the default) or
        its part that does not climb the tension gradient, :func:`tangent_performance`
        ("tangent", beyond the paper: g_i . u_i <= 0 for every vessel; module docstring).

    Notes
    -----
    State: the hysteresis edges sigma (N, N), set to the threshold graph of ``positions`` on
    :meth:`reset` (whatever ``links`` and ``views``: the fleet's deployment) and updated at
    every call (on the pairs seen, with links or views; module docstring) (read-only view:
    :attr:`edges`); a call on a fleet size that
    :meth:`reset` did not see raises ``RuntimeError``, invalid inputs a ``ValueError``
    (:func:`~safeswarm.filters.base.check_inputs`; the edges are then left as they were).
    ``info`` is a :class:`LisicInfo` with ``grad_norm`` |g_i| and ``thrust_scale`` lambda_i
    (u_i = lambda_i w_i); ``weight`` is c1_i in both thrust modes.

    Examples
    --------
    Two linked vessels 8 km apart (R_com = 9 km) whose performance controls pull them apart
    at full thrust. Each one's safety direction points at the other, with the weight
    c1 = expit(|g| - rho) of Eq. 11, so each applies (2 c1 - 1) U_max towards the other:
    LISIC turns the separation into a slow approach, within the thrust bound.

    >>> import numpy as np
    >>> from scipy.special import expit
    >>> from safeswarm import SwarmParams
    >>> from safeswarm.filters import LISIC, Observation
    >>> params = SwarmParams()  # U_max = 0.1 m/s, R_com = 9 km, rho = 1
    >>> f = LISIC(params)
    >>> obs = Observation(t=0.0, positions=np.array([[0.0, 0.0], [8000.0, 0.0]]))
    >>> f.reset(obs)  # the hysteresis edges start from the threshold graph: one link
    >>> f.edges.astype(int).tolist()
    [[0, 1], [1, 0]]
    >>> out = f(obs, np.array([[-0.1, 0.0], [0.1, 0.0]]))
    >>> bool(np.allclose(out.weight, expit(out.info.grad_norm - params.rho)))
    True
    >>> c1 = float(out.weight[0])
    >>> round(c1, 3), bool(np.isclose(out.u[0, 0], (2 * c1 - 1) * params.u_max))
    (0.725, True)
    >>> bool(np.all(np.linalg.norm(out.u, axis=1) <= params.u_max + 1e-12))
    True
    """

    name = "lisic"

    def __init__(
        self,
        params: SwarmParams,
        length_scale: float = DEFAULT_LENGTH_SCALE,
        clip_distance: float | None = None,
        thrust: Literal["blend", "full"] = "blend",
        performance: Literal["blend", "tangent"] = "blend",
    ) -> None:
        if thrust not in THRUST_MODES:
            raise ValueError(f"thrust: must be one of {THRUST_MODES}, got {thrust!r}")
        if performance not in PERFORMANCE_TERMS:
            raise ValueError(
                f"performance: must be one of {PERFORMANCE_TERMS}, got {performance!r}"
            )
        self.thrust = thrust
        self.performance = performance
        self.potential = PairPotential(params, length_scale, clip_distance)
        self.params = params
        self.length_scale = self.potential.length_scale
        self.clip_distance = clip_distance
        self._edges: np.ndarray | None = None

    @property
    def edges(self) -> np.ndarray | None:
        """Current hysteresis edges sigma (N, N) (None before :meth:`reset`)."""
        return read_only_view(self._edges)

    def reset(self, obs: Observation) -> None:
        """Start the hysteresis from the threshold graph: sigma_ij = [|q_ij| < R_com]."""
        self._edges = np.ascontiguousarray(initial_edges(obs.positions, self.params.r_com))

    def _seen_gradient(self, obs: Observation, q: np.ndarray, edges: np.ndarray) -> np.ndarray:
        """G over the pairs each vessel sees, at its views; the ``edges`` move on those pairs."""
        n = q.shape[0]
        if obs.views is None:
            views, own = np.broadcast_to(q[None, :, :], (n, n, 2)), q
        else:
            views = np.asarray(obs.views, dtype=float)
            own = views[np.arange(n), np.arange(n)]
        seen = np.ones((n, n), dtype=bool) if obs.links is None else obs.links
        return self.potential.seen_gradient(own, views, seen, edges)

    def __call__(self, obs: Observation, u_perf: np.ndarray) -> FilterOutput:
        """The LISIC blend of the connectivity gradient and ``u_perf``; the edges move on."""
        q, u_perf = check_inputs(
            obs, u_perf, self.params.u_max, self.name, handles=("links", "views")
        )
        n = q.shape[0]
        if self._edges is None or self._edges.shape != (n, n):
            raise RuntimeError(f"LISIC: call reset(obs) for this {n}-vessel fleet first")
        if obs.links is None and obs.views is None:
            g = self.potential.update_edges_and_gradient(q, self._edges)
        else:
            g = self._seen_gradient(obs, q, self._edges)
        u_max = self.params.u_max_array(n)
        term = tangent_performance(g, u_perf) if self.performance == "tangent" else u_perf
        u, c1 = lisic_blend(g, term, u_max, self.params.rho)
        if self.thrust == "full":
            u, scale = full_thrust(u, u_max)
        else:
            scale = np.ones(n)
        return FilterOutput(
            u=u,
            weight=c1,
            status=np.full(n, FilterStatus.OK, dtype=np.int8),
            info=LisicInfo(grad_norm=np.hypot(g[:, 0], g[:, 1]), thrust_scale=scale),
        )
