"""Reading the missions' parts of a run directory, each verified against its checksums.

Both sides of a run directory use it: the writer
(:class:`~safeswarm.experiment.rundir.store.RunStore`) to check parts before it resumes and
consolidates (and to move damaged ones aside), and the reader
(:class:`~safeswarm.experiment.rundir.run.Run`) to read the rows of a study still running,
without writing anything. The layout is :mod:`~safeswarm.experiment.rundir.layout`'s.
"""

from __future__ import annotations

import io
import json
import warnings
from pathlib import Path

import pandas as pd
import pyarrow as pa

from safeswarm._files import sha256
from safeswarm.errors import DamagedPartWarning, StudyError
from safeswarm.experiment.rundir.layout import CHECKSUM_LINE, PARTS, completed_parts, part_name
from safeswarm.experiment.rundir.results import normalise_results
from safeswarm.experiment.spec import StudySpec

__all__ = ["PartReader"]


class _DamagedPart(Exception):
    """Why a part of a run directory cannot be used.

    Internal to the run directory's modules: the writer moves such a part aside, the reader leaves
    it out.
    """


class PartReader:
    """The parts of run directory ``root`` holding ``spec``, read and verified.

    Parameters
    ----------
    root : path
        The run directory.
    spec : StudySpec
        The study it holds (the keys every part must have).
    sampled : bool
        Whether each part stores its sampled mission beside its rows.
    """

    def __init__(self, root: str | Path, spec: StudySpec, sampled: bool) -> None:
        self.root = Path(root)
        self.parts = self.root / PARTS
        self.spec = spec
        self.sampled = sampled

    def part_path(self, index: int) -> Path:
        """The rows of mission ``index`` (written last: it marks the mission done)."""
        return self.parts / part_name(index, ".parquet")

    def completed(self) -> set[int]:
        """Indices of the missions whose part is written (not verified: see :meth:`read`)."""
        return completed_parts(self.parts)

    def done_rows(self, n_missions: int) -> pd.DataFrame:
        """The verified rows of the missions done so far (a study running or stopped).

        Read only: unlike the writer's ``verified`` and ``consolidate``, nothing is moved or
        written. A part that fails verification (:meth:`read`) is left out with a
        :class:`DamagedPartWarning` naming it. Raises ``StudyError`` when no mission is done.
        """
        parts = []
        for index in sorted(i for i in self.completed() if 0 <= i < n_missions):
            try:
                parts.append(self.read(index, n_missions)[0])
            except _DamagedPart as err:
                warnings.warn(f"{self.part_path(index)}: {err}: left out", DamagedPartWarning,
                              stacklevel=2)  # fmt: skip
        if not parts:
            raise StudyError(f"{self.root}: no mission is done yet")
        return normalise_results(pd.concat(parts, ignore_index=True))

    def read(self, index: int, n_missions: int) -> tuple[pd.DataFrame, dict | None]:
        """The verified rows of mission ``index`` and (sampled studies) its mission's dict.

        Verified: the checksum file lists the SHA-256 of the rows (and the mission), each
        file matches it, the rows decode, and their keys are exactly ``index`` x the spec's
        settings (x its fault levels) x its filter keys, once each
        (:meth:`StudySpec.row_keys`).

        Raises
        ------
        _DamagedPart
            Why the part cannot be used.
        """
        if not 0 <= index < n_missions:
            raise _DamagedPart(f"mission {index} is not in the study's 0..{n_missions - 1}")
        names = [part_name(index, ".parquet")]
        if self.sampled:
            names.append(part_name(index, ".json"))
        expected = self._checksums(index)
        data: dict[str, bytes] = {}
        for name in names:
            if name not in expected:
                raise _DamagedPart(f"no checksum of {name}")
            try:
                data[name] = (self.parts / name).read_bytes()
            except OSError as err:
                raise _DamagedPart(f"{name}: {err.strerror}") from err
            if sha256(data[name]) != expected[name]:
                raise _DamagedPart(f"{name} does not match its checksum")
        try:
            rows = pd.read_parquet(io.BytesIO(data[names[0]]))
            mission = json.loads(data[names[1]]) if self.sampled else None
        except (pa.ArrowException, OSError, ValueError) as err:
            raise _DamagedPart(f"unreadable ({err})") from err
        want = set(self.spec.row_keys(index))
        columns = self.spec.key_columns
        if not set(columns) <= set(rows.columns):
            raise _DamagedPart(f"no key columns {list(columns)}")
        keys = list(zip(*(rows[c].tolist() for c in columns), strict=True))
        if len(keys) != len(want) or set(keys) != want:
            raise _DamagedPart(f"its rows are not mission {index} x the spec's settings x filters")
        return rows, mission

    def _checksums(self, index: int) -> dict[str, str]:
        """File name -> SHA-256 from the checksum file of mission ``index``."""
        path = self.parts / part_name(index, ".sha256")
        try:
            lines = path.read_text().splitlines()
        except FileNotFoundError as err:
            raise _DamagedPart(f"no checksum file {path.name}") from err
        except (OSError, UnicodeDecodeError) as err:
            raise _DamagedPart(f"unreadable checksum file {path.name} ({err})") from err
        sums = {}
        for line in lines:
            match = CHECKSUM_LINE.fullmatch(line)
            if match is None:
                raise _DamagedPart(f"malformed checksum file {path.name}")
            sums[match.group(2)] = match.group(1)
        return sums
