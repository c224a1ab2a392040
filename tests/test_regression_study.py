"""Behaviour is unchanged: a small study's rows equal the committed reference rows.

The reference (``tests/data/regression_*.csv``) was written by ``tests/regression_study.py
--write`` from the code before the restructuring of issue 12; every filter, both settings.
"""

import pytest
from regression_study import _as_written, differences, read_reference, study_rows


@pytest.mark.parametrize("world", ["double-gyre", pytest.param("gulf", marks=pytest.mark.slow)])
def test_small_study_rows_equal_the_reference(world):
    now = _as_written(study_rows(world))
    diff = differences(now, read_reference(world))
    assert not diff, "\n".join(diff[:20])


def test_the_comparison_sees_a_changed_value():
    reference = read_reference("double-gyre")
    changed = reference.copy()
    changed.loc[3, "min_pair_distance"] *= 1 + 1e-9
    diff = differences(changed, reference)
    assert len(diff) == 1 and "min_pair_distance" in diff[0]
