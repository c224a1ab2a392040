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
import re
import typing
from collections.abc import Callable, Mapping
from typing import Any

from safeswarm._annotations import check_argument_types, factory_label
from safeswarm._checks import did_you_mean
from safeswarm.config import SwarmParams
from safeswarm.errors import FilterArgumentError, UnknownFilterError
from safeswarm.filters.base import Passthrough, SafetyFilter
from safeswarm.filters.cbf import CBFQP
from safeswarm.filters.dcbf import DecentralisedCBF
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
    "dcbf": DecentralisedCBF,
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
    """``obj`` if it builds filters, else :class:`UnknownFilterError`.

    It builds filters if it is a concrete :class:`SafetyFilter` subclass, or a function
    annotated to return one.
    """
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
        raise UnknownFilterError(
            f"unknown filter {name_or_path!r}{did_you_mean(name_or_path, registry)}; known: "
            f"{sorted(registry)}"
        )
    return registry[name_or_path]


def takes_params(factory: FilterFactory) -> bool:
    """Whether ``factory``'s signature has a ``params`` argument (the fleet parameters)."""
    return "params" in inspect.signature(factory).parameters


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


def build(name_or_class: str | FilterFactory, params: SwarmParams, **kwargs: Any) -> SafetyFilter:
    """A fresh filter: ``factory(params=params, **kwargs)``.

    Or ``factory(**kwargs)`` when its constructor takes no ``params``.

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
        raise FilterArgumentError(f"filter {factory_label(factory)}: {err}") from err
    kwargs = check_argument_types(factory, kwargs)
    return factory(**({"params": params, **kwargs} if takes_params(factory) else kwargs))
