"""Files written whole or not at all, and their checksums (the run store and the raster cache).

:func:`atomic_write` writes to a temporary sibling, fsyncs it and moves it into place with
``os.replace`` (or creates it exclusively), so that a process killed at any instant leaves
the complete file or none, and concurrent writers never see each other's halves.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

__all__ = ["atomic_write", "save_npy", "sha256"]


def save_npy(path: Path, array: np.ndarray) -> None:
    """``array`` as .npy at ``path``, no pickles (through a file object: np.save adds a suffix)."""
    with path.open("wb") as fh:
        np.save(fh, array, allow_pickle=False)


def sha256(data: bytes) -> str:
    """SHA-256 of ``data`` as 64 hex digits."""
    return hashlib.sha256(data).hexdigest()


def atomic_write(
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
