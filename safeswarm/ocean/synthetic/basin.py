"""The Gulf of Mexico basin as a polygon: which sea points belong to the Gulf.

The synthetic Gulf's data cover lon [-98, -76.4], lat [18.09, 31.96] (GOMu0.04), a box that
also holds part of the Atlantic east of Florida and of the Caribbean south of Cuba. The
paper's missions are Gulf missions, so the sampler keeps targets and starts inside the basin
closed by the two straits (the IHO-style limits):

- the Florida Straits: along the Florida Keys from Key Largo to Key West, then Key West
  (-81.80, 24.55) to Havana (-82.35, 23.14);
- the Yucatan Channel: Cabo San Antonio (-84.95, 21.86) to Cabo Catoche (-87.10, 21.61).

Elsewhere the polygon runs over land (the Florida peninsula, Cuba, Yucatan, Mexico and the
US Gulf coast) or outside the data, so only these two lines separate Gulf water from
other water; land itself is left to the land mask. Vertices are (lon, lat) in degrees.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # matplotlib (13 MB) loads only where a mission is sampled
    from matplotlib.path import Path

__all__ = ["GULF_BASIN", "in_gulf_basin"]

#: The basin's boundary, counter-clockwise from the south-west corner (lon, lat) [deg].
GULF_BASIN: tuple[tuple[float, float], ...] = (
    (-99.0, 17.5),  # south-west, beyond the data (Mexico)
    (-90.5, 17.5),  # Guatemala / Belize border region, inland
    (-88.0, 20.0),  # Yucatan interior, west of the Caribbean coast (Tulum -87.46)
    (-87.10, 21.61),  # Cabo Catoche
    (-84.95, 21.86),  # Cabo San Antonio: the Yucatan Channel is the segment before
    (-82.35, 23.14),  # Havana, over Cuba's land from Cabo San Antonio
    (-81.80, 24.55),  # Key West: the Florida Straits are the segment before
    (-81.10, 24.70),  # the Keys (Seven Mile Bridge)
    (-80.75, 24.85),  # the Keys (Long Key)
    (-80.45, 25.15),  # Key Largo
    (-80.90, 25.40),  # the Everglades, west of Biscayne Bay
    (-81.00, 26.00),  # the Florida peninsula's interior ...
    (-81.20, 27.00),
    (-81.50, 28.00),
    (-82.00, 29.50),
    (-83.00, 32.00),  # ... up to Georgia, beyond the data
    (-99.0, 32.0),  # north-west, beyond the data
)


@functools.cache
def _basin_path() -> Path:
    from matplotlib.path import Path

    return Path(np.array(GULF_BASIN + GULF_BASIN[:1]), closed=True)


def in_gulf_basin(lon: np.ndarray | float, lat: np.ndarray | float) -> np.ndarray:
    """True where (lon, lat) [deg] lies inside the Gulf basin polygon :data:`GULF_BASIN`.

    Arrays broadcast; the result has their shape (a 0-d array for scalars). A point of the
    Atlantic east of Florida or of the Caribbean south of Cuba is outside; land is not
    excluded here (the land mask does that).
    """
    lon, lat = np.broadcast_arrays(np.asarray(lon, dtype=float), np.asarray(lat, dtype=float))
    points = np.column_stack([lon.ravel(), lat.ravel()])
    return _basin_path().contains_points(points).reshape(lon.shape)
