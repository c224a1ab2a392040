"""The run directory: spec, missions, per-mission parts, consolidated results.

:class:`RunStore` writes a run directory (creates or resumes it, stores each mission,
consolidates); :class:`Run` reads one back, typed: its :class:`StudySpec`, missions,
results table and saved trajectories. The file names below are spelled only here.

Layout::

    RUN/spec.json                      the StudySpec (identity of the study)
    RUN/missions.json                  the missions: {"missions": [Mission.to_dict(), ...]}
                                       (a sampled study writes it when it consolidates)
    RUN/parts/mission_00012.json       mission 12 as sampled by its task (sampled studies)
    RUN/parts/mission_00012.parquet    the rows of mission 12 (one per setting x filter)
    RUN/trajectories/mission_00012_fc-hc_lisic.nc   (optional)
    RUN/results.parquet                all parts, consolidated once every mission is done

Every file is written to a temporary name in the same folder and moved into place with
``os.replace``, so a study killed at any instant leaves complete files or none. A mission
counts as done once its part exists; its trajectories and mission are written before the
part. One study process per run directory.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable, Sequence
from functools import cached_property
from pathlib import Path
from typing import Any

import pandas as pd
import xarray as xr

from safeswarm.experiment.spec import DEFAULT_N_MISSIONS, StudyError, StudySpec, spec_from_dict
from safeswarm.metrics import METRICS
from safeswarm.missions import Mission
from safeswarm.missions import load_missions as read_missions

__all__ = [
    "ERROR_COLUMNS",
    "KEY_COLUMNS",
    "TIMING_COLUMNS",
    "Run",
    "RunStore",
    "load_missions",
    "normalise_results",
    "trajectory_name",
]

KEY_COLUMNS: tuple[str, ...] = ("mission", "setting", "filter")
#: Wall-clock columns: the only ones that differ between two runs of the same spec.
TIMING_COLUMNS: tuple[str, ...] = ("hj_seconds", "sim_seconds", "filter_ms_per_step")
ERROR_COLUMNS: tuple[str, ...] = ("error", "error_where")
_INT_COLUMNS = {"mission", *(c for c, m in METRICS.items() if m.kind == "count")}
_BOOL_COLUMNS = {c for c, m in METRICS.items() if m.kind == "indicator"}
_STR_COLUMNS = {"setting", "filter", *ERROR_COLUMNS}
_SPEC = "spec.json"
_MISSIONS = "missions.json"
_RESULTS = "results.parquet"
_PARTS = "parts"
_TRAJECTORIES = "trajectories"
_OWN_ENTRIES = {_SPEC, _MISSIONS, _PARTS, _TRAJECTORIES, _RESULTS}
_PART = re.compile(r"mission_(\d{5,})\.parquet")


def _part_name(index: int, suffix: str) -> str:
    """File name of mission ``index``: under ``RUN/parts``, ``.parquet`` its rows and
    ``.json`` its mission."""
    return f"mission_{index:05d}{suffix}"


def trajectory_name(index: int, setting: str, key: str) -> str:
    """File name under ``RUN/trajectories`` of mission ``index`` behind filter ``key`` in
    ``setting``."""
    return _part_name(index, f"_{setting}_{key}.nc")


def _completed(parts: Path) -> set[int]:
    """Indices of the missions whose part is written in the folder ``parts``."""
    if not parts.exists():
        return set()
    return {int(m.group(1)) for p in parts.iterdir() if (m := _PART.fullmatch(p.name))}


def _atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """Write ``path`` through ``write(tmp)`` to a temporary sibling, fsync, then rename."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        with tmp.open("rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _write_json(path: Path, data: Any) -> None:
    _atomic_write(path, lambda tmp: tmp.write_text(json.dumps(data, indent=1) + "\n"))


def _json_normal(data: Any) -> Any:
    return json.loads(json.dumps(data))


def normalise_results(df: pd.DataFrame) -> pd.DataFrame:
    """Results with fixed column order and dtypes (whatever rows failed or were concatenated).

    Order: mission, setting, filter; the columns of the registry
    :data:`safeswarm.metrics.METRICS` in its order (timing columns excepted); further metric
    columns sorted by name; the timing columns; error, error_where. Dtypes (from the
    registry's kinds): nullable boolean for indicators, nullable Int64 for counts and the
    mission index, str for keys and errors, float64 otherwise.
    """
    registered = tuple(c for c in METRICS if c not in TIMING_COLUMNS)
    first = [c for c in KEY_COLUMNS + registered if c in df]
    last = [c for c in TIMING_COLUMNS + ERROR_COLUMNS if c in df]
    middle = sorted(set(df.columns) - set(first) - set(last))
    df = df[first + middle + last].copy()
    for col in df.columns:
        if col in _BOOL_COLUMNS:  # parts may hold bool, 0/1 floats or NaN: all bool-like
            df[col] = pd.array([pd.NA if pd.isna(v) else bool(v) for v in df[col]], dtype="boolean")
        elif col in _INT_COLUMNS:
            df[col] = df[col].astype("Int64")
        elif col in _STR_COLUMNS:
            df[col] = df[col].fillna("").astype(str)
        else:
            df[col] = df[col].astype("float64")
    return df.reset_index(drop=True)


def load_missions(path: str | Path) -> list[Mission]:
    """:func:`safeswarm.missions.load_missions`, its errors as :class:`StudyError`."""
    try:
        return read_missions(path)
    except ValueError as err:
        raise StudyError(str(err)) from err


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
        """
        root = Path(root)
        if not root.is_dir():
            raise StudyError(f"{root}: no such run directory")
        path = root / _SPEC
        if not path.is_file():
            raise StudyError(f"{root}: not a run directory (no {_SPEC})")
        try:
            return cls(root, spec_from_dict(json.loads(path.read_text())))
        except json.JSONDecodeError as err:
            raise StudyError(f"{path}: invalid JSON: {err}") from err
        except StudyError as err:
            raise StudyError(f"{path}: {err}") from err

    @property
    def n_missions(self) -> int:
        """Number of missions: all of the stored missions file's, else the ``n_missions``
        (default :data:`~safeswarm.experiment.spec.DEFAULT_N_MISSIONS`) sampled ones."""
        if self.spec.missions_file is not None:
            return len(self.missions)
        return self.spec.n_missions or DEFAULT_N_MISSIONS

    @cached_property
    def missions(self) -> list[Mission]:
        """The missions by index (a sampled study stores them once it has finished)."""
        path = self.root / _MISSIONS
        if not path.is_file():
            raise StudyError(self._unfinished(_MISSIONS))
        return load_missions(path)

    @cached_property
    def results(self) -> pd.DataFrame:
        """The consolidated results: one row per mission x setting x filter (see
        :func:`normalise_results` for the columns)."""
        path = self.root / _RESULTS
        if not path.is_file():
            raise StudyError(self._unfinished(_RESULTS))
        results = pd.read_parquet(path)
        missing = [c for c in (*KEY_COLUMNS, "error") if c not in results]
        if missing:
            raise StudyError(f"{path}: not a results table (no columns {missing})")
        return results

    def trajectory(self, index: int, setting: str, key: str) -> xr.Dataset | None:
        """The saved trajectory of mission ``index`` behind filter ``key`` in ``setting``, or
        None if the study did not save it (see :func:`safeswarm.experiment.replay`)."""
        path = self.root / _TRAJECTORIES / trajectory_name(index, setting, key)
        return xr.load_dataset(path) if path.is_file() else None

    def _unfinished(self, name: str) -> str:
        done = len(_completed(self.root / _PARTS))
        return (
            f"{self.root}: no {name} (the study has not finished: {done} missions done; "
            "rerun it to complete)"
        )


class RunStore:
    """A run directory (see the module docstring); :meth:`open` creates or resumes one.

    Parameters
    ----------
    root : path
        The run directory.
    """

    def __init__(self, root: str | Path, sampled: bool = False) -> None:
        self.root = Path(root)
        self.parts = self.root / _PARTS
        self.trajectories = self.root / _TRAJECTORIES
        self.sampled = sampled

    @classmethod
    def open(
        cls, root: str | Path, spec: StudySpec, missions: Sequence[Mission] | None
    ) -> RunStore:
        """Create the run directory for ``spec``, or resume it if it holds the same study.

        ``missions``: the missions of the study's file, or None for a study whose tasks
        sample their missions (the spec then determines them).

        Raises
        ------
        StudyError
            The directory holds another study (different spec or missions), or files that
            are not a run directory's.
        """
        store = cls(root, sampled=missions is None)
        spec_d = _json_normal(spec.to_dict())
        missions_d = None
        if missions is not None:
            missions_d = _json_normal({"missions": [m.to_dict() for m in missions]})
        spec_path, missions_path = store.root / _SPEC, store.root / _MISSIONS
        if spec_path.exists():
            old = json.loads(spec_path.read_text())
            if old != spec_d:
                keys = sorted(k for k in set(old) | set(spec_d) if old.get(k) != spec_d.get(k))
                raise StudyError(
                    f"{store.root} holds a different study (spec differs in {keys}); "
                    "rerun with the same spec or choose another output directory"
                )
            if missions_d is not None and json.loads(missions_path.read_text()) != missions_d:
                raise StudyError(
                    f"{store.root} holds a study with different missions; "
                    "choose another output directory"
                )
        else:
            if store.root.exists():
                foreign = sorted(
                    p.name
                    for p in store.root.iterdir()
                    if p.name not in _OWN_ENTRIES and not p.name.endswith(".tmp")
                )
                if foreign:
                    raise StudyError(
                        f"{store.root} is not empty and not a run directory "
                        f"(contains {foreign[:5]}); choose another output directory"
                    )
            store.root.mkdir(parents=True, exist_ok=True)
            if missions_d is not None:
                _write_json(missions_path, missions_d)
            _write_json(spec_path, spec_d)  # written last: marks the directory as a run
        store.parts.mkdir(exist_ok=True)
        if spec.save_trajectories:
            store.trajectories.mkdir(exist_ok=True)
        return store

    def part_path(self, index: int) -> Path:
        """The rows of mission ``index`` (written last: it marks the mission done)."""
        return self.parts / _part_name(index, ".parquet")

    def completed(self) -> set[int]:
        """Indices of the missions whose part is written."""
        return _completed(self.parts)

    def write_mission(
        self,
        index: int,
        rows: Sequence[dict[str, Any]],
        trajectories: dict[str, xr.Dataset],
        mission: Mission | None = None,
    ) -> None:
        """Write mission ``index``'s trajectories and (sampled studies) the mission, then its
        rows (the part marks it done)."""
        if self.sampled:
            if mission is None:
                raise ValueError("a sampled study stores each mission with its rows")
            _write_json(self.parts / _part_name(index, ".json"), mission.to_dict())
        for name, traj in trajectories.items():
            _atomic_write(
                self.trajectories / name, lambda tmp, t=traj: t.to_netcdf(tmp, engine="netcdf4")
            )
        df = normalise_results(pd.DataFrame(list(rows)))
        _atomic_write(self.part_path(index), lambda tmp: df.to_parquet(tmp, index=False))

    def consolidate(self, n_missions: int) -> pd.DataFrame:
        """Concatenate the parts of missions 0..n-1 into ``results.parquet`` and return it."""
        missing = sorted(set(range(n_missions)) - self.completed())
        if missing:
            raise StudyError(f"{self.root}: missions {missing[:10]} are not done")
        if self.sampled:
            missions = [
                json.loads((self.parts / _part_name(i, ".json")).read_text())
                for i in range(n_missions)
            ]
            _write_json(self.root / _MISSIONS, {"missions": missions})
        parts = [pd.read_parquet(self.part_path(i)) for i in range(n_missions)]
        df = normalise_results(pd.concat(parts, ignore_index=True))
        _atomic_write(self.root / _RESULTS, lambda tmp: df.to_parquet(tmp, index=False))
        return df
