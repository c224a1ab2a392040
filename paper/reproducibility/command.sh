#!/usr/bin/env bash
# The first 100 missions of paper/study.toml on this CPU and as another CPU computes them
# (issue 27, item 5); run from the repository root. Each study takes about 8 minutes on one
# core of the development machine; README.md here is the comparison.
set -euo pipefail
safeswarm compare --spec paper/study.toml --n-missions 100 --out paper/reproducibility/host \
  --workers 1
NUMBA_CACHE_DIR="$(mktemp -d)" NUMBA_CPU_NAME=generic OPENBLAS_CORETYPE=Sandybridge \
  NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR" \
  safeswarm compare --spec paper/study.toml --n-missions 100 \
  --out paper/reproducibility/other-cpu --workers 1
python - <<'PY'
from pathlib import Path

from safeswarm.analysis.reproducibility import reproducibility_report
from safeswarm.experiment import Run

root = Path("paper/reproducibility")
text = reproducibility_report(Run.open(root / "host"), Run.open(root / "other-cpu"))
(root / "README.md").write_text(text + "\n")
PY
