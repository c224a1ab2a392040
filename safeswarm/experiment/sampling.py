"""Sampling missions as in the paper (Sec. VI), on any source of hindcasts.

The hindcast comes from a :class:`~safeswarm.experiment.hindcasts.HindcastSource`: the
data's lon/lat extent, a field over a box and time window, and where mission points may lie.
The synthetic Gulf is one (:class:`~safeswarm.experiment.hindcasts.GulfHindcast`, what a
:class:`~safeswarm.ocean.synthetic.SyntheticGulf` given to :class:`MissionSampler` is wrapped
in); files are another (:class:`~safeswarm.experiment.worlds.file_data.FileHindcast`). The
sources and the data boxes (:func:`~safeswarm.experiment.hindcasts.data_box`,
:func:`~safeswarm.experiment.hindcasts.mission_box`) are in
:mod:`~safeswarm.experiment.hindcasts`; this module re-exports them.

For mission i (its own generator, seeded from (seed, i)):

1. a start time t0 uniform in [start, end], on the hour;
2. a target centre uniform in the target box (paper: lon [-96, -78], lat [20, 29]) where the
   source admits mission points (the Gulf:
   :func:`~safeswarm.ocean.synthetic.in_gulf_basin`, not the Atlantic east of Florida nor
   the Caribbean south of Cuba) whose distance to land is at least ``min_target_land``
   (111 km); target radius 0.1 degree;
3. the hindcast over a box of +-``box_half_width`` degrees around the target (clipped to the
   source's extent: :func:`data_box`; the Gulf's is read back through the HYCOM reader
   exactly like a real file), projected onto the local frame of the
   target, and the hindcast value function (multi-time HJ reachability backward from the
   target over the mission length) solved on it;
4. a fleet of N vessels around a centre drawn among the grid nodes whose time-to-reach lies
   in [72, 144] h; every vessel at least ``min_start_land`` (40 km) from land, inside the
   Gulf basin, able to reach the target in [72, 144] h, the network connected (R_com) and
   no pair closer than R_coll (the basin: where the source admits mission points). Two
   placements (``fleet``):

   - ``"disk"`` (default, the original code's ``sample_connected_feasible_points``): the
     vessels are placed one at a time (:func:`~safeswarm.experiment.fleets.disk_fleet`),
     each candidate at angle uniform in [0, 2 pi) and radius uniform in
     [0, ``fleet_radius``] (40 km; uniform in radius, not in area, so the fleet is denser
     near the centre); a candidate that fails
     land, basin or time-to-reach counts as a rejection (after ``5 N`` the centre is given
     up, as in the original), the first admissible one is placed, later ones only within
     R_com of a placed vessel and more than ``min_spacing`` (3 km) from all of them. Like
     the original the disk is drawn in degrees: the radius is converted with the original's
     111.12 km per degree and the offset r (cos a, sin a) is added to (lon, lat), so in
     metres the disk is an ellipse, 40 km north-south and 40 cos(lat) km east-west
     (:func:`~safeswarm.experiment.fleets.degree_disk_axes`);
   - ``"lattice"``: a square lattice (spacing ``spacing``, random orientation, jittered),
     accepted or rejected as a whole.

Retries are bounded (``fleet_tries`` centres per target, ``target_tries`` targets per
mission, ``fleet_draws`` candidate vessels per disk centre); a mission that finds no fleet
raises a ``RuntimeError`` saying so. The hindcast value function of each mission can be
cached to ``tube_dir`` (NetCDF) for the HC-HC planner. A mission's own data box, once its
fleet is known, is :func:`mission_box` (the target and every start, padded).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from safeswarm import graph, hjr
from safeswarm.config import SwarmParams
from safeswarm.experiment.fleets import FLEETS, Fleet, degree_disk_axes, disk_fleet, lattice_fleet
from safeswarm.experiment.hindcasts import (
    GulfHindcast,
    HindcastSource,
    data_box,
    hindcast_field,
    mission_box,
)
from safeswarm.geo import LocalFrame, deg_to_m
from safeswarm.hjr.settings import HJSettings
from safeswarm.missions import Mission
from safeswarm.ocean.base import CurrentField
from safeswarm.ocean.land import DEFAULT_MARGIN, cached_raster, distance_to_land, is_land
from safeswarm.ocean.synthetic import SyntheticGulf
from safeswarm.ocean.synthetic.store import GulfStore

__all__ = [
    "Drawn",
    "GulfHindcast",
    "HindcastSource",
    "MissionSampler",
    "SamplingSettings",
    "data_box",
    "grid_inside",
    "hindcast_field",
    "load_tube",
    "mission_box",
    "sample_missions",
]

_EPOCH = np.datetime64("1970-01-01T00:00:00", "s")
_HOUR = 3600.0


@dataclass(frozen=True)
class SamplingSettings:
    """Constraints of the paper's mission set (defaults: Sec. VI and NOTES).

    The fleet (module docstring, step 4): ``fleet`` "disk" (the original's placement:
    ``fleet_radius`` [m], ``min_spacing`` [m] between vessels, at most ``fleet_draws``
    candidate vessels per centre; unconstrained fleets of 30 need about 170 on average and
    rarely 700) or "lattice" (``spacing`` [m], ``jitter`` [m]).
    """

    n_agents: int = 30
    start: str = "2022-04-01"
    end: str = "2022-12-31"
    target_box: tuple[float, float, float, float] = (-96.0, -78.0, 20.0, 29.0)
    target_radius_deg: float = 0.1
    min_target_land: float = 111_000.0
    min_start_land: float = 40_000.0
    ttr_range_h: tuple[float, float] = (72.0, 144.0)
    duration_h: float = 144.0
    fleet: Fleet = "disk"
    fleet_radius: float = 40_000.0
    min_spacing: float = 3_000.0
    fleet_draws: int = 3_000
    spacing: float = 3_000.0
    jitter: float = 300.0
    box_half_width: float = 2.0
    hj: HJSettings = dataclasses.field(default_factory=lambda: HJSettings(dx=4_000.0))
    fleet_tries: int = 60
    target_tries: int = 20

    def __post_init__(self) -> None:
        if self.n_agents < 1:
            raise ValueError(f"n_agents: must be >= 1, got {self.n_agents}")
        lo, hi = self.ttr_range_h
        if not 0 <= lo < hi <= self.duration_h:
            raise ValueError(f"ttr_range_h: need 0 <= lo < hi <= duration_h, got {lo, hi}")
        if self.hj.dx is None:
            raise ValueError("hj: the sampler's HJ settings need a grid spacing dx")
        if self.fleet not in FLEETS:
            raise ValueError(f"fleet: must be one of {FLEETS}, got {self.fleet!r}")
        for name in ("spacing", "box_half_width", "min_target_land", "fleet_radius"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name}: must be positive")
        if self.jitter < 0 or self.min_spacing < 0:
            raise ValueError("jitter and min_spacing must be >= 0")
        if min(self.fleet_tries, self.target_tries, self.fleet_draws) < 1:
            raise ValueError(
                "the retry counts (fleet_tries, target_tries, fleet_draws) must be >= 1"
            )


class Drawn(NamedTuple):
    """One sampled mission with the hindcast field and value function it was checked on."""

    mission: Mission
    tube: hjr.ValueTube
    hindcast: CurrentField


class MissionSampler:
    """Draws missions on ``world`` under :class:`SamplingSettings`.

    ``world`` is a :class:`HindcastSource`, or a :class:`SyntheticGulf` (sampled through
    :class:`GulfHindcast` on its default block store); ``self.world`` is what was given,
    ``self.source`` the source.

    The distance-to-land raster of the target box (1/100 degree, fine enough to see small
    islands such as Cayo Arenas) is computed once per box and kept in the raster cache on
    disk (:func:`safeswarm.ocean.land.cached_raster`), memory-mapped by every process.
    """

    raster_step = 0.01  # [deg]

    def __init__(
        self,
        world: SyntheticGulf | HindcastSource,
        params: SwarmParams | None = None,
        settings: SamplingSettings | None = None,
    ) -> None:
        self.world = world
        self.source = GulfHindcast(GulfStore(world)) if isinstance(world, SyntheticGulf) else world
        if not isinstance(self.source, HindcastSource):
            raise TypeError(f"world: a SyntheticGulf or a HindcastSource, got {world!r}")
        self.params = params or SwarmParams()
        self.settings = settings or SamplingSettings()
        lon0, lon1, lat0, lat1 = self.settings.target_box
        pad = self.settings.box_half_width
        box = (lon0 - pad, lon1 + pad, lat0 - pad, lat1 + pad)
        self._lon, self._lat, self._coast = _coast_raster(box, self.raster_step)

    def land_distance(self, lon: np.ndarray | float, lat: np.ndarray | float) -> np.ndarray:
        """Distance to land [m] (nearest raster node; negative on land)."""
        step = self.raster_step
        i = np.clip(
            np.round((np.asarray(lat) - self._lat[0]) / step).astype(int), 0, self._lat.size - 1
        )
        j = np.clip(
            np.round((np.asarray(lon) - self._lon[0]) / step).astype(int), 0, self._lon.size - 1
        )
        return self._coast[i, j]

    def sample(
        self,
        n: int,
        seed: int,
        tube_dir: str | Path | None = None,
        progress: Callable[[int], None] | None = None,
    ) -> list[Mission]:
        """``n`` missions; mission i depends only on (seed, i). ``progress(i)`` after each."""
        if n < 1:
            raise ValueError(f"n: must be >= 1, got {n}")
        missions = []
        for i in range(n):
            mission, tube = self.sample_one(seed, i)
            if tube_dir is not None:
                Path(tube_dir).mkdir(parents=True, exist_ok=True)
                tube.to_netcdf(Path(tube_dir) / f"{mission.name}_hindcast_tube.nc")
            missions.append(mission)
            if progress is not None:
                progress(i)
        return missions

    def sample_one(self, seed: int, index: int) -> tuple[Mission, hjr.ValueTube]:
        """Mission ``index`` of the set drawn with ``seed`` and its hindcast value function."""
        drawn = self.draw(seed, index)
        return drawn.mission, drawn.tube

    def draw(self, seed: int, index: int) -> Drawn:
        """Mission ``index`` of the set drawn with ``seed``, its hindcast tube and field.

        The hindcast value function and the hindcast field (over the data box, mission start to end
        + 1 h).
        """
        st = self.settings
        rng = np.random.default_rng([seed, index])
        start = np.datetime64(st.start, "s")
        span = (np.datetime64(st.end, "s") - start) / np.timedelta64(1, "s")
        for _ in range(st.target_tries):
            t0 = start + np.timedelta64(int(rng.uniform(0, span) // _HOUR * _HOUR), "s")
            lon_t, lat_t = self._draw_target(rng)
            found = self._place_fleet(rng, t0, lon_t, lat_t, f"mission-{index:04d}")
            if found is not None:
                return found
        raise RuntimeError(
            f"mission {index} (seed {seed}): no target admitted a fleet after {st.target_tries} "
            f"targets x {st.fleet_tries} fleet placements; relax the SamplingSettings"
        )

    def _draw_target(self, rng: np.random.Generator) -> tuple[float, float]:
        lon0, lon1, lat0, lat1 = self.settings.target_box
        for _ in range(10_000):
            lon, lat = rng.uniform(lon0, lon1), rng.uniform(lat0, lat1)
            far = self.land_distance(lon, lat) >= self.settings.min_target_land
            if far and self.source.admits(lon, lat):
                return float(lon), float(lat)
        raise RuntimeError(
            f"no target point of the target box {self.settings.target_box} that the hindcast "
            f"admits (the Gulf: in its basin) is at least {self.settings.min_target_land:g} m "
            f"from land"
        )

    def _place_fleet(self, rng, t0, lon_t, lat_t, name) -> Drawn | None:
        st, p = self.settings, self.params
        frame = LocalFrame(lon_t, lat_t)
        bounds = data_box(lon_t, lat_t, st.box_half_width, self.source.extent)
        duration = st.duration_h * _HOUR
        field = self.source.field(
            frame, bounds, t0, t0 + np.timedelta64(int(duration + _HOUR), "s")
        )
        t0s = float((t0 - _EPOCH) / np.timedelta64(1, "s"))
        if st.hj.dx is None:  # SamplingSettings refuses this at construction
            raise ValueError("hj: the sampler's HJ settings need a grid spacing dx")
        grid = grid_inside(field, st.hj.dx)
        radius = deg_to_m(st.target_radius_deg)
        tube = hjr.solve(
            field,
            grid,
            hjr.Disk((0.0, 0.0), radius),
            t0=t0s,
            horizon=duration,
            u_max=float(np.max(p.u_max_array(st.n_agents))),
            settings=st.hj,
        )
        nodes = grid.nodes()
        ttr = tube.time_to_reach(t0s, nodes) / _HOUR
        lo, hi = st.ttr_range_h
        ok = (ttr >= lo) & (ttr <= hi)
        if not np.any(ok):
            return None
        candidates = nodes[ok]

        def accept(points: np.ndarray) -> np.ndarray:
            return self._admissible_points(points, frame, field, tube, t0s)

        for _ in range(st.fleet_tries):
            centre = candidates[rng.integers(candidates.shape[0])]
            if st.fleet == "lattice":
                starts = centre + lattice_fleet(rng, st.n_agents, st.spacing, st.jitter)
            else:
                starts = disk_fleet(
                    rng,
                    centre,
                    st.n_agents,
                    st.fleet_radius,
                    p.r_com,
                    st.min_spacing,
                    accept,
                    max_draws=st.fleet_draws,
                    max_rejects=5 * st.n_agents,
                    axes=degree_disk_axes(frame, centre),
                )
                if starts is None:
                    continue
            if self._admissible(starts, frame, field, tube, t0s):
                mission = Mission(
                    t0=t0s,
                    starts=starts,
                    target=(0.0, 0.0),
                    target_radius=radius,
                    duration=duration,
                    frame=frame,
                    name=name,
                )
                return Drawn(mission, tube, field)
        return None

    def _admissible_points(self, xy, frame, field, tube, t0s) -> np.ndarray:
        """Per vessel (N,) bool: whether the start is admitted.

        Inside the field, off land, at least ``min_start_land`` from land, admitted by the source
        (the Gulf: in its basin) and time-to-reach in ``ttr_range_h``.
        """
        st = self.settings
        ok = np.asarray(field.domain.contains(xy), dtype=bool).copy()
        if np.any(ok):
            ok[ok] = ~field.is_land(xy[ok])
        lon, lat = frame.to_lonlat(xy[:, 0], xy[:, 1])
        # the raster first: points far from land never need GSHHG's coastline polygons
        ok &= (self.land_distance(lon, lat) >= st.min_start_land) & self.source.admits(lon, lat)
        if np.any(ok):
            ok[ok] = ~is_land(lon[ok], lat[ok])
        if np.any(ok):
            ttr = tube.time_to_reach(t0s, xy[ok]) / _HOUR
            ok[ok] = (ttr >= st.ttr_range_h[0]) & (ttr <= st.ttr_range_h[1])
        return ok

    def _admissible(self, starts, frame, field, tube, t0s) -> bool:
        """Every constraint of the paper's missions, checked on the candidate fleet."""
        p = self.params
        if not np.all(self._admissible_points(starts, frame, field, tube, t0s)):
            return False
        d = graph.pairwise_distances(starts)[np.triu_indices(starts.shape[0], 1)]
        if starts.shape[0] > 1 and (d.min() <= p.r_coll):
            return False
        return starts.shape[0] == 1 or bool(graph.is_connected(starts, p.r_com))


@functools.lru_cache(maxsize=4)
def _coast_raster(
    box: tuple[float, float, float, float], step: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lon and lat axes of ``box`` at ``step`` [deg] and the distance to land [m] on them.

    Read-only; it costs seconds for the paper's target box, so it is built once per box and cached
    on disk, keyed by box, step and padding margin.
    """
    lon = np.arange(box[0], box[1] + 1e-9, step)
    lat = np.arange(box[2], box[3] + 1e-9, step)
    key = {"box": [float(b) for b in box], "step": float(step), "margin": DEFAULT_MARGIN}
    coast = cached_raster("coast_distance", key, lambda: distance_to_land(lon, lat))
    for array in (lon, lat):
        array.flags.writeable = False
    return lon, lat, coast


def grid_inside(field: CurrentField, dx: float) -> hjr.Grid:
    """An HJ grid of cell side ``dx`` whose cell centres all lie inside ``field``'s domain.

    ``Grid.uniform`` covers its box with whole cells (centres up to dx/2 beyond it), so the
    box is shrunk to whole cells first; land cells come from the field.
    """
    (x0, x1), (y0, y1) = field.domain.x, field.domain.y
    nx, ny = int((x1 - x0) // dx), int((y1 - y0) // dx)
    return hjr.Grid.uniform(x0, x0 + nx * dx, y0, y0 + ny * dx, dx).with_land_of(field)


def load_tube(path: str | Path) -> hjr.ValueTube:
    """A value function cached by :meth:`MissionSampler.sample` (``tube_dir``)."""
    return hjr.ValueTube.from_netcdf(path)


def sample_missions(
    n: int,
    seed: int,
    world: SyntheticGulf,
    params: SwarmParams | None = None,
    settings: SamplingSettings | None = None,
    tube_dir: str | Path | None = None,
) -> list[Mission]:
    """``n`` missions drawn as in the paper on ``world``.

    Shorthand for ``MissionSampler(world, params, settings).sample(n, seed, tube_dir)`` (the
    constraints are listed in the module docstring); mission i depends only on ``(seed, i)``.
    """
    return MissionSampler(world, params, settings).sample(n, seed, tube_dir=tube_dir)
