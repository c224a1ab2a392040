"""Keyword arguments from a spec, checked and coerced against a callable's annotations.

A study spec (TOML) gives a filter's or a world's keyword arguments as plain values: bools,
ints, floats, strings, lists. :func:`check_argument_types` compares each with the annotation
of the parameter it is for (:func:`typing.get_type_hints` of the constructor) before the
object is built, so that ``length_scale = "1000"`` or ``horizon = 2.5`` is refused with one
line naming the argument, the expected and the given type, instead of failing at the first
step or being truncated. The one coercion is exact: a float without a fractional part given
for an ``int`` becomes that int (``horizon = 6.0`` -> 6). A ``Literal[...]`` annotation (a
string option such as ``solver: Literal["osqp", "ipopt"]``) accepts only its choices, and the
message lists them: ``expected one of 'osqp', 'ipopt', got str 'foo'``.

Used by the filter registry (:func:`safeswarm.filters.registry.build`) and by the study's
worlds; it knows neither (the standard library, numpy and :mod:`safeswarm.errors` only).
"""

from __future__ import annotations

import inspect
import math
import numbers
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Literal, Union

import numpy as np

from safeswarm.errors import FilterArgumentError

__all__ = ["check_argument_types", "factory_label"]


class _Mismatch(Exception):
    """A value that does not conform to an annotation (internal to the type check)."""


def factory_label(factory: Callable[..., Any]) -> str:
    """``name (ClassName)`` for a class with a string ``name``, the callable's own name otherwise.

    A class with a string ``name`` is e.g. a filter or a world.
    """
    cls_name = getattr(factory, "__name__", type(factory).__name__)
    name = getattr(factory, "name", None)
    return f"{name} ({cls_name})" if isinstance(name, str) else cls_name


def _is_bool(value: Any) -> bool:
    return isinstance(value, bool | np.bool_)


def _describe(hint: Any) -> str:
    """An annotation in words: "float", "float or None", "one of 'a', 'b'", "a tuple of int"."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is None or hint is type(None):
        return "None"
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin is Union or origin is types.UnionType:
        return " or ".join(_describe(a) for a in args)
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a tuple of {_describe(args[0])}"
        return f"a tuple ({', '.join(_describe(a) for a in args)})" if args else "a tuple"
    if isinstance(origin, type) and issubclass(origin, Sequence):
        return f"a list of {_describe(args[0])}" if args else "a list"
    return getattr(hint, "__name__", str(hint))


def _given(value: Any) -> str:
    """A value and its type in words, e.g. "str '1000'" (long values shortened)."""
    text = repr(value)
    return f"{type(value).__name__} {text if len(text) <= 60 else text[:57] + '...'}"


def _length(value: Any) -> int:
    """Number of items of a list, tuple or array; 0 for anything else."""
    return len(value) if _is_sequence(value) else 0


def _is_sequence(value: Any) -> bool:
    """A list, a tuple or an array of at least one dimension (not a string)."""
    return isinstance(value, list | tuple) or (isinstance(value, np.ndarray) and value.ndim > 0)


def _coerce_items(value: Any, hints: Sequence[Any]) -> Any:
    """The items of a list/tuple/array, each conformed to its annotation (same container)."""
    if not _is_sequence(value):
        raise _Mismatch
    items = list(value)
    if len(hints) != len(items):
        raise _Mismatch
    out = [_coerce(item, hint) for item, hint in zip(items, hints, strict=True)]
    if isinstance(value, np.ndarray) or all(a is b for a, b in zip(out, items, strict=True)):
        return value
    return type(value)(out)


def _coerce(value: Any, hint: Any) -> Any:
    """``value`` if it conforms to the annotation ``hint``, :class:`_Mismatch` otherwise.

    An integral float given for an ``int`` is returned as that int.

    Checked: ``bool`` (only bools), ``int`` (integers, or floats without a fractional part;
    never bools), ``float`` (real numbers, never bools), ``str``, ``Literal`` choices (of the
    same type), unions (``X | None``), ``tuple[X, ...]``, ``tuple[X, Y]``, sequences
    (``Sequence[X]``, ``list[X]``: a list or tuple), ``numpy.ndarray`` (an array, list or
    tuple) and plain classes (``isinstance``). ``Any``, protocols and other typing
    constructs are not checked.
    """
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is Any or hint is inspect.Parameter.empty:
        return value
    if hint is None or hint is type(None):
        if value is None:
            return value
        raise _Mismatch
    if origin is Literal:
        if any(type(value) is type(choice) and value == choice for choice in args):
            return value
        raise _Mismatch
    if origin is Union or origin is types.UnionType:
        for member in args:
            try:
                return _coerce(value, member)
            except _Mismatch:
                continue
        raise _Mismatch
    if hint is bool:
        if _is_bool(value):
            return value
        raise _Mismatch
    if hint is int:
        if _is_bool(value) or not isinstance(value, numbers.Real):
            raise _Mismatch
        if isinstance(value, numbers.Integral):
            return value
        if math.isfinite(value) and float(value).is_integer():
            # typeshed's numbers.Real declares no __int__ (every real type here has one)
            return int(value)  # type: ignore[call-overload]
        raise _Mismatch
    if hint is float:
        if _is_bool(value) or not isinstance(value, numbers.Real):
            raise _Mismatch
        return value
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            args = (args[0],) * _length(value)
        return _coerce_items(value, args)
    if isinstance(origin, type) and issubclass(origin, Sequence) and origin is not str:
        return _coerce_items(value, (args[0] if args else Any,) * _length(value))
    if hint is np.ndarray:
        if isinstance(value, np.ndarray | list | tuple):
            return value
        raise _Mismatch
    if origin is not None:
        return value
    if isinstance(hint, type) and not getattr(hint, "_is_protocol", False):
        if isinstance(value, hint):
            return value
        raise _Mismatch
    return value


def _annotations(factory: Callable[..., Any]) -> dict[str, Any]:
    """The resolved annotations of ``factory``'s constructor.

    A class's ``__init__``, a function itself, a callable object's ``__call__``.
    """
    if isinstance(factory, type):
        target: Any = factory.__init__  # type: ignore[misc]  # the class's own constructor
    elif inspect.isroutine(factory):
        target = factory
    else:
        target = type(factory).__call__
    try:
        return typing.get_type_hints(target)
    except (NameError, TypeError):
        # annotations naming what the module only imports for type checkers, or a target
        # without annotations (a builtin slot): nothing to check against
        return {}


def check_argument_types(
    factory: Callable[..., Any], kwargs: Mapping[str, Any], what: str = "filter"
) -> dict[str, Any]:
    """Check keyword arguments against the annotations of ``factory``'s constructor.

    Parameters
    ----------
    factory : filter class or factory
        Whose constructor the arguments are for (:func:`typing.get_type_hints` of its
        ``__init__``); any annotated class works (the study worlds use it too).
    kwargs : mapping
        The arguments, by name. Names the constructor has no parameter for (those a
        ``**kwargs`` takes) and parameters without an annotation are not checked.
    what : str
        What the factory builds, for the message ("filter", "world").

    Returns
    -------
    dict
        ``kwargs``, every value the one given except a float without a fractional part
        given for an ``int`` argument, which becomes that int (``horizon = 6.0`` -> 6).

    Raises
    ------
    FilterArgumentError
        A value of another type than annotated: a bool is not an int or a float, a string
        is not a number, a float with a fractional part is not an int (``horizon = 2.5``),
        a value must be one of a ``Literal``'s choices. The message names the filter, the
        argument, the expected and the given type, e.g. ``filter lisic (LISIC): argument
        'length_scale': expected float, got str '1000'``.
    """
    hints = _annotations(factory)
    parameters = inspect.signature(factory).parameters
    checked = dict(kwargs)
    for name, value in kwargs.items():
        if name not in parameters or name not in hints:
            continue
        try:
            checked[name] = _coerce(value, hints[name])
        except _Mismatch:
            raise FilterArgumentError(
                f"{what} {factory_label(factory)}: argument {name!r}: expected "
                f"{_describe(hints[name])}, got {_given(value)}"
            ) from None
    return checked
