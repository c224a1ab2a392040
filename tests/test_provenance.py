"""Every run directory says where its rows were computed (``provenance.json``), a resume under
another provenance warns once naming what differs, and directories without one keep working."""

import json
import os
import re
import subprocess
import sys
import warnings

import pytest

from safeswarm.analysis.report import write_report
from safeswarm.experiment import FilterSpec, PlannerSpec, Run, StudySpec, WorldSpec, run_study
from safeswarm.experiment.provenance import (
    ProvenanceWarning,
    collect_provenance,
    format_provenance,
    provenance_differences,
)
from safeswarm.experiment.rundir import store as store_module

PLANNER = PlannerSpec(dx=10_000.0, scheme="eno2")


def tiny_spec(n_missions: int = 1) -> StudySpec:
    return StudySpec(
        world=WorldSpec("double-gyre"),
        n_missions=n_missions,
        n_agents=4,
        hours=1.0,
        settings=("hc-hc",),
        filters=(FilterSpec("passthrough"),),
        planner=PLANNER,
    )


def test_the_provenance_names_the_code_the_libraries_and_the_cpu_code_paths():
    prov = collect_provenance()
    import numba
    import numpy

    assert prov["libraries"]["numpy"] == numpy.__version__
    assert prov["libraries"]["numba"] == numba.__version__
    assert set(prov["libraries"]) >= {"scipy", "osqp", "casadi", "xarray"}
    assert prov["python"] == sys.version.split()[0]
    assert prov["cpu"] and prov["numba_cpu"]
    assert any(b.startswith("openblas") and "(" in b for b in prov["blas"])
    assert json.loads(json.dumps(prov)) == prov
    # in a git checkout (the tests' own case) the commit, marked when the package is edited
    assert prov["commit"] is None or re.fullmatch(r"[0-9a-f]{40}(\+dirty)?", prov["commit"])


def test_the_environment_that_chooses_the_code_paths_is_recorded():
    """Under another numba target, OpenBLAS core type and numpy SIMD level (a fresh
    interpreter: all three are read at import), the provenance says so."""
    code = "import json; from safeswarm.experiment.provenance import collect_provenance as c; "
    code += "print(json.dumps(c()))"
    env = {
        **os.environ,
        "NUMBA_CPU_NAME": "generic",
        "OPENBLAS_CORETYPE": "Sandybridge",
        "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    }
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    prov = json.loads(out.stdout)
    assert prov["numba_cpu"] == "generic"
    assert all("(Sandybridge)" in b for b in prov["blas"]), prov["blas"]
    assert "X86_V4" not in prov["numpy_simd"]
    assert prov["environment"]["NUMBA_CPU_NAME"] == "generic"
    here = collect_provenance()  # this process: the fields differ where its settings do
    changed = {line.split(":")[0] for line in provenance_differences(here, prov)}
    if here["numba_cpu"] != "generic":
        assert "numba_cpu" in changed
    if here["environment"] != prov["environment"]:
        assert "environment" in changed


def test_differences_name_each_library_and_ignore_the_resume_list():
    a = {"cpu": "X", "libraries": {"numpy": "2.0", "scipy": "1.1"}, "resumed_under": []}
    b = {"cpu": "Y", "libraries": {"numpy": "2.1", "scipy": "1.1"}, "resumed_under": [a]}
    assert provenance_differences(a, b) == ["cpu: X -> Y", "numpy: 2.0 -> 2.1"]
    assert provenance_differences(a, dict(a)) == []


def test_a_new_run_directory_records_its_provenance(tmp_path):
    run_study(tiny_spec(), tmp_path / "run", progress=False)
    recorded = json.loads((tmp_path / "run" / "provenance.json").read_text())
    assert provenance_differences(recorded, collect_provenance()) == []
    assert Run.open(tmp_path / "run").provenance == recorded


def test_a_resume_under_another_provenance_warns_once_and_is_recorded(tmp_path, monkeypatch):
    out = tmp_path / "run"
    run_study(tiny_spec(1), out, progress=False)
    with warnings.catch_warnings():  # the same machine: silent
        warnings.simplefilter("error", ProvenanceWarning)
        run_study(tiny_spec(1), out, progress=False)
    other = {**collect_provenance(), "cpu": "Another CPU", "numba_cpu": "another-target"}
    monkeypatch.setattr(store_module, "collect_provenance", lambda: other)
    with pytest.warns(ProvenanceWarning) as caught:
        run_study(tiny_spec(1), out, progress=False)
    mine = [w for w in caught if issubclass(w.category, ProvenanceWarning)]
    assert len(mine) == 1
    message = str(mine[0].message)
    assert "cpu: " in message and "-> Another CPU" in message and "numba_cpu" in message
    with pytest.warns(ProvenanceWarning):  # recorded once, however often it resumes
        run_study(tiny_spec(1), out, progress=False)
    recorded = json.loads((out / "provenance.json").read_text())
    assert [r["cpu"] for r in recorded["resumed_under"]] == ["Another CPU"]
    rows = dict(format_provenance(recorded))
    assert "Another CPU" in rows["resumed under"]


def test_a_run_directory_without_provenance_keeps_working(tmp_path):
    out = tmp_path / "run"
    run_study(tiny_spec(1), out, progress=False)
    (out / "provenance.json").unlink()
    run = Run.open(out)
    assert run.provenance is None
    with warnings.catch_warnings():
        warnings.simplefilter("error", ProvenanceWarning)
        run_study(tiny_spec(1), out, progress=False)  # resumes; its provenance stays unknown
    assert not (out / "provenance.json").exists()
    assert format_provenance(None) == [
        ("provenance", "unknown (the run directory has no provenance.json)")
    ]


def test_the_report_shows_the_provenance(tmp_path):
    out = tmp_path / "run"
    filters = tuple(FilterSpec(n) for n in ("passthrough", "reactive", "lisic"))
    spec = StudySpec(world=WorldSpec("double-gyre"), n_missions=2, n_agents=4, hours=6.0,
                     filters=filters, planner=PLANNER)  # fmt: skip
    run_study(spec, out, progress=False)
    text = write_report(out, tmp_path / "rep", None).read_text()
    prov = Run.open(out).provenance
    assert "Where the rows were computed (`provenance.json`)" in text
    assert f"| numba target | {prov['numba_cpu']} |" in text
    assert f"| CPU | {prov['cpu']} |" in text
    (out / "provenance.json").unlink()
    text = write_report(out, tmp_path / "rep2", None).read_text()
    assert "| provenance | unknown (the run directory has no provenance.json) |" in text


def test_a_blas_another_wheel_vendors_is_not_numpy_or_scipy_s(monkeypatch):
    """cvxpy's import loads scs's own OpenBLAS: it computes no row and must not make a resume
    in a process that imported cvxpy read as another machine; a system BLAS counts."""
    import threadpoolctl

    from safeswarm.experiment import provenance

    site = "/venv/lib/python3.11/site-packages"
    libs = [
        ("0.3.31", f"{site}/numpy.libs/libscipy_openblas64_-a.so"),
        ("0.3.30", f"{site}/scipy.libs/libscipy_openblas-b.so"),
        ("0.3.15", f"{site}/scs.libs/libopenblas-r0-c.3.15.so"),
        ("0.3.21", "/usr/lib/x86_64-linux-gnu/libopenblas.so.0"),
    ]
    info = [{"user_api": "blas", "internal_api": "openblas", "version": v, "filepath": p,
             "architecture": "Haswell"} for v, p in libs]  # fmt: skip
    monkeypatch.setattr(threadpoolctl, "threadpool_info", lambda: info)
    assert provenance._blas() == [
        "openblas 0.3.21 (Haswell)", "openblas 0.3.30 (Haswell)", "openblas 0.3.31 (Haswell)",
    ]  # fmt: skip
