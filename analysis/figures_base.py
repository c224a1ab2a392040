"""What the figures of a study share: the rows they draw, their order, bar slots, colours.

A figure draws the successful runs (:func:`~safeswarm.experiment.results_summary.ok_runs`: ``error``
empty) with the filters in order of first appearance and the settings in
:data:`~safeswarm.experiment.spec.SETTINGS` order (:func:`filters_and_settings`); grouped bars and
boxes put the settings side by side around each filter's tick (:func:`slots`). A figure that cannot
be drawn from what the run holds raises :class:`FigureSkipped`. Colours are colour-blind safe
(Okabe-Ito).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from safeswarm.errors import SafeswarmError
from safeswarm.experiment.results_summary import ok_runs
from safeswarm.experiment.spec import SETTINGS
from safeswarm.viz.style import OKABE_ITO

__all__ = [
    "CATEGORICAL",
    "MARKERS",
    "SETTING_COLORS",
    "FigureSkipped",
    "filters_and_settings",
    "ok_runs",
    "require_columns",
    "slots",
]

#: Colours of the settings (Okabe-Ito, colour-blind safe).
SETTING_COLORS = OKABE_ITO[:4]
#: Colours of filters and kappas (Okabe-Ito); black is kept for sweep points.
CATEGORICAL = OKABE_ITO[:7]
#: Markers of the settings.
MARKERS = ("o", "s", "^", "D")


class FigureSkipped(SafeswarmError):
    """A figure cannot be drawn from what the run holds; the message says why."""


def filters_and_settings(results: pd.DataFrame) -> tuple[list[str], list[str]]:
    """Filters in order of first appearance; settings in :data:`SETTINGS` order."""
    filters = list(dict.fromkeys(results["filter"]))
    present = set(results["setting"])
    settings = [s for s in SETTINGS if s in present] + sorted(present - set(SETTINGS))
    return filters, settings


def slots(n_filters: int, n_settings: int, width: float = 0.8) -> tuple[np.ndarray, float]:
    """Offsets (n_settings,) of the settings around each filter's tick, and one slot width."""
    w = width / n_settings
    return (np.arange(n_settings) - (n_settings - 1) / 2) * w, w


def require_columns(results: pd.DataFrame, columns: Sequence[str], figure: str) -> pd.DataFrame:
    """The successful runs of ``results``.

    :class:`FigureSkipped` (naming ``figure``) if it lacks ``setting``, ``filter`` or one of
    ``columns``, or has no successful run.
    """
    missing = [c for c in ("setting", "filter", *columns) if c not in results]
    if missing:
        raise FigureSkipped(f"{figure}: results have no column(s) {missing}")
    ok = ok_runs(results)
    if ok.empty:
        raise FigureSkipped(f"{figure}: no successful runs in the results")
    return ok
