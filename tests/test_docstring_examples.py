"""The docstring examples of the main public entry points run, and each one has them.

Every entry point of :data:`ENTRY_POINTS` has a numpy-style ``Examples`` section with
``>>>`` lines, and every doctest of the listed modules runs and prints what its docstring
says (a failure shows doctest's own report). Every filter registered in
:data:`safeswarm.filters.FILTERS` must be listed.

Why a test file rather than ``--doctest-modules`` in pyproject's ``addopts``: that option
imports every module under the collected paths (the cvxpy prototype, the Copernicus
fetcher, the figure modules: optional dependencies, slow imports) and runs whatever ``>>>``
lines any docstring holds, while this file runs the examples of an exact list of modules,
fails when a listed entry point loses its ``Examples`` section, and is collected by a plain
``python -m pytest`` (what ``.ci/run`` runs) from ``testpaths = ["tests"]`` unchanged.
"""

import doctest
import importlib
import inspect
import io
import re

import pytest

from safeswarm.filters import FILTERS

#: The entry points whose docstrings show an example that runs: module -> qualified names.
ENTRY_POINTS: dict[str, tuple[str, ...]] = {
    "safeswarm.sim": ("simulate",),
    "safeswarm.filters.base": ("Passthrough",),
    "safeswarm.filters.lisic": ("LISIC",),
    "safeswarm.filters.reactive": ("ReactiveConnectivity",),
    "safeswarm.filters.cbf": ("CBFQP",),
    "safeswarm.filters.dcbf": ("DecentralisedCBF",),
    "safeswarm.filters.mpc": ("MPCFilter",),
    "safeswarm.filters.gated": ("ForecastGated",),
    "safeswarm.filters.contract": ("check_filter_contract",),
    "safeswarm.hjr.solver": ("solve",),
    "safeswarm.evaluation.metrics": ("evaluate",),
    "safeswarm.experiment.study": ("run_study",),
    "safeswarm.experiment.rundir.run": ("Run.open",),
}

LISTED = [(module, name) for module, names in ENTRY_POINTS.items() for name in names]

#: A numpy-style section header: the title, then a line of dashes as long.
EXAMPLES_HEADER = re.compile(r"^Examples\n-{8}$", re.MULTILINE)


def entry_point(module: str, qualname: str) -> object:
    obj: object = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


@pytest.mark.parametrize(("module", "qualname"), LISTED)
def test_entry_point_has_examples(module, qualname):
    doc = inspect.getdoc(entry_point(module, qualname)) or ""
    found = EXAMPLES_HEADER.search(doc)
    assert found, f"{module}.{qualname}: its docstring has no 'Examples' section"
    assert ">>>" in doc[found.end() :], f"{module}.{qualname}: its Examples show no '>>>' line"


def test_every_registered_filter_is_listed():
    listed = set(LISTED)
    missing = [
        f"{name} ({cls.__module__}.{cls.__qualname__})"
        for name, cls in FILTERS.items()
        if (cls.__module__, cls.__qualname__) not in listed
    ]
    assert not missing, f"registered filters without a docstring example here: {missing}"


@pytest.mark.parametrize("module", sorted(ENTRY_POINTS))
def test_docstring_examples_run(module):
    tests = doctest.DocTestFinder(exclude_empty=True).find(importlib.import_module(module))
    names = {test.name for test in tests}
    absent = [q for q in ENTRY_POINTS[module] if f"{module}.{q}" not in names]
    assert not absent, f"{module}: doctest finds no examples in {absent}"
    runner = doctest.DocTestRunner(verbose=False)
    report = io.StringIO()
    for test in sorted(tests, key=lambda t: t.name):
        runner.run(test, out=report.write)
    failed, attempted = runner.summarize(verbose=False)
    assert attempted > 0
    assert failed == 0, f"{module}: {failed} of {attempted} examples failed\n{report.getvalue()}"
