"""The synthetic Gulf's features: constants, their random schedule, and their state in time.

Times are float seconds since the world's epoch start. The schedule is drawn once per world
from ``numpy.random.default_rng([seed, stream])``, one stream per kind of feature, so the
same seed gives the same world and changing one kind's constants leaves the others alone:

- Loop Current cycles k: shedding times t_k with gamma-distributed intervals (draws outside
  ``shed_months`` are discarded); in cycle k the tongue (a capsule rooted at the anchor)
  first retreats from the length l_{k-1} to l_min over ``retreat_days``, then grows to l_k with a
  wobble of periods of weeks to months. At t_k a ring of radius b_k is born at the tongue's
  tip and drifts west-southwest at a few km/day, its amplitude ramping in over
  ``ring_ramp_days`` and decaying as exp(-age / tau_k); while the tongue retreats the ring
  moves ``ring_detach`` radii on along the tongue's heading, which opens the neck.
- Frontal cyclones: Gaussian cyclones riding the outside of the tongue's edge downstream.
- Background eddies: Gaussian eddies of both signs born at sea at a constant rate, drifting
  west, with amplitude A sin^2(pi age / life).
- Small scales: plane waves with a k^-slope kinetic-energy spectrum translating at random
  phase speeds.
- Near-inertial oscillations: each wind event excites patches of current (uniform at their
  centres, fading as a Gaussian) inside its footprint, all rotating clockwise at the inertial
  frequency f = 2 Omega sin(phi) of the storm's centre with envelope
  A (1 - exp(-age / onset)) exp(-age / decay). A divergence-free oscillation confined to a
  patch carries as much anticlockwise as clockwise energy (the integrals of |d Phi/dz|^2 and
  |d Phi/dz*|^2 agree), so the current turns clockwise within about sigma of a patch's centre
  and anticlockwise, weaker, in its outer ring.

Every eddy, ring, frontal cyclone and inertial patch is faded out near land by a smoothstep of
the distance from its centre to the coast, so that the coastal blend never meets a large
stream function.
A forecast sees the same features through :class:`IssueErrors`: positions offset by
sigma_0 xi_0 + g tau xi_1 (tau the lead in days, xi standard normal per feature and issue),
amplitudes scaled by 1 + a_0 eta_0 + a_1 tau eta_1, the tongue's length and heading, mode
and inertial phases shifted alike, and small features absent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from safeswarm import _libm as libm
from safeswarm.ocean.synthetic._streams import R

__all__ = [
    "DAY",
    "OMEGA",
    "EddyParams",
    "FeatureState",
    "ForecastErrorParams",
    "Forecasting",
    "InertialParams",
    "IssueErrors",
    "LoopCurrentParams",
    "Perturbation",
    "SmallScaleParams",
    "draw_cycles",
    "draw_eddies",
    "draw_events",
    "draw_frontal",
    "draw_modes",
    "to_degrees",
]

DAY = 86_400.0
OMEGA = 7.2921159e-5  # Earth's rotation rate [rad/s]


@dataclass(frozen=True)
class LoopCurrentParams:
    """Loop Current, its rings and frontal cyclones (lengths in metres, times in days)."""

    psi0: float = 9.6e4  # stream-function jump across the jet [m^2/s]
    width: float = 31_000.0  # jet half width W [m]; core speed psi0 / (2 W)
    path_lon: tuple[float, ...] = (
        -85.25, -85.3, -85.55, -85.8, -85.7, -85.2, -84.3, -83.2, -82.0, -81.0, -80.2,
        -79.75, -79.6, -79.6, -79.75, -79.55, -79.0, -78.0, -76.2,
    )  # fmt: skip
    path_lat: tuple[float, ...] = (
        15.0, 18.0, 20.0, 21.5, 22.5, 23.3, 23.85, 24.05, 24.05, 24.1, 24.4,
        25.1, 26.0, 27.0, 28.3, 29.6, 30.6, 31.6, 33.0,
    )  # fmt: skip
    anchor_lon: float = -85.5  # root of the tongue [deg]
    anchor_lat: float = 23.3
    heading_deg: tuple[float, float] = (105.0, 130.0)  # tongue heading, from east CCW
    length_min: float = 40_000.0
    length_max: tuple[float, float] = (260_000.0, 420_000.0)
    radius: tuple[float, float] = (105_000.0, 165_000.0)  # tongue half width = ring radius
    shed_gamma_mean_months: float = 11.5  # before clipping: intervals average ~9.5 months
    shed_months: tuple[float, float] = (2.0, 18.0)
    shed_gamma_shape: float = 3.0
    retreat_days: float = 30.0
    wobble: float = 35_000.0  # amplitude of the extent wobble [m]
    wobble_days: tuple[float, float, float] = (23.0, 41.0, 67.0)
    ring_ramp_days: float = 5.0
    ring_detach: float = 0.7  # ring moves this many radii along the heading while detaching
    ring_drift_km_day: tuple[float, float] = (2.5, 5.5)
    ring_heading_deg: tuple[float, float] = (190.0, 225.0)
    ring_decay_days: tuple[float, float] = (220.0, 360.0)
    ring_life_days: float = 540.0
    frontal_interval_days: float = 12.0
    frontal_life_days: tuple[float, float] = (25.0, 60.0)
    frontal_sigma: tuple[float, float] = (18_000.0, 35_000.0)
    frontal_speed: tuple[float, float] = (0.2, 0.45)


@dataclass(frozen=True)
class EddyParams:
    """Background mesoscale eddies (Gaussian; sigma is the radius of peak swirl)."""

    births_per_day: float = 2.5
    life_days: tuple[float, float] = (40.0, 200.0)
    sigma: tuple[float, float] = (25_000.0, 75_000.0)  # log-uniform [m]
    speed: tuple[float, float] = (0.12, 0.5)  # peak swirl [m/s]
    cyclone_fraction: float = 0.5
    drift_west_km_day: tuple[float, float] = (1.5, 5.0)
    drift_north_sd_km_day: float = 1.5


@dataclass(frozen=True)
class SmallScaleParams:
    """Plane waves filling the 15-100 km band (the strain that pulls fleets apart)."""

    modes: int = 128
    wavelength: tuple[float, float] = (15_000.0, 100_000.0)  # [m], log-uniform
    rms_speed: float = 0.10  # [m/s]
    spectral_slope: float = 3.0  # kinetic energy spectrum E(k) ~ k^-slope
    phase_speed: tuple[float, float] = (0.02, 0.12)  # [m/s]


@dataclass(frozen=True)
class InertialParams:
    """Near-inertial oscillations: wind events exciting patches of clockwise rotating current."""

    interval_days: float = 3.0  # mean time between wind events
    amplitude: tuple[float, float] = (0.08, 0.3)  # speed at a patch centre [m/s]
    decay_days: tuple[float, float] = (3.0, 8.0)
    onset_hours: float = 12.0
    footprint: tuple[float, float] = (500_000.0, 900_000.0)  # radius of a storm [m]
    patches: tuple[int, int] = (50, 90)  # patches per event
    patch_sigma: tuple[float, float] = (40_000.0, 80_000.0)  # [m]
    phase_spread: float = 0.4  # [rad], spread of the patches' phases within an event


@dataclass(frozen=True)
class ForecastErrorParams:
    """Forecast error model: lead-0 scale and growth per day of lead, per kind of feature."""

    eddy_position: float = 15_000.0  # [m]
    eddy_position_growth: float = 7_000.0  # [m/day]
    ring_position: float = 20_000.0
    ring_position_growth: float = 7_000.0
    frontal_position: float = 0.03  # fraction of the tongue's perimeter
    frontal_position_growth: float = 0.015
    amplitude: float = 0.15  # relative
    amplitude_growth: float = 0.06
    tongue_length: float = 20_000.0  # [m]
    tongue_length_growth: float = 10_000.0
    tongue_heading_deg: float = 2.0
    tongue_heading_growth_deg: float = 1.0
    mode_phase: float = 1.0  # [rad]
    mode_phase_growth: float = 0.35
    inertial_phase: float = 0.6
    inertial_phase_growth: float = 0.35
    min_sigma: float = 35_000.0  # background eddies smaller than this are missing [m]
    min_wavelength: float = 40_000.0  # shorter plane waves are missing [m]


class FeatureState(NamedTuple):
    """Kernel inputs at nt times.

    capsules (nt, nc, 6); eddies (lon, lat, sigma, amplitude), each (nt, ne); inertial
    patches (lon, lat, sigma, complex weight, event), each (np,), with the events'
    coefficients -A sin(theta), -A cos(theta), each (nt, E); plane waves kx, ky (M,) and
    coef (nt, M).
    """

    capsules: np.ndarray
    eddies: tuple[np.ndarray, ...]
    patches: tuple[np.ndarray, ...]
    inertial_sin: np.ndarray
    inertial_cos: np.ndarray
    kx: np.ndarray
    ky: np.ndarray
    coef: np.ndarray


class Perturbation(NamedTuple):
    """Standard normal draws xi_0, xi_1 of one issue for a set of features."""

    xi0: np.ndarray
    xi1: np.ndarray

    @classmethod
    def draw(cls, rng: np.random.Generator, shape: tuple[int, ...]) -> Perturbation:
        """Standard normal draws of ``shape`` for xi_0 and xi_1."""
        return cls(rng.standard_normal(shape), rng.standard_normal(shape))

    def at(self, tau: np.ndarray, scale: float, growth: float, index=None) -> np.ndarray:
        """Errors scale xi_0 + growth tau xi_1 (nt, *feature shape) at leads tau (nt,) [days].

        ``index`` selects features (all when None).
        """
        x0, x1 = (self.xi0, self.xi1) if index is None else (self.xi0[index], self.xi1[index])
        tau = np.reshape(tau, np.shape(tau) + (1,) * np.ndim(x0))
        return scale * x0 + growth * tau * x1


class IssueErrors(NamedTuple):
    """The draws of one forecast issue, indexed like the schedule's features."""

    eddy_position: Perturbation
    eddy_amplitude: Perturbation
    ring_position: Perturbation
    ring_amplitude: Perturbation
    frontal_position: Perturbation
    frontal_amplitude: Perturbation
    tongue_length: Perturbation
    tongue_heading: Perturbation
    mode_phase: Perturbation
    inertial_phase: Perturbation
    inertial_amplitude: Perturbation

    @classmethod
    def draw(cls, rng: np.random.Generator, sizes: dict[str, int]) -> IssueErrors:
        """Draws for ``sizes`` = numbers of eddies, rings, frontal cyclones, modes, events."""
        shapes = {
            "eddy_position": (sizes["eddies"], 2),
            "eddy_amplitude": (sizes["eddies"],),
            "ring_position": (sizes["rings"], 2),
            "ring_amplitude": (sizes["rings"],),
            "frontal_position": (sizes["frontal"],),
            "frontal_amplitude": (sizes["frontal"],),
            "tongue_length": (),
            "tongue_heading": (),
            "mode_phase": (sizes["modes"],),
            "inertial_phase": (sizes["events"],),
            "inertial_amplitude": (sizes["events"],),
        }
        return cls(**{name: Perturbation.draw(rng, shape) for name, shape in shapes.items()})


class Forecasting(NamedTuple):
    """A forecast's view: issue time [s], its draws and the error constants."""

    issue: float
    draws: IssueErrors
    params: ForecastErrorParams

    def gain(self, which: Perturbation, tau: np.ndarray, index=None) -> np.ndarray:
        """Amplitude factor max(0, 1 + a_0 eta_0 + a_1 tau eta_1)."""
        p = self.params
        return np.maximum(0.0, 1.0 + which.at(tau, p.amplitude, p.amplitude_growth, index))


def _uniform(rng: np.random.Generator, bounds: tuple[float, float], n: int) -> np.ndarray:
    return rng.uniform(bounds[0], bounds[1], n)


def to_degrees(lat0, dx, dy) -> tuple[np.ndarray, np.ndarray]:
    """Metric offsets (dx, dy) [m] at latitude lat0 [deg] to (d lon, d lat) [deg]."""
    return np.rad2deg(dx / (R * np.cos(np.deg2rad(lat0)))), np.rad2deg(dy / R)


def draw_cycles(rng, p: LoopCurrentParams, t_first: float, t_end: float) -> dict:
    """Shedding times and each cycle's tongue, ring birth place, drift and decay."""
    month = 30.44 * DAY
    lo, hi = p.shed_months[0] * month, p.shed_months[1] * month
    n_max = int((t_end - t_first) / lo) + 3
    draws = rng.gamma(
        p.shed_gamma_shape, p.shed_gamma_mean_months * month / p.shed_gamma_shape, 8 * n_max
    )
    intervals = draws[(draws >= lo) & (draws <= hi)]
    t_shed = t_first - rng.uniform(0.0, 1.0) * intervals[0] + np.cumsum(intervals)
    t_shed = t_shed[: int(np.searchsorted(t_shed, t_end)) + 2]
    n = t_shed.size
    length = _uniform(rng, p.length_max, n)
    heading = np.deg2rad(_uniform(rng, p.heading_deg, n))
    dlon, dlat = to_degrees(p.anchor_lat, length * np.cos(heading), length * np.sin(heading))
    speed = _uniform(rng, p.ring_drift_km_day, n) * 1000.0 / DAY
    drift = np.deg2rad(_uniform(rng, p.ring_heading_deg, n))
    return {
        "t_shed": t_shed,
        "length": length,
        "heading": heading,
        "radius": _uniform(rng, p.radius, n),
        "lon0": p.anchor_lon + dlon,
        "lat0": p.anchor_lat + dlat,
        "drift_u": speed * np.cos(drift),
        "drift_v": speed * np.sin(drift),
        "decay": _uniform(rng, p.ring_decay_days, n) * DAY,
    }


def draw_frontal(rng, p: LoopCurrentParams, t_first: float, t_end: float) -> dict:
    """The frontal features over [t_first, t_end]: Poisson birth times, lives, sizes, amplitudes."""
    n = rng.poisson((t_end - t_first) / (p.frontal_interval_days * DAY))
    sigma = _uniform(rng, p.frontal_sigma, n)
    return {
        "t_birth": np.sort(rng.uniform(t_first, t_end, n)),
        "life": _uniform(rng, p.frontal_life_days, n) * DAY,
        "sigma": sigma,
        "amp": -_uniform(rng, p.frontal_speed, n) * sigma * math.exp(0.5),
        "along0": rng.uniform(0.12, 0.4, n),
        "travel": rng.uniform(0.25, 0.5, n),
    }


def draw_eddies(rng, e: EddyParams, distance_at, taper, extent, t_first, t_end) -> dict:
    """Background eddies born at sea, at least ``taper`` + sigma from land (``distance_at``)."""
    n = rng.poisson(e.births_per_day * (t_end - t_first) / DAY)
    sigma = libm.exp(rng.uniform(*(math.log(s) for s in e.sigma), n))
    lon, lat = np.full(n, np.nan), np.full(n, np.nan)
    todo = np.arange(n)
    while todo.size:
        clon = rng.uniform(extent[0], extent[1], todo.size)
        clat = rng.uniform(extent[2], extent[3], todo.size)
        ok = distance_at(clon, clat) >= taper + sigma[todo]
        lon[todo[ok]], lat[todo[ok]] = clon[ok], clat[ok]
        todo = todo[~ok]
    sign = np.where(rng.uniform(size=n) < e.cyclone_fraction, -1.0, 1.0)
    return {
        "t_birth": rng.uniform(t_first, t_end, n),
        "life": _uniform(rng, e.life_days, n) * DAY,
        "sigma": sigma,
        "amp": sign * _uniform(rng, e.speed, n) * sigma * math.exp(0.5),
        "lon0": lon,
        "lat0": lat,
        "drift_u": -_uniform(rng, e.drift_west_km_day, n) * 1000.0 / DAY,
        "drift_v": rng.normal(0.0, e.drift_north_sd_km_day, n) * 1000.0 / DAY,
    }


def draw_modes(rng, s: SmallScaleParams) -> dict:
    """Plane waves: log-uniform |k|, isotropic; sum of k^2 a^2 / 2 = rms_speed^2."""
    k = 2.0 * np.pi / libm.exp(rng.uniform(*(math.log(w) for w in s.wavelength), s.modes))
    direction = rng.uniform(0.0, 2.0 * np.pi, s.modes)
    amp = libm.power(k, -(1.0 + s.spectral_slope) / 2.0)
    amp *= s.rms_speed / np.sqrt(0.5 * np.sum((k * amp) ** 2))
    speed = _uniform(rng, s.phase_speed, s.modes)
    heading = rng.uniform(0.0, 2.0 * np.pi, s.modes)
    kx, ky = k * np.cos(direction), k * np.sin(direction)
    return {
        "kx": kx,
        "ky": ky,
        "amp": amp,
        "phase": rng.uniform(0.0, 2.0 * np.pi, s.modes),
        "omega": speed * (kx * np.cos(heading) + ky * np.sin(heading)),
    }


def draw_events(rng, ip: InertialParams, distance_at, extent, t_first, t_end) -> dict:
    """Wind events and their patches (centres at sea within the storm's footprint).

    An event rotates at the inertial frequency f = 2 Omega sin(phi) of its storm's centre.
    """
    n = rng.poisson((t_end - t_first) / (ip.interval_days * DAY))
    storm_lon = rng.uniform(extent[0], extent[1], n)
    storm_lat = rng.uniform(extent[2], extent[3], n)
    count = rng.integers(ip.patches[0], ip.patches[1] + 1, n)
    event = np.repeat(np.arange(n), count)
    radius = _uniform(rng, ip.footprint, n)[event] * np.sqrt(rng.uniform(size=event.size))
    angle = rng.uniform(0.0, 2.0 * np.pi, event.size)
    dlon, dlat = to_degrees(storm_lat[event], radius * np.cos(angle), radius * np.sin(angle))
    lon, lat = storm_lon[event] + dlon, storm_lat[event] + dlat
    inside = (lon > extent[0]) & (lon < extent[1]) & (lat > extent[2]) & (lat < extent[3])
    inside[inside] = distance_at(lon[inside], lat[inside]) > 0.0
    patch = {
        "event": event,
        "lon": lon,
        "lat": lat,
        "sigma": _uniform(rng, ip.patch_sigma, event.size),
        "weight": rng.uniform(0.6, 1.0, event.size)
        * np.exp(1j * rng.normal(0.0, ip.phase_spread, event.size)),
    }
    return {
        "t_start": rng.uniform(t_first, t_end, n),
        "amp": _uniform(rng, ip.amplitude, n),
        "decay": _uniform(rng, ip.decay_days, n) * DAY,
        "f": 2.0 * OMEGA * np.sin(np.deg2rad(storm_lat)),
        "phase": rng.uniform(0.0, 2.0 * np.pi, n),
        "patches": {name: values[inside] for name, values in patch.items()},
    }
