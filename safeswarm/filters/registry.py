"""Every safety layer by its study / command-line name, and the one way to build one.

    f = build("cbf", params, gamma=0.25)    # CBFQP(params=params, gamma=0.25)
    f = build(Passthrough, params)          # Passthrough(params=params)
    f = build("mypkg.filters:MyLayer", params)   # a class outside the registry, imported

:func:`build` takes a registered name, an import path ``"module.path:ClassName"`` (resolved
by :func:`resolve`) or a filter class (or any factory with a filter's constructor signature,
e.g. a study's registry entry) and passes ``params`` when the constructor has a ``params``
argument; the runner, the command line and the sweeps all build their filters through it.
Before constructing, it checks every keyword argument's type against the constructor's
annotations (:func:`check_argument_types`), so that a study spec's ``length_scale = "1000"``
or ``horizon = 2.5`` is refused instead of failing at the first step or being truncated.
"""

from __future__ import annotations

import importlib
import inspect
import math
import numbers
import re
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Literal, Union

import numpy as np

from safeswarm.config import SwarmParams
from safeswarm.errors import FilterArgumentError, UnknownFilterError
from safeswarm.filters.base import Passthrough, SafetyFilter
from safeswarm.filters.cbf import CBFQP
from safeswarm.filters.gated import ForecastGated
from safeswarm.filters.lisic import LISIC
from safeswarm.filters.mpc import MPCFilter
from safeswarm.filters.reactive import ReactiveConnectivity

__all__ = [
    "FILTERS",
    "MIN_AGENTS",
    "FilterArgumentError",
    "FilterFactory",
    "UnknownFilterError",
    "build",
    "check_argument_types",
    "is_import_path",
    "min_agents",
    "resolve",
    "takes_params",
]

#: A filter class, or any callable with a filter constructor's signature.
FilterFactory = Callable[..., SafetyFilter]

#: Every safety layer by its study / command-line name.
FILTERS: dict[str, type[SafetyFilter]] = {
    "passthrough": Passthrough,
    "reactive": ReactiveConnectivity,
    "lisic": LISIC,
    "cbf": CBFQP,
    "mpc": MPCFilter,
    "gated": ForecastGated,
}

#: Smallest fleet a filter class (and its subclasses) can run on; 1 for the others. The
#: reactive baseline steers by each vessel's two nearest other vessels, so it needs three.
MIN_AGENTS: dict[type[SafetyFilter], int] = {ReactiveConnectivity: 3}


#: An import path: dotted module, a colon, a (dotted) attribute, e.g. "mypkg.filters:MyLayer".
_IMPORT_PATH = re.compile(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*(\.[A-Za-z_]\w*)*")


def is_import_path(name_or_path: str) -> bool:
    """Whether ``name_or_path`` is written as an import path (it has a ``":"``)."""
    return ":" in name_or_path


def _import(path: str) -> Any:
    """The object at ``"module.path:Attr"`` (``Attr`` may be dotted: ``"m:Outer.Inner"``)."""
    if not _IMPORT_PATH.fullmatch(path):
        raise UnknownFilterError(
            f"filter class {path!r}: expected an import path 'module.path:ClassName'"
        )
    module_name, _, attribute = path.partition(":")
    try:
        obj: Any = importlib.import_module(module_name)
    except ImportError as err:
        missing = err.name if isinstance(err, ModuleNotFoundError) else None
        if missing is not None and (module_name + ".").startswith(missing + "."):
            raise UnknownFilterError(
                f"filter class {path!r}: no module named {missing!r} (is its directory on "
                "sys.path, e.g. in PYTHONPATH, or its package installed?)"
            ) from err
        raise UnknownFilterError(
            f"filter class {path!r}: importing module {module_name!r} failed: {err}"
        ) from err
    owner = module_name
    for part in attribute.split("."):
        if not hasattr(obj, part):
            raise UnknownFilterError(f"filter class {path!r}: {owner!r} has no attribute {part!r}")
        obj, owner = getattr(obj, part), f"{owner}.{part}"
    return obj


def _returns_filter(factory: Callable[..., Any]) -> bool:
    """Whether a function's return annotation is a :class:`SafetyFilter` subclass."""
    try:
        returned = typing.get_type_hints(factory).get("return")
    except (NameError, TypeError):
        return False
    return isinstance(returned, type) and issubclass(returned, SafetyFilter)


def _check_factory(path: str, obj: Any) -> FilterFactory:
    """``obj`` if it builds filters: a concrete :class:`SafetyFilter` subclass, or a
    function annotated to return one; :class:`UnknownFilterError` otherwise."""
    if isinstance(obj, type):
        if not issubclass(obj, SafetyFilter):
            raise UnknownFilterError(
                f"filter class {path!r}: {obj.__qualname__} is not a SafetyFilter subclass"
            )
        if inspect.isabstract(obj):
            missing = ", ".join(sorted(obj.__abstractmethods__))
            raise UnknownFilterError(
                f"filter class {path!r}: {obj.__qualname__} is abstract (it does not "
                f"implement {missing})"
            )
        return obj
    if inspect.isroutine(obj) and _returns_filter(obj):
        return obj
    raise UnknownFilterError(
        f"filter class {path!r}: {type(obj).__name__} {obj!r:.60} is not a SafetyFilter "
        "subclass, nor a function annotated to return one (-> SafetyFilter)"
    )


def resolve(
    name_or_path: str, registry: Mapping[str, FilterFactory] | None = None
) -> FilterFactory:
    """The filter class (or factory) that a name or an import path stands for.

    Parameters
    ----------
    name_or_path : str
        A name in ``registry``, or an import path ``"module.path:ClassName"`` (any string
        with a ``":"``), imported with :func:`importlib.import_module` (the module must be
        importable: installed, or its directory on ``sys.path`` / ``PYTHONPATH``).
    registry : mapping, optional
        Filters by name (default: :data:`FILTERS`).

    Returns
    -------
    FilterFactory
        A registry entry; or the imported object, which must be a concrete
        :class:`SafetyFilter` subclass or a function annotated to return one.

    Raises
    ------
    UnknownFilterError
        (a ``ValueError``) An unknown name (the message lists the known ones); an import
        path that is malformed, whose module cannot be imported or lacks the attribute, or
        whose object is no filter class or factory (the message names the path).
    """
    registry = FILTERS if registry is None else registry
    if is_import_path(name_or_path):
        return _check_factory(name_or_path, _import(name_or_path))
    if name_or_path not in registry:
        raise UnknownFilterError(f"unknown filter {name_or_path!r}; known: {sorted(registry)}")
    return registry[name_or_path]


class _Mismatch(Exception):
    """A value that does not conform to an annotation (internal to the type check)."""


def takes_params(factory: FilterFactory) -> bool:
    """Whether ``factory``'s signature has a ``params`` argument (the fleet parameters)."""
    return "params" in inspect.signature(factory).parameters


def _label(factory: FilterFactory) -> str:
    """``name (ClassName)`` for a filter class, the factory's own name otherwise."""
    cls_name = getattr(factory, "__name__", type(factory).__name__)
    name = getattr(factory, "name", None)
    return f"{name} ({cls_name})" if isinstance(name, str) else cls_name


def min_agents(factory: FilterFactory) -> int:
    """Smallest fleet the filters of ``factory`` run on.

    For a filter class: the :data:`MIN_AGENTS` entry of the class or of its nearest
    registered base class; 1 for the others and for factories that are not classes.
    """
    if isinstance(factory, type):
        for cls in factory.__mro__:
            if cls in MIN_AGENTS:
                return MIN_AGENTS[cls]
    return 1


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
    """``value`` if it conforms to the annotation ``hint``, an integral float given for an
    ``int`` as that int; :class:`_Mismatch` otherwise.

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
            return int(value)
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


def _annotations(factory: FilterFactory) -> dict[str, Any]:
    """The resolved annotations of ``factory``'s constructor (a class's ``__init__``, a
    function itself, a callable object's ``__call__``)."""
    if isinstance(factory, type):
        target: Any = factory.__init__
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
    factory: FilterFactory, kwargs: Mapping[str, Any], what: str = "filter"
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
                f"{what} {_label(factory)}: argument {name!r}: expected "
                f"{_describe(hints[name])}, got {_given(value)}"
            ) from None
    return checked


def build(name_or_class: str | FilterFactory, params: SwarmParams, **kwargs: Any) -> SafetyFilter:
    """A fresh filter: ``factory(params=params, **kwargs)``, or ``factory(**kwargs)`` when
    its constructor takes no ``params``.

    Parameters
    ----------
    name_or_class : str or filter class (or factory)
        A name in :data:`FILTERS`, an import path ``"module.path:ClassName"``
        (:func:`resolve`), or the class itself.
    params : SwarmParams
        The fleet parameters, passed to constructors that take them.
    **kwargs
        The constructor's other arguments, checked against its annotations first
        (:func:`check_argument_types`).

    Raises
    ------
    ValueError
        Unknown name (the message lists the known ones) or unusable import path
        (:class:`UnknownFilterError`, see :func:`resolve`), or a value that the constructor
        rejects.
    FilterArgumentError
        A keyword argument the constructor does not take, or one of another type than its
        annotation (a ``TypeError``; the message names the filter, the argument and the
        expected and given types).
    """
    factory = resolve(name_or_class) if isinstance(name_or_class, str) else name_or_class
    given = {"params": params, **kwargs} if takes_params(factory) else kwargs
    try:
        inspect.signature(factory).bind(**given)
    except TypeError as err:
        raise FilterArgumentError(f"filter {_label(factory)}: {err}") from err
    kwargs = check_argument_types(factory, kwargs)
    return factory(**({"params": params, **kwargs} if takes_params(factory) else kwargs))
