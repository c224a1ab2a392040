"""The files of a run directory: their names, and how they are written and read.

Every name of the layout is spelled here only; :mod:`~safeswarm.experiment.rundir.store` (the
writer, :class:`RunStore`), :mod:`~safeswarm.experiment.rundir.run` (the reader, :class:`Run`) and
:mod:`~safeswarm.experiment.rundir.parts` (the verified reading of the missions' parts that both
use; the reader never imports the writer) share them.

Layout::

    RUN/.lock                          locked by the study writing RUN; holds its pid
    RUN/spec.json                      the StudySpec (identity of the study)
    RUN/provenance.json                the code, libraries and CPU code paths that computed
                                       the rows (:mod:`~safeswarm.experiment.provenance`);
                                       ``resumed_under`` lists any other that resumed it
    RUN/missions.json                  the missions: {"missions": [Mission.to_dict(), ...]}
                                       (a sampled study writes it when it consolidates)
    RUN/parts/mission_00012.json       mission 12 as sampled by its task (sampled studies)
    RUN/parts/mission_00012.sha256     SHA-256 of mission 12's part files (sha256sum format)
    RUN/parts/mission_00012.parquet    the rows of mission 12 (one per setting x filter)
    RUN/parts/damaged/                 parts that failed verification, moved aside
    RUN/trajectories/mission_00012_fc-hc_lisic.nc   (optional)
    RUN/results.parquet                all parts, consolidated once every mission is done

Files are written to a temporary sibling, fsynced and moved into place
(:func:`safeswarm._files.atomic_write`), so that a study killed at any instant leaves complete
files or none.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from pathlib import Path
from typing import Any

from safeswarm._files import atomic_write
from safeswarm.errors import StudyError
from safeswarm.missions import Mission
from safeswarm.missions import load_missions as read_missions

__all__ = [
    "CHECKSUM_LINE",
    "DAMAGED",
    "DAMAGED_HINT",
    "LOCK",
    "MISSIONS",
    "OWN_ENTRIES",
    "PARTS",
    "PART_FILE",
    "PROVENANCE",
    "RESULTS",
    "SPEC",
    "TRAJECTORIES",
    "WORK_ENTRIES",
    "check_writable",
    "completed_parts",
    "free_path",
    "json_normal",
    "load_missions",
    "part_name",
    "read_json",
    "trajectory_name",
    "write_json",
]

LOCK = ".lock"
SPEC = "spec.json"
PROVENANCE = "provenance.json"
MISSIONS = "missions.json"
RESULTS = "results.parquet"
PARTS = "parts"
DAMAGED = "damaged"
TRAJECTORIES = "trajectories"
OWN_ENTRIES = {LOCK, SPEC, PROVENANCE, MISSIONS, PARTS, TRAJECTORIES, RESULTS}
#: Entries that hold a study's work: without a spec.json they are somebody else's.
WORK_ENTRIES = {PARTS, TRAJECTORIES, RESULTS}
PART_FILE = re.compile(r"mission_(\d{5,})\.parquet")
CHECKSUM_LINE = re.compile(r"([0-9a-f]{64})  (\S+)")
DAMAGED_HINT = "the run directory is damaged: restore the file or choose another output directory"


def part_name(index: int, suffix: str) -> str:
    """File name of mission ``index``.

    Under ``RUN/parts``, ``.parquet`` its rows, ``.json`` its mission and ``.sha256`` the checksums
    of both.
    """
    return f"mission_{index:05d}{suffix}"


def trajectory_name(index: int, setting: str, key: str) -> str:
    """File name under ``RUN/trajectories`` of a mission behind a filter in a setting.

    Mission ``index``, filter ``key``, setting ``setting``.
    """
    return part_name(index, f"_{setting}_{key}.nc")


def completed_parts(parts: Path) -> set[int]:
    """Indices of the missions whose part is written in the folder ``parts`` (unverified)."""
    if not parts.exists():
        return set()
    return {int(m.group(1)) for p in parts.iterdir() if (m := PART_FILE.fullmatch(p.name))}


def write_json(path: Path, data: Any, exclusive: bool = False) -> str:
    """Write ``data`` as indented JSON through a temporary sibling; its checksum."""
    text = json.dumps(data, indent=1) + "\n"

    def write(tmp: Path) -> None:
        tmp.write_text(text)

    return atomic_write(path, write, exclusive=exclusive)


def read_json(path: Path) -> Any:
    """The JSON in ``path``; :class:`StudyError` naming the file if it does not read back."""
    try:
        return json.loads(path.read_text())
    except FileNotFoundError as err:
        raise StudyError(f"{path}: missing; {DAMAGED_HINT}") from err
    except json.JSONDecodeError as err:
        raise StudyError(f"{path}: invalid JSON ({err}); {DAMAGED_HINT}") from err
    except (UnicodeDecodeError, OSError) as err:
        raise StudyError(f"{path}: unreadable ({err}); {DAMAGED_HINT}") from err


def json_normal(data: Any) -> Any:
    """``data`` as it reads back from JSON (tuples as lists, keys as strings)."""
    return json.loads(json.dumps(data))


def check_writable(folder: Path) -> None:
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


def free_path(path: Path) -> Path:
    """``path``, or ``path.1``, ``path.2``, ... : the first that does not exist."""
    candidate, k = path, 0
    while candidate.exists():
        k += 1
        candidate = path.with_name(f"{path.name}.{k}")
    return candidate


def load_missions(path: str | Path) -> list[Mission]:
    """:func:`safeswarm.missions.load_missions`, its errors as :class:`StudyError`."""
    try:
        return read_missions(path)
    except ValueError as err:
        raise StudyError(str(err)) from err
