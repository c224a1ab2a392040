"""The documentation: its API reference covers the public names, its references are checked,
the README's example is the example file's, and the long description has no broken links."""

import importlib
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
SUBPACKAGES = ("safeswarm", "safeswarm.ocean", "safeswarm.hjr", "safeswarm.filters",
               "safeswarm.faults", "safeswarm.evaluation", "safeswarm.viz",
               "safeswarm.experiment")  # fmt: skip


def test_the_api_reference_lists_every_public_name():
    listed = set(re.findall(r"^   (\S+)$", (DOCS / "api.rst").read_text(), flags=re.M))
    missing = []
    for name in SUBPACKAGES:
        module = importlib.import_module(name)
        for public in module.__all__:
            if type(getattr(module, public)).__name__ != "module" and public not in listed:
                missing.append(f"{name}.{public}")
    assert not missing, f"docs/api.rst does not list {missing}"


def _sphinx(tmp_path: Path, page: str) -> subprocess.CompletedProcess:
    """Build a one-page project with the documentation's reference check, warnings as errors."""
    src = tmp_path / "src"
    src.mkdir(parents=True)
    (src / "conf.py").write_text(
        textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(DOCS)!r})
        from conf import NormBars, _undocumented_but_real
        extensions = ["myst_parser"]
        nitpicky = True
        def setup(app):
            app.connect("missing-reference", _undocumented_but_real)
            app.add_transform(NormBars)
    """)
    )
    (src / "index.md").write_text(page)
    return subprocess.run(
        [sys.executable, "-m", "sphinx", "-b", "html", "-W", "-q", str(src), str(tmp_path / "out")],
        capture_output=True, text=True, check=False,
    )  # fmt: skip


def test_a_page_naming_a_function_that_does_not_exist_fails_the_build(tmp_path):
    pytest.importorskip("sphinx")
    pytest.importorskip("myst_parser")
    real = "# Page\n\n{func}`safeswarm.filters.base.check_inputs` and {class}`~safeswarm.Mission`\n"
    assert _sphinx(tmp_path / "real", real).returncode == 0
    built = _sphinx(tmp_path / "fake", real + "and {func}`safeswarm.filters.no_such_function`\n")
    assert built.returncode != 0
    assert "safeswarm.filters.no_such_function" in built.stderr


def test_norm_bars_in_a_docstring_are_text_not_substitutions(tmp_path):
    pytest.importorskip("sphinx")
    pytest.importorskip("myst_parser")
    page = "# Page\n\n```{eval-rst}\nthe distance \\|q_i - q_j| and |q_ij|\n```\n"
    built = _sphinx(tmp_path / "bars", page)
    assert built.returncode == 0, built.stderr
    html = (tmp_path / "bars" / "out" / "index.html").read_text()
    assert "|q_ij|" in html


def test_the_command_line_page_holds_every_command(tmp_path):
    pytest.importorskip("docutils")
    sys.path.insert(0, str(DOCS))
    try:
        conf = importlib.import_module("conf")
    finally:
        sys.path.remove(str(DOCS))
    from safeswarm.cli import _COMMANDS

    conf.write_cli_page(tmp_path / "cli.md")
    page = (tmp_path / "cli.md").read_text()
    for name in _COMMANDS:
        assert f"## `safeswarm {name}`" in page and f"usage: safeswarm {name}" in page


def test_the_readme_example_is_the_example_file():
    """The README's layer is examples/custom_filter.py's class, which the gallery runs."""
    readme = (ROOT / "README.md").read_text()
    block = re.search(r"```python\n(.*?)```", readme, flags=re.S)[1]
    example = (ROOT / "examples" / "custom_filter.py").read_text()
    start = example.index("class CentroidPull")
    cls = example[start : example.index("\n\n\n", start)]
    assert cls in block


def test_relative_links_of_the_readme_exist_and_the_long_description_has_none():
    link = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")
    for target in link.findall((ROOT / "README.md").read_text()):
        if not target.startswith(("http://", "https://", "#")):
            assert (ROOT / target).exists(), target
    description = (DOCS / "description.md").read_text()
    relative = [t for t in link.findall(description) if not t.startswith(("http", "#"))]
    assert not relative
    import tomllib

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["readme"]["file"] == "docs/description.md"
