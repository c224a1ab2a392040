"""What the worlds whose missions come from a :class:`MissionSampler` share (the synthetic
Gulf, files): drawing mission ``index`` and choosing the field it flies on.

The sampler checks each mission on a hindcast field over its own box around the target and
solves the hindcast value function there. A mission whose truth box (:meth:`_bounds`) is that
box flies on the sampler's field and reuses its tube; any other flies on its own truth
(:meth:`truth`) and the HC-HC planner solves again, so that a tube is never flown on another
field.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from safeswarm.experiment.sampling import MissionSampler
from safeswarm.experiment.worlds.base import Sample
from safeswarm.hjr.settings import HJSettings
from safeswarm.missions import Mission
from safeswarm.ocean.base import CurrentField

__all__ = ["SampledWorld", "posix_to_datetime"]

_EPOCH = np.datetime64("1970-01-01T00:00:00", "s")

Box = tuple[float, float, float, float]


def posix_to_datetime(t: float) -> np.datetime64:
    """POSIX seconds -> datetime64[s] (UTC), rounded to the second."""
    return _EPOCH + np.timedelta64(round(t), "s")


class SampledWorld(ABC):
    """Base of the worlds that draw missions with a :class:`MissionSampler` (module doc).

    Subclasses give the sampler (cached per fleet size, duration and HJ settings), the
    mission's truth box, the sampler's box (None where the sampler's field may never be
    reused) and the truth on the mission's box.
    """

    hj_dx: float

    @abstractmethod
    def _sampler(self, n_agents: int, duration: float, hj: HJSettings) -> MissionSampler: ...

    @abstractmethod
    def _bounds(self, mission: Mission) -> Box: ...

    @abstractmethod
    def _sampler_box(self, mission: Mission) -> Box | None: ...

    @abstractmethod
    def truth(self, mission: Mission, index: int, seed: int) -> CurrentField: ...

    def sample(
        self, index: int, seed: int, n_agents: int, duration: float, hj: HJSettings
    ) -> Sample:
        """Mission ``index`` with its truth and, when it was solved on that truth, the
        hindcast value function the sampler solved (with ``hj``)."""
        drawn = self._sampler(n_agents, duration, hj).draw(seed, index)
        m = drawn.mission
        if self._bounds(m) == self._sampler_box(m):
            return Sample(m, drawn.hindcast, drawn.tube)
        return Sample(m, self.truth(m, index, seed), None)

    def prepare_sampling(self, n_agents: int, duration: float, hj: HJSettings) -> None:
        """Build the sampler of missions of ``n_agents`` vessels over ``duration`` [s] with
        ``hj``: its construction builds (or opens) the coast-distance raster of the sampling
        box in the disk cache, which this process's later missions and every worker on this
        machine then memory-map instead of building it at once."""
        self._sampler(n_agents, duration, hj)

    def mission(self, index: int, seed: int, n_agents: int, duration: float) -> Mission:
        """Mission ``index`` alone (sampled with the world's HJ grid spacing ``hj_dx``)."""
        hj = HJSettings(dx=self.hj_dx)
        return self._sampler(n_agents, duration, hj).sample_one(seed, index)[0]
