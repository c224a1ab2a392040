"""Shared configurations and helpers for the safety-filter tests."""

import numpy as np

from safeswarm.config import SwarmParams
from safeswarm.filters import FilterOutput, Observation, SafetyFilter
from safeswarm.graph import adjacency
from safeswarm.missions import Mission, demo_mission
from safeswarm.ocean import DoubleGyre, UniformFlow

P = SwarmParams()
STILL = UniformFlow()

#: Four vessels 4 - 6 km apart (no pair near R_coll or R_c) and gentle performance controls
#: inside every input polygon: a filter must let them pass.
COMFORTABLE_FLEET = np.array([[0.0, 0.0], [4000.0, 0.0], [0.0, 4500.0], [4200.0, 4100.0]])
COMFORTABLE_U = np.array([[0.03, 0.0], [0.0, 0.04], [-0.02, 0.01], [0.01, -0.05]])


def reset_filter(
    cls: type[SafetyFilter], q, field=STILL, t: float = 0.0, **kw
) -> tuple[SafetyFilter, Observation]:
    """``cls(P, **kw)`` reset at the observation (t, q, field); returns both."""
    f = cls(P, **kw)
    obs = Observation(t, np.asarray(q, float), field)
    f.reset(obs)
    return f, obs


def shortcut_pair(
    cls: type[SafetyFilter], q, field=STILL, t: float = 0.0, **kw
) -> tuple[SafetyFilter, SafetyFilter, Observation]:
    """The filter with the inactive-step shortcut on and off, both reset at (t, q, field)."""
    on, obs = reset_filter(cls, q, field, t, **kw)
    off, _ = reset_filter(cls, q, field, t, skip_inactive=False, **kw)
    return on, off, obs


def count_calls(monkeypatch, module, name: str) -> list:
    """Replace ``module.name`` by a wrapper that appends to the returned list per call."""
    calls = []
    real = getattr(module, name)

    def counting(*args, **kw):
        calls.append(1)
        return real(*args, **kw)

    monkeypatch.setattr(module, name, counting)
    return calls


class FailingConic:
    """Stands in for the MPC filter's CasADi solver: every solve fails."""

    def __call__(self, **kw):
        return {"x": np.zeros(1)}

    def stats(self):
        return {"success": False, "return_status": "forced failure"}


class FixedFallback(SafetyFilter):
    """A fallback filter that answers every call with the controls ``u`` (N, 2) it was given
    (over the thrust bound, non-finite or of the wrong shape, to see what the optimising
    filters make of them)."""

    name = "fixed"

    def __init__(self, u):
        self.u = np.asarray(u, float)

    def __call__(self, obs, u_perf):
        n = len(obs.positions)
        return FilterOutput(u=self.u.copy(), weight=np.zeros(n), status=np.zeros(n, np.int8))


class NonFiniteAt:
    """A forecast: ``field``'s currents with NaN in row ``vessel`` of every query."""

    def __init__(self, field, vessel: int):
        self.field, self.vessel, self.domain = field, vessel, field.domain

    def velocity(self, t, xy):
        v = np.array(self.field.velocity(t, xy), float)
        v[self.vessel] = np.nan
        return v

    def is_land(self, xy):
        return self.field.is_land(xy)


class Divergent:
    """1 m/s eastward for x > 0 and westward for x < 0: pairs across x = 0 are torn apart."""

    domain = UniformFlow().domain

    def velocity(self, t, xy):
        return np.column_stack([np.sign(xy[:, 0]), np.zeros(len(xy))])

    def is_land(self, xy):
        return np.zeros(len(xy), bool)


def links_lost(traj, r_com: float) -> int:
    """Number of threshold-graph links that exist at one instant and not at the next."""
    adj = adjacency(traj.position.values, r_com)
    return int(np.count_nonzero(adj[:-1] & ~adj[1:]) // 2)


def random_chain(rng: np.random.Generator, n: int, lo: float, hi: float) -> np.ndarray:
    """Positions (n, 2) of a chain with random hops in [lo, hi] m around a random heading,
    centred at a random point of the double gyre's interior."""
    steps = rng.uniform(lo, hi, n - 1)
    ang = rng.uniform(-0.6, 0.6, n - 1) + rng.uniform(0.0, 2 * np.pi)
    hops = np.column_stack([np.cos(ang), np.sin(ang)]) * steps[:, None]
    pts = np.vstack([[0.0, 0.0], np.cumsum(hops, axis=0)])
    return pts + rng.uniform(60e3, 140e3, 2) - pts.mean(axis=0)


def random_mission(rng: np.random.Generator, n: int = 7, hours: float = 6.0) -> Mission:
    """A chain with hops of 1.5 km to 8.4 km (some pairs close, some links near R_c) in a
    random place and orientation, aiming at a random target."""
    return Mission(
        t0=float(rng.uniform(0.0, 86400.0)),
        starts=random_chain(rng, n, 1500.0, 8400.0),
        target=tuple(rng.uniform(20e3, 180e3, 2)),
        target_radius=5e3,
        duration=hours * 3600.0,
    )


def random_gyre(rng: np.random.Generator) -> DoubleGyre:
    return DoubleGyre(u0=float(rng.uniform(0.2, 0.6)), epsilon=float(rng.uniform(0.0, 0.3)))


class Breathing:
    """Full thrust away from the fleet's centroid until ``t_turn``, then towards it: links
    stretch (the filter acts), then relax (inactive again)."""

    name = "breathing"

    def __init__(self, u_max: float, t_turn: float):
        self.u_max, self.t_turn = u_max, t_turn

    def reset(self, mission: Mission) -> None:
        """Stateless: nothing to prepare."""

    def __call__(self, t, xy):
        d = xy - xy.mean(axis=0)
        d /= np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)[:, None]
        return (1.0 if t < self.t_turn else -1.0) * self.u_max * d


def breathing_case() -> tuple[Mission, DoubleGyre, Breathing]:
    """A 3 x 3 lattice at 8 km in the double gyre, 6 h, out for 2 h and back."""
    return (
        demo_mission(n_agents=9, hours=6.0, spacing=8000.0),
        DoubleGyre(),
        Breathing(P.u_max, 2 * 3600.0),
    )


class Recorder(SafetyFilter):
    """Passes calls through and keeps each output's ``info`` (a ``SolverInfo`` here)."""

    def __init__(self, inner):
        self.inner, self.name, self.modes, self.infos = inner, inner.name, inner.modes, []

    def reset(self, obs):
        self.inner.reset(obs)

    def __call__(self, obs, u_perf):
        out = self.inner(obs, u_perf)
        self.infos.append(out.info)
        return out


def pentagon() -> np.ndarray:
    """A pentagon with sides of about 8.46 km (diagonals 13.7 km: not linked) and one side,
    vessels 0 - 1, stretched to 8.53 km > R_c: that longest side of the only cycle is no tree
    link, and no triangle shows it."""
    ang = 2 * np.pi * np.arange(5) / 5
    q = 7200.0 * np.column_stack([np.cos(ang), np.sin(ang)])
    q[0] = 1.004 * q[0] + [0.0, -60.0]
    return q


def assert_same_trajectory(a, b, atol: float = 1e-6, weight: bool = True) -> None:
    """Two simulated trajectories agree: controls (atol m/s), positions (1e3 atol m),
    statuses exactly and, with ``weight``, the recorded weights."""
    np.testing.assert_allclose(a.u.values, b.u.values, rtol=0, atol=atol)
    np.testing.assert_allclose(a.position.values, b.position.values, rtol=0, atol=1e3 * atol)
    np.testing.assert_array_equal(a.status.values, b.status.values)
    if weight:
        np.testing.assert_allclose(a.weight.values, b.weight.values, rtol=0, atol=atol)


def lattice_fleet(
    rng: np.random.Generator, rows: int, cols: int, spacing: float = 3000.0, jitter: float = 300.0
) -> np.ndarray:
    """A ``rows`` x ``cols`` lattice [m] with ``spacing`` and random ``jitter`` where the
    filters act: vessel 1 is moved 250 m from vessel 0 (a collision-close pair) and the last
    one 8.7 km from its neighbour, at the edge of R_com (a stretched link)."""
    g = np.stack(np.meshgrid(np.arange(cols), np.arange(rows)), -1).reshape(-1, 2) * spacing
    q = g + rng.uniform(-jitter, jitter, g.shape) + 50e3
    q[1] = q[0] + rng.uniform(150.0, 300.0) * np.array([1.0, 0.0])
    q[-1] = q[-2] + np.array([8700.0, 0.0])
    return q


def converging_controls(rng: np.random.Generator, q: np.ndarray, u_max: float) -> np.ndarray:
    """Controls at 0.6 - 1 U_max: the close pair (0, 1) head-on, the stretched last vessel
    pulled away, the rest random."""
    n = q.shape[0]
    ang = rng.uniform(0, 2 * np.pi, n)
    u = rng.uniform(0.6, 1.0, n)[:, None] * u_max * np.column_stack([np.cos(ang), np.sin(ang)])
    d = (q[1] - q[0]) / np.linalg.norm(q[1] - q[0])
    u[0], u[1], u[-1] = 0.9 * u_max * d, -0.9 * u_max * d, [0.9 * u_max, 0.0]
    return u
