"""Checks of input values shared by the parameter objects, missions, faults and specs.

Every check raises ``ValueError`` with one line that starts with the name of the value
checked (``"rho: expected a number, got str 'a'"``), so that a user who mistyped one field of
a spec or a constructor sees which. Callers that report another exception class (a spec's
``StudyError``) wrap these or test with the predicates (:func:`is_number`, :func:`is_int`).

A *number* is a real number that is not a bool: Python's and numpy's ints and floats
(``numbers.Real``), never ``True``/``False`` and never a string, although
``numpy.asarray(..., dtype=float)`` would turn both into numbers.
"""

from __future__ import annotations

import difflib
import math
import numbers
from collections.abc import Iterable
from typing import Any

import numpy as np

__all__ = [
    "check_numbers",
    "did_you_mean",
    "finite_positive",
    "is_int",
    "is_number",
    "number",
    "number_array",
    "probability",
    "require",
]


def require(condition: bool, name: str, message: str) -> None:
    """``ValueError("name: message")`` unless ``condition``."""
    if not condition:
        raise ValueError(f"{name}: {message}")


def is_number(value: Any) -> bool:
    """Whether ``value`` is a real number: an int or float (numpy's too), not a bool or string."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def is_int(value: Any) -> bool:
    """Whether ``value`` is a Python int that is not a bool."""
    return isinstance(value, int) and not isinstance(value, bool)


def number(value: Any, name: str, *, low: float | None = None, inf: bool = False) -> float:
    """``value`` as a float if it is a valid number, else ``ValueError`` naming ``name``.

    Valid: a number (:func:`is_number`), not NaN, at least ``low`` (when given) and finite unless
    ``inf``.
    """
    require(is_number(value), name, f"expected a number, got {type(value).__name__} {value!r}")
    x = float(value)
    bound = "a number" if inf else "a finite number"
    if low is not None:
        bound += f" >= {low:g}"
    ok = not math.isnan(x) and (inf or math.isfinite(x)) and (low is None or x >= low)
    require(ok, name, f"must be {bound}, got {value!r}")
    return x


def finite_positive(value: Any, name: str) -> float:
    """``value`` as a float if it is a finite number > 0; else ``ValueError`` naming ``name``."""
    require(is_number(value), name, f"expected a number, got {type(value).__name__} {value!r}")
    require(
        math.isfinite(value) and value > 0, name, f"must be a finite positive number, got {value!r}"
    )
    return float(value)


def probability(value: Any, name: str) -> float:
    """``value`` as a float in [0, 1]; else ``ValueError`` naming ``name``."""
    p = number(value, name, low=0.0)
    require(p <= 1.0, name, f"must be in [0, 1], got {p!r}")
    return p


def number_array(value: Any, name: str) -> np.ndarray:
    """A list, tuple or array of numbers as a float array.

    ``ValueError`` naming ``name`` for strings, bools or other entries (and arrays of another
    dtype).
    """
    if isinstance(value, np.ndarray):
        ok = value.dtype.kind in "iuf"
        bad = value.dtype
    else:
        items = list(value)
        wrong = [v for v in items if not is_number(v)]
        ok, bad = not wrong, (repr(wrong[0]) if wrong else "")
    require(ok, name, f"expected numbers, got {bad}")
    return np.array(value, dtype=float)


def check_numbers(value: Any, name: str) -> None:
    """Raise ``ValueError`` naming ``name`` unless ``value`` holds only numbers.

    Numbers: an array of integer or float dtype, or nested lists/tuples of ints and floats (no
    strings, no bools).
    """
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            raise ValueError(f"{name}: expected numbers, got an array of dtype {value.dtype}")
        return
    stack = [value]
    while stack:
        item = stack.pop()
        if isinstance(item, list | tuple):
            stack.extend(reversed(item))
        elif isinstance(item, np.ndarray):
            check_numbers(item, name)
        elif not is_number(item):
            raise ValueError(f"{name}: expected numbers, got {type(item).__name__} {item!r}")


def did_you_mean(names: str | Iterable[str], known: Iterable[str]) -> str:
    """``" (did you mean 'x'?)"`` for the known name closest to one of ``names``, else "".

    :func:`difflib.get_close_matches` with a cut-off ratio of 0.8: a typo of a known name (a
    letter missing, doubled or swapped) gets a suggestion, another word none.
    """
    names = [names] if isinstance(names, str) else list(names)
    choices = [str(k) for k in known]
    hints = []
    for name in names:
        close = difflib.get_close_matches(str(name), choices, n=1, cutoff=0.8)
        if close and close[0] != name:
            hints.append(f"{close[0]!r}" if len(names) == 1 else f"{close[0]!r} for {name!r}")
    return f" (did you mean {', '.join(hints)}?)" if hints else ""
