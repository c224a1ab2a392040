"""What the worlds whose missions come from a :class:`MissionSampler` share.

The synthetic Gulf and files: their sampling parameters, drawing mission ``index`` and choosing the
field it flies on.

The sampler checks each mission on a hindcast field over its own box around the target and
solves the hindcast value function there. A mission whose truth box (:meth:`_bounds`) is that
box flies on the sampler's field and reuses its tube; any other flies on its own truth
(:meth:`truth`) and the HC-HC planner solves again, so that a tube is never flown on another
field. The "fleet" truth box (:meth:`SampledWorld._fleet_box`) is the bounding box of the
target and every start padded by ``box_margin`` degrees; a mission whose vessels still leave
it may run again with the margin doubled (:meth:`SampledWorld._wider`).
"""

# No ``from __future__ import annotations`` here: the fields' annotations must be objects, not
# strings, so that the constructors of the subclasses (other modules) resolve them when the
# study checks a spec's world parameters (safeswarm.filters.registry.check_argument_types).

import dataclasses
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar, Self

import numpy as np

from safeswarm._checks import is_int
from safeswarm.errors import StudyError
from safeswarm.experiment.fleets import FLEETS, Fleet
from safeswarm.experiment.hindcasts import mission_box
from safeswarm.experiment.sampling import MissionSampler, SamplingSettings
from safeswarm.experiment.worlds.base import Sample, check_positive_parameters
from safeswarm.geo import LocalFrame
from safeswarm.hjr.settings import HJSettings
from safeswarm.missions import Mission
from safeswarm.ocean.base import CurrentField

__all__ = ["SampledWorld", "geographic_frame", "posix_to_datetime"]

_EPOCH = np.datetime64("1970-01-01T00:00:00", "s")

Box = tuple[float, float, float, float]


def geographic_frame(mission: Mission) -> LocalFrame:
    """The lon/lat frame of ``mission``; :class:`StudyError` if it has none.

    The sampled worlds' ``check_mission`` refuses a mission without one, so this names a
    mission that was not checked.
    """
    if mission.frame is None:
        raise StudyError(f"mission {mission.name!r}: this world needs a geographic frame")
    return mission.frame


def posix_to_datetime(t: float) -> np.datetime64:
    """POSIX seconds -> datetime64[s] (UTC), rounded to the second."""
    return _EPOCH + np.timedelta64(round(t), "s")


@dataclass(kw_only=True)
class SampledWorld(ABC):
    """Base of the worlds that draw missions with a :class:`MissionSampler` (module doc).

    Parameters
    ----------
    box_half_width : float
        Half-width [deg] of the sampler's data box around the target (where the sampler
        solves the hindcast value function and places the fleet).
    fleet : {"disk", "lattice"}
        How the sampler places the fleet (:mod:`~safeswarm.experiment.sampling`): "disk",
        the original code's one-at-a-time placement, or the jittered square "lattice".
    fleet_radius : float
        Radius [m] of the "disk" placement (default 40 km, as the original).
    fleet_draws : int
        Candidate vessels drawn per disk centre before the sampler gives the centre up
        (default 3000; a fleet of 30 needs about 170). A study of larger fleets at the
        original's density scales it with the fleet (``paper/fleet_size``).
    target_radius : float
        Radius [deg] of the target disk (default 0.1 degree, the paper's Sec. VI; the
        original mission generator's config has 0.25).
    box_margin : float
        Margin [deg] of the "fleet" truth and forecast box (default 2 degrees). A mission
        whose vessels still leave it is run again with the margin doubled (``widened``; the
        study rows count the widenings).
    hj_dx : float
        HJ grid spacing [m] when the planner leaves it unset (default 4 km, the 1/25 degree
        HYCOM grid).

    Subclasses give the sampler of a fleet size, duration and HJ settings
    (:meth:`_new_sampler`; cached here), the mission's truth box, the sampler's box (None
    where the sampler's field may never be reused) and the truth on the mission's box.
    """

    # the sampler's defaults, declared once in SamplingSettings
    box_half_width: float = SamplingSettings.box_half_width
    fleet: Fleet = SamplingSettings.fleet
    fleet_radius: float = SamplingSettings.fleet_radius
    fleet_draws: int = SamplingSettings.fleet_draws
    target_radius: float = SamplingSettings.target_radius_deg
    box_margin: float = 2.0
    hj_dx: float = 4000.0
    _samplers: dict = field(default_factory=dict, init=False, repr=False)

    #: The parameters that must be finite positive numbers (subclasses add theirs).
    positive: ClassVar[tuple[str, ...]] = (
        "box_half_width",
        "fleet_radius",
        "target_radius",
        "box_margin",
    )

    def __post_init__(self) -> None:
        if self.fleet not in FLEETS:
            raise StudyError(f"world.fleet: must be one of {FLEETS}, got {self.fleet!r}")
        check_positive_parameters(self, self.positive)
        if not (is_int(self.fleet_draws) and self.fleet_draws >= 1):
            raise StudyError(
                f"world.fleet_draws: must be a positive integer, got {self.fleet_draws!r}"
            )

    @abstractmethod
    def _new_sampler(self, n_agents: int, duration: float, hj: HJSettings) -> MissionSampler:
        """The sampler of missions of ``n_agents`` vessels over ``duration`` [s] with ``hj``.

        From :meth:`_sampling_settings` and the world's hindcast source.
        """

    @abstractmethod
    def _bounds(self, mission: Mission) -> Box: ...

    @abstractmethod
    def _sampler_box(self, mission: Mission) -> Box | None: ...

    @abstractmethod
    def truth(self, mission: Mission, index: int, seed: int) -> CurrentField:
        """The truth currents of mission ``index``."""
        ...

    def _sampler(self, n_agents: int, duration: float, hj: HJSettings) -> MissionSampler:
        """:meth:`_new_sampler`, built once per fleet size, duration and HJ settings."""
        key = (n_agents, duration, hj)
        if key not in self._samplers:
            self._samplers[key] = self._new_sampler(n_agents, duration, hj)
        return self._samplers[key]

    def _sampling_settings(
        self, n_agents: int, duration: float, hj: HJSettings, **more: Any
    ) -> SamplingSettings:
        """The sampler's settings.

        ``n_agents`` vessels that reach the target in [T/2, T] (T = ``duration``), with the world's
        box, fleet and target parameters and ``hj``, and the world's own settings ``more``.
        """
        return SamplingSettings(
            n_agents=n_agents,
            duration_h=duration / 3600.0,
            ttr_range_h=(duration / 7200.0, duration / 3600.0),
            box_half_width=self.box_half_width,
            hj=hj,
            fleet=self.fleet,
            fleet_radius=self.fleet_radius,
            fleet_draws=self.fleet_draws,
            target_radius_deg=self.target_radius,
            **more,
        )

    def _fleet_box(self, mission: Mission, extent: Box) -> Box:
        """The "fleet" truth box, clipped to ``extent``.

        The target and every start padded by ``box_margin`` degrees
        (:func:`~safeswarm.experiment.hindcasts.mission_box`).
        """
        xy = np.vstack([np.asarray(mission.target, dtype=float)[None, :], mission.starts])
        lon, lat = geographic_frame(mission).to_lonlat(xy[:, 0], xy[:, 1])
        return mission_box(lon, lat, self.box_margin, extent)

    def _wider(self, extent: Box) -> Self | None:
        """The same world with twice the ``box_margin``; None once the margin spans ``extent``.

        The same missions, a larger truth and forecast box.
        """
        if self.box_margin >= max(extent[1] - extent[0], extent[3] - extent[2]):
            return None
        return dataclasses.replace(self, box_margin=2.0 * self.box_margin)

    def sample(
        self, index: int, seed: int, n_agents: int, duration: float, hj: HJSettings
    ) -> Sample:
        """Mission ``index`` with its truth and, maybe, the sampler's hindcast tube.

        The hindcast value function the sampler solved (with ``hj``), when it was solved on that
        truth.
        """
        drawn = self._sampler(n_agents, duration, hj).draw(seed, index)
        m = drawn.mission
        if self._bounds(m) == self._sampler_box(m):
            return Sample(m, drawn.hindcast, drawn.tube)
        return Sample(m, self.truth(m, index, seed), None)

    def prepare_sampling(self, n_agents: int, duration: float, hj: HJSettings) -> None:
        """Build the sampler of missions of ``n_agents`` vessels over ``duration`` [s] with ``hj``.

        Its construction builds (or opens) the coast-distance raster of the sampling box in the disk
        cache, which this process's later missions and every worker on this machine then memory-map
        instead of building it at once.
        """
        self._sampler(n_agents, duration, hj)

    def mission(self, index: int, seed: int, n_agents: int, duration: float) -> Mission:
        """Mission ``index`` alone (sampled with the world's HJ grid spacing ``hj_dx``)."""
        hj = HJSettings(dx=self.hj_dx)
        return self._sampler(n_agents, duration, hj).sample_one(seed, index)[0]
