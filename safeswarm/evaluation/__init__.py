"""Evaluation of trajectories: the paper's metrics, the notebooks' metrics, the energy check.

- :mod:`safeswarm.evaluation.registry`: the one registry of a results row's columns
  (:data:`METRICS`);
- :mod:`safeswarm.evaluation.metrics`: per-mission metrics of a trajectory (:func:`evaluate`,
  :func:`time_series`; paper Sec. II-D);
- :mod:`safeswarm.evaluation.paper_code`: the same metrics as the authors' notebooks define
  them;
- :mod:`safeswarm.evaluation.theory`: the paper's energy-decrease inequality (Eq. 10) checked
  at every step (:func:`energy_check`);
- :mod:`safeswarm.evaluation.row`: one results row of a trajectory (all of the above).

Evaluation reads trajectories only: it imports no safety layer, simulator or study.
"""

from safeswarm.evaluation import metrics, paper_code, theory
from safeswarm.evaluation.metrics import evaluate, time_series
from safeswarm.evaluation.registry import METRICS, UNITS, Metric
from safeswarm.evaluation.row import result_row
from safeswarm.evaluation.theory import energy_check, tension_energy

__all__ = [
    "METRICS",
    "UNITS",
    "Metric",
    "energy_check",
    "evaluate",
    "metrics",
    "paper_code",
    "result_row",
    "tension_energy",
    "theory",
    "time_series",
]
