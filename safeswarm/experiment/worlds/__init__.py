"""Worlds: where a study's missions happen, which currents are true, which are forecast.

``base`` holds the :class:`World` protocol and what every world shares (samples, forecasts,
their issue times); ``sampled`` what the worlds drawn by the paper's mission sampler share
(their sampling parameters); ``double_gyre``, ``gulf`` and ``file_world`` (a season of
hindcast and forecast files, read lazily through ``file_data``) hold one world each. Worlds
are looked up by name in :data:`WORLDS` (name -> factory taking the world's keyword
parameters, the ``[world]`` table of a study spec).
"""

from collections.abc import Callable

from safeswarm.experiment.worlds.base import (
    Forecast,
    Sample,
    TimeShifted,
    World,
    lattice_offsets,
    mission_rng,
)
from safeswarm.experiment.worlds.double_gyre import DoubleGyreWorld
from safeswarm.experiment.worlds.file_world import FileWorld, MissingForecastError
from safeswarm.experiment.worlds.gulf import GulfWorld

#: Worlds by name: factories taking the world's keyword parameters (``[world]`` table).
WORLDS: dict[str, Callable[..., World]] = {
    "double-gyre": DoubleGyreWorld,
    "files": FileWorld,
    "gulf": GulfWorld,
}

__all__ = [
    "WORLDS",
    "DoubleGyreWorld",
    "FileWorld",
    "Forecast",
    "GulfWorld",
    "MissingForecastError",
    "Sample",
    "TimeShifted",
    "World",
    "lattice_offsets",
    "mission_rng",
]
