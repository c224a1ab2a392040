"""The distribution installs every package of the tree, and only names of this project."""

import tomllib
from pathlib import Path

import safeswarm
import safeswarm.analysis

ROOT = Path(__file__).resolve().parents[1]
CONFIG = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def _packages(folder: Path, name: str) -> set[str]:
    return {
        ".".join([name, *init.parent.relative_to(folder).parts])
        for init in folder.rglob("__init__.py")
        if "__pycache__" not in init.parts
    }


def test_the_package_list_is_the_tree():
    """pyproject.toml lists its packages by hand (``analysis/`` is mapped), so a new
    subpackage must be added there; this test says which."""
    tree = _packages(ROOT / "safeswarm", "safeswarm") | _packages(
        ROOT / "analysis", "safeswarm.analysis"
    )
    assert set(CONFIG["packages"]) == tree


def test_only_names_of_this_project_are_installed():
    assert {p.split(".")[0] for p in CONFIG["packages"]} == {"safeswarm"}
    assert CONFIG["package-dir"] == {"safeswarm.analysis": "analysis"}


def test_the_package_says_it_is_typed():
    assert (Path(safeswarm.__file__).parent / "py.typed").is_file()
    assert Path(safeswarm.analysis.__file__).parent.name == "analysis"


def test_the_metadata_and_the_citation_name_the_toolkit_and_the_paper():

    import yaml  # PyYAML, a dependency of dask

    root = Path(__file__).resolve().parents[1]
    project = tomllib.loads((root / "pyproject.toml").read_text())["project"]
    assert project["authors"] and project["keywords"]
    assert "Programming Language :: Python :: 3.11" in project["classifiers"]
    assert project["urls"]["Paper"] == "https://arxiv.org/abs/2307.01927"
    cff = yaml.safe_load((root / "CITATION.cff").read_text())
    assert cff["version"] == project["version"] and cff["license"] == "MIT"
    paper = cff["preferred-citation"]
    assert [a["family-names"] for a in paper["authors"]] == ["Hoischen", "Wiggert", "Tomlin"]
    assert paper["identifiers"][0]["value"] == "arXiv:2307.01927"
