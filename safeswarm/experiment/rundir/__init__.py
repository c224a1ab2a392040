"""The run directory of a study: its layout, the writer, the reader and the table's columns.

- :mod:`~safeswarm.experiment.rundir.layout`: every file name of the directory and how a
  file is written (atomically) and read back;
- :mod:`~safeswarm.experiment.rundir.store`: the writer, :class:`RunStore` (creates or
  resumes a directory under a lock, stores each mission, consolidates the results);
- :mod:`~safeswarm.experiment.rundir.run`: the reader, :class:`Run` (``Run.open(path)``: its
  spec, missions, results and trajectories, finished or not);
- :mod:`~safeswarm.experiment.rundir.replay`: :func:`~safeswarm.experiment.replay`
  re-simulates one mission of a directory (it runs the mission, so this package does not
  import it: :mod:`safeswarm.experiment` exports it);
- :mod:`~safeswarm.experiment.rundir.parts`: the verified reading of the missions' parts
  that writer and reader share (the reader never imports the writer);
- :mod:`~safeswarm.experiment.rundir.results`: the columns and dtypes of the results table.
"""

from safeswarm.experiment.rundir.layout import load_missions, trajectory_name
from safeswarm.experiment.rundir.results import (
    FAULT_COLUMN,
    KEY_COLUMNS,
    TIMING_COLUMNS,
    normalise_results,
)
from safeswarm.experiment.rundir.run import Run
from safeswarm.experiment.rundir.store import DamagedPartWarning, RunStore

__all__ = [
    "FAULT_COLUMN",
    "KEY_COLUMNS",
    "TIMING_COLUMNS",
    "DamagedPartWarning",
    "Run",
    "RunStore",
    "load_missions",
    "normalise_results",
    "trajectory_name",
]
