"""The figure style every plot of the package and of ``analysis`` shares.

The colour-blind-safe palette of Okabe and Ito (:data:`OKABE_ITO`) and the colours and
colormaps of mission maps and trajectories, and :func:`save_figure`, which writes a Figure so
that the same data give the same file.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure

__all__ = [
    "ISOLATION_CMAP",
    "LAND_COLOR",
    "LINK_COLOR",
    "LINK_WIDTH",
    "OKABE_ITO",
    "SPEED_CMAP",
    "START_COLOR",
    "TARGET_COLOR",
    "save_figure",
]

#: Okabe & Ito's colour-blind-safe categorical colours, most distinct first: blue, orange,
#: bluish green, vermillion, reddish purple, sky blue, yellow, black.
OKABE_ITO: tuple[str, ...] = (
    "#0072B2", "#E69F00", "#009E73", "#D55E00", "#CC79A7", "#56B4E9", "#F0E442", "#000000",
)  # fmt: skip
#: Colour of target disks and other marks that must stand out (vermillion).
TARGET_COLOR = OKABE_ITO[3]
#: Colour of fleet start positions on mission maps (blue).
START_COLOR = OKABE_ITO[0]
#: Styles of the mission maps' fleet-to-target links and land fill.
LINK_COLOR, LINK_WIDTH, LAND_COLOR = "0.3", 0.4, "0.82"
#: Colormap of the fraction of time a vessel was isolated (perceptually uniform, CVD-safe).
ISOLATION_CMAP = "plasma"
#: Colormap of the current speed behind trajectories: white to 55 % grey, so that the
#: paths (coloured by :data:`ISOLATION_CMAP`) keep their contrast on fast jets.
SPEED_CMAP = ListedColormap(matplotlib.colormaps["Greys"](np.linspace(0.0, 0.55, 256)), "speed")


def save_figure(fig: Figure, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` (format from the suffix); returns the path.

    PDFs are written without a creation date, so that regenerating a figure from the same
    data gives the same file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    metadata = {"CreationDate": None} if path.suffix.lower() == ".pdf" else None
    fig.savefig(path, dpi=130, metadata=metadata)
    return path
