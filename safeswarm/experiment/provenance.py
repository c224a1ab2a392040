"""Where a run directory's rows were computed: code, libraries and the CPU's code paths.

A study's rows are the same on any machine where the code paths that round differently are
the same (README, "Reproducible results"): numba's compiled instructions (``NUMBA_CPU_NAME``,
else the host CPU), OpenBLAS's kernels (``OPENBLAS_CORETYPE``, else chosen for the CPU) and
numpy's SIMD loops (``NPY_DISABLE_CPU_FEATURES``). :func:`collect_provenance` records them with
the versions of the code and libraries; the run directory keeps it in ``provenance.json``
(written when the study starts, checked when it resumes: :func:`provenance_differences`).
"""

from __future__ import annotations

import importlib.metadata
import os
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

from safeswarm.errors import ProvenanceWarning

__all__ = [
    "CODE_PATH_VARIABLES",
    "LIBRARIES",
    "ProvenanceWarning",
    "collect_provenance",
    "format_provenance",
    "provenance_differences",
]

#: The environment variables that choose a process's machine-dependent code paths.
CODE_PATH_VARIABLES = (
    "NUMBA_CPU_NAME",
    "NUMBA_CPU_FEATURES",
    "OPENBLAS_CORETYPE",
    "NPY_DISABLE_CPU_FEATURES",
    "GLIBC_TUNABLES",
)
#: The libraries whose versions are recorded (the ones that compute a row's numbers).
LIBRARIES = ("numpy", "scipy", "numba", "llvmlite", "osqp", "casadi", "xarray", "pandas")


def _version(name: str) -> str | None:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def _git_commit() -> str | None:
    """The commit of the safeswarm checkout this code was imported from.

    ``+dirty`` when the package's own files have uncommitted changes (the code that computes rows,
    not the studies' data beside it); None outside a git checkout or without git.
    """
    here = Path(__file__).resolve().parents[1]  # the package: safeswarm/
    try:
        head = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--show-toplevel", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
        )
        lines = head.stdout.split()
        # a checkout of safeswarm itself, not some repository an installed copy sits in
        if head.returncode != 0 or len(lines) != 2 or Path(lines[0]) / "safeswarm" != here:
            return None
        dirty = subprocess.run(
            ["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no", "--", "."],
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return lines[1] + ("+dirty" if dirty.stdout.strip() else "")


def _cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what :mod:`platform` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def _numba_cpu() -> str:
    """The CPU numba compiles for.

    ``NUMBA_CPU_NAME`` if set, else the host's LLVM name; and whether it vectorises maths with
    Intel's SVML (then the C library's bits are not kept).
    """
    import llvmlite.binding as llvm
    import numba

    # numba.config's settings are made at import: no stub names them
    cpu_name = numba.config.CPU_NAME  # type: ignore[attr-defined]
    svml = numba.config.USING_SVML  # type: ignore[attr-defined]
    target = cpu_name or f"host ({llvm.get_host_cpu_name()})"
    return target + (", SVML" if svml else "")


def _blas() -> list[str]:
    """The BLAS of numpy and of scipy (they may differ): library, version, kernels chosen.

    A BLAS another wheel vendors (in its own ``<package>.libs`` folder, e.g. the one of scs
    that importing cvxpy loads) computes no row, and whether it is loaded depends on what the
    process imported before: it is left out, so that a resume in a process that imported
    more does not read as another machine. A BLAS outside any wheel (a system library) counts.
    """
    import numpy  # noqa: F401  (loads numpy's BLAS)
    import scipy.linalg  # noqa: F401  (loads scipy's)
    import threadpoolctl

    found = {
        f"{i.get('internal_api')} {i.get('version')} ({i.get('architecture', 'unknown')})"
        for i in threadpoolctl.threadpool_info()
        if i.get("user_api") == "blas" and _numpy_or_scipy(str(i.get("filepath", "")))
    }
    return sorted(found)


def _numpy_or_scipy(path: str) -> bool:
    """Whether a loaded library is numpy's or scipy's: not in another wheel's ``*.libs``."""
    vendored = [part for part in Path(path).parts if part.endswith(".libs")]
    return not vendored or vendored[-1] in ("numpy.libs", "scipy.libs")


def _numpy_simd() -> list[str]:
    """The SIMD targets numpy dispatches to in this process.

    After ``NPY_DISABLE_CPU_FEATURES``.
    """
    try:  # numpy >= 2 (its stubs do not name numpy._core._multiarray_umath)
        from numpy._core import _multiarray_umath as umath  # type: ignore[attr-defined]
    except ImportError:  # numpy 1.26
        from numpy.core import _multiarray_umath as umath

    features = umath.__cpu_features__
    return [name for name in umath.__cpu_dispatch__ if features.get(name)]


def collect_provenance() -> dict[str, Any]:
    """The provenance of rows computed by this process.

    Returns
    -------
    dict
        ``safeswarm`` (version), ``commit`` (or None), ``python``, ``libc`` (the C library,
        whose maths numba's kernels call), ``libraries`` (name ->
        version), ``cpu`` (model), ``numba_cpu`` (the target numba compiles for, ", SVML"
        where numba vectorises maths with Intel's SVML), ``blas``
        (each BLAS with its kernels' core type), ``numpy_simd`` (numpy's SIMD targets in use)
        and ``environment`` (the variables that choose those code paths, where set).
    """
    return {
        "safeswarm": _version("safeswarm"),
        "commit": _git_commit(),
        "python": sys.version.split()[0],
        "libc": " ".join(platform.libc_ver()) or "unknown",
        "libraries": {name: _version(name) for name in LIBRARIES},
        "cpu": _cpu_model(),
        "numba_cpu": _numba_cpu(),
        "blas": _blas(),
        "numpy_simd": _numpy_simd(),
        "environment": {k: os.environ[k] for k in CODE_PATH_VARIABLES if k in os.environ},
    }


def provenance_differences(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """What differs between two provenances, one line per field (libraries one by one).

    Each line is ``"field: old -> new"``; empty when the rows would come from the same code and
    machine.
    """
    out = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if key == "libraries" and isinstance(a, dict) and isinstance(b, dict):
            out += [
                f"{name}: {a.get(name)} -> {b.get(name)}"
                for name in sorted(set(a) | set(b))
                if a.get(name) != b.get(name)
            ]
        elif key != "resumed_under" and a != b:
            out.append(f"{key}: {a} -> {b}")
    return out


def format_provenance(prov: dict[str, Any] | None) -> list[tuple[str, str]]:
    """(field, text) rows for a report.

    ``[("provenance", "unknown")]`` for a run directory written before provenance was recorded.
    """
    if prov is None:
        return [("provenance", "unknown (the run directory has no provenance.json)")]
    libs = ", ".join(f"{k} {v}" for k, v in (prov.get("libraries") or {}).items() if v)
    rows = [
        ("code", f"safeswarm {prov.get('safeswarm')}, commit {prov.get('commit') or 'unknown'}"),
        ("libraries", f"Python {prov.get('python')}, {prov.get('libc', 'libc unknown')}, {libs}"),
        ("CPU", str(prov.get("cpu"))),
        ("numba target", str(prov.get("numba_cpu"))),
        ("BLAS", "; ".join(prov.get("blas") or []) or "unknown"),
        ("numpy SIMD", ", ".join(prov.get("numpy_simd") or []) or "baseline only"),
    ]
    if prov.get("environment"):
        rows.append(("environment", ", ".join(f"{k}={v}" for k, v in prov["environment"].items())))
    for later in prov.get("resumed_under") or []:
        changed = "; ".join(provenance_differences(prov, later))
        rows.append(("resumed under", changed))
    return rows
