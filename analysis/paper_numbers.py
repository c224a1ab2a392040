"""The paper's published results (:data:`PAPER_CITATION`, Table I and Sec. V-B), as data.

Filter keys map to the paper's controllers: ``passthrough`` = mt-HJR-B, ``reactive`` =
mt-HJR-RC, ``lisic`` = mt-HJR-LISIC. Rates are fractions (0-1), d_min(T) is in km. The
paper's p-values come from one-sided tests of LISIC against RC over 1000 missions; its
disconnection p-values are exactly those of a pooled z test on its rounded rates with
n = 1000 (99 vs 448 and 99 vs 580 disconnections give 6.3e-69 and 1.7e-114).

:data:`PAPER_CLAIMS` lists the paper's qualitative statements that
:func:`safeswarm.analysis.claims.check_claims` checks on a run.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Literal

import pandas as pd

from safeswarm.evaluation.metrics import Metric
from safeswarm.experiment.results_summary import SUMMARY_METRICS

__all__ = [
    "PAPER_CITATION",
    "PAPER_CLAIMS",
    "PAPER_LABELS",
    "PAPER_N_MISSIONS",
    "PAPER_P_VALUES",
    "PAPER_SETUP",
    "PAPER_SIGNIFICANT",
    "PAPER_TABLE1",
    "TABLE1_COLUMNS",
    "TABLE1_METRICS",
    "Claim",
    "PaperPValue",
    "PaperRow",
    "paper_table",
]

#: The paper, as the report and the README cite it (Markdown, with its arXiv link).
PAPER_CITATION = (
    "N. Hoischen, M. Wiggert and C. J. Tomlin, *Safe Connectivity Maintenance of "
    "Underactuated Multi-Agent Networks in Dynamic Oceanic Environments*, "
    "[arXiv:2307.01927](https://arxiv.org/abs/2307.01927)"
)

#: Filter key -> the paper's name of the controller.
PAPER_LABELS: MappingProxyType[str, str] = MappingProxyType(
    {"passthrough": "B", "reactive": "RC", "lisic": "LISIC"}
)

#: Missions per setting and filter in the paper.
PAPER_N_MISSIONS: int = 1000

#: The paper's set-up (Sec. V-A, Table II), for the side-by-side in the report.
PAPER_SETUP: MappingProxyType[str, str] = MappingProxyType(
    {
        "world": "Gulf of Mexico: HYCOM hindcasts (truth), Copernicus hindcasts (forecasts)",
        "missions": "1000 (start times April-December 2022)",
        "fleet size": "30 vessels",
        "duration": "144 h",
        "time step": "600 s",
        "settings": "hc-hc, fc-hc",
        "filters": "B (passthrough), RC (reactive), LISIC",
        "swarm": "u_max 0.1 m/s, R_com 9000 m, R_coll 100 m, eps 300 m, kappa 2, rho 1",
    }
)

#: The metrics of Table I (registry entries with Table I headers), in the paper's column
#: order.
TABLE1_COLUMNS: tuple[Metric, ...] = tuple(m for m in SUMMARY_METRICS if m.markdown)

#: Summary columns of Table I (:attr:`~safeswarm.evaluation.metrics.Metric.summary_column`), in the
#: paper's column order; the fields of :class:`PaperRow`.
TABLE1_METRICS: tuple[str, ...] = tuple(m.summary_column for m in TABLE1_COLUMNS)


@dataclass(frozen=True)
class PaperRow:
    """One row of the paper's Table I (rates as fractions, d_min in km)."""

    setting: str
    filter: str
    collision_rate: float
    disconnection_rate: float
    ipm_mean: float
    lambda2_min_mean: float
    dmin_target_km_mean: float


#: The paper's Table I.
PAPER_TABLE1: tuple[PaperRow, ...] = (
    PaperRow("hc-hc", "passthrough", 0.685, 0.501, 0.37, 0.39, 0.0),
    PaperRow("hc-hc", "reactive", 0.0, 0.448, 0.19, 0.42, 0.14),
    PaperRow("hc-hc", "lisic", 0.007, 0.099, 0.05, 1.15, 5.90),
    PaperRow("fc-hc", "passthrough", 0.391, 0.705, 0.92, 0.23, 10.55),
    PaperRow("fc-hc", "reactive", 0.0, 0.58, 0.23, 0.30, 10.84),
    PaperRow("fc-hc", "lisic", 0.007, 0.099, 0.043, 1.15, 13.96),
)

#: (setting, filter, summary column) of the cells the paper marks with * (significantly
#: better, LISIC against RC).
PAPER_SIGNIFICANT: frozenset[tuple[str, str, str]] = frozenset(
    (setting, f, col)
    for setting in ("hc-hc", "fc-hc")
    for f, col in (
        ("lisic", "disconnection_rate"),
        ("lisic", "ipm_mean"),
        ("lisic", "lambda2_min_mean"),
        ("reactive", "dmin_target_km_mean"),
    )
)


@dataclass(frozen=True)
class PaperPValue:
    """A p-value of the paper: ``better`` significantly better than ``worse`` in ``metric``.

    ``bound`` is "=" for a reported value, "<" for an upper bound, and "n.s." where the
    paper says the difference is not significant (``p`` is then NaN).
    """

    setting: str
    metric: str
    better: str
    worse: str
    p: float
    bound: Literal["=", "<", "n.s."]


#: The paper's tests of LISIC against RC (metric names of
#: :data:`safeswarm.analysis.stats.TESTED_METRICS`).
PAPER_P_VALUES: tuple[PaperPValue, ...] = (
    PaperPValue("hc-hc", "disconnection", "lisic", "reactive", 6.3e-69, "="),
    PaperPValue("fc-hc", "disconnection", "lisic", "reactive", 1.7e-114, "="),
    *(
        PaperPValue(s, "collision", "lisic", "reactive", float("nan"), "n.s.")
        for s in ("hc-hc", "fc-hc")
    ),
    *(
        PaperPValue(s, m, "lisic", "reactive", 1e-30, "<")
        for s in ("hc-hc", "fc-hc")
        for m in ("ipm", "lambda2_min")
    ),
    *(PaperPValue(s, "dmin_target", "reactive", "lisic", 1e-40, "<") for s in ("hc-hc", "fc-hc")),
)


@dataclass(frozen=True)
class Claim:
    """A qualitative statement of the paper, checkable on any run.

    Kinds:

    - ``"better"``: ``filters[0]`` has a better ``metric`` than ``filters[1]``; with
      ``significant=True`` also significantly (one-sided test at alpha); with
      ``significant=False`` the paper says it is *not* significantly better.
    - ``"best"`` / ``"worst"``: ``filters[0]`` has the best / worst ``metric`` of the
      paper's three filters (strictly: a tie is not a best).
    - ``"gap_smaller"``: |metric(filters[0]) - metric(filters[1])| is smaller in
      ``setting`` than in ``other_setting``.

    ``metric`` is a key of :data:`safeswarm.analysis.stats.TESTED_METRICS`; ``source`` cites the
    paper.
    """

    kind: Literal["better", "best", "worst", "gap_smaller"]
    metric: str
    filters: tuple[str, ...]
    setting: str
    text: str
    source: str
    significant: bool | None = None
    other_setting: str = ""


def _claims() -> tuple[Claim, ...]:
    out: list[Claim] = []
    for s in ("hc-hc", "fc-hc"):
        out += [
            Claim("better", "disconnection", ("lisic", "reactive"), s,
                  "LISIC has a significantly lower disconnection rate than RC",
                  "Sec. V-B", significant=True),
            Claim("better", "collision", ("lisic", "reactive"), s,
                  "LISIC is not significantly better than RC at avoiding collisions",
                  "Sec. V-B", significant=False),
            Claim("better", "collision", ("reactive", "lisic"), s,
                  "RC has a (slightly) lower collision rate than LISIC", "Sec. V-C"),
            Claim("better", "ipm", ("lisic", "reactive"), s,
                  "LISIC has a significantly lower mean IPM than RC", "Sec. V-B",
                  significant=True),
            Claim("better", "lambda2_min", ("lisic", "reactive"), s,
                  "LISIC has a significantly higher mean lambda2_min than RC", "Sec. V-B",
                  significant=True),
            Claim("better", "dmin_target", ("reactive", "lisic"), s,
                  "RC has a significantly lower mean d_min(T) than LISIC", "Sec. V-B",
                  significant=True),
        ]  # fmt: skip
        for f in ("reactive", "lisic"):
            name = PAPER_LABELS[f]
            for metric, what in (
                ("collision", "a lower collision rate"),
                ("disconnection", "a lower disconnection rate"),
                ("ipm", "a lower mean IPM"),
                ("lambda2_min", "a higher mean lambda2_min"),
            ):
                out.append(
                    Claim("better", metric, (f, "passthrough"), s,
                          f"{name} has {what} than B", "Sec. V-B")
                )  # fmt: skip
        out += [
            Claim("best", "collision", ("reactive",), s,
                  "RC has the lowest collision rate", "Table I (bold)"),
            Claim("best", "disconnection", ("lisic",), s,
                  "LISIC has the lowest disconnection rate", "Table I (bold)"),
            Claim("best", "ipm", ("lisic",), s, "LISIC has the lowest mean IPM", "Sec. V-B"),
            Claim("best", "lambda2_min", ("lisic",), s,
                  "LISIC has the highest mean lambda2_min", "Sec. V-B"),
            Claim("best", "dmin_target", ("passthrough",), s,
                  "B has the lowest mean d_min(T)", "Table I (bold)"),
        ]  # fmt: skip
        out.append(
            Claim("worst", "collision", ("passthrough",), s,
                  "B has the highest collision rate", "Table I")
        )  # fmt: skip
    out.append(
        Claim("gap_smaller", "dmin_target", ("lisic", "reactive"), "fc-hc",
              "The d_min(T) gap between LISIC and RC is smaller in FC-HC than in HC-HC",
              "Sec. V-C", other_setting="hc-hc")
    )  # fmt: skip
    return tuple(out)


#: The paper's qualitative claims (see :class:`Claim`).
PAPER_CLAIMS: tuple[Claim, ...] = _claims()


def paper_table() -> pd.DataFrame:
    """The paper's Table I: columns setting, filter, paper_label and :data:`TABLE1_METRICS`."""
    rows = [
        {"setting": r.setting, "filter": r.filter, "paper_label": PAPER_LABELS[r.filter]}
        | {c: getattr(r, c) for c in TABLE1_METRICS}
        for r in PAPER_TABLE1
    ]
    return pd.DataFrame(rows)
