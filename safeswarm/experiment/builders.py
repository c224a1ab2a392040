"""A study's parts built from its spec: the world, each safety filter, the HJ settings.

Every module of the study layer builds them here, so that a name or a parameter the spec
gets wrong is the same :class:`~safeswarm.experiment.spec.StudyError` before the study
(:func:`~safeswarm.experiment.checks.check_study`) and inside a mission task.
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Mapping

from safeswarm._checks import did_you_mean
from safeswarm.config import SWARM_FIELDS
from safeswarm.experiment.spec import FilterSpec, StudyError, StudySpec
from safeswarm.experiment.worlds import WORLDS, World
from safeswarm.filters import FILTERS, SafetyFilter, build
from safeswarm.filters.registry import (
    FilterArgumentError,
    UnknownFilterError,
    check_argument_types,
    factory_label,
    resolve,
    takes_params,
)
from safeswarm.hjr.settings import HJSettings

__all__ = [
    "FILTERS",
    "FilterRegistry",
    "build_filter",
    "build_world",
    "hj_settings",
    "n_study_missions",
]

#: A filter registry: name -> filter class (default :data:`safeswarm.filters.FILTERS`).
FilterRegistry = Mapping[str, type[SafetyFilter]]


def build_world(spec: StudySpec) -> World:
    """The study's world, from :data:`WORLDS`; :class:`StudyError` for bad names/parameters."""
    name = spec.world.name
    if name not in WORLDS:
        raise StudyError(
            f"unknown world {name!r}{did_you_mean(name, WORLDS)}; known: {sorted(WORLDS)}"
        )
    factory = WORLDS[name]
    known = [k for k, p in inspect.signature(factory).parameters.items()
             if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]  # fmt: skip
    unknown = sorted(set(spec.world.kwargs) - set(known))
    if unknown:
        raise StudyError(
            f"world: unknown keys {unknown}{did_you_mean(unknown, ['name', *known])} for world "
            f"{name!r}; known: {['name', *known]}"
        )
    try:
        return factory(**check_argument_types(factory, spec.world.kwargs, "world"))
    except FilterArgumentError as err:
        raise StudyError(str(err)) from err
    except TypeError as err:
        raise StudyError(f"world {name!r}: {err}") from err


def build_filter(fspec: FilterSpec, spec: StudySpec, registry: FilterRegistry) -> SafetyFilter:
    """A fresh filter built from the spec, with the study's fleet parameters.

    :func:`safeswarm.filters.build` of the registry's entry or of the class at the spec's import
    path (:func:`~safeswarm.filters.registry.resolve`). An argument named like a field of
    :class:`~safeswarm.config.SwarmParams` that the constructor does not take itself (LISIC's
    ``rho`` or ``kappa``) replaces that field in the copy of the study's fleet parameters this
    filter receives (the axes of a sweep, :mod:`~safeswarm.experiment.sweep`, are set so); the
    simulator, the planner and the metrics keep the study's own.
    """
    try:
        factory = resolve(fspec.target, registry)
    except UnknownFilterError as err:
        raise StudyError(str(err)) from err
    kwargs = dict(fspec.kwargs)
    own = inspect.signature(factory).parameters
    fleet = {k: kwargs.pop(k) for k in list(kwargs) if k in SWARM_FIELDS and k not in own}
    params = spec.swarm
    if fleet:
        if not takes_params(factory):
            raise StudyError(
                f"filter {fspec.key!r}: {sorted(fleet)} are fleet parameters (SwarmParams) and "
                f"{factory_label(factory)} takes none"
            )
        try:
            params = dataclasses.replace(spec.swarm, **fleet)
        except (TypeError, ValueError) as err:
            raise StudyError(f"filter {fspec.key!r}: {err}") from err
    return build(factory, params, **kwargs)


def n_study_missions(spec: StudySpec) -> int:
    """Number of missions of a sampled study (:attr:`StudySpec.n_sampled`)."""
    return spec.n_sampled


def hj_settings(spec: StudySpec, world: World) -> HJSettings:
    """How the study's tubes are solved.

    The spec's planner settings, with the world's ``hj_dx`` where the spec leaves ``dx`` unset.
    """
    return spec.planner.hj(world.hj_dx)
