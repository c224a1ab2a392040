"""The step loop: performance policy -> safety filter -> RK4 integration -> Trajectory.

At every control instant t_k = t0 + k dt the policy gives u_perf, the safety filter gives u
(both held constant over the step) and the positions integrate

    q_i' = v(q_i, t) + u_i

with classical RK4 on sub-steps of ``SimSettings.substep`` (the current is sampled at every
RK stage). A vessel that reaches land is marked stranded and stops there. The result is an
``xarray.Dataset`` (see :func:`safeswarm.trajectory.trajectory_dataset`) with the parameters
and the mission in its attributes; :mod:`safeswarm.trajectory` also writes it as a CF-1.8
trajectory file and reads it back.

Faults (:mod:`safeswarm.faults`) act between the world and the controllers: observation
noise on the positions the policy and the filter see, dropped links and stale positions
(the filter's :class:`~safeswarm.filters.Observation` carries ``links`` and ``views``; the
policy sees the observed positions), thruster failures (u_i = 0 after the filter), actuator
dynamics (the applied thrust follows the command per RK4 sub-step). Without faults the loop
is the one above, number for number.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import xarray as xr
from numba import njit

from safeswarm.config import SimSettings, SwarmParams
from safeswarm.faults import ActuationState, FaultMission, FaultRealisation, FaultSet
from safeswarm.filters.base import THRUST_TOL, Observation, SafetyFilter
from safeswarm.missions import Mission, as_positions
from safeswarm.ocean.base import CurrentField, OutOfDomainError
from safeswarm.ocean.forecasts import forecast_as_issued
from safeswarm.policies import PerformancePolicy
from safeswarm.trajectory import trajectory_dataset

__all__ = ["rk4_step", "simulate"]


def rk4_step(
    field: CurrentField, t: float, q: np.ndarray, u: np.ndarray, h: float, moving: np.ndarray
) -> np.ndarray:
    """One classical RK4 step of q' = v(q, t) + u with the control ``u`` held fixed.

    Rows where ``moving`` is False keep their position.
    """
    if np.all(moving):

        def rhs(tt: float, qq: np.ndarray) -> np.ndarray:
            return field.velocity(tt, qq) + u

    else:
        m = moving[:, None]

        def rhs(tt: float, qq: np.ndarray) -> np.ndarray:
            return np.where(m, field.velocity(tt, qq) + u, 0.0)

    k1 = rhs(t, q)
    k2 = rhs(t + 0.5 * h, q + 0.5 * h * k1)
    k3 = rhs(t + 0.5 * h, q + 0.5 * h * k2)
    k4 = rhs(t + h, q + h * k3)
    return q + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _advance(
    truth: CurrentField,
    t: float,
    q: np.ndarray,
    u: np.ndarray,
    h: float,
    n_sub: int,
    stranded: np.ndarray,
    actuator: ActuationState | None = None,
    off: np.ndarray | None = None,
) -> np.ndarray:
    """Positions after ``n_sub`` RK4 sub-steps from ``t``; ``stranded`` is updated in place.

    A vessel that is on land after a sub-step stops there. Vessels do not interact within a
    control step (u is held), so with the field's compiled ``advect`` every moving vessel's
    sub-step path is computed at once and cut at its first landfall: the same positions as
    the sub-step loop on :meth:`velocity`. With an ``actuator`` the command ``u`` is held
    but the applied thrust is the actuator's output, new at every sub-step (0 for the
    vessels in ``off``: failed or stranded), so the sub-steps run one by one.
    """
    advect = getattr(truth, "advect", None)
    try:
        if advect is None or actuator is not None:
            for s in range(n_sub):
                u_s = u
                if actuator is not None:
                    u_s = actuator.applied(u)
                    if off is not None:
                        u_s = np.where(off[:, None], 0.0, u_s)
                    actuator.advance(u, h)
                q = rk4_step(truth, t + s * h, q, u_s, h, ~stranded)
                stranded |= truth.is_land(q)
            return q
        moving = np.flatnonzero(~stranded)
        if moving.size == 0:
            return q
        path = advect(t, q[moving], u[moving], h, n_sub)  # (n_sub, M, 2)
        land = truth.is_land(path.reshape(-1, 2)).reshape(n_sub, moving.size)
        hit = land.any(axis=0)
        first = np.where(hit, land.argmax(axis=0), n_sub - 1)
        q = q.copy()
        q[moving] = path[first, np.arange(moving.size)]
        stranded[moving] = hit
        return q
    except OutOfDomainError as err:
        raise OutOfDomainError(f"vessels left the truth field after t={t}: {err}") from err


@njit(cache=True)
def _first_bad_control(u: np.ndarray, u_max: np.ndarray, tol: float) -> tuple[int, int]:
    """(kind, vessel) of the first control that fails; (0, -1) when all pass.

    Kind 1 is non-finite, 2 is |u| over u_max (1 + tol) + 1e-15 (|u| = hypot). Finiteness is checked
    over all vessels first.
    """
    for i in range(u.shape[0]):
        if not (np.isfinite(u[i, 0]) and np.isfinite(u[i, 1])):
            return 1, i
    for i in range(u.shape[0]):
        if np.hypot(u[i, 0], u[i, 1]) > u_max[i] * (1.0 + tol) + 1e-15:
            return 2, i
    return 0, -1


def _check_controls(name: str, u: np.ndarray, n: int, u_max: np.ndarray, t: float) -> np.ndarray:
    u = np.asarray(u, dtype=float)
    if u.shape != (n, 2):
        raise ValueError(f"{name} returned controls of shape {u.shape} at t={t}, expected ({n}, 2)")
    kind, i = _first_bad_control(np.ascontiguousarray(u), u_max, THRUST_TOL)
    if kind == 1:
        raise ValueError(f"{name} returned non-finite controls at t={t}")
    if kind == 2:
        raise ValueError(
            f"{name} returned |u| = {np.hypot(u[i, 0], u[i, 1]):.6g} m/s > u_max = "
            f"{u_max[i]:.6g} m/s for vessel {i} at t={t}"
        )
    return u


def _fault_records(faults: FaultSet, nt: int, n: int) -> dict[str, np.ndarray]:
    """The trajectory's arrays of what the faults do (see :func:`simulate`)."""
    rec: dict[str, np.ndarray] = {}
    if faults.kind("noise") is not None:
        rec["observed_position"] = np.empty((nt, n, 2))
    if faults.kind("failure") is not None:
        rec["failed"] = np.zeros((nt, n), dtype=bool)
    if faults.kind("actuation") is not None:
        rec["u_applied"] = np.empty((nt, n, 2))
    if faults.kind("links") is not None:
        rec["dropped_links"] = np.zeros(nt, dtype=np.int64)
    return rec


def _record_faults(
    rec: dict[str, np.ndarray],
    k: int,
    state: FaultRealisation,
    seen: np.ndarray,
    failed: np.ndarray,
    u: np.ndarray,
    off: np.ndarray,
    links: np.ndarray | None = None,
) -> None:
    """Step k of :func:`_fault_records`' arrays.

    The positions seen, the failed vessels, the actuator's output under the command ``u`` (0 for the
    vessels ``off``), the number of pairs dropped (the False pairs i < j of ``links``: all are
    within R_com).
    """
    if "observed_position" in rec:
        rec["observed_position"][k] = seen
    if "failed" in rec:
        rec["failed"][k] = failed
    if "u_applied" in rec and state.actuator is not None:
        rec["u_applied"][k] = np.where(off[:, None], 0.0, state.actuator.applied(u))
    if "dropped_links" in rec and links is not None:
        n = links.shape[0]
        rec["dropped_links"][k] = (n * (n - 1) - int(np.count_nonzero(links))) // 2


def simulate(
    mission: Mission,
    truth: CurrentField,
    policy: PerformancePolicy,
    safety: SafetyFilter,
    params: SwarmParams,
    settings: SimSettings | None = None,
    forecast: CurrentField | None = None,
    faults: FaultSet | None = None,
    fault_rng: np.random.Generator | None = None,
) -> xr.Dataset:
    """Simulate one mission and return its trajectory.

    Parameters
    ----------
    mission : Mission
        Start positions, target and duration T.
    truth : CurrentField
        Currents that move the vessels.
    policy : PerformancePolicy
        Performance policy ``policy(t, xy) -> (N, 2)`` m/s with a ``name``;
        ``policy.reset(mission)`` is called first. A plain function f(t, xy) can be wrapped in
        :class:`~safeswarm.policies.FunctionPolicy`.
    safety : SafetyFilter
        Safety layer; ``safety.reset(obs)`` is called at t0.
    params : SwarmParams
        Fleet parameters (``u_max`` bounds every applied control).
    settings : SimSettings, optional
        Control period dt and RK4 sub-step (defaults: 600 s, 60 s).
    forecast : CurrentField, optional
        Field handed to predictive filters through :class:`Observation`. A family of issues
        (:class:`~safeswarm.ocean.forecasts.IssuedForecast`) is handed as issued at each step's
        time (:func:`~safeswarm.ocean.forecasts.forecast_as_issued`): every query of the
        filter in that step, whatever its lead, reads the issue in force at ``obs.t``.
    faults : FaultSet, optional
        Faults applied between the world and the controllers (:mod:`safeswarm.faults`);
        None or an empty set: none (the fault-free loop, unchanged).
    fault_rng : numpy.random.Generator, optional
        Draws of the faults' realisation (required with faults): the same seed gives the
        same noise and failures whatever the filter.

    Returns
    -------
    xarray.Dataset
        See :func:`~safeswarm.trajectory.trajectory_dataset`. Recorded instants
        t_k = t0 + k dt for k = 0..ceil(T / dt) (the last one clamped to t0 + T), controls
        included. With faults: ``position`` stays the true positions; noise adds
        ``observed_position`` (what the controllers saw), failures ``failed`` (time, agent),
        actuation ``u_applied`` (the actuator's output at t_k) and dropped links
        ``dropped_links`` (time,): the number of in-range pairs dropped at t_k (the mask
        itself is not kept: it is O(N^2) per step and redrawn from the seed); stale
        positions add nothing (the views are ``observed_position`` k steps back, or
        ``position`` without noise); ``attrs["faults"]`` is :meth:`FaultSet.to_dict` as
        JSON.

    Examples
    --------
    Three drifters (no thrust, no safety layer) on a uniform 0.2 m/s eastward current for
    2 h: 13 instants 600 s apart, and every vessel ends 0.2 m/s x 7200 s = 1440 m east of
    its start (RK4 is exact for a constant current).

    >>> import numpy as np
    >>> import safeswarm as ss
    >>> from safeswarm.ocean import UniformFlow
    >>> from safeswarm.policies import Drift
    >>> params = ss.SwarmParams()
    >>> mission = ss.Mission(t0=0.0, starts=[[0.0, 0.0], [4000.0, 0.0], [2000.0, 3000.0]],
    ...                      target=(50e3, 0.0), target_radius=5e3, duration=2 * 3600.0)
    >>> traj = ss.simulate(mission, truth=UniformFlow(u=0.2), policy=Drift(),
    ...                    safety=ss.filters.Passthrough(), params=params)
    >>> dict(traj.sizes)
    {'time': 13, 'agent': 3, 'component': 2}
    >>> shift = traj.position.isel(time=-1) - traj.position.isel(time=0)
    >>> np.round(shift.values, 6).tolist()
    [[1440.0, 0.0], [1440.0, 0.0], [1440.0, 0.0]]

    The same fleet steering straight for a target across the double gyre, behind LISIC:
    the applied controls stay within U_max = 0.1 m/s at every step.

    >>> from safeswarm.policies import StraightToTarget
    >>> mission = ss.Mission(t0=0.0, starts=[[95e3, 120e3], [99e3, 120e3], [97e3, 123e3]],
    ...                      target=(150e3, 60e3), target_radius=10e3, duration=6 * 3600.0)
    >>> traj = ss.simulate(mission, truth=ss.ocean.DoubleGyre(),
    ...                    policy=StraightToTarget(params.u_max),
    ...                    safety=ss.filters.LISIC(params), params=params)
    >>> traj.attrs["filter"], traj.attrs["policy"]
    ('lisic', 'straight')
    >>> speed = np.linalg.norm(traj.u.transpose("time", "agent", "component").values, axis=-1)
    >>> bool(np.all(speed <= params.u_max + 1e-12))
    True
    """
    if not isinstance(policy, PerformancePolicy):
        raise TypeError(
            f"policy: {policy!r} is not a PerformancePolicy (a name, reset(mission) and "
            "__call__(t, xy)); wrap a plain function f(t, xy) in safeswarm.policies.FunctionPolicy"
        )
    if isinstance(safety, type):
        raise TypeError(
            f"safety: {safety.__name__} is a class; pass an instance built with its "
            f"parameters, e.g. safety={safety.__name__}(params)"
        )
    settings = settings or SimSettings()
    if mission.duration < settings.dt:
        raise ValueError(
            f"mission.duration: {mission.duration:g} s is shorter than one control step "
            f"(dt = {settings.dt:g} s); durations are in seconds (48 h = 172800 s)"
        )
    q = as_positions(mission.starts, "mission.starts").copy()
    n = q.shape[0]
    u_max = params.u_max_array(n)
    t_end = mission.t0 + mission.duration
    truth.domain.check(mission.t0, t_end, q, what="mission vs truth field")
    on_land = truth.is_land(q)
    if np.any(on_land):
        raise ValueError(
            f"mission.starts: vessels {np.flatnonzero(on_land).tolist()} start on land"
        )

    n_steps = math.ceil(mission.duration / settings.dt - 1e-9)
    times = np.minimum(mission.t0 + settings.dt * np.arange(n_steps + 1), t_end)
    rec: dict[str, Any] = {
        "position": np.empty((n_steps + 1, n, 2)),
        "u_perf": np.empty((n_steps + 1, n, 2)),
        "u": np.empty((n_steps + 1, n, 2)),
        "current": np.empty((n_steps + 1, n, 2)),
        "weight": np.empty((n_steps + 1, n)),
        "status": np.empty((n_steps + 1, n), dtype=np.int8),
        "stranded": np.zeros((n_steps + 1, n), dtype=bool),
    }
    if safety.modes:
        rec["mode"] = np.empty((n_steps + 1, n), dtype=np.int8)
    stranded = np.zeros(n, dtype=bool)
    policy_name = policy.name
    policy.reset(mission)
    state = None
    if faults:
        if fault_rng is None:
            raise ValueError("fault_rng: faults need a numpy Generator for their draws")
        state = faults.start(FaultMission(n, mission.t0, t_end, params.r_com), fault_rng)
        rec.update(_fault_records(faults, n_steps + 1, n))

    for k, t in enumerate(times):
        t = float(t)
        links = views = None
        if state is None:
            seen = q
        else:
            seen = state.observe(t, q)
            links = state.delivered(t, q)
            views = state.views(t, seen)
        if k == 0:
            safety.reset(Observation(t=mission.t0, positions=seen.copy(),
                                     forecast=forecast_as_issued(forecast, mission.t0),
                                     links=links, views=views))  # fmt: skip
        u_perf = _check_controls(f"policy {policy_name}", policy(t, seen.copy()), n, u_max, t)
        obs = Observation(t=t, positions=seen.copy(), forecast=forecast_as_issued(forecast, t),
                          links=links, views=views)  # fmt: skip
        out = safety(obs, u_perf)
        u = _check_controls(f"filter {safety.name}", out.u, n, u_max, t)
        u = np.where(stranded[:, None], 0.0, u)
        off = stranded
        if state is not None:
            failed = state.failed(t, n)
            off = stranded | failed
            u = np.where(off[:, None], 0.0, u)
            _record_faults(rec, k, state, seen, failed, u, off, links)
        rec["position"][k] = q
        rec["u_perf"][k] = u_perf
        rec["u"][k] = u
        rec["current"][k] = truth.velocity(t, q)
        rec["weight"][k] = out.weight
        rec["status"][k] = out.status
        rec["stranded"][k] = stranded
        if safety.modes:
            if out.mode is None:
                raise ValueError(f"filter {safety.name} declares modes but returned no mode")
            rec["mode"][k] = out.mode
        if k == n_steps:
            break
        step = float(times[k + 1]) - t
        n_sub = max(1, math.ceil(step / settings.substep - 1e-9))
        actuator = None if state is None else state.actuator
        q = _advance(truth, t, q, u, step / n_sub, n_sub, stranded, actuator, off)
    if faults:
        rec["faults"] = json.dumps(faults.to_dict())
    return trajectory_dataset(
        times,
        params=params,
        mission=mission,
        settings=settings,
        filter_name=safety.name,
        policy_name=policy_name,
        modes=safety.modes,
        **rec,
    )
