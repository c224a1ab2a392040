"""Phrases of the reports in Markdown: numbers, lists, ties, error lines, start times, links.

Small text builders shared by the sections of the Table I report (:mod:`safeswarm.analysis.report`)
and the robustness report: a p-value ("0.012", "< 1e-300", "n/a"), a tested metric's value
in its display unit, "A, B and C", who holds the lowest or highest value of a metric with
ties said as ties (values equal within a relative tolerance of 1e-12, as Table I's bold),
one line of an error message with Markdown specials escaped, a mission's start time, a
filter or world of a spec in words, and the figure files of a report as relative links.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd

from safeswarm.analysis.paper_numbers import PAPER_LABELS
from safeswarm.analysis.stats import TESTED_METRICS
from safeswarm.analysis.tables import format_value
from safeswarm.evaluation.metrics import Metric
from safeswarm.experiment import FilterSpec, WorldSpec
from safeswarm.experiment.worlds.sampled import posix_to_datetime
from safeswarm.missions import Mission

__all__ = [
    "error_line",
    "extreme_text",
    "extremes",
    "figure_links",
    "filter_name",
    "filter_text",
    "fmt_metric",
    "fmt_p",
    "join_and",
    "per_setting",
    "start_time",
    "world_text",
    "yes_no",
]


def fmt_p(p: float) -> str:
    """A p-value in two significant digits; "< 1e-300" for 0 (underflow), "n/a" for NaN."""
    if p is None or math.isnan(p):
        return "n/a"
    if p == 0:
        return "< 1e-300"
    return f"{p:.2g}"


def fmt_metric(metric: str, value: float) -> str:
    """A value of a :data:`~safeswarm.analysis.stats.TESTED_METRICS` metric in Table I style.

    From its stored unit (e.g. m) to the registry's display unit (e.g. km).
    """
    info = TESTED_METRICS[metric]
    return format_value(info.to_display(value), info)


def yes_no(v: bool | None) -> str:
    """A verdict as "yes", "no", or "n/a" for None (cannot be checked)."""
    return "n/a" if v is None else "yes" if v else "no"


#: Characters with a meaning in Markdown inline text, backslash-escaped in error messages
#: (``markdown_table`` escapes "|" and newlines).
_MARKDOWN_SPECIALS = frozenset("\\`*_[]<>#~")


def error_line(message: str) -> str:
    """The first line of an error message, whole, with Markdown specials escaped.

    Followed by how many lines follow it ("(and 3 more lines)").
    """
    lines = message.splitlines() or [""]
    text = "".join("\\" + c if c in _MARKDOWN_SPECIALS else c for c in lines[0])
    more = len(lines) - 1
    return text + (f" (and {more} more line{'s' if more > 1 else ''})" if more else "")


def start_time(mission: Mission) -> str:
    """A mission's start: UTC date and time for a geographic mission, else seconds and hours.

    A geographic mission's POSIX t0 reads "2021-11-24 12:00 UTC"; an analytic one (``frame`` None)
    gives seconds and hours.
    """
    if mission.frame is None:
        return f"t0 = {mission.t0:g} s ({mission.t0 / 3600.0:.1f} h)"
    stamp = posix_to_datetime(mission.t0)
    unit: Literal["m", "s"] = "m" if stamp.astype(int) % 60 == 0 else "s"
    return np.datetime_as_string(stamp, unit=unit).replace("T", " ") + " UTC"


def filter_name(key: str) -> str:
    """The paper's label of a filter (B, RC, LISIC), else its key."""
    return PAPER_LABELS.get(key, key)


def join_and(names: Sequence[str]) -> str:
    """Join names as "A", "A and B", "A, B and C"."""
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def extremes(values: Mapping[str, float], lower: bool) -> list[str]:
    """The keys at the lowest (``lower``) or highest of the non-NaN ``values``, ties included.

    Every key that ties with it (relative tolerance 1e-12, as Table I's bold).
    """
    finite = {k: v for k, v in values.items() if not math.isnan(v)}
    if not finite:
        return []
    best = min(finite.values()) if lower else max(finite.values())
    return [k for k, v in finite.items() if math.isclose(v, best, rel_tol=1e-12, abs_tol=0.0)]


def extreme_text(values: Mapping[str, float], metric: Metric, lower: bool) -> str:
    """Who holds the lowest (highest) of ``values`` (filter -> summary value), ties said as ties.

    "RC (0.0 %)", "RC and LISIC, both 0.0 %", "B, RC and LISIC, all 0.0 %"; a runner-up that prints
    the same is named ("LISIC's 0.0 % is higher before rounding").
    """
    keys = extremes(values, lower)
    if not keys:
        return "n/a"
    shown = format_value(values[keys[0]], metric)
    names = join_and([filter_name(k) for k in keys])
    if len(keys) == 1:
        text = f"{names} ({shown})"
    else:
        text = f"{names}, {'both' if len(keys) == 2 else 'all'} {shown}"
    alike = [
        filter_name(k) + "'s"
        for k, v in values.items()
        if k not in keys and not math.isnan(v) and format_value(v, metric) == shown
    ]
    if alike:
        side = "higher" if lower else "lower"
        verb = "is" if len(alike) == 1 else "are"
        text += f"; {join_and(alike)} {shown} {verb} {side} before rounding"
    return text


def per_setting(summary_df: pd.DataFrame, metric: Metric) -> dict[str, dict[str, float]]:
    """Setting -> filter -> the summary value of ``metric`` (NaN where the run lacks it)."""
    col = metric.summary_column
    out: dict[str, dict[str, float]] = {}
    for _, row in summary_df.iterrows():
        value = float(row[col]) if col in summary_df else math.nan
        out.setdefault(row["setting"], {})[row["filter"]] = value
    return out


def filter_text(spec: FilterSpec, label: str | None = None) -> str:
    """A filter of a study spec in words: "`key` = name (label) [param = value, ...]".

    The name only where it differs from the key, ``label`` (e.g. the paper's) where given.
    """
    extra = {k: v for k, v in spec.to_dict().items() if k not in ("name", "label")}
    text = f"`{spec.key}`"
    if spec.key != spec.name:
        text += f" = {spec.name}"
    if label is not None:
        text += f" ({label})"
    if extra:
        text += " [" + ", ".join(f"{k} = {v}" for k, v in extra.items()) + "]"
    return text


def world_text(world: WorldSpec) -> str:
    """A world of a study spec in words: "name (param = value, ...)", or its name alone."""
    params = {k: v for k, v in world.to_dict().items() if k != "name"}
    if not params:
        return world.name
    return world.name + " (" + ", ".join(f"{k} = {v}" for k, v in params.items()) + ")"


def figure_links(paths: Sequence[str | Path], out_dir: Path) -> tuple[list[str], list[str]]:
    """Figure files as links relative to the report's folder ``out_dir`` (POSIX form).

    The PNGs, which a report shows, and the other formats, which it links.
    """
    rel = [Path(os.path.relpath(Path(p), out_dir)).as_posix() for p in paths]
    pngs = [r for r in rel if r.lower().endswith(".png")]
    return pngs, [r for r in rel if not r.lower().endswith(".png")]
