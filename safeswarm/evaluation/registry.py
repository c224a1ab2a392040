"""The one registry of the columns of a results row: a :class:`Metric` each.

:data:`METRICS` maps each column of a results row (one mission x setting x filter) to its
unit, dtype, display unit and scale, direction of "better", statistical test and table
headers. Every summary, table, test and figure axis of the package and of ``analysis`` is
derived from it; :data:`UNITS` gives the units of the columns :func:`evaluate` computes.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Literal

__all__ = ["METRICS", "UNITS", "Metric"]


@dataclass(frozen=True)
class Metric:
    """One column of a results row: its unit, how it is summarised, tested and shown.

    Parameters
    ----------
    column : str
        Column of a results row (a key of :func:`evaluate`'s dict, or one the study runner
        adds).
    unit : str
        Unit of the stored value: SI, ``"bool"`` for indicators, ``"-"`` dimensionless
        (``filter_ms_per_step`` is in ms, as its name says).
    kind : {"indicator", "count", "float"}
        Stored as nullable boolean, nullable integer or float64. The summary gives the rate
        (fraction of runs) of an indicator and the mean of the others.
    label : str
        What a summary value is called in tables: "collision rate", "mean IPM".
    symbol : str
        What one run's value is called on plot axes (default: ``column``).
    source : {"evaluate", "runner"}
        Returned by :func:`evaluate`, or added to each row by the study runner.
    display_unit : str
        Unit of summaries, tables and axes when it is not ``unit`` (e.g. "km").
    scale : float
        Display value = stored value x ``scale`` (1e-3 for metres shown in km).
    percent : bool
        A fraction that text tables print in percent (the summary keeps the fraction).
    better : {"lower", "higher"} or None
        Direction of "better"; None for descriptive columns.
    test : {"z", "welch"} or None
        Two-sample test between filters: pooled z test of proportions (indicators) or
        Welch's t test of means; None: not tested. Tested metrics have standard errors in
        the summary.
    stem : str
        Name of its summary columns before the display unit (default: ``column``).
    header : str
        Header in :func:`~safeswarm.experiment.results_summary.format_summary` ("": not
        shown there).
    digits : int
        Significant digits in that text table.
    markdown, latex : str
        Headers in the paper's Table I ("" : not in Table I).
    optional : bool
        Left out of summaries when the results lack the column (older runs).
    """

    column: str
    unit: str
    kind: Literal["indicator", "count", "float"]
    label: str
    symbol: str = ""
    source: Literal["evaluate", "runner"] = "evaluate"
    display_unit: str = ""
    scale: float = 1.0
    percent: bool = False
    better: Literal["lower", "higher"] | None = None
    test: Literal["z", "welch"] | None = None
    stem: str = ""
    header: str = ""
    digits: int = 3
    markdown: str = ""
    latex: str = ""
    optional: bool = False

    @property
    def lower_is_better(self) -> bool:
        """True when a lower value is better (False also for descriptive columns)."""
        return self.better == "lower"

    @property
    def shown_unit(self) -> str:
        """Unit of the displayed values: ``display_unit``, else ``unit``."""
        return self.display_unit or self.unit

    @property
    def summary_column(self) -> str:
        """``<stem>[_<display unit>]_rate`` for an indicator, ``..._mean`` otherwise."""
        stem = self.stem or self.column
        if self.display_unit:
            stem += f"_{self.display_unit}"
        return stem + ("_rate" if self.kind == "indicator" else "_mean")

    @property
    def sem_column(self) -> str:
        """Summary column of the standard error: ``<rate>_sem`` or ``<stem>_sem``."""
        return self.summary_column.removesuffix("_mean") + "_sem"

    def to_display(self, value: Any) -> Any:
        """``value`` (scalar or array, in ``unit``) in the display unit: value x ``scale``."""
        return value * self.scale

    def printed(self, value: Any) -> Any:
        """A summary value as text tables print it: x 100 (percent) for a percent metric."""
        return value * 100 if self.percent else value

    def axis_label(self, *, summary: bool = False) -> str:
        """Axis label of one run's values, or with ``summary`` of the summary's.

        E.g. "IPM [vessels]", "mean d_min(T) [km]"; no unit on rates and dimensionless values.
        """
        if not summary:
            return f"{self.symbol or self.column} [{self.shown_unit}]"
        if self.kind == "indicator" or self.shown_unit == "-":
            return self.label
        return f"{self.label} [{self.shown_unit}]"


def _energy_fraction(column: str, label: str, symbol: str) -> Metric:
    """A fraction of steps the runner's energy check (:mod:`.theory`) writes, in percent."""
    return Metric(column, "-", "float", label, symbol, source="runner", percent=True, optional=True)


def _registry(*metrics: Metric) -> MappingProxyType[str, Metric]:
    return MappingProxyType({m.column: m for m in metrics})


#: The metric registry: every column of :func:`evaluate` (in its order), then the row
#: columns the study runner adds. Summaries, tables, tests and axes derive from it.
METRICS: MappingProxyType[str, Metric] = _registry(
    Metric("n_agents", "vessels", "count", "fleet size", "N"),
    Metric("duration", "s", "float", "mission duration", "T"),
    Metric(
        "collision", "bool", "indicator", "collision rate", percent=True, better="lower",
        test="z", header="coll. %", markdown="Coll. ↓", latex=r"Coll. $\downarrow$",
    ),
    Metric("min_pair_distance", "m", "float", "minimum pair distance", "min pair distance"),
    Metric(
        "disconnection", "bool", "indicator", "disconnection rate", percent=True,
        better="lower", test="z", header="disconn. %", markdown="Disconn. ↓",
        latex=r"Disconn. $\downarrow$",
    ),
    Metric(
        "lambda2_min", "-", "float", "mean lambda2_min", "λ₂ min", better="higher",
        test="welch", header="mean l2_min", markdown="μ(λ2_min) ↑",
        latex=r"$\mu(\lambda_2^{min}) \uparrow$",
    ),
    Metric(
        "ipm", "vessels", "float", "mean IPM", "IPM", better="lower", test="welch",
        header="mean IPM", markdown="μ(IPM) ↓", latex=r"$\mu(\textsc{IPM}) \downarrow$",
    ),
    Metric(
        "dmin_target", "m", "float", "mean d_min(T)", "d_min(T)", display_unit="km",
        scale=1e-3, better="lower", test="welch", header="centroid d_min km",
        markdown="μ(d_min(T)) ↓", latex=r"$\mu(d_{min}(\mathcal{T})) \downarrow$ [km]",
    ),
    Metric(
        "reached_fraction", "-", "float", "reached", "reached fraction", percent=True,
        better="higher", header="reached %",
    ),
    Metric("mean_time_to_target", "s", "float", "mean time to target", better="lower"),
    Metric(
        "mean_interference", "-", "float", "interference", "|u - u_perf| / u_max",
        stem="interference", header="interf.",
    ),
    Metric("mean_weight", "-", "float", "mean safety weight", "safety weight"),
    Metric("stranded_count", "vessels", "count", "stranded vessels", better="lower"),
    Metric("steps_relaxed", "vessel-steps", "count", "relaxed vessel-steps"),
    Metric("steps_failed", "vessel-steps", "count", "failed vessel-steps", better="lower"),
    Metric(
        "failure_rate", "-", "float", "filter failure rate", "failure rate",
        better="lower", header="fail rate", digits=2,
    ),
    Metric("steps_ok", "vessel-steps", "count", "OK vessel-steps", source="runner"),
    *(
        _energy_fraction(column, label, symbol)
        for column, label, symbol in (
            ("energy_holds_fraction", "energy decrease holds", "Eq. 10 holds"),
            ("energy_implication_ok_fraction", "energy implication ok", "Eq. 10 ⇒ dH_i/dt ≤ 0"),
            (
                "energy_predicted_steps_fraction",
                "steps with Eq. 10 fleet-wide",
                "Eq. 10 holds for all vessels",
            ),
            (
                "energy_predicted_decreased_fraction",
                "predicted steps where H fell",
                "H fell | Eq. 10 fleet-wide",
            ),
            (
                "energy_steps_decreased_fraction",
                "steps where H fell",
                "H fell (steps without edge changes)",
            ),
            (
                "energy_implication_where_holds_fraction",
                "energy implication where Eq. 10 holds",
                "dH_i/dt ≤ 0 | Eq. 10",
            ),
            (
                "energy_unpredicted_decreased_fraction",
                "other steps where H fell",
                "H fell | not Eq. 10 fleet-wide",
            ),
        )
    ),
    *(
        Metric(column, unit, "count", label, source="runner", optional=True)
        for column, unit, label in (
            ("energy_vessel_steps", "vessel-steps", "vessel-steps checked"),
            ("energy_holds_count", "vessel-steps", "vessel-steps meeting Eq. 10"),
            ("energy_implication_failures", "vessel-steps", "Eq. 10 held, dH_i/dt > 0"),
            ("energy_comparable_steps", "steps", "steps without edge changes"),
            ("energy_predicted_steps", "steps", "steps with Eq. 10 fleet-wide (count)"),
            ("energy_comparable_decreased_steps", "steps", "steps where H fell (count)"),
            ("energy_predicted_decreased_steps", "steps", "predicted steps where H fell (count)"),
        )
    ),
    Metric("hj_reused", "bool", "indicator", "HJ tube reused", source="runner"),
    Metric(
        "data_box_widenings", "-", "count", "data box widenings", source="runner",
        optional=True,
    ),
    Metric(
        "filter_ms_per_step", "ms", "float", "filter ms/step", "filter time per step",
        source="runner", header="ms/step",
    ),
)  # fmt: skip

#: Units of the fields returned by :func:`evaluate` (``"-"``: dimensionless), from
#: :data:`METRICS`.
UNITS: MappingProxyType[str, str] = MappingProxyType(
    {c: m.unit for c, m in METRICS.items() if m.source == "evaluate"}
)
