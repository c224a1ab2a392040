"""Every measured number of the hand-written discussions is in a table the analysis computed.

The discussions of `paper/` that no script renders (`paper/discussion.md`,
`paper/beyond/discussion.md`, `paper/lattice/discussion.md`) quote rates, means, intervals and
p-values. Each such number (a decimal, a number followed by %, "pt", "points" or "km", or a
p-value) must equal, to its printed precision, a value of the computed tables: a numeric cell
of a CSV under `paper/` (outside run directories), a number of a generated Markdown table
(`safeswarm analyse`'s reports without their "Discussion" section, `diagnosis.md`,
`candidates.md`, `hypotheses.md`), or the paper's own Table I and p-values; fractions also
as percent and metres as km. A number typed from memory or left behind by a rerun fails.

What it cannot see: an integer count without a unit (missions, discordant pairs) is not
checked, and a number that happens to equal another cell passes. With these pools a number
moved by three in its last digit still matches some cell most of the time (measured when the
test was written: about 85 %), so this test catches numbers that are nowhere in the tables,
not every wrong one; the discussions rendered from their tables are checked exactly by
`tests/test_paper_discussions.py`.
"""

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from safeswarm.analysis.paper_numbers import PAPER_P_VALUES, paper_table

PAPER = Path(__file__).resolve().parents[1] / "paper"
DISCUSSIONS = ("discussion.md", "beyond/discussion.md", "lattice/discussion.md")
#: A number not inside a word, a path, code or a version, with an optional unit after it.
NUMBER = re.compile(r"(?<![\w.\-/`])(-?\d+(?:\.\d+)?(?:e-?\d+)?)(\s?(?:%|pt\b|points\b|km\b))?")
P_BEFORE = re.compile(r"p\s*(?:=|<|≤|<=)\s*$")
GENERATED_MD = ("table1.md", "diagnosis.md", "candidates.md", "hypotheses.md")


def _markdown_numbers(text: str) -> list[float]:
    """The numbers of a generated Markdown file, without its Discussion section."""
    text = re.split(r"^## Discussion\s*$", text, flags=re.M)[0]
    return [float(m.group(1)) for m in NUMBER.finditer(text)]


def _pool() -> np.ndarray:
    values: list[float] = []
    for path in PAPER.rglob("*.csv"):
        if "run" in path.relative_to(PAPER).parts:
            continue
        frame = pd.read_csv(path)
        for column in frame.columns:
            values += pd.to_numeric(frame[column], errors="coerce").dropna().tolist()
    for path in PAPER.rglob("*.md"):
        if path.name == "README.md" or path.name in GENERATED_MD:
            values += _markdown_numbers(path.read_text())
    table = paper_table().select_dtypes("number").to_numpy(float).ravel()
    values += table[np.isfinite(table)].tolist()
    values += [p.p for p in PAPER_P_VALUES if math.isfinite(p.p)]
    v = np.abs(np.asarray(values, dtype=float))
    v = v[np.isfinite(v)]
    return np.unique(np.concatenate([v, 100 * v, v / 1000]))


def _found(token: str, pool: np.ndarray) -> bool:
    """Whether a pool value rounds to ``token`` at its printed precision."""
    mantissa, _, exponent = token.lstrip("-").partition("e")
    decimals = len(mantissa.partition(".")[2])
    half = 0.5 * 10.0 ** ((int(exponent) if exponent else 0) - decimals)
    value = abs(float(token))
    lo, hi = np.searchsorted(pool, [value - half * (1 + 1e-9), value + half * (1 + 1e-9)])
    return bool(hi > lo)


def _checked(text: str):
    """(line, token) of each measured number of ``text`` (module doc)."""
    for i, line in enumerate(text.splitlines(), start=1):
        for m in NUMBER.finditer(line):
            token, unit = m.group(1), m.group(2)
            if "." in token or "e" in token or unit or P_BEFORE.search(line[: m.start()]):
                yield i, token


@pytest.fixture(scope="module")
def pool() -> np.ndarray:
    return _pool()


@pytest.mark.parametrize("name", DISCUSSIONS)
def test_every_measured_number_of_a_discussion_is_in_the_computed_tables(name, pool):
    text = (PAPER / name).read_text()
    checked = list(_checked(text))
    assert len(checked) > 20  # the discussion quotes numbers, and the pattern finds them
    missing = [f"{name}:{i}: {token}" for i, token in checked if not _found(token, pool)]
    assert not missing, "numbers in no computed table:\n" + "\n".join(missing)


def test_the_check_finds_a_number_that_is_nowhere(pool):
    assert _found("0.23", pool)  # LISIC's lambda2 min, summary.csv, to two decimals
    assert not _found("12345.678", pool)
    text = "LISIC disconnects in 12345.6 % of missions (p = 0.0000123), 3 vessels"
    assert [t for _, t in _checked(text)] == ["12345.6", "0.0000123"]
