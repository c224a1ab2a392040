"""Reading a run directory back: :class:`Run` gives its spec, missions, results, trajectories.

The directory is the one :class:`~safeswarm.experiment.rundir.store.RunStore` writes (layout in
:mod:`~safeswarm.experiment.rundir.layout`); a run is opened finished or not, and what is not there
yet is a :class:`~safeswarm.experiment.spec.StudyError` that says so.
"""

from __future__ import annotations

import json
from functools import cached_property
from pathlib import Path

import pandas as pd
import pyarrow as pa
import xarray as xr

from safeswarm.experiment.rundir.layout import (
    MISSIONS,
    PARTS,
    PROVENANCE,
    RESULTS,
    SPEC,
    TRAJECTORIES,
    completed_parts,
    load_missions,
    read_json,
    trajectory_name,
)
from safeswarm.experiment.rundir.parts import PartReader
from safeswarm.experiment.rundir.results import KEY_COLUMNS
from safeswarm.experiment.spec import StudyError, StudySpec, spec_from_dict
from safeswarm.missions import Mission
from safeswarm.trajectory import read_trajectory

__all__ = ["Run"]


class Run:
    """A run directory opened for reading (:meth:`open`): spec, missions, results, trajectories.

    Parameters
    ----------
    root : path
        The run directory.
    spec : StudySpec
        The study it holds (its ``spec.json``).
    """

    def __init__(self, root: str | Path, spec: StudySpec) -> None:
        self.root = Path(root)
        self.spec = spec

    @classmethod
    def open(cls, root: str | Path) -> Run:
        """Open the run directory ``root``, finished or not, and read its spec.

        Raises
        ------
        StudyError
            No such directory, no ``spec.json`` in it (not a run directory), or a
            ``spec.json`` that does not read back as a spec.

        Examples
        --------
        A finished study of one mission read back from its run directory (a temporary
        one): the spec it holds is the study that ran, and its results are the rows that
        :func:`~safeswarm.experiment.run_study` returned.

        >>> import tempfile
        >>> from pathlib import Path
        >>> from safeswarm.experiment import (FilterSpec, PlannerSpec, Run, StudySpec,
        ...                                   WorldSpec, run_study)
        >>> spec = StudySpec(world=WorldSpec("double-gyre"), filters=(FilterSpec("lisic"),),
        ...                  settings=("hc-hc",), n_missions=1, n_agents=3, hours=1.0,
        ...                  planner=PlannerSpec(dx=10_000.0, scheme="eno2"))
        >>> tmp = tempfile.TemporaryDirectory()
        >>> out = Path(tmp.name) / "run"
        >>> rows = run_study(spec, out, progress=False)
        >>> run = Run.open(out)
        >>> run.spec == spec, run.n_missions, run.missions[0].starts.shape
        (True, 1, (3, 2))
        >>> run.results[["mission", "setting", "filter"]].values.tolist()
        [[0, 'hc-hc', 'lisic']]
        >>> bool(run.results["lambda2_min"].equals(rows["lambda2_min"]))
        True
        >>> run.trajectory(0, "hc-hc", "lisic") is None  # save_trajectories was off
        True
        >>> Run.open(tmp.name)  # doctest: +ELLIPSIS
        Traceback (most recent call last):
            ...
        safeswarm.errors.StudyError: ...: not a run directory (no spec.json)
        >>> tmp.cleanup()
        """
        root = Path(root)
        if not root.is_dir():
            raise StudyError(f"{root}: no such run directory")
        path = root / SPEC
        if not path.is_file():
            raise StudyError(f"{root}: not a run directory (no {SPEC})")
        try:
            return cls(root, spec_from_dict(json.loads(path.read_text())))
        except json.JSONDecodeError as err:
            raise StudyError(f"{path}: invalid JSON: {err}") from err
        except UnicodeDecodeError as err:
            raise StudyError(f"{path}: unreadable ({err})") from err
        except StudyError as err:
            raise StudyError(f"{path}: {err}") from err

    @property
    def n_missions(self) -> int:
        """Number of missions: all of the stored missions file's, else the sampled ones.

        The sampled ones: :attr:`~safeswarm.experiment.spec.StudySpec.n_sampled` (the split's
        side, else ``n_missions``, default :data:`~safeswarm.experiment.spec.DEFAULT_N_MISSIONS`).
        """
        if self.spec.missions_file is not None:
            return len(self.missions)
        return self.spec.n_sampled

    @cached_property
    def missions(self) -> list[Mission | None]:
        """The missions by index.

        A sampled study stores them once it has finished; None where a mission's sampling failed,
        its rows carry the error.
        """
        path = self.root / MISSIONS
        if not path.is_file():
            raise StudyError(self._unfinished(MISSIONS))
        data = read_json(path)
        entries = data.get("missions") if isinstance(data, dict) else data
        if isinstance(entries, list) and None in entries:  # failed samplings (null)
            return [None if e is None else Mission.from_dict(e) for e in entries]
        return list(load_missions(path))

    @cached_property
    def provenance(self) -> dict | None:
        """Where the rows were computed, or None for a directory from before provenance.

        ``provenance.json``: code, libraries, CPU code paths (see
        :func:`~safeswarm.experiment.provenance.collect_provenance`); None for a run directory
        written before provenance was recorded.
        """
        path = self.root / PROVENANCE
        if not path.is_file():
            return None
        data = read_json(path)
        if not isinstance(data, dict):
            raise StudyError(f"{path}: not a provenance record")
        return data

    @cached_property
    def results(self) -> pd.DataFrame:
        """The consolidated results: one row per mission x setting x filter.

        See :func:`~safeswarm.experiment.rundir.results.normalise_results` for the columns.
        """
        path = self.root / RESULTS
        if not path.is_file():
            raise StudyError(self._unfinished(RESULTS))
        try:
            results = pd.read_parquet(path)
        except (pa.ArrowException, OSError, ValueError) as err:
            raise StudyError(
                f"{path}: unreadable ({err}); rerun the study to rebuild it from its parts"
            ) from err
        missing = [c for c in (*KEY_COLUMNS, "error") if c not in results]
        if missing:
            raise StudyError(f"{path}: not a results table (no columns {missing})")
        return results

    def results_so_far(self) -> pd.DataFrame:
        """The rows of the missions done so far.

        :attr:`results` once the study has finished, else the verified parts written (read only,
        :meth:`~safeswarm.experiment.rundir.parts.PartReader.done_rows`), for a study still running
        or stopped part way.
        """
        if (self.root / RESULTS).is_file():
            return self.results
        sampled = self.spec.missions_file is None
        return PartReader(self.root, self.spec, sampled=sampled).done_rows(self.n_missions)

    def trajectory(self, index: int, setting: str, key: str) -> xr.Dataset | None:
        """The saved trajectory of mission ``index`` behind filter ``key`` in ``setting``.

        None if the study did not save it (see :func:`safeswarm.experiment.replay`).
        """
        path = self.root / TRAJECTORIES / trajectory_name(index, setting, key)
        return read_trajectory(path) if path.is_file() else None

    def _unfinished(self, name: str) -> str:
        done = len(completed_parts(self.root / PARTS))
        return (
            f"{self.root}: no {name} (the study has not finished: {done} missions done; "
            "rerun it to complete)"
        )
