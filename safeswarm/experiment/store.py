"""The run directory: spec, missions, per-mission parts, consolidated results.

:class:`RunStore` writes a run directory (creates or resumes it, stores each mission,
consolidates); :class:`Run` reads one back, typed: its :class:`StudySpec`, missions,
results table and saved trajectories. The file names below are spelled only here.

Layout::

    RUN/.lock                          locked by the study writing RUN; holds its pid
    RUN/spec.json                      the StudySpec (identity of the study)
    RUN/missions.json                  the missions: {"missions": [Mission.to_dict(), ...]}
                                       (a sampled study writes it when it consolidates)
    RUN/parts/mission_00012.json       mission 12 as sampled by its task (sampled studies)
    RUN/parts/mission_00012.sha256     SHA-256 of mission 12's part files (sha256sum format)
    RUN/parts/mission_00012.parquet    the rows of mission 12 (one per setting x filter)
    RUN/parts/damaged/                 parts that failed verification, moved aside
    RUN/trajectories/mission_00012_fc-hc_lisic.nc   (optional)
    RUN/results.parquet                all parts, consolidated once every mission is done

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
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import io
import json
import os
import re
import tempfile
import warnings
from collections.abc import Callable, Sequence
from functools import cached_property
from itertools import islice
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import xarray as xr

from safeswarm.experiment.spec import DEFAULT_N_MISSIONS, StudyError, StudySpec, spec_from_dict
from safeswarm.metrics import METRICS
from safeswarm.missions import Mission
from safeswarm.missions import load_missions as read_missions

__all__ = [
    "ERROR_COLUMNS",
    "KEY_COLUMNS",
    "TIMING_COLUMNS",
    "DamagedPartWarning",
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
_LOCK = ".lock"
_SPEC = "spec.json"
_MISSIONS = "missions.json"
_RESULTS = "results.parquet"
_PARTS = "parts"
_DAMAGED = "damaged"
_TRAJECTORIES = "trajectories"
_OWN_ENTRIES = {_LOCK, _SPEC, _MISSIONS, _PARTS, _TRAJECTORIES, _RESULTS}
#: Entries that hold a study's work: without a spec.json they are somebody else's.
_WORK_ENTRIES = {_PARTS, _TRAJECTORIES, _RESULTS}
_PART = re.compile(r"mission_(\d{5,})\.parquet")
_CHECKSUM_LINE = re.compile(r"([0-9a-f]{64})  (\S+)")
_DAMAGED_HINT = "the run directory is damaged: restore the file or choose another output directory"


class DamagedPartWarning(UserWarning):
    """A part of a run directory failed verification: moved aside, its mission recomputed."""


class _DamagedPart(Exception):
    """Why a part of a run directory cannot be used (internal to this module)."""


def _part_name(index: int, suffix: str) -> str:
    """File name of mission ``index``: under ``RUN/parts``, ``.parquet`` its rows, ``.json``
    its mission and ``.sha256`` the checksums of both."""
    return f"mission_{index:05d}{suffix}"


def trajectory_name(index: int, setting: str, key: str) -> str:
    """File name under ``RUN/trajectories`` of mission ``index`` behind filter ``key`` in
    ``setting``."""
    return _part_name(index, f"_{setting}_{key}.nc")


def _completed(parts: Path) -> set[int]:
    """Indices of the missions whose part is written in the folder ``parts`` (unverified)."""
    if not parts.exists():
        return set()
    return {int(m.group(1)) for p in parts.iterdir() if (m := _PART.fullmatch(p.name))}


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _atomic_write(
    path: Path,
    write: Callable[[Path], None],
    *,
    before_replace: Callable[[str], None] | None = None,
    exclusive: bool = False,
) -> str:
    """Write ``path`` through ``write(tmp)`` to a temporary sibling, fsync, then move it in.

    Parameters
    ----------
    path : Path
        The file to write.
    write : callable
        Writes the content to the temporary path it is given.
    before_replace : callable, optional
        Called with the SHA-256 of the bytes once they are on disk, before they appear at
        ``path`` (a part's checksums are written there).
    exclusive : bool
        Create ``path`` (``FileExistsError`` if it exists) instead of replacing it.

    Returns
    -------
    str
        SHA-256 (hex) of the bytes written.
    """
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        with tmp.open("rb") as fh:
            digest = hashlib.file_digest(fh, "sha256").hexdigest()
            os.fsync(fh.fileno())
        if before_replace is not None:
            before_replace(digest)
        if exclusive:
            _create_from(tmp, path)
        else:
            os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return digest


def _create_from(tmp: Path, path: Path) -> None:
    """Create ``path`` with the content of ``tmp``; ``FileExistsError`` if it exists.

    A hard link publishes the complete file at once; on a filesystem without hard links the
    file is created exclusively (``O_EXCL``) and then filled.
    """
    try:
        os.link(tmp, path)
    except FileExistsError:
        raise
    except OSError:  # no hard links here (EPERM, ENOTSUP, ...): exclusive creation instead
        with path.open("xb") as fh:
            fh.write(tmp.read_bytes())
            fh.flush()
            os.fsync(fh.fileno())


def _write_json(path: Path, data: Any, exclusive: bool = False) -> str:
    text = json.dumps(data, indent=1) + "\n"
    return _atomic_write(path, lambda tmp: tmp.write_text(text), exclusive=exclusive)


def _read_json(path: Path) -> Any:
    """The JSON in ``path``; :class:`StudyError` naming the file if it does not read back."""
    try:
        return json.loads(path.read_text())
    except FileNotFoundError as err:
        raise StudyError(f"{path}: missing; {_DAMAGED_HINT}") from err
    except json.JSONDecodeError as err:
        raise StudyError(f"{path}: invalid JSON ({err}); {_DAMAGED_HINT}") from err
    except (UnicodeDecodeError, OSError) as err:
        raise StudyError(f"{path}: unreadable ({err}); {_DAMAGED_HINT}") from err


def _json_normal(data: Any) -> Any:
    return json.loads(json.dumps(data))


def _check_writable(folder: Path) -> None:
    """:class:`StudyError` unless a file can be created in ``folder``."""
    try:
        fd, name = tempfile.mkstemp(prefix=".write-check.", suffix=".tmp", dir=folder)
    except OSError as err:
        raise StudyError(
            f"{folder}: not writable ({err.strerror}); a study stores every mission there: "
            "fix its permissions or choose another output directory"
        ) from err
    os.close(fd)
    os.unlink(name)


def _free_path(path: Path) -> Path:
    """``path``, or ``path.1``, ``path.2``, ... : the first that does not exist."""
    candidate, k = path, 0
    while candidate.exists():
        k += 1
        candidate = path.with_name(f"{path.name}.{k}")
    return candidate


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
        except UnicodeDecodeError as err:
            raise StudyError(f"{path}: unreadable ({err})") from err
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
    def missions(self) -> list[Mission | None]:
        """The missions by index (a sampled study stores them once it has finished; None
        where a mission's sampling failed, its rows carry the error)."""
        path = self.root / _MISSIONS
        if not path.is_file():
            raise StudyError(self._unfinished(_MISSIONS))
        data = _read_json(path)
        entries = data.get("missions") if isinstance(data, dict) else data
        if isinstance(entries, list) and None in entries:  # failed samplings (null)
            return [None if e is None else Mission.from_dict(e) for e in entries]
        return load_missions(path)

    @cached_property
    def results(self) -> pd.DataFrame:
        """The consolidated results: one row per mission x setting x filter (see
        :func:`normalise_results` for the columns)."""
        path = self.root / _RESULTS
        if not path.is_file():
            raise StudyError(self._unfinished(_RESULTS))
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
        self.parts = self.root / _PARTS
        self.trajectories = self.root / _TRAJECTORIES
        self.sampled = sampled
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
            _check_writable(store.root)
            store._claim(missions)
            folders = [store.parts] + ([store.trajectories] if spec.save_trajectories else [])
            for folder in folders:
                folder.mkdir(exist_ok=True)
                _check_writable(folder)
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
        path = self.root / _LOCK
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
        """:class:`StudyError` if ``root`` exists without a ``spec.json`` and holds anything but
        a lock, temporary files and a ``missions.json`` (what a study killed while creating
        its directory leaves).

        Unlocked, only files that are not a run directory's are refused: a study's work
        without its spec may be another study's that is creating the directory right now
        (its spec is written first, then its parts), which the lock then tells.
        """
        if not self.root.exists() or (self.root / _SPEC).exists():
            return
        if not self.root.is_dir():
            raise StudyError(f"{self.root}: not a directory; choose another output directory")
        entries = {p.name for p in self.root.iterdir() if not p.name.endswith(".tmp")}
        foreign = sorted(entries - _OWN_ENTRIES)
        if foreign:
            raise StudyError(
                f"{self.root} is not empty and not a run directory "
                f"(contains {foreign[:5]}); choose another output directory"
            )
        work = sorted(entries & _WORK_ENTRIES)
        if work and locked:
            raise StudyError(
                f"{self.root} holds a study's {work} but no {_SPEC} (another study's, or its "
                f"spec was lost); refusing to adopt them: restore {_SPEC} or choose another "
                "output directory"
            )

    def _claim(self, missions: Sequence[Mission] | None) -> None:
        """Check that the (locked) directory holds this study, or make it this study's."""
        spec_d = _json_normal(self.spec.to_dict())
        missions_d = None
        if missions is not None:
            missions_d = _json_normal({"missions": [m.to_dict() for m in missions]})
        spec_path, missions_path = self.root / _SPEC, self.root / _MISSIONS
        if spec_path.exists():
            old = _read_json(spec_path)
            if not isinstance(old, dict):
                raise StudyError(f"{spec_path}: not a study spec; {_DAMAGED_HINT}")
            if old != spec_d:
                keys = sorted(k for k in set(old) | set(spec_d) if old.get(k) != spec_d.get(k))
                raise StudyError(
                    f"{self.root} holds a different study (spec differs in {keys}); "
                    "rerun with the same spec or choose another output directory"
                )
            if missions_d is not None and _read_json(missions_path) != missions_d:
                raise StudyError(
                    f"{self.root} holds a study with different missions; "
                    "choose another output directory"
                )
            return
        self._refuse_foreign()
        if missions_d is not None:
            _write_json(missions_path, missions_d)
        try:  # written last and exclusively: it marks the directory as this study's
            _write_json(spec_path, spec_d, exclusive=True)
        except FileExistsError as err:
            raise StudyError(
                f"{self.root}: another study created {_SPEC} at the same time; "
                "choose another output directory"
            ) from err

    def part_path(self, index: int) -> Path:
        """The rows of mission ``index`` (written last: it marks the mission done)."""
        return self.parts / _part_name(index, ".parquet")

    def completed(self) -> set[int]:
        """Indices of the missions whose part is written (not verified: see :meth:`verified`)."""
        return _completed(self.parts)

    def verified(self, n_missions: int) -> set[int]:
        """Indices of the missions done, every part verified (:meth:`_read_part`).

        A part that fails, or one of a mission outside ``0..n_missions-1``, is moved to
        ``parts/damaged`` with a :class:`DamagedPartWarning`: its mission is not done.
        """
        good = set()
        for index in sorted(self.completed()):
            try:
                self._read_part(index, n_missions)
            except _DamagedPart as err:
                self._set_aside(index, str(err))
            else:
                good.add(index)
        return good

    def _read_part(self, index: int, n_missions: int) -> tuple[pd.DataFrame, dict | None]:
        """The verified rows of mission ``index`` and (sampled studies) its mission's dict.

        Verified: the checksum file lists the SHA-256 of the rows (and the mission), each
        file matches it, the rows decode, and their keys are exactly ``index`` x the spec's
        settings x its filter keys, once each.

        Raises
        ------
        _DamagedPart
            Why the part cannot be used.
        """
        if not 0 <= index < n_missions:
            raise _DamagedPart(f"mission {index} is not in the study's 0..{n_missions - 1}")
        names = [_part_name(index, ".parquet")]
        if self.sampled:
            names.append(_part_name(index, ".json"))
        expected = self._checksums(index)
        data: dict[str, bytes] = {}
        for name in names:
            if name not in expected:
                raise _DamagedPart(f"no checksum of {name}")
            try:
                data[name] = (self.parts / name).read_bytes()
            except OSError as err:
                raise _DamagedPart(f"{name}: {err.strerror}") from err
            if _sha256(data[name]) != expected[name]:
                raise _DamagedPart(f"{name} does not match its checksum")
        try:
            rows = pd.read_parquet(io.BytesIO(data[names[0]]))
            mission = json.loads(data[names[1]]) if self.sampled else None
        except (pa.ArrowException, OSError, ValueError) as err:
            raise _DamagedPart(f"unreadable ({err})") from err
        want = {(index, s, f.key) for s in self.spec.settings for f in self.spec.filters}
        if not set(KEY_COLUMNS) <= set(rows.columns):
            raise _DamagedPart(f"no key columns {list(KEY_COLUMNS)}")
        keys = list(zip(*(rows[c].tolist() for c in KEY_COLUMNS), strict=True))
        if len(keys) != len(want) or set(keys) != want:
            raise _DamagedPart(f"its rows are not mission {index} x the spec's settings x filters")
        return rows, mission

    def _checksums(self, index: int) -> dict[str, str]:
        """File name -> SHA-256 from the checksum file of mission ``index``."""
        path = self.parts / _part_name(index, ".sha256")
        try:
            lines = path.read_text().splitlines()
        except FileNotFoundError as err:
            raise _DamagedPart(f"no checksum file {path.name}") from err
        except (OSError, UnicodeDecodeError) as err:
            raise _DamagedPart(f"unreadable checksum file {path.name} ({err})") from err
        sums = {}
        for line in lines:
            match = _CHECKSUM_LINE.fullmatch(line)
            if match is None:
                raise _DamagedPart(f"malformed checksum file {path.name}")
            sums[match.group(2)] = match.group(1)
        return sums

    def _set_aside(self, index: int, reason: str) -> None:
        """Move the files of mission ``index``'s part to ``parts/damaged`` (the rows first:
        from then on the mission is not done) and warn."""
        damaged = self.parts / _DAMAGED
        damaged.mkdir(exist_ok=True)
        for suffix in (".parquet", ".json", ".sha256"):
            path = self.parts / _part_name(index, suffix)
            if path.exists():
                os.replace(path, _free_path(damaged / path.name))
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
        """Write mission ``index``'s trajectories and (sampled studies) the mission, then the
        checksums, then its rows (the part marks it done)."""
        digests: dict[str, str] = {}
        if self.sampled:  # mission None: its sampling failed (the rows say why), stored as null
            name = _part_name(index, ".json")
            sampled = None if mission is None else mission.to_dict()
            digests[name] = _write_json(self.parts / name, sampled)
        for name, traj in trajectories.items():
            _atomic_write(
                self.trajectories / name, lambda tmp, t=traj: t.to_netcdf(tmp, engine="netcdf4")
            )
        df = normalise_results(pd.DataFrame(list(rows)))
        part = self.part_path(index)

        def write_checksums(digest: str) -> None:
            text = "".join(f"{d}  {n}\n" for n, d in {part.name: digest, **digests}.items())
            _atomic_write(self.parts / _part_name(index, ".sha256"), lambda t: t.write_text(text))

        _atomic_write(part, lambda tmp: df.to_parquet(tmp, index=False),
                      before_replace=write_checksums)  # fmt: skip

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
                rows, mission = self._read_part(i, n_missions)
            except _DamagedPart as err:
                self._set_aside(i, str(err))
                raise StudyError(
                    f"{self.part_path(i)}: {err} (moved aside); rerun the study to compute "
                    f"mission {i} again"
                ) from err
            parts.append(rows)
            missions.append(mission)
        if self.sampled:
            _write_json(self.root / _MISSIONS, {"missions": missions})
        df = normalise_results(pd.concat(parts, ignore_index=True))
        _atomic_write(self.root / _RESULTS, lambda tmp: df.to_parquet(tmp, index=False))
        return df
