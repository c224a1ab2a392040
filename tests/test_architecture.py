"""The layout's rules, checked on the source: no import cycles, and each layer imports only below.

The import graph is read from the source with ``ast`` (nothing is imported): an edge
``a -> b`` for every ``import b`` / ``from b import x`` in module ``a`` (``from p import m``
with ``p.m`` a module gives ``a -> p.m``). A package's ``__init__`` importing its own
submodules is containment, not a cycle; the implicit import of parent packages and the
imports of a script's ``if __name__ == "__main__":`` block (run, never imported) are ignored.
"""

import ast
from pathlib import Path

import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("safeswarm", "analysis")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}


def _is_package(name: str, modules: dict[str, Path]) -> bool:
    return modules[name].name == "__init__.py"


def _is_main_block(node: ast.stmt) -> bool:
    """Whether ``node`` is ``if __name__ == "__main__": ...``."""
    test = node.test if isinstance(node, ast.If) else None
    return (
        isinstance(test, ast.Compare)
        and isinstance(test.left, ast.Name)
        and test.left.id == "__name__"
        and isinstance(test.comparators[0], ast.Constant)
        and test.comparators[0].value == "__main__"
    )


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The project modules that module ``name`` imports (at any depth of its code)."""
    out: set[str] = set()
    package = name if _is_package(name, modules) else name.rpartition(".")[0]
    tree = ast.parse(path.read_text())
    tree.body = [node for node in tree.body if not _is_main_block(node)]
    for node in ast.walk(tree):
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
#: The ``safeswarm`` command: its entry point and the modules of its commands.
CLI = tuple(sorted(m for m in GRAPH if m == "safeswarm.cli" or m.startswith("safeswarm.cli_")))


def test_the_graph_sees_the_imports():
    assert GRAPH.has_edge("safeswarm.sim", "safeswarm.filters.base")
    assert GRAPH.has_edge("safeswarm.experiment.mission_run", "safeswarm.filters")
    assert GRAPH.number_of_edges() > 100
    assert GRAPH.has_edge("safeswarm.cli", "safeswarm.cli_study")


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
        ("safeswarm.sim", ("safeswarm.experiment", "analysis")),
        # evaluation reads trajectories, not the loop or the filters
        ("safeswarm.trajectory", ("safeswarm.filters", "safeswarm.sim", "safeswarm.experiment")),
        (
            "safeswarm.metrics",
            ("safeswarm.experiment", "analysis", "safeswarm.filters", "safeswarm.sim"),
        ),
        ("safeswarm.metrics_paper_code", ("safeswarm.filters", "safeswarm.sim")),
        (
            "safeswarm.theory",
            ("safeswarm.experiment", "analysis", "safeswarm.filters", "safeswarm.sim"),
        ),
        ("safeswarm.plotting", ("safeswarm.experiment", "analysis", "safeswarm.filters")),
        ("safeswarm.animation", ("safeswarm.experiment", "analysis", "safeswarm.filters")),
        # the toolkit's exceptions sit below everything
        ("safeswarm.errors", ("safeswarm", "analysis")),
        ("safeswarm.faults", ("safeswarm.experiment", "analysis", "safeswarm.filters")),
        ("safeswarm.experiment", ("analysis", *CLI)),
        # the run directory's reader (and the part reading both sides share) never the writer
        ("safeswarm.experiment.rundir.run", ("safeswarm.experiment.rundir.store",)),
        ("safeswarm.experiment.rundir.replay", ("safeswarm.experiment.rundir.store",)),
        (
            "safeswarm.experiment.rundir.parts",
            ("safeswarm.experiment.rundir.store", "safeswarm.experiment.rundir.run"),
        ),
        # one result row reads the trajectory only: the metrics layer, not the study layer
        (
            "safeswarm.result_row",
            ("safeswarm.experiment", "analysis", "safeswarm.filters", "safeswarm.sim"),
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


def test_only_the_command_imports_the_modules_of_its_commands():
    """``safeswarm.cli_*`` are parts of ``safeswarm.cli``: nothing else imports them."""
    parts = [m for m in CLI if m != "safeswarm.cli"]
    bad = sorted((a, b) for a, b in GRAPH.edges if b in parts and a not in CLI)
    assert parts and not bad, f"outside the command: {bad}"
