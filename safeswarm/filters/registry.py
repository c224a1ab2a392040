"""Every safety layer by its study / command-line name, and the one way to build one.

    f = build("cbf", params, gamma=0.25)    # CBFQP(params=params, gamma=0.25)
    f = build(Passthrough, params)          # Passthrough(): it takes no params

:func:`build` takes a registered name or a filter class (or any factory with a filter's
constructor signature, e.g. a study's registry entry) and passes ``params`` when the
constructor has a ``params`` argument; the runner, the command line and the sweeps all build
their filters through it.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

from safeswarm.config import SwarmParams
from safeswarm.filters.base import Passthrough, SafetyFilter
from safeswarm.filters.cbf import CBFQP
from safeswarm.filters.lisic import LISIC
from safeswarm.filters.mpc import MPCFilter
from safeswarm.filters.reactive import ReactiveConnectivity

__all__ = ["FILTERS", "FilterArgumentError", "FilterFactory", "build", "takes_params"]

#: A filter class, or any callable with a filter constructor's signature.
FilterFactory = Callable[..., SafetyFilter]

#: Every safety layer by its study / command-line name.
FILTERS: dict[str, type[SafetyFilter]] = {
    "passthrough": Passthrough,
    "reactive": ReactiveConnectivity,
    "lisic": LISIC,
    "cbf": CBFQP,
    "mpc": MPCFilter,
}


class FilterArgumentError(TypeError):
    """Keyword arguments that a filter's constructor does not take (the message names it)."""


def takes_params(factory: FilterFactory) -> bool:
    """Whether ``factory``'s signature has a ``params`` argument (the fleet parameters)."""
    return "params" in inspect.signature(factory).parameters


def _label(factory: FilterFactory) -> str:
    """``name (ClassName)`` for a filter class, the factory's own name otherwise."""
    cls_name = getattr(factory, "__name__", type(factory).__name__)
    name = getattr(factory, "name", None)
    return f"{name} ({cls_name})" if isinstance(name, str) else cls_name


def build(name_or_class: str | FilterFactory, params: SwarmParams, **kwargs: Any) -> SafetyFilter:
    """A fresh filter: ``factory(params=params, **kwargs)``, or ``factory(**kwargs)`` when
    its constructor takes no ``params``.

    Parameters
    ----------
    name_or_class : str or filter class (or factory)
        A name in :data:`FILTERS`, or the class itself.
    params : SwarmParams
        The fleet parameters, passed to constructors that take them.
    **kwargs
        The constructor's other arguments.

    Raises
    ------
    ValueError
        Unknown name (the message lists the known ones), or a value that the constructor
        rejects.
    FilterArgumentError
        A keyword argument the constructor does not take (a ``TypeError``; the message
        names the filter).
    """
    if isinstance(name_or_class, str):
        if name_or_class not in FILTERS:
            raise ValueError(f"unknown filter {name_or_class!r}; known: {sorted(FILTERS)}")
        factory: FilterFactory = FILTERS[name_or_class]
    else:
        factory = name_or_class
    if takes_params(factory):
        kwargs = {"params": params, **kwargs}
    try:
        inspect.signature(factory).bind(**kwargs)
    except TypeError as err:
        raise FilterArgumentError(f"filter {_label(factory)}: {err}") from err
    return factory(**kwargs)
