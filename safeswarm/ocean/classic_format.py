"""Where the data of each variable of a classic-format NetCDF file end, read from its header.

The netCDF library reads a truncated classic-format file (CDF-1 "classic", CDF-2 "64-bit
offset", CDF-5 "64-bit data") without an error: the bytes past the end of the file come back
as zeros, which decode as calm water. HDF5-based NetCDF-4 files do not need this (the HDF5
library refuses them). This module parses just enough of the header (the format
specification, NetCDF Users Guide, "The NetCDF Classic Format") to say how long the file must
be for each variable:

- a fixed-size variable of ``n`` values of ``s`` bytes starting at ``begin`` ends at
  ``begin + n s``;
- a record variable (first dimension unlimited) with ``m`` values of ``s`` bytes per record
  ends at ``begin + (numrecs - 1) recsize + m s``, where ``recsize`` is the sum of every
  record variable's per-record size, each padded to 4 bytes (no padding when there is only
  one record variable).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from safeswarm.errors import ClassicHeaderError

__all__ = ["CLASSIC_MAGIC", "ClassicHeaderError", "variable_ends"]

#: First four bytes of the three classic formats (CDF-1, CDF-2, CDF-5).
CLASSIC_MAGIC = (b"CDF\x01", b"CDF\x02", b"CDF\x05")

#: Bytes per value of each external type (NC_BYTE .. NC_UINT64).
_TYPE_SIZE = {1: 1, 2: 1, 3: 2, 4: 4, 5: 4, 6: 8, 7: 1, 8: 2, 9: 4, 10: 8, 11: 8}
_STREAMING = (2**32 - 1, 2**64 - 1)  # numrecs of a file still being written


@dataclass(frozen=True)
class _Header:
    """The field widths of one format version: 4 or 8 bytes."""

    fp: BinaryIO
    size: str  # struct code of NON_NEG (counts, lengths, dim ids)
    offset: str  # struct code of OFFSET (begin)

    def read(self, code: str) -> int:
        width = struct.calcsize(code)
        raw = self.fp.read(width)
        if len(raw) < width:
            raise ClassicHeaderError("the header ends before its variable list is complete")
        return int(struct.unpack(code, raw)[0])

    def count(self) -> int:
        return self.read(self.size)

    def skip_padded(self, n_bytes: int) -> None:
        self.fp.seek(4 * math.ceil(n_bytes / 4), 1)

    def name(self) -> str:
        n = self.count()
        raw = self.fp.read(4 * math.ceil(n / 4))
        return raw[:n].decode("utf-8", errors="replace")

    def skip_attributes(self) -> None:
        self.read(">I")  # NC_ATTRIBUTE or ABSENT
        for _ in range(self.count()):
            self.name()
            kind = self.read(">I")
            self.skip_padded(self.count() * _type_size(kind))


def _type_size(kind: int) -> int:
    if kind not in _TYPE_SIZE:
        raise ClassicHeaderError(f"unknown external type code {kind}")
    return _TYPE_SIZE[kind]


def variable_ends(path: Path) -> dict[str, int] | None:
    """Byte offset just past each variable's data, or None if ``path`` is not classic format.

    Parameters
    ----------
    path
        A local file.

    Returns
    -------
    dict or None
        ``{variable name: end offset}``; the file is complete for a variable when its size
        is at least that offset. Record variables of a file whose record count is
        "streaming" (still being written) are left out.

    Raises
    ------
    ClassicHeaderError
        If the header ends early or names an unknown type.
    """
    with path.open("rb") as fp:
        magic = fp.read(4)
        if magic not in CLASSIC_MAGIC:
            return None
        cdf5 = magic == CLASSIC_MAGIC[2]
        h = _Header(fp, ">Q" if cdf5 else ">I", ">I" if magic == CLASSIC_MAGIC[0] else ">Q")
        numrecs = h.count()
        h.read(">I")  # NC_DIMENSION or ABSENT
        lengths = []
        for _ in range(h.count()):
            h.name()
            lengths.append(h.count())  # 0 marks the unlimited (record) dimension
        h.skip_attributes()  # global attributes
        h.read(">I")  # NC_VARIABLE or ABSENT
        variables = []
        for _ in range(h.count()):
            name = h.name()
            dims = [h.count() for _ in range(h.count())]
            h.skip_attributes()
            kind = h.read(">I")
            h.count()  # vsize: redundant, and clipped for variables over 4 GiB
            begin = h.read(h.offset)
            record = bool(dims) and lengths[dims[0]] == 0
            shape = [lengths[d] for d in dims[1:]] if record else [lengths[d] for d in dims]
            variables.append((name, record, begin, math.prod(shape) * _type_size(kind)))
    n_record = sum(record for _, record, _, _ in variables)
    pad = (lambda n: n) if n_record == 1 else (lambda n: 4 * math.ceil(n / 4))
    recsize = sum(pad(size) for _, record, _, size in variables if record)
    ends = {}
    for name, record, begin, size in variables:
        if not record:
            ends[name] = begin + size
        elif numrecs not in _STREAMING:
            ends[name] = begin + max(numrecs - 1, 0) * recsize + size if numrecs else begin
    return ends
