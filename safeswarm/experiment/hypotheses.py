"""Comparisons declared before a study runs: the ``[[hypotheses]]`` of a spec.

A confirmatory study states what it will judge before it sees a mission: each entry names a
candidate filter, a baseline filter of the same study, a metric with a direction of "better"
(:data:`~safeswarm.evaluation.metrics.METRICS`), the kind of claim and the number of missions
at which it is judged::

    [[hypotheses]]
    candidate = "lisic_rho3"          # filter keys of this study
    baseline = "lisic"
    metric = "disconnection"          # a rate (indicator) or a mean of the registry
    claim = "non-inferiority"         # or "superiority"
    margin = 0.03                     # in the metric's unit (a rate: a proportion), >= 0
    n_missions = 400                  # judged on missions 0..n_missions-1
    settings = ["hc-hc", "fc-hc"]     # default: every setting of the study
    alpha = 0.05                      # one family-wise level for all the entries
    fault = "links_p0.3_burst3"       # a study with fault levels: the level compared at

In a study with fault levels (``[[faults]]``) every entry names the level (its key in the
results' ``fault`` column) at which candidate and baseline are compared, both under the same
faults on the same missions; a study without them takes no ``fault``.

With "better" meaning lower (the rates, d_min(T)) and D = candidate - baseline on the same
missions, superiority claims D < 0 and non-inferiority claims D < margin; for a metric where
higher is better the signs turn (D > 0, D > -margin). Every (entry, setting) pair is one test
of one family, judged with Holm's correction at ``alpha``
(:mod:`safeswarm.analysis.hypotheses`). The entries are part of the spec, so they are written
to the run directory's ``spec.json`` when the study starts and a run cannot be resumed under
changed hypotheses (:class:`~safeswarm.experiment.rundir.store.RunStore` compares the specs).
"""

from __future__ import annotations

import math
import typing
from dataclasses import dataclass, fields
from typing import Any, Literal

from safeswarm.errors import StudyError
from safeswarm.evaluation.registry import METRICS
from safeswarm.experiment.spec_tables import checked_table, expect, is_int, is_list_of

__all__ = ["CLAIMS", "Claim", "Hypothesis", "hypothesis"]

#: The kinds of claim a hypothesis makes.
Claim = Literal["superiority", "non-inferiority"]
CLAIMS: tuple[Claim, ...] = typing.get_args(Claim)


@dataclass(frozen=True)
class Hypothesis:
    """One declared comparison (module docstring); checked against its study by the spec.

    Parameters
    ----------
    candidate, baseline : str
        Filter keys of the study (``FilterSpec.key``), different.
    metric : str
        A metric of the registry with a direction of "better" (``Metric.better``).
    claim : {"superiority", "non-inferiority"}
    margin : float
        Non-inferiority margin in the metric's unit, > 0; 0 for superiority.
    n_missions : int
        The number of missions (0..n_missions-1) the claim is judged on, >= 2.
    settings : tuple of str
        The settings judged (empty: every setting of the study).
    alpha : float
        Family-wise level in (0, 0.5).
    fault : str
        The fault level compared at (a study with fault levels), else empty.
    """

    candidate: str
    baseline: str
    metric: str
    claim: Claim
    n_missions: int
    margin: float = 0.0
    settings: tuple[str, ...] = ()
    alpha: float = 0.05
    fault: str = ""

    def __post_init__(self) -> None:
        for key in ("candidate", "baseline", "metric", "claim", "fault"):
            expect(isinstance(getattr(self, key), str), key, "a string", getattr(self, key))
        expect(is_int(self.n_missions), "n_missions", "an integer", self.n_missions)
        expect(is_list_of(self.settings, str), "settings", "a list of strings", self.settings)
        object.__setattr__(self, "settings", tuple(self.settings))
        for key in ("margin", "alpha"):
            value = getattr(self, key)
            number = isinstance(value, int | float) and not isinstance(value, bool)
            expect(number and math.isfinite(value), key, "a finite number", value)
        if self.candidate == self.baseline:
            raise StudyError(f"candidate and baseline are the same filter {self.candidate!r}")
        metric = METRICS.get(self.metric)
        if metric is None or metric.better is None:
            judged = sorted(k for k, m in METRICS.items() if m.better is not None)
            raise StudyError(f"metric: {self.metric!r} has no direction of better; use {judged}")
        if self.claim not in CLAIMS:
            raise StudyError(f"claim: expected one of {list(CLAIMS)}, got {self.claim!r}")
        if self.claim == "superiority" and self.margin != 0.0:
            raise StudyError(f"margin: a superiority claim has margin 0, got {self.margin!r}")
        if self.claim == "non-inferiority" and not self.margin > 0.0:
            raise StudyError(f"margin: a non-inferiority margin is > 0, got {self.margin!r}")
        if not self.n_missions >= 2:
            raise StudyError(f"n_missions: at least 2 missions, got {self.n_missions!r}")
        if not 0.0 < self.alpha < 0.5:
            raise StudyError(f"alpha: must lie in (0, 0.5), got {self.alpha!r}")

    @property
    def lower_is_better(self) -> bool:
        """Whether the metric's better direction is lower."""
        return METRICS[self.metric].better == "lower"

    def to_dict(self) -> dict[str, Any]:
        """The TOML table of this entry (the inverse of :func:`hypothesis`)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["settings"] = list(self.settings)
        d["margin"] = float(self.margin)
        if not self.fault:  # the spec.json of a study without faults stays as it was
            del d["fault"]
        return d


_KEYS = [f.name for f in fields(Hypothesis)]


def hypothesis(entry: Any, i: int) -> Hypothesis:
    """The :class:`Hypothesis` of the spec's ``hypotheses[i]`` table.

    Raises
    ------
    StudyError
        Not a table, unknown or missing keys, or a refused value, naming ``hypotheses[i]``.
    """
    where = f"hypotheses[{i}]"
    required = ("candidate", "baseline", "metric", "claim", "n_missions")
    table = checked_table(entry, where, _KEYS, required)
    try:
        return Hypothesis(**table)
    except StudyError as err:
        raise StudyError(f"{where}.{err}") from err
