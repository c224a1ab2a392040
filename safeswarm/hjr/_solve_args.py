"""The arguments of :func:`~safeswarm.hjr.solver.solve` checked: its settings and the field.

:func:`solve_settings` gives the :class:`~safeswarm.hjr.settings.HJSettings` of a call,
accepting the keywords that :func:`~safeswarm.hjr.solver.solve` took one by one before it
took an ``HJSettings`` (``scheme=``, ``cfl=`` ..., or the scheme as its 7th positional
argument) with a ``DeprecationWarning``; :func:`check_coverage` refuses a field that does
not cover the grid and the time window of the solve.
"""

from __future__ import annotations

import dataclasses
import warnings
from typing import Any

from safeswarm.hjr.grid import Grid
from safeswarm.hjr.settings import HJSettings
from safeswarm.ocean.base import CurrentField

__all__ = ["SETTING_KEYWORDS", "check_coverage", "solve_settings"]

#: The settings :func:`~safeswarm.hjr.solver.solve` took one by one before it took an
#: :class:`HJSettings`.
SETTING_KEYWORDS = tuple(f.name for f in dataclasses.fields(HJSettings) if f.name != "dx")


def solve_settings(settings: HJSettings | str | None, deprecated: dict[str, Any]) -> HJSettings:
    """The settings of a :func:`~safeswarm.hjr.solver.solve` call.

    The old keywords (``scheme=``, ``cfl=`` ..., or the scheme as the 7th positional
    argument) still work, with a DeprecationWarning.
    """
    if isinstance(settings, str):  # solve(..., u_max, "eno2"): the old positional scheme
        deprecated = {"scheme": settings, **deprecated}
        settings = None
    unknown = sorted(set(deprecated) - set(SETTING_KEYWORDS))
    if unknown:
        raise TypeError(f"solve() got unexpected keyword arguments {unknown}")
    if not deprecated:
        return HJSettings() if settings is None else settings
    if settings is not None:
        raise TypeError(f"solve(): pass settings=HJSettings(...) or {sorted(deprecated)}, not both")
    warnings.warn(
        f"solve(..., {', '.join(f'{k}=...' for k in deprecated)}) is deprecated and will be "
        "removed in the next release: pass settings=HJSettings(...)",
        DeprecationWarning,
        stacklevel=3,
    )
    return HJSettings(**deprecated)


def check_coverage(field: CurrentField, grid: Grid, t0: float, t_end: float) -> None:
    """``ValueError`` unless ``field`` covers the time window [t0, t_end] and the grid.

    The grid's cell centres must lie in the field's domain; the message gives both ranges.
    """
    dom = field.domain
    if t0 < dom.t[0] or t_end > dom.t[1]:
        raise ValueError(
            f"field does not cover the time window [{t0:.6g}, {t_end:.6g}] s "
            f"(field time range [{dom.t[0]:.6g}, {dom.t[1]:.6g}] s)"
        )
    if (
        grid.x[0] < dom.x[0]
        or grid.x[-1] > dom.x[1]
        or grid.y[0] < dom.y[0]
        or grid.y[-1] > dom.y[1]
    ):
        raise ValueError(
            f"field does not cover the grid: cell centres x [{grid.x[0]:.6g}, {grid.x[-1]:.6g}], "
            f"y [{grid.y[0]:.6g}, {grid.y[-1]:.6g}] m; field domain x {dom.x}, y {dom.y} m"
        )
