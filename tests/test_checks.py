"""safeswarm._checks: which values count as numbers, and the one-line errors naming them."""

import math

import numpy as np
import pytest

from safeswarm._checks import (
    check_numbers,
    finite_positive,
    is_int,
    is_number,
    number,
    number_array,
    probability,
)


@pytest.mark.parametrize("value", [0, 1.5, -3, np.int32(2), np.float64(0.5), math.inf, math.nan])
def test_numbers_are_reals(value):
    assert is_number(value)


@pytest.mark.parametrize("value", [True, np.bool_(False), "1", None, [1.0], 1j])
def test_bools_strings_and_containers_are_not_numbers(value):
    assert not is_number(value)


def test_is_int_refuses_bools_and_floats():
    assert is_int(3) and not is_int(True) and not is_int(3.0)


def test_number_bounds_and_messages():
    assert number(2, "x") == 2.0 and isinstance(number(np.int64(2), "x"), float)
    assert number(math.inf, "x", inf=True) == math.inf
    with pytest.raises(ValueError, match=r"^x: must be a finite number, got inf$"):
        number(math.inf, "x")
    with pytest.raises(ValueError, match=r"^x: must be a number, got nan$"):
        number(math.nan, "x", inf=True)
    with pytest.raises(ValueError, match=r"^x: must be a finite number >= 0, got -1$"):
        number(-1, "x", low=0.0)
    with pytest.raises(ValueError, match=r"^x: expected a number, got bool True$"):
        number(True, "x")


def test_finite_positive_and_probability():
    assert finite_positive(0.1, "dt") == 0.1
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match=r"^dt: must be a finite positive number"):
            finite_positive(bad, "dt")
    assert probability(0, "p") == 0.0 and probability(1, "p") == 1.0
    with pytest.raises(ValueError, match=r"^p: must be in \[0, 1\], got 1.5$"):
        probability(1.5, "p")


def test_arrays_of_numbers():
    np.testing.assert_array_equal(number_array([1, 2.5], "u"), [1.0, 2.5])
    with pytest.raises(ValueError, match=r"^u: expected numbers, got True$"):
        number_array([1.0, True], "u")
    with pytest.raises(ValueError, match=r"^u: expected numbers, got <U1$"):
        number_array(np.array(["a"]), "u")
    check_numbers([[0.0, 1], (2, np.float32(3.0))], "starts")
    with pytest.raises(ValueError, match=r"^starts: expected numbers, got str 'a'$"):
        check_numbers([[0.0, 1.0], [2.0, "a"]], "starts")
    with pytest.raises(ValueError, match="dtype bool"):
        check_numbers([np.array([True])], "starts")


def test_did_you_mean_suggests_the_closest_known_name_only_for_a_typo():
    from safeswarm._checks import did_you_mean

    assert did_you_mean("lisc", ["passthrough", "reactive", "lisic"]) == " (did you mean 'lisic'?)"
    assert did_you_mean("zzz", ["passthrough", "lisic"]) == ""
    assert did_you_mean(["nam", "boxx"], ["name", "box"]) == (
        " (did you mean 'name' for 'nam', 'box' for 'boxx'?)"
    )


def test_a_typo_in_a_world_table_lists_the_worlds_keys_and_the_closest():
    from safeswarm.errors import StudyError
    from safeswarm.experiment import StudySpec, WorldSpec
    from safeswarm.experiment.builders import build_world

    spec = StudySpec(world=WorldSpec("double-gyre", (("spacng", 5000.0),)))
    with pytest.raises(
        StudyError,
        match=r"world: unknown keys \['spacng'\] \(did you mean "
        r"'spacing'\?\) for world 'double-gyre'; known: \['name'",
    ):
        build_world(spec)  # fmt: skip
    with pytest.raises(StudyError, match=r"unknown world 'gulff' \(did you mean 'gulf'\?\)"):
        build_world(StudySpec(world=WorldSpec("gulff")))


def test_an_unknown_filter_name_gets_the_closest_registered_one():
    from safeswarm.filters import UnknownFilterError
    from safeswarm.filters.registry import resolve

    with pytest.raises(UnknownFilterError, match=r"unknown filter 'lisc' \(did you mean 'lisic'"):
        resolve("lisc")
