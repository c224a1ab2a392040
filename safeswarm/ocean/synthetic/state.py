"""The synthetic Gulf's features at given times, as the truth or as a forecast sees them.

:class:`FeatureSchedule` holds one world's random draws (:mod:`features`) and turns
them into kernel inputs (:class:`FeatureState`) at times t [s since the epoch start]:

- the Loop Current tongue, a capsule rooted at the anchor with length
  l(t) = l_{k-1} + (l_min - l_{k-1}) h(a / T_r) + (l_k - l_min) g + w sin(pi g) m(t) in cycle k
  (a the time since the last shedding, T_r the retreat time, g in [0, 1] the growth
  fraction, m a unit wobble of three periods), its heading and radius blending from cycle
  k-1 to k during the retreat; the rings, capsules of length 0 drifting from the tongue's
  tip at their shedding;
- Gaussian eddies: frontal cyclones at perimeter fraction s(t) of the tongue inflated by
  W + 1.5 sigma, and the background eddies, each with amplitude A sin^2(pi age / life),
  faded near the coast and near the Loop Current's front (which the frontal cyclones ride);
- inertial patches: currents fading as Gaussians that rotate clockwise at the inertial
  frequency of their wind event, in the event's footprint;
- plane waves: the small-scale modes c = a exp(i (theta - omega t)).

With a :class:`Forecasting` (the issue time and its draws), each feature is shifted and scaled
by its perturbation at lead tau = (t - issue) / day, and the features a coarse forecast does
not carry (eddies with sigma < ``min_sigma``, waves shorter than ``min_wavelength``) are left
out. Eddies and patches are only handed over when they reach the grid's box.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from safeswarm import _libm as libm
from safeswarm.ocean.synthetic._paths import path_distance_at
from safeswarm.ocean.synthetic._streams import R, smoothstep
from safeswarm.ocean.synthetic.coast import CoastFields
from safeswarm.ocean.synthetic.features import (
    DAY,
    EddyParams,
    FeatureState,
    Forecasting,
    InertialParams,
    LoopCurrentParams,
    SmallScaleParams,
    draw_cycles,
    draw_eddies,
    draw_events,
    draw_frontal,
    draw_modes,
    to_degrees,
)

__all__ = ["FeatureSchedule"]

_FADE = 60.0 * DAY  # rings fade out over their last 60 days
_EDDY_REACH = 6.0  # Gaussian eddies are evaluated within 6 sigma of the grid's box
_EVENT_REACH = 10.0  # wind events last 10 decay times


@dataclass(frozen=True)
class FeatureSchedule:
    """All features of one world from two years before the epoch start to ``t_end``."""

    loop: LoopCurrentParams
    inertial: InertialParams
    coast: CoastFields
    path: tuple[np.ndarray, np.ndarray]  # the jet path's vertices (lon, lat) [deg]
    taper: float
    cycles: dict[str, np.ndarray]
    frontal: dict[str, np.ndarray]
    eddy: dict[str, np.ndarray]
    modes: dict[str, np.ndarray]
    events: dict[str, np.ndarray]
    wobble: np.ndarray  # (3, 2): weight and phase of each wobble period

    @classmethod
    def draw(
        cls,
        seed: int,
        t_end: float,
        constants: tuple[LoopCurrentParams, EddyParams, SmallScaleParams, InertialParams],
        coast: CoastFields,
        path: tuple[np.ndarray, np.ndarray],
        taper: float,
        extent: tuple[float, float, float, float],
    ) -> FeatureSchedule:
        """Draw every feature from ``numpy.random.default_rng([seed, stream])``."""
        loop, eddies, small, inertial = constants
        t_first = -2.0 * 365.0 * DAY
        rng = [np.random.default_rng([seed, stream]) for stream in range(6)]
        weights = rng[5].uniform(0.5, 1.0, 3)
        return cls(
            loop=loop,
            inertial=inertial,
            coast=coast,
            path=path,
            taper=taper,
            cycles=draw_cycles(rng[0], loop, t_first, t_end),
            frontal=draw_frontal(rng[1], loop, t_first, t_end),
            eddy=draw_eddies(rng[2], eddies, coast.distance_at, taper, extent, t_first, t_end),
            modes=draw_modes(rng[3], small),
            events=draw_events(rng[4], inertial, coast.distance_at, extent, t_first, t_end),
            wobble=np.column_stack([weights / weights.sum(), rng[5].uniform(0, 2 * np.pi, 3)]),
        )

    # -- Loop Current ---------------------------------------------------------------------
    def tongue(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """Tongue length l [m], heading theta [rad from east] and radius b [m] at times t."""
        p, c = self.loop, self.cycles
        t = np.asarray(t, float)
        prev = np.searchsorted(c["t_shed"], t, side="right") - 1
        nxt = prev + 1
        age = t - c["t_shed"][prev]
        retreat = p.retreat_days * DAY
        r = smoothstep(age / retreat)
        grow = np.clip((age - retreat) / (c["t_shed"][nxt] - c["t_shed"][prev] - retreat), 0, 1)
        periods = np.asarray(p.wobble_days) * DAY
        phase = 2.0 * np.pi * t[..., None] / periods + self.wobble[:, 1]
        wobble = (self.wobble[:, 0] * np.sin(phase)).sum(axis=-1)
        length = (
            c["length"][prev]
            + (p.length_min - c["length"][prev]) * r
            + (c["length"][nxt] - p.length_min) * grow
            + p.wobble * np.sin(np.pi * grow) * wobble
        )
        blend = {n: c[n][prev] + (c[n][nxt] - c[n][prev]) * r for n in ("heading", "radius")}
        return {"length": np.maximum(length, 0.0), **blend}

    def rings_alive(self, t0: float, t1: float) -> np.ndarray:
        """Indices of the rings that exist at some time in [t0, t1]."""
        p, c = self.loop, self.cycles
        born = c["t_shed"] - p.ring_ramp_days * DAY
        return np.flatnonzero((born <= t1) & (c["t_shed"] + p.ring_life_days * DAY >= t0))

    def ring_centres(self, t: np.ndarray, rings: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Centres (nt, nr) [deg] of ``rings`` at times t: birth place + detachment + drift."""
        p, c = self.loop, self.cycles
        age = np.maximum(t[:, None] - c["t_shed"][rings], 0.0)
        detach = p.ring_detach * c["radius"][rings] * smoothstep(age / (p.retreat_days * DAY))
        dlon, dlat = to_degrees(
            c["lat0"][rings],
            c["drift_u"][rings] * age + detach * np.cos(c["heading"][rings]),
            c["drift_v"][rings] * age + detach * np.sin(c["heading"][rings]),
        )
        return c["lon0"][rings] + dlon, c["lat0"][rings] + dlat

    def ring_amplitude(self, t, rings, lon, lat) -> np.ndarray:
        """Ramp-in x exp(-age / tau) x fade-out x coastal fade of ``rings`` at (lon, lat)."""
        p, c = self.loop, self.cycles
        age = t[:, None] - c["t_shed"][rings]
        ramp_time = p.ring_ramp_days * DAY
        ramp = smoothstep((age + ramp_time) / ramp_time)
        decay = libm.exp(-np.maximum(age, 0.0) / c["decay"][rings])
        fade = 1.0 - smoothstep((age - p.ring_life_days * DAY + _FADE) / _FADE)
        reach = 2.0 * p.width + self.taper
        coast = smoothstep((self.coast.distance_at(lon, lat) - c["radius"][rings]) / reach)
        return ramp * decay * fade * coast

    def _perimeter(self, t, along, offset) -> tuple[np.ndarray, np.ndarray]:
        """Points (nt, n) [deg] at perimeter fraction ``along`` of the inflated tongue.

        The tongue inflated by ``offset`` [m], clockwise from the root on the left flank
        (downstream).
        """
        p, tongue = self.loop, self.tongue(t)
        length, theta = tongue["length"][:, None], tongue["heading"][:, None]
        b = tongue["radius"][:, None] + offset
        s = np.clip(along, 0.0, 1.0) * (2.0 * length + np.pi * b)
        e = np.stack(np.broadcast_arrays(np.cos(theta), np.sin(theta)), axis=-1)
        n = np.stack(np.broadcast_arrays(-np.sin(theta), np.cos(theta)), axis=-1)
        angle = np.clip((s - length) / b, 0.0, np.pi)[..., None]
        flank = s[..., None] * e + b[..., None] * n
        tip = length[..., None] * e + b[..., None] * (n * np.cos(angle) + e * np.sin(angle))
        back = (2.0 * length + np.pi * b - s)[..., None] * e - b[..., None] * n
        on_tip = (s > length) & (s <= length + np.pi * b)
        xy = np.where((s <= length)[..., None], flank, np.where(on_tip[..., None], tip, back))
        dlon, dlat = to_degrees(p.anchor_lat, xy[..., 0], xy[..., 1])
        return p.anchor_lon + dlon, p.anchor_lat + dlat

    # -- state ----------------------------------------------------------------------------
    def state(
        self, t: np.ndarray, box: tuple[float, float, float, float], fc: Forecasting | None
    ) -> FeatureState:
        """Kernel inputs at times t (nt,) for a grid inside ``box`` (lon0, lon1, lat0, lat1)."""
        t = np.asarray(t, float)
        tau = np.zeros_like(t) if fc is None else (t - fc.issue) / DAY
        caps = self._capsules(t, tau, fc)
        front, back = self._frontal(t, tau, fc), self._background(t, tau, box, fc, caps)
        eddies = tuple(np.concatenate(pair, axis=1) for pair in zip(front, back, strict=True))
        patches, sin_coef, cos_coef = self._inertial(t, tau, box, fc)
        return FeatureState(caps, eddies, patches, sin_coef, cos_coef, *self._waves(t, tau, fc))

    @staticmethod
    def _near(lon, lat, sigma, box) -> np.ndarray:
        """Features (columns of (nt, n) centres) within 6 sigma of ``box`` at some time."""
        reach_lat = np.rad2deg(_EDDY_REACH * sigma / R)
        reach_lon = reach_lat / np.cos(np.deg2rad(lat))
        return (
            (lon >= box[0] - reach_lon)
            & (lon <= box[1] + reach_lon)
            & (lat >= box[2] - reach_lat)
            & (lat <= box[3] + reach_lat)
        ).any(axis=0)

    def _front_clearance(self, lon, lat, sigma, caps) -> np.ndarray:
        """Fade (nt, ne) of eddies at (lon, lat) near the Loop Current's front.

        With d the signed distance to the front of the jet and tongue (their smooth maximum,
        as in :func:`loop_current`) and d_c that of ring c (amplitude a_c), the factor is
        h((|d| - W) / (2 sigma)) prod_c (1 - a_c (1 - h((|d_c| - W) / (2 sigma)))).
        """
        w = self.loop.width

        def clear(d):
            return smoothstep((np.abs(d) - w) / (2.0 * sigma[..., None]))

        def radius_from(cap, length):
            dx = R * np.cos(np.deg2rad(cap[..., 1])) * np.deg2rad(lon[..., None] - cap[..., 0])
            dy = R * np.deg2rad(lat[..., None] - cap[..., 1])
            s = np.clip(dx * np.cos(cap[..., 2]) + dy * np.sin(cap[..., 2]), 0.0, length)
            return np.hypot(dx - s * np.cos(cap[..., 2]), dy - s * np.sin(cap[..., 2]))

        tongue = caps[:, None, :1, :]  # (nt, 1, 1, 6)
        d_tongue = tongue[..., 4] - radius_from(tongue, tongue[..., 3])
        d_path = path_distance_at(lon, lat, *self.path)[..., None]
        fade = clear(w * np.logaddexp(d_path / w, d_tongue / w))[..., 0]
        rings = caps[:, None, 1:, :]  # (nt, 1, nr, 6)
        d_rings = rings[..., 4] - radius_from(rings, 0.0)
        return fade * np.prod(1.0 - rings[..., 5] * (1.0 - clear(d_rings)), axis=-1)

    def _capsules(self, t, tau, fc: Forecasting | None) -> np.ndarray:
        """(nt, 1 + nr, 6): the tongue, then the rings (root lon, lat, heading, l, b, a)."""
        p, c = self.loop, self.cycles
        tongue = self.tongue(t)
        length, heading = tongue["length"], tongue["heading"]
        rings = self.rings_alive(t[0], t[-1])
        lon, lat = self.ring_centres(t, rings)
        if fc is not None:
            e, d = fc.params, fc.draws
            length = length + d.tongue_length.at(tau, e.tongue_length, e.tongue_length_growth)
            length = np.maximum(length, 0.0)
            heading = heading + np.deg2rad(
                d.tongue_heading.at(tau, e.tongue_heading_deg, e.tongue_heading_growth_deg)
            )
            shift = d.ring_position.at(tau, e.ring_position, e.ring_position_growth, rings)
            dlon, dlat = to_degrees(lat, shift[..., 0], shift[..., 1])
            lon, lat = lon + dlon, lat + dlat
        amp = self.ring_amplitude(t, rings, lon, lat)
        if fc is not None:
            amp = amp * fc.gain(fc.draws.ring_amplitude, tau, rings)
        caps = np.zeros((t.size, 1 + rings.size, 6))
        caps[:, 0] = np.column_stack(
            [np.full(t.size, p.anchor_lon), np.full(t.size, p.anchor_lat), heading, length,
             tongue["radius"], np.ones(t.size)]
        )  # fmt: skip
        caps[:, 1:, 0], caps[:, 1:, 1] = lon, lat
        caps[:, 1:, 4], caps[:, 1:, 5] = c["radius"][rings], amp
        return caps

    def _frontal(self, t, tau, fc: Forecasting | None):
        """Frontal cyclones: (lon, lat, sigma, amplitude), each (nt, nf)."""
        f = self.frontal
        idx = np.flatnonzero((f["t_birth"] <= t[-1]) & (f["t_birth"] + f["life"] >= t[0]))
        life = np.clip((t[:, None] - f["t_birth"][idx]) / f["life"][idx], 0.0, 1.0)
        along = f["along0"][idx] + f["travel"][idx] * life
        if fc is not None:
            e = fc.params
            along = along + fc.draws.frontal_position.at(
                tau, e.frontal_position, e.frontal_position_growth, idx
            )
        sigma = np.broadcast_to(f["sigma"][idx], life.shape)
        lon, lat = self._perimeter(t, along, self.loop.width + 1.5 * sigma)
        coast = smoothstep((self.coast.distance_at(lon, lat) - self.taper) / (2.0 * sigma))
        amp = f["amp"][idx] * np.sin(np.pi * life) ** 2 * coast
        if fc is not None:
            amp = amp * fc.gain(fc.draws.frontal_amplitude, tau, idx)
        return lon, lat, sigma, amp

    def _background(self, t, tau, box, fc: Forecasting | None, caps: np.ndarray):
        """Background eddies that reach ``box``: (lon, lat, sigma, amplitude), each (nt, ne)."""
        g = self.eddy
        alive = (g["t_birth"] <= t[-1]) & (g["t_birth"] + g["life"] >= t[0])
        if fc is not None:
            alive &= g["sigma"] >= fc.params.min_sigma
        idx = np.flatnonzero(alive)
        age = np.clip(t[:, None] - g["t_birth"][idx], 0.0, g["life"][idx])
        dlon, dlat = to_degrees(g["lat0"][idx], g["drift_u"][idx] * age, g["drift_v"][idx] * age)
        lon, lat = g["lon0"][idx] + dlon, g["lat0"][idx] + dlat
        if fc is not None:
            e = fc.params
            shift = fc.draws.eddy_position.at(tau, e.eddy_position, e.eddy_position_growth, idx)
            dlon, dlat = to_degrees(lat, shift[..., 0], shift[..., 1])
            lon, lat = lon + dlon, lat + dlat
        near = self._near(lon, lat, g["sigma"][idx], box)
        lon, lat, age, idx = lon[:, near], lat[:, near], age[:, near], idx[near]
        sigma = np.broadcast_to(g["sigma"][idx], lon.shape)
        coast = smoothstep((self.coast.distance_at(lon, lat) - self.taper) / (2.0 * sigma))
        fade = coast * self._front_clearance(lon, lat, sigma, caps)
        amp = g["amp"][idx] * np.sin(np.pi * age / g["life"][idx]) ** 2 * fade
        if fc is not None:
            amp = amp * fc.gain(fc.draws.eddy_amplitude, tau, idx)
        return lon, lat, sigma, amp

    def _active_patches(self, t0: float, t1: float) -> np.ndarray:
        """Indices of the patches whose wind event is active at some time in [t0, t1]."""
        ev = self.events
        active = (ev["t_start"] <= t1) & (ev["t_start"] + _EVENT_REACH * ev["decay"] >= t0)
        return np.flatnonzero(active[ev["patches"]["event"]])

    def _patch_weight(self, idx: np.ndarray) -> np.ndarray:
        """Complex weights of patches ``idx`` with the coastal fade h((d - D) / sigma)."""
        pt = self.events["patches"]
        d = self.coast.distance_at(pt["lon"][idx], pt["lat"][idx])
        return pt["weight"][idx] * smoothstep((d - self.taper) / pt["sigma"][idx])

    def _envelope(self, t, events) -> tuple[np.ndarray, np.ndarray]:
        """Speed A(t) (1 - exp(-age / onset)) exp(-age / decay) and phase of ``events``."""
        ev, ip = self.events, self.inertial
        age = t[:, None] - ev["t_start"][events]
        on = np.maximum(age, 0.0)
        onset = 1.0 - libm.exp(-on / (ip.onset_hours * 3600.0))
        fade = libm.exp(-on / ev["decay"][events])
        size = np.where(age > 0.0, ev["amp"][events] * onset * fade, 0)
        return size, ev["f"][events] * on + ev["phase"][events]

    def inertial_patches(self, t: float) -> dict[str, np.ndarray]:
        """The patches active at time t: centre, sigma, event, period [s], speed at the centre."""
        pt = self.events["patches"]
        idx = self._active_patches(t, t)
        size, _ = self._envelope(np.array([t]), pt["event"][idx])
        return {
            "lon": pt["lon"][idx],
            "lat": pt["lat"][idx],
            "sigma": pt["sigma"][idx],
            "event": pt["event"][idx],
            "period": 2.0 * np.pi / self.events["f"][pt["event"][idx]],
            "speed": size[0] * np.abs(self._patch_weight(idx)),
        }

    def _inertial(self, t, tau, box, fc: Forecasting | None):
        """Patches of the wind events near ``box`` and the events' coefficients in time.

        Patch weights carry the coastal fade; event e has envelope A_e(t) and phase
        theta_e = f_e (t - t_e) + theta_0 (both perturbed in a forecast), handed over as
        -A sin(theta), -A cos(theta) (see :func:`inertial_events`).
        """
        pt = self.events["patches"]
        idx = self._active_patches(t[0], t[-1])
        idx = idx[self._near(pt["lon"][idx][None], pt["lat"][idx][None], pt["sigma"][idx], box)]
        events, local = np.unique(pt["event"][idx], return_inverse=True)
        size, theta = self._envelope(t, events)
        if fc is not None:
            e = fc.params
            theta = theta + fc.draws.inertial_phase.at(
                tau, e.inertial_phase, e.inertial_phase_growth, events
            )
            size = size * fc.gain(fc.draws.inertial_amplitude, tau, events)
        patches = (pt["lon"][idx], pt["lat"][idx], pt["sigma"][idx], self._patch_weight(idx), local)
        return patches, -size * np.sin(theta), -size * np.cos(theta)

    def _waves(self, t, tau, fc: Forecasting | None):
        """Small-scale modes: kx, ky (M,) [rad/m] and coef (nt, M) [m^2/s]."""
        m = self.modes
        keep = np.ones(m["kx"].size, bool)
        phase = m["phase"] - m["omega"] * t[:, None]
        if fc is not None:
            e = fc.params
            keep = np.hypot(m["kx"], m["ky"]) <= 2.0 * np.pi / e.min_wavelength
            phase = phase + fc.draws.mode_phase.at(tau, e.mode_phase, e.mode_phase_growth)
        return m["kx"][keep], m["ky"][keep], (m["amp"] * np.exp(1j * phase))[:, keep]
