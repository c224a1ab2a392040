"""The layout's rules, checked on the source: no import cycles, and each layer imports only below.

The import graph is read from the source with ``ast`` (nothing is imported): an edge
``a -> b`` for every ``import b`` / ``from b import x`` in module ``a`` (``from p import m``
with ``p.m`` a module gives ``a -> p.m``). A package's ``__init__`` importing its own
submodules is containment, not a cycle; the implicit import of parent packages is ignored.
The imports of an ``if __name__ == "__main__":`` block count like any other: a module run as a
script still makes the import.
"""

import ast
from pathlib import Path

import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Package name -> its folder: ``analysis/`` is installed as ``safeswarm.analysis``.
PACKAGES = {"safeswarm": ROOT / "safeswarm", "safeswarm.analysis": ROOT / "analysis"}
ANALYSIS = "safeswarm.analysis"


def _module_name(package: str, folder: Path, path: Path) -> str:
    parts = [package, *path.relative_to(folder).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {
        _module_name(pkg, folder, p): p
        for pkg, folder in PACKAGES.items()
        for p in folder.rglob("*.py")
    }


def _is_package(name: str, modules: dict[str, Path]) -> bool:
    return modules[name].name == "__init__.py"


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The project modules that module ``name`` imports (at any depth of its code)."""
    out: set[str] = set()
    package = name if _is_package(name, modules) else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name in modules)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{anchor}.{base}" if base else anchor
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if sub in modules:
                    out.add(sub)
                elif base in modules:
                    out.add(base)
    return out


def import_graph() -> nx.DiGraph:
    modules = _modules()
    graph = nx.DiGraph()
    graph.add_nodes_from(modules)
    for name, path in modules.items():
        for target in _imports(name, path, modules):
            contained = _is_package(name, modules) and target.startswith(name + ".")
            if target != name and not contained:
                graph.add_edge(name, target)
    return graph


GRAPH = import_graph()
#: The ``safeswarm`` command: its package and ``python -m safeswarm``.
CLI = tuple(
    sorted(
        m
        for m in GRAPH
        if m in ("safeswarm.cli", "safeswarm.__main__") or m.startswith("safeswarm.cli.")
    )
)
#: The library: every module of ``safeswarm`` but the command.
LIBRARY = tuple(
    sorted(m for m in GRAPH if m not in CLI and m != ANALYSIS and not m.startswith(ANALYSIS + "."))
)


def test_the_graph_sees_the_imports():
    assert GRAPH.has_edge("safeswarm.sim", "safeswarm.filters.base")
    assert GRAPH.has_edge("safeswarm.experiment.mission_run", "safeswarm.filters")
    assert GRAPH.number_of_edges() > 100
    assert GRAPH.has_edge("safeswarm.cli.analyse", "safeswarm.analysis.report")
    assert GRAPH.has_edge("safeswarm.__main__", "safeswarm.cli")  # a __main__ module's imports


def test_no_module_imports_one_that_imports_it_back():
    cycles = [sorted(c) for c in nx.strongly_connected_components(GRAPH) if len(c) > 1]
    assert not cycles, f"import cycles: {cycles}"


def _reachable(source_prefix: str) -> set[tuple[str, str]]:
    """(module, imported module) for every module under ``source_prefix``, transitively."""
    pairs = set()
    for module in GRAPH:
        if module == source_prefix or module.startswith(source_prefix + "."):
            pairs.update((module, target) for target in nx.descendants(GRAPH, module))
    return pairs


@pytest.mark.parametrize(
    ("layer", "forbidden"),
    [
        # currents know no controllers, filters no simulator or planner, the planner no filter
        ("safeswarm.ocean", ("safeswarm.filters", "safeswarm.hjr", "safeswarm.sim")),
        ("safeswarm.filters", ("safeswarm.sim", "safeswarm.hjr", "safeswarm.policies")),
        ("safeswarm.hjr", ("safeswarm.filters", "safeswarm.sim")),
        # the library never imports the study layer or the analysis
        ("safeswarm.sim", ("safeswarm.experiment", ANALYSIS)),
        # evaluation reads trajectories, not the loop or the filters
        ("safeswarm.trajectory", ("safeswarm.filters", "safeswarm.sim", "safeswarm.experiment")),
        (
            "safeswarm.evaluation.metrics",
            ("safeswarm.experiment", ANALYSIS, "safeswarm.filters", "safeswarm.sim"),
        ),
        ("safeswarm.evaluation.paper_code", ("safeswarm.filters", "safeswarm.sim")),
        (
            "safeswarm.evaluation.theory",
            ("safeswarm.experiment", ANALYSIS, "safeswarm.filters", "safeswarm.sim"),
        ),
        (
            "safeswarm.evaluation",
            (
                "safeswarm.experiment",
                ANALYSIS,
                "safeswarm.filters",
                "safeswarm.sim",
                "safeswarm.viz",
            ),
        ),
        ("safeswarm.viz", ("safeswarm.experiment", ANALYSIS, "safeswarm.filters")),
        ("safeswarm.viz.animation", ("safeswarm.experiment", ANALYSIS, "safeswarm.filters")),
        # the toolkit's exceptions sit below everything
        ("safeswarm.errors", ("safeswarm", ANALYSIS)),
        ("safeswarm.faults", ("safeswarm.experiment", ANALYSIS, "safeswarm.filters")),
        # the argument checker of the filter registry and the study's worlds knows neither
        ("safeswarm._annotations", ("safeswarm.filters", "safeswarm.experiment")),
        ("safeswarm.experiment", (ANALYSIS, *CLI)),
        # the run directory's reader (and the part reading both sides share) never the writer
        ("safeswarm.experiment.rundir.run", ("safeswarm.experiment.rundir.store",)),
        ("safeswarm.experiment.rundir.replay", ("safeswarm.experiment.rundir.store",)),
        (
            "safeswarm.experiment.rundir.parts",
            ("safeswarm.experiment.rundir.store", "safeswarm.experiment.rundir.run"),
        ),
        # one result row reads the trajectory only: the metrics layer, not the study layer
        (
            "safeswarm.evaluation.row",
            ("safeswarm.experiment", ANALYSIS, "safeswarm.filters", "safeswarm.sim"),
        ),
        # reading sources knows no product: the readers build on it, not it on them
        ("safeswarm.ocean.sources", ("safeswarm.ocean.readers", "safeswarm.ocean.cf_currents")),
        ("safeswarm.ocean.source_checks", ("safeswarm.ocean.sources", "safeswarm.ocean.readers")),
    ],
)
def test_each_layer_imports_only_below_it(layer, forbidden):
    bad = sorted(
        (a, b)
        for a, b in _reachable(layer)
        if any(b == f or b.startswith(f + ".") for f in forbidden)
    )
    assert not bad, f"{layer} reaches {bad[:10]}"


def test_nothing_imports_the_command():
    """The command line parses arguments and calls the library: no module outside it imports
    any part of it (``__main__`` blocks included)."""
    bad = sorted((a, b) for a, b in GRAPH.edges if b in CLI and a not in CLI)
    assert len(CLI) > 3 and not bad, f"outside the command: {bad}"


def test_the_library_never_imports_the_analysis():
    """``analysis`` post-processes run directories with the library; the library (every module
    of ``safeswarm`` but the command) never imports it, even indirectly."""
    bad = sorted(
        (a, b)
        for a in LIBRARY
        for b in nx.descendants(GRAPH, a)
        if b == ANALYSIS or b.startswith(ANALYSIS + ".")
    )
    assert not bad, f"the library reaches the analysis: {bad[:10]}"


def test_only_the_command_parses_arguments():
    """``argparse`` is imported by the command's modules only."""
    users = sorted(
        name
        for name, path in _modules().items()
        if name not in CLI
        and any(
            isinstance(node, ast.Import | ast.ImportFrom)
            and "argparse"
            in ([a.name for a in node.names] if isinstance(node, ast.Import) else [node.module])
            for node in ast.walk(ast.parse(path.read_text()))
        )
    )
    assert not users, f"argparse outside the command: {users}"


def test_the_analysis_is_imported_by_its_installed_name():
    """``analysis/`` is the package ``safeswarm.analysis``: no module, test, example or
    benchmark imports a top-level ``analysis`` (which would load a second copy)."""
    bad = []
    for folder in ("safeswarm", "analysis", "tests", "examples", "benchmarks"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                names = (
                    [a.name for a in node.names]
                    if isinstance(node, ast.Import)
                    else [node.module or ""]
                    if isinstance(node, ast.ImportFrom) and node.level == 0
                    else []
                )
                bad += [
                    f"{path.relative_to(ROOT)}: {n}" for n in names if n.split(".")[0] == "analysis"
                ]
    assert not bad, bad


#: The most lines a module of the library may have (one idea per module).
MAX_LINES = 450


def test_no_module_is_longer_than_one_idea():
    long = {
        name: n
        for name, path in _modules().items()
        if (n := len(path.read_text().splitlines())) > MAX_LINES
    }
    assert not long, f"modules over {MAX_LINES} lines (split them by idea): {long}"


def test_importing_the_package_leaves_the_optional_heavy_libraries_unloaded():
    """CasADi, matplotlib, dask and cf_xarray load where they are used, not with the package.

    Each worker of a study imports the package; these four cost it about 34 MB of resident
    memory (the performance issue's memory target) and the command line its start-up time.
    """
    import subprocess
    import sys

    heavy = ("casadi", "matplotlib", "dask", "cf_xarray")
    code = (
        "import sys, safeswarm, safeswarm.experiment, safeswarm.filters; "
        f"print(sorted({{m.split('.')[0] for m in sys.modules}} & {set(heavy)!r}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_the_command_lines_help_loads_no_command_and_no_numerics():
    """``safeswarm --help`` imports no command's module, numpy or numba (it answers at once);
    ``import safeswarm`` loads its names on first use."""
    import subprocess
    import sys

    code = (
        "import sys, contextlib, io\n"
        "from safeswarm.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()) as out:\n"
        "    try:\n"
        "        main(['--help'])\n"
        "    except SystemExit:\n"
        "        pass\n"
        "assert 'compare' in out.getvalue() and 'analyse' in out.getvalue()\n"
        "loaded = {m for m in sys.modules if m.startswith(('safeswarm.cli.', 'numpy', 'numba',"
        " 'xarray', 'safeswarm.experiment'))}\n"
        "print(sorted(loaded - {'safeswarm.cli._args'}))\n"
        "import safeswarm\n"
        "print(safeswarm.simulate.__module__, safeswarm.ocean.__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.splitlines() == ["[]", "safeswarm.sim safeswarm.ocean"], out.stdout
