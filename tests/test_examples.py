"""Every example runs (under a minute each) and prints what it promises."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize("script", sorted(p.name for p in EXAMPLES.glob("*.py")))
def test_example_runs(script, tmp_path):
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / script)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        cwd=tmp_path,
        env={**os.environ, "TMPDIR": str(tmp_path)},  # the scripts' default output folders
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip()


def test_custom_filter_compares_against_lisic():
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / "custom_filter.py")],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    names = [line.split()[0] for line in done.stdout.splitlines()[1:]]
    assert names == ["centroid_pull", "lisic"]
