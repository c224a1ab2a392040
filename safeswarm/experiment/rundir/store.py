"""Writing a run directory: creating or resuming it, each mission, the consolidated results.

:class:`RunStore` creates or resumes it, stores each mission and consolidates the results (the
layout is in :mod:`~safeswarm.experiment.rundir.layout`; the reader is
:class:`~safeswarm.experiment.rundir.run.Run`).

What the store guarantees:

- One study per directory. :meth:`RunStore.open` holds an exclusive lock (``flock``) on
  ``RUN/.lock`` until :meth:`RunStore.close`; a second study refuses at once. ``spec.json``
  is created exclusively, and a directory with a study's files but no ``spec.json`` is
  refused, never adopted.
- Complete files or none. Every file is written to a temporary name in the same folder,
  fsynced and moved into place with ``os.replace``. A mission counts as done once its part
  (``.parquet``) exists: its trajectories, mission and checksums are written before it.
- Verified parts. Before a study resumes and before it consolidates, every part is checked:
  its files match their checksums, its rows decode, and its keys are exactly the mission x
  settings x filters of the spec. A part that fails is moved to ``parts/damaged`` with a
  :class:`DamagedPartWarning`, and its mission is computed again.
- No lost work. The directory must be writable before any mission runs.
- Known provenance. A new directory records where its rows are computed
  (``provenance.json``, :func:`~safeswarm.experiment.provenance.collect_provenance`); a
  resume under another provenance warns once (:class:`ProvenanceWarning`), naming what
  differs, and is added to the file's ``resumed_under``. A directory written before
  provenance was recorded is resumed as it is (its provenance stays unknown).
"""

from __future__ import annotations

import errno
import fcntl
import os
import warnings
from collections.abc import Sequence
from itertools import islice
from pathlib import Path
from typing import Any

import pandas as pd
import xarray as xr

from safeswarm._files import atomic_write
from safeswarm.errors import DamagedPartWarning
from safeswarm.experiment.provenance import (
    ProvenanceWarning,
    collect_provenance,
    provenance_differences,
)
from safeswarm.experiment.rundir.layout import (
    DAMAGED,
    DAMAGED_HINT,
    LOCK,
    MISSIONS,
    OWN_ENTRIES,
    PARTS,
    PROVENANCE,
    RESULTS,
    SPEC,
    TRAJECTORIES,
    WORK_ENTRIES,
    check_writable,
    free_path,
    json_normal,
    part_name,
    read_json,
    write_json,
)
from safeswarm.experiment.rundir.parts import PartReader, _DamagedPart
from safeswarm.experiment.rundir.results import normalise_results
from safeswarm.experiment.spec import StudyError, StudySpec
from safeswarm.missions import Mission
from safeswarm.trajectory import write_trajectory

__all__ = ["DamagedPartWarning", "ProvenanceWarning", "RunStore"]


def _write_trajectory(path: Path, traj: xr.Dataset) -> None:
    """Write ``traj`` to ``path`` through a temporary sibling (:func:`atomic_write`)."""

    def write(tmp: Path) -> None:
        write_trajectory(traj, tmp)

    atomic_write(path, write)


class RunStore:
    """A run directory being written (see the module docstring).

    :meth:`open` creates or resumes one and locks it; :meth:`close` (or the end of a
    ``with`` block) releases it.

    Parameters
    ----------
    root : path
        The run directory.
    spec : StudySpec
        The study it holds.
    sampled : bool
        Whether the study's tasks sample their missions (each is stored with its rows).
    """

    def __init__(self, root: str | Path, spec: StudySpec, sampled: bool = False) -> None:
        self.root = Path(root)
        self.spec = spec
        self.parts = self.root / PARTS
        self.trajectories = self.root / TRAJECTORIES
        self.sampled = sampled
        self.reader = PartReader(self.root, spec, sampled)
        self._lock_fd: int | None = None

    @classmethod
    def open(
        cls, root: str | Path, spec: StudySpec, missions: Sequence[Mission] | None
    ) -> RunStore:
        """Create the run directory for ``spec``, or resume it if it holds the same study.

        ``missions``: the missions of the study's file, or None for a study whose tasks
        sample their missions (the spec then determines them). The directory stays locked
        until :meth:`close`.

        Raises
        ------
        StudyError
            The directory is in use by another study; holds another study (different spec
            or missions), a study's files without its ``spec.json``, or files that are not a
            run directory's; has a damaged ``spec.json`` or ``missions.json``; or is not
            writable.
        """
        store = cls(root, spec, sampled=missions is None)
        store._refuse_foreign(locked=False)  # before anything is created in a foreign folder
        try:
            store.root.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise StudyError(f"{store.root}: cannot create the run directory ({err})") from err
        store._lock()
        try:
            check_writable(store.root)
            store._claim(missions)
            folders = [store.parts] + ([store.trajectories] if spec.save_trajectories else [])
            for folder in folders:
                folder.mkdir(exist_ok=True)
                check_writable(folder)
        except BaseException:
            store.close()
            raise
        return store

    def close(self) -> None:
        """Release the lock on the run directory (another study may then open it)."""
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # closing the descriptor releases its flock
            self._lock_fd = None

    def __enter__(self) -> RunStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _lock(self) -> None:
        """Take the exclusive, non-blocking lock on ``RUN/.lock`` and write our pid in it."""
        path = self.root / LOCK
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as err:
            raise StudyError(
                f"{self.root}: not writable ({err.strerror}); fix its permissions or choose "
                "another output directory"
            ) from err
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            if err.errno in (errno.EAGAIN, errno.EACCES):
                raise StudyError(
                    f"{self.root} is in use by another study (pid {holder}); wait for it to "
                    "finish or choose another output directory"
                ) from err
            raise StudyError(f"{path}: cannot lock ({err.strerror})") from err
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._lock_fd = fd

    def _refuse_foreign(self, locked: bool = True) -> None:
        """Refuse a ``root`` that exists without a ``spec.json`` and holds other files.

        :class:`StudyError` if it holds anything but a lock, temporary files and a ``missions.json``
        (what a study killed while creating its directory leaves).

        Unlocked, only files that are not a run directory's are refused: a study's work
        without its spec may be another study's that is creating the directory right now
        (its spec is written first, then its parts), which the lock then tells.
        """
        if not self.root.exists() or (self.root / SPEC).exists():
            return
        if not self.root.is_dir():
            raise StudyError(f"{self.root}: not a directory; choose another output directory")
        entries = {p.name for p in self.root.iterdir() if not p.name.endswith(".tmp")}
        foreign = sorted(entries - OWN_ENTRIES)
        if foreign:
            raise StudyError(
                f"{self.root} is not empty and not a run directory "
                f"(contains {foreign[:5]}); choose another output directory"
            )
        work = sorted(entries & WORK_ENTRIES)
        if work and locked:
            raise StudyError(
                f"{self.root} holds a study's {work} but no {SPEC} (another study's, or its "
                f"spec was lost); refusing to adopt them: restore {SPEC} or choose another "
                "output directory"
            )

    def _claim(self, missions: Sequence[Mission] | None) -> None:
        """Check that the (locked) directory holds this study, or make it this study's."""
        spec_d = json_normal(self.spec.to_dict())
        missions_d = None
        if missions is not None:
            missions_d = json_normal({"missions": [m.to_dict() for m in missions]})
        spec_path, missions_path = self.root / SPEC, self.root / MISSIONS
        if spec_path.exists():
            old = read_json(spec_path)
            if not isinstance(old, dict):
                raise StudyError(f"{spec_path}: not a study spec; {DAMAGED_HINT}")
            if old != spec_d:
                keys = sorted(k for k in set(old) | set(spec_d) if old.get(k) != spec_d.get(k))
                raise StudyError(
                    f"{self.root} holds a different study (spec differs in {keys}); "
                    "rerun with the same spec or choose another output directory"
                )
            if missions_d is not None and read_json(missions_path) != missions_d:
                raise StudyError(
                    f"{self.root} holds a study with different missions; "
                    "choose another output directory"
                )
            self._record_provenance()  # a resume: compare with the recorded provenance
            return
        self._refuse_foreign()
        write_json(self.root / PROVENANCE, collect_provenance())
        if missions_d is not None:
            write_json(missions_path, missions_d)
        try:  # written last and exclusively: it marks the directory as this study's
            write_json(spec_path, spec_d, exclusive=True)
        except FileExistsError as err:
            raise StudyError(
                f"{self.root}: another study created {SPEC} at the same time; "
                "choose another output directory"
            ) from err

    def _record_provenance(self) -> None:
        """On a resume: warn once if this process's provenance differs from the directory's.

        And add it to ``resumed_under`` (a new directory wrote its own in :meth:`_claim`).
        """
        path = self.root / PROVENANCE
        if not path.is_file():
            return  # written before provenance was recorded: unknown, and stays so
        recorded = read_json(path)
        if not isinstance(recorded, dict):
            raise StudyError(f"{path}: not a provenance record; {DAMAGED_HINT}")
        now = json_normal(collect_provenance())
        changes = provenance_differences(recorded, now)
        if not changes:
            return
        warnings.warn(
            f"{self.root} was started under another provenance; its rows will come from two "
            f"machines or versions of the code ({'; '.join(changes)})",
            ProvenanceWarning,
            stacklevel=3,
        )
        later = recorded.get("resumed_under") or []
        if all(provenance_differences(seen, now) for seen in later):
            write_json(path, {**recorded, "resumed_under": [*later, now]})

    def part_path(self, index: int) -> Path:
        """The rows of mission ``index`` (written last: it marks the mission done)."""
        return self.reader.part_path(index)

    def completed(self) -> set[int]:
        """Indices of the missions whose part is written (not verified: see :meth:`verified`)."""
        return self.reader.completed()

    def done_rows(self, n_missions: int) -> pd.DataFrame:
        """The verified rows of the missions done so far, read only.

        See :meth:`~safeswarm.experiment.rundir.parts.PartReader.done_rows`.
        """
        return self.reader.done_rows(n_missions)

    def verified(self, n_missions: int) -> set[int]:
        """Indices of the missions done, every part verified.

        See :meth:`~safeswarm.experiment.rundir.parts.PartReader.read`.

        A part that fails, or one of a mission outside ``0..n_missions-1``, is moved to
        ``parts/damaged`` with a :class:`DamagedPartWarning`: its mission is not done.
        """
        good = set()
        for index in sorted(self.completed()):
            try:
                self.reader.read(index, n_missions)
            except _DamagedPart as err:
                self._set_aside(index, str(err))
            else:
                good.add(index)
        return good

    def _set_aside(self, index: int, reason: str) -> None:
        """Move the files of mission ``index``'s part to ``parts/damaged`` and warn.

        The rows first: from then on the mission is not done.
        """
        damaged = self.parts / DAMAGED
        damaged.mkdir(exist_ok=True)
        for suffix in (".parquet", ".json", ".sha256"):
            path = self.parts / part_name(index, suffix)
            if path.exists():
                os.replace(path, free_path(damaged / path.name))
        warnings.warn(
            f"{self.parts}: the part of mission {index} is damaged ({reason}); moved it to "
            f"{damaged}, computing mission {index} again",
            DamagedPartWarning,
            stacklevel=3,
        )

    def write_mission(
        self,
        index: int,
        rows: Sequence[dict[str, Any]],
        trajectories: dict[str, xr.Dataset],
        mission: Mission | None = None,
    ) -> None:
        """Write mission ``index``: trajectories, mission, checksums, then its rows.

        The mission only in sampled studies; the rows last (the part marks it done).
        """
        digests: dict[str, str] = {}
        if self.sampled:  # mission None: its sampling failed (the rows say why), stored as null
            name = part_name(index, ".json")
            sampled = None if mission is None else mission.to_dict()
            digests[name] = write_json(self.parts / name, sampled)
        for name, traj in trajectories.items():
            _write_trajectory(self.trajectories / name, traj)
        df = normalise_results(pd.DataFrame(list(rows)))
        part = self.part_path(index)

        def write_checksums(digest: str) -> None:
            text = "".join(f"{d}  {n}\n" for n, d in {part.name: digest, **digests}.items())

            def write_text(tmp: Path) -> None:
                tmp.write_text(text)

            atomic_write(self.parts / part_name(index, ".sha256"), write_text)

        def write_part(tmp: Path) -> None:
            df.to_parquet(tmp, index=False)

        atomic_write(part, write_part, before_replace=write_checksums)

    def consolidate(self, n_missions: int) -> pd.DataFrame:
        """Concatenate the verified parts of missions 0..n-1 into ``results.parquet``.

        Raises
        ------
        StudyError
            A mission is not done, or its part fails verification (it is then moved aside:
            rerunning the study computes it again).
        """
        done = self.completed()
        if sum(1 for i in done if 0 <= i < n_missions) < n_missions:
            missing = list(islice((i for i in range(n_missions) if i not in done), 10))
            raise StudyError(f"{self.root}: missions {missing} are not done")
        parts, missions = [], []
        for i in range(n_missions):
            try:
                rows, mission = self.reader.read(i, n_missions)
            except _DamagedPart as err:
                self._set_aside(i, str(err))
                raise StudyError(
                    f"{self.part_path(i)}: {err} (moved aside); rerun the study to compute "
                    f"mission {i} again"
                ) from err
            parts.append(rows)
            missions.append(mission)
        if self.sampled:
            write_json(self.root / MISSIONS, {"missions": missions})
        df = normalise_results(pd.concat(parts, ignore_index=True))
        atomic_write(self.root / RESULTS, lambda tmp: df.to_parquet(tmp, index=False))
        return df
