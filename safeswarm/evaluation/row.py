"""One row of a results table from one trajectory: every metric a study records of a run.

The row holds, in this order:

- the metrics of :func:`safeswarm.evaluation.metrics.evaluate` (the registry
  :data:`safeswarm.evaluation.metrics.METRICS`);
- the same metrics as the original notebooks computed them, prefixed ``paper_code_``
  (:func:`safeswarm.evaluation.paper_code.evaluate_paper_code`);
- ``steps_ok``: the number of vessel-steps whose filter status is
  :attr:`~safeswarm.trajectory.FilterStatus.OK`;
- the fractions of the energy check of the paper's Eq. 10
  (:func:`safeswarm.evaluation.theory.energy_check`, columns :data:`ENERGY_COLUMNS`).

It reads the trajectory only (never the loop that produced it nor the safety layers), so any
trajectory Dataset of :mod:`safeswarm.trajectory` gives its row; the study layer adds the keys
(mission, setting, filter) and the wall-clock columns.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

from safeswarm.config import SwarmParams
from safeswarm.evaluation.metrics import evaluate
from safeswarm.evaluation.paper_code import PREFIX as PAPER_CODE
from safeswarm.evaluation.paper_code import evaluate_paper_code
from safeswarm.evaluation.theory import energy_check
from safeswarm.trajectory import FilterStatus

__all__ = ["ENERGY_COLUMNS", "result_row"]

#: Row columns of the energy check (:func:`safeswarm.evaluation.theory.energy_check`) and the report
#: attributes they hold: two per vessel-step (the condition's rate, a finding about the
#: currents; the implication, a consistency check) and three per step (how often the
#: condition held for the whole fleet, how often H then fell over the step: the evidence,
#: and how often H fell over any step without edge changes: the baseline); then the
#: implication over the vessel-steps where the condition holds (NaN: vacuous), the matched
#: baseline (H fell over the run's other comparable steps) and the counts behind the
#: fractions, so that runs pool step by step (:mod:`safeswarm.analysis.energy`).
ENERGY_COLUMNS: dict[str, str] = {
    "energy_holds_fraction": "fraction_holds",
    "energy_implication_ok_fraction": "fraction_implication_ok",
    "energy_predicted_steps_fraction": "fraction_steps_decrease_predicted",
    "energy_predicted_decreased_fraction": "fraction_predicted_steps_decreased",
    "energy_steps_decreased_fraction": "fraction_comparable_steps_decreased",
    "energy_implication_where_holds_fraction": "fraction_implication_ok_where_holds",
    "energy_unpredicted_decreased_fraction": "fraction_unpredicted_steps_decreased",
    "energy_vessel_steps": "n_vessel_steps",
    "energy_holds_count": "n_holds",
    "energy_implication_failures": "n_implication_failures",
    "energy_comparable_steps": "n_steps_comparable",
    "energy_predicted_steps": "n_steps_decrease_predicted",
    "energy_comparable_decreased_steps": "n_steps_comparable_decreased",
    "energy_predicted_decreased_steps": "n_predicted_steps_decreased",
}


def result_row(traj: xr.Dataset, params: SwarmParams) -> dict[str, Any]:
    """The metric columns of the row of the run that flew ``traj`` with fleet ``params``.

    Parameters
    ----------
    traj : xarray.Dataset
        A trajectory (:func:`safeswarm.trajectory.trajectory_dataset`'s layout).
    params : SwarmParams
        The fleet parameters it was flown with (radii, speeds: what the metrics compare to).

    Returns
    -------
    dict
        Column -> value, in the order of the module docstring.
    """
    row: dict[str, Any] = dict(evaluate(traj, params))
    # the same metrics as the original notebooks computed Table I
    row.update({PAPER_CODE + k: v for k, v in evaluate_paper_code(traj, params).items()})
    row["steps_ok"] = int(np.count_nonzero(traj["status"].values == FilterStatus.OK))
    energy = energy_check(traj, params)
    for column, attr in ENERGY_COLUMNS.items():
        row[column] = energy.attrs[attr]
    return row
