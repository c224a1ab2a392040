"""The run directory: spec, missions, per-mission parts, consolidated results.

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
from pathlib import Path
from typing import Any

import pandas as pd
import xarray as xr

from safeswarm.experiment.spec import StudyError, StudySpec
from safeswarm.metrics import UNITS
from safeswarm.missions import Mission
from safeswarm.missions import load_missions as read_missions

__all__ = [
    "ERROR_COLUMNS",
    "KEY_COLUMNS",
    "TIMING_COLUMNS",
    "RunStore",
    "load_missions",
    "load_results",
    "normalise_results",
]

KEY_COLUMNS: tuple[str, ...] = ("mission", "setting", "filter")
#: Wall-clock columns: the only ones that differ between two runs of the same spec.
TIMING_COLUMNS: tuple[str, ...] = ("hj_seconds", "sim_seconds", "filter_ms_per_step")
ERROR_COLUMNS: tuple[str, ...] = ("error", "error_where")
_INT_COLUMNS = {
    "mission",
    "n_agents",
    "stranded_count",
    "steps_ok",
    "steps_relaxed",
    "steps_failed",
}
_BOOL_COLUMNS = {k for k, unit in UNITS.items() if unit == "bool"} | {"hj_reused"}
_STR_COLUMNS = {"setting", "filter", *ERROR_COLUMNS}
_PART = re.compile(r"mission_(\d{5,})\.parquet")
_OWN_ENTRIES = {"spec.json", "missions.json", "parts", "trajectories", "results.parquet"}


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

    Order: mission, setting, filter; the metrics in :data:`safeswarm.metrics.UNITS` order;
    further metric columns sorted by name; the timing columns; error, error_where. Dtypes:
    nullable boolean for the boolean metrics, nullable Int64 for counts, str for keys and
    errors, float64 otherwise.
    """
    first = [c for c in KEY_COLUMNS + tuple(UNITS) + ("steps_ok",) if c in df]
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


def load_results(run_dir: str | Path) -> pd.DataFrame:
    """The consolidated results table of a finished run directory."""
    path = Path(run_dir) / "results.parquet"
    if not path.exists():
        raise StudyError(f"{run_dir}: no results.parquet (the study has not finished)")
    return pd.read_parquet(path)


class RunStore:
    """A run directory (see the module docstring); :meth:`open` creates or resumes one.

    Parameters
    ----------
    root : path
        The run directory.
    """

    def __init__(self, root: str | Path, sampled: bool = False) -> None:
        self.root = Path(root)
        self.parts = self.root / "parts"
        self.trajectories = self.root / "trajectories"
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
        spec_path, missions_path = store.root / "spec.json", store.root / "missions.json"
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
        return self.parts / f"mission_{index:05d}.parquet"

    def completed(self) -> set[int]:
        """Indices of the missions whose part is written."""
        if not self.parts.exists():
            return set()
        return {int(m.group(1)) for p in self.parts.iterdir() if (m := _PART.fullmatch(p.name))}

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
            _write_json(self.parts / f"mission_{index:05d}.json", mission.to_dict())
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
                json.loads((self.parts / f"mission_{i:05d}.json").read_text())
                for i in range(n_missions)
            ]
            _write_json(self.root / "missions.json", {"missions": missions})
        parts = [pd.read_parquet(self.part_path(i)) for i in range(n_missions)]
        df = normalise_results(pd.concat(parts, ignore_index=True))
        _atomic_write(self.root / "results.parquet", lambda tmp: df.to_parquet(tmp, index=False))
        return df
