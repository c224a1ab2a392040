"""The committed study specs read back unchanged: every ``paper/**/spec.json`` (a run directory
resumes, and compares, its spec.json) and every ``paper/**/*.toml`` study spec."""

import json
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from safeswarm.experiment import load_spec, spec_from_dict
from safeswarm.experiment.tune_spec import load_tune_spec, tune_spec_from_dict

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "paper"
SPEC_FILES = sorted(PAPER.rglob("spec.json"))
TOML_SPECS = sorted(PAPER.rglob("*.toml"))
#: The committed tune specs (a ``[tune]`` table): read with load_tune_spec, not as a study.
TUNE_SPECS = [p for p in TOML_SPECS if "tune" in tomllib.loads(p.read_text())]
STUDY_SPECS = [p for p in TOML_SPECS if p not in TUNE_SPECS]
#: spec.json files written before some planner keys existed: read back, they gain today's
#: defaults of exactly these keys (and nothing else changes).
OLDER = {
    "lattice/sweep/spec.json": {
        "planner": {
            "target_interior": "profile",
            "boundary": "obstacle",
            "near_obstacles": "upwind1",
        }
    }
}


def _written(data: dict[str, Any]) -> str:
    """The text a run directory's writer stores for ``data`` (``rundir.layout.write_json``),
    without its final newline (a hand-edited file may lack it): the same keys in the same
    order."""
    return json.dumps(data, indent=1)


def _contains(full: Any, part: Any) -> bool:
    """Whether ``part`` (a TOML table as written) is ``full`` (the serialised spec) with
    some keys of its tables left out (defaults)."""
    if isinstance(part, dict):
        return isinstance(full, dict) and all(
            k in full and _contains(full[k], v) for k, v in part.items()
        )
    if isinstance(part, list):
        return (
            isinstance(full, list)
            and len(full) == len(part)
            and all(_contains(f, p) for f, p in zip(full, part, strict=True))
        )
    return (type(full) is type(part) and full == part) or (
        isinstance(part, int) and isinstance(full, float) and float(part) == full
    )


def test_the_paper_has_committed_specs():
    assert len(SPEC_FILES) >= 10 and len(STUDY_SPECS) >= 4 and len(TUNE_SPECS) >= 3


@pytest.mark.parametrize("path", SPEC_FILES, ids=lambda p: str(p.relative_to(PAPER)))
def test_a_committed_spec_json_is_rebuilt_to_the_same_text(path):
    text = path.read_text()
    data = json.loads(text)
    rebuilt = spec_from_dict(data).to_dict()
    older = OLDER.get(str(path.relative_to(PAPER)))
    if older is None:
        assert rebuilt == data
        assert _written(rebuilt) == text.rstrip("\n")
    else:
        expected = {**data, **{k: {**data[k], **v} for k, v in older.items()}}
        assert rebuilt == expected


def _read_back(path: Path, load: Callable[[Path], Any], from_dict: Callable[[dict], Any]) -> dict:
    """The spec at ``path`` serialised, checked to hold every key of the file and to rebuild."""
    with path.open("rb") as fh:
        table = tomllib.load(fh)
    spec = load(path)
    serialised = spec.to_dict()
    assert _contains(serialised, table), "a key of the TOML file is read as another value"
    assert from_dict(serialised) == spec and from_dict(serialised).to_dict() == serialised
    return serialised


@pytest.mark.parametrize("path", STUDY_SPECS, ids=lambda p: str(p.relative_to(PAPER)))
def test_a_committed_toml_spec_keeps_its_keys_and_its_run_directory(path):
    serialised = _read_back(path, load_spec, spec_from_dict)
    run = path.parent / "run" / "spec.json"
    if run.is_file():  # the run directory it was run in resumes with this spec
        assert _written(serialised) == run.read_text().rstrip("\n")


@pytest.mark.parametrize("path", TUNE_SPECS, ids=lambda p: str(p.relative_to(PAPER)))
def test_a_committed_tune_spec_keeps_its_keys_and_its_missions(path):
    """A tune spec reads back with every key it writes, and its pool is in its missions file."""
    _read_back(path, load_tune_spec, tune_spec_from_dict)
    spec = load_tune_spec(path)
    missions = ROOT / spec.study.missions_file
    pool = json.loads(missions.read_text())["missions"]
    assert len(pool) >= spec.split.train + spec.split.test


@pytest.mark.parametrize("path", TOML_SPECS, ids=lambda p: str(p.relative_to(PAPER)))
def test_a_committed_toml_spec_names_its_world(path):
    """No committed study runs in the default world by leaving ``[world] name`` out: a new
    default (the Gulf since issue 32, the double gyre before) changes none of them."""
    with path.open("rb") as fh:
        world = tomllib.load(fh).get("world", {})
    assert isinstance(world.get("name"), str), f"{path}: no [world] name"
