"""How far the regression study's rows move when the machine changes: one row table per CPU.

The rows of ``tests/regression_study.py`` (every filter, both settings) are computed in fresh
interpreters, each with an empty numba cache, under the settings that choose the machine-
dependent code paths of a process:

- ``NUMBA_CPU_NAME=generic``: numba compiles for a generic x86-64 instead of this CPU;
- ``OPENBLAS_CORETYPE``: OpenBLAS's kernels of another CPU (``Haswell`` is an AVX2 machine,
  ``Sandybridge`` one with AVX only, ``SkylakeX`` an AVX-512 one);
- ``NPY_DISABLE_CPU_FEATURES``: numpy's loops without AVX-512 (its exp, log, arctan2, power
  and einsum have AVX-512 versions whose last bits differ), as on a CPU without AVX-512;
- ``GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA``: the C library's exp, log, sin, cos and pow
  without FMA. Every x86-64 CPU of the last ten years has FMA, so this is not another
  machine of this kind: it stands for a C library whose last bits differ (another glibc
  version), to measure how far last-bit differences in the maths grow along a study.

Each table is compared with the first (this machine as it is) by
:func:`safeswarm.analysis.reproducibility.row_differences`: identical, or per column the largest
relative change of a float column and the number of rows that differ. ``--save`` writes the
report as JSON (``benchmarks/results/``).

    python benchmarks/bench_reproducibility.py [--world double-gyre|gulf] [--variants ...]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

from safeswarm.analysis.reproducibility import row_differences
from safeswarm.experiment.provenance import collect_provenance

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from regression_study import rows_in_subprocess

#: The machines emulated, by name: the environment that selects their code paths.
VARIANTS: dict[str, dict[str, str]] = {
    "host": {},
    "numba-generic": {"NUMBA_CPU_NAME": "generic"},
    "openblas-haswell": {"OPENBLAS_CORETYPE": "Haswell"},
    "openblas-sandybridge": {"OPENBLAS_CORETYPE": "Sandybridge"},
    "openblas-skylakex": {"OPENBLAS_CORETYPE": "SkylakeX"},
    "numpy-no-avx512": {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"},
    "libm-no-fma": {"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA"},
    "all-generic": {
        "NUMBA_CPU_NAME": "generic",
        "OPENBLAS_CORETYPE": "Sandybridge",
        "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    },
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--world", choices=("double-gyre", "gulf"), default="double-gyre")
    parser.add_argument("--variants", nargs="+", choices=sorted(VARIANTS), default=list(VARIANTS))
    parser.add_argument("--save", type=Path, metavar="JSON", help="write the report as JSON")
    args = parser.parse_args(argv)
    names = ["host"] + [v for v in args.variants if v != "host"]
    tables, seconds = {}, {}
    for name in names:
        start = time.perf_counter()
        with tempfile.TemporaryDirectory() as cache:
            tables[name] = rows_in_subprocess(args.world, VARIANTS[name], Path(cache))
        seconds[name] = round(time.perf_counter() - start, 1)
        print(f"{name}: {len(tables[name])} rows in {seconds[name]} s", flush=True)
    report = {
        "world": args.world,
        "cpu": collect_provenance()["cpu"],
        "rows": len(tables["host"]),
        "variants": {name: VARIANTS[name] for name in names},
        "seconds": seconds,
        "changes": {},
    }
    print(f"\nchanges against host ({report['cpu']}), world {args.world}")
    for name in names[1:]:
        diff = row_differences(tables["host"], tables[name])
        changes = {
            r.column: r.max_rel_change if not math.isnan(r.max_rel_change) else r.rows_differ
            for r in diff.itertuples()
        }
        report["changes"][name] = changes
        if not changes:
            print(f"  {name}: all {len(tables[name])} rows bit-identical")
            continue
        print(f"  {name}: {len(changes)} columns differ")
        for col, value in sorted(changes.items(), key=lambda kv: -float(kv[1])):
            kind = "max rel" if isinstance(value, float) else "rows"
            print(f"    {col:<40s} {kind} {value:.3g}")
    if args.save:
        args.save.parent.mkdir(parents=True, exist_ok=True)
        args.save.write_text(json.dumps(report, indent=1) + "\n")
        print(f"wrote {args.save}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
