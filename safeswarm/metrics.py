"""Per-mission metrics of a trajectory (paper Sec. II-D) plus performance and solver counts.

:func:`evaluate` reduces a trajectory (the Dataset of :func:`safeswarm.sim.trajectory_dataset`)
to one flat ``dict`` -- one row of a results table. :func:`time_series` gives the per-instant
quantities it reduces (for plots). Every quantity is evaluated at the recorded instants
t_0 < ... < t_K only; what happens between two instants (600 s apart in the simulator) is not
seen, so e.g. two vessels that cross between samples do not count as a collision.

:data:`METRICS` is the one registry of the columns of a results row (a :class:`Metric` each):
unit, dtype, display unit and scale, direction of "better", statistical test and table
headers. Every summary, table, test and figure axis of the package and of ``analysis`` is
derived from it.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Literal

import numpy as np
import xarray as xr

from safeswarm.config import SwarmParams
from safeswarm.filters.base import FilterStatus
from safeswarm.graph import (
    algebraic_connectivity,
    connectivity_tol,
    isolated_count,
    pairwise_distances,
)
from safeswarm.sim import trajectory_mission, trajectory_params

__all__ = ["METRICS", "UNITS", "Metric", "evaluate", "time_series"]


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
        Header in :func:`safeswarm.experiment.table.format_summary` ("" : not shown there).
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
        """Axis label of one run's values, "IPM [vessels]", or with ``summary`` of the
        summary's, "mean d_min(T) [km]" (no unit on rates and dimensionless values)."""
        if not summary:
            return f"{self.symbol or self.column} [{self.shown_unit}]"
        if self.kind == "indicator" or self.shown_unit == "-":
            return self.label
        return f"{self.label} [{self.shown_unit}]"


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
        scale=1e-3, better="lower", test="welch", header="mean d_min km",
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
    Metric(
        "energy_holds_fraction", "-", "float", "energy decrease holds", "Eq. 10 holds",
        source="runner", percent=True, optional=True,
    ),
    Metric(
        "energy_implication_ok_fraction", "-", "float", "energy implication ok",
        "Eq. 10 ⇒ dH_i/dt ≤ 0", source="runner", percent=True, optional=True,
    ),
    Metric("hj_reused", "bool", "indicator", "HJ tube reused", source="runner"),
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


def time_series(traj: xr.Dataset, params: SwarmParams | None = None) -> xr.Dataset:
    """Per-instant graph and target quantities of a trajectory.

    Returns a Dataset on the trajectory's ``time`` coordinate with ``lambda2`` [-] (Fiedler
    value of the threshold graph G(q(t), R_com)), ``isolated`` [vessels] (vertices of degree
    0), ``min_pair_distance`` [m] (min_{i<j} |q_i - q_j|, +inf for one vessel) and
    ``target_distance`` [m] (max(|centroid(t) - target| - target_radius, 0)).
    """
    params = trajectory_params(traj) if params is None else params
    mission = trajectory_mission(traj)
    q = np.asarray(traj["position"].transpose("time", "agent", "component").values, float)
    n = q.shape[1]
    d = pairwise_distances(q)
    adj = (d < params.r_com) & ~np.eye(n, dtype=bool)  # graph.adjacency, from the same d
    iu = np.triu_indices(n, k=1)
    dmin = d[:, iu[0], iu[1]].min(axis=1) if n > 1 else np.full(q.shape[0], np.inf)
    centroid = q.mean(axis=1)
    gap = np.linalg.norm(centroid - mission.target_xy, axis=1) - mission.target_radius
    return xr.Dataset(
        {
            "lambda2": ("time", np.atleast_1d(algebraic_connectivity(adj))),
            "isolated": ("time", np.atleast_1d(isolated_count(adj))),
            "min_pair_distance": ("time", dmin, {"units": "m"}),
            "target_distance": ("time", np.maximum(gap, 0.0), {"units": "m"}),
        },
        coords={"time": traj["time"]},
    )


def evaluate(traj: xr.Dataset, params: SwarmParams | None = None) -> dict[str, float | int | bool]:
    """Metrics of one mission, as a flat dict (one row of a results table).

    Notation: recorded instants t_0 < ... < t_K (``traj.time`` [s]), positions q_i(t_k),
    N vessels, target disk (c, r) of the stored mission. ``params`` defaults to the
    trajectory's own (``attrs["params"]``). Plain Python ``bool``/``int``/``float`` values:

    ``n_agents`` [vessels]
        N.
    ``duration`` [s]
        T = t_K - t_0.
    ``collision`` [bool], ``min_pair_distance`` [m]
        d_min = min_k min_{i<j} |q_i - q_j|; collision iff d_min <= R_coll (the paper's
        constraint d > R_coll is violated). For N = 1: d_min = inf, no collision.
    ``disconnection`` [bool], ``lambda2_min`` [-]
        lambda2_min = min_k lambda_2(L(G(q(t_k), R_com))) (paper Eq. 6); disconnection iff
        lambda2_min <= tau(N) = 1e-9 N (:func:`safeswarm.graph.connectivity_tol`).
    ``ipm`` [vessels]
        Isolated platform metric (paper Eq. 7), (1/T) int M(t) dt with M the number of
        degree-0 vertices of the threshold graph. M is held constant from t_k to t_{k+1}
        (left rectangles, like the simulator's sample-and-hold control), so
        IPM = sum_{k<K} M(t_k) (t_{k+1} - t_k) / T; M(t_K) carries no weight. For K = 0,
        IPM = M(t_0).
    ``dmin_target`` [m]
        min_k max(|centroid(t_k) - c| - r, 0), centroid = mean_i q_i.
    ``reached_fraction`` [-], ``mean_time_to_target`` [s]
        Fraction of vessels with |q_i(t_k) - c| <= r at some instant; mean over those vessels
        of (first such t_k) - t_0, NaN if none reached.
    ``mean_interference`` [-]
        mean over all vessel-instants of |u_i - u_perf,i| / U_max,i.
    ``mean_weight`` [-]
        mean over all vessel-instants of the safety weight.
    ``stranded_count`` [vessels]
        Vessels stranded at t_K.
    ``steps_relaxed``, ``steps_failed`` [vessel-steps], ``failure_rate`` [-]
        Number of vessel-instants with filter status RELAXED / FAILED, and the fraction of
        vessel-instants FAILED.
    ``mode_fraction_<name>`` [-]
        Only for filters with modes (e.g. the reactive baseline): fraction of vessel-instants
        spent in each mode.
    """
    params = trajectory_params(traj) if params is None else params
    mission = trajectory_mission(traj)
    dims = ("time", "agent", "component")
    q = np.asarray(traj["position"].transpose(*dims).values, float)
    t = np.asarray(traj["time"].values, float)
    nt, n = q.shape[:2]
    series = time_series(traj, params)

    duration = float(t[-1] - t[0])
    isolated = series["isolated"].values.astype(float)
    ipm = float(isolated[:-1] @ np.diff(t) / duration) if nt > 1 else float(isolated[0])

    lam2_min = float(series["lambda2"].min())
    d_min = float(series["min_pair_distance"].min())

    inside = np.linalg.norm(q - mission.target_xy, axis=2) <= mission.target_radius
    reached = inside.any(axis=0)
    first = t[np.argmax(inside, axis=0)] - t[0]
    mean_ttt = float(first[reached].mean()) if reached.any() else float("nan")

    du = traj["u"].transpose(*dims).values - traj["u_perf"].transpose(*dims).values
    interference = np.hypot(du[..., 0], du[..., 1]) / params.u_max_array(n)
    status = traj["status"].transpose("time", "agent").values
    n_failed = int(np.count_nonzero(status == FilterStatus.FAILED))

    metrics: dict[str, float | int | bool] = {
        "n_agents": int(n),
        "duration": duration,
        "collision": bool(d_min <= params.r_coll),
        "min_pair_distance": d_min,
        "disconnection": bool(lam2_min <= connectivity_tol(n)),
        "lambda2_min": lam2_min,
        "ipm": ipm,
        "dmin_target": float(series["target_distance"].min()),
        "reached_fraction": float(reached.mean()),
        "mean_time_to_target": mean_ttt,
        "mean_interference": float(interference.mean()),
        "mean_weight": float(traj["weight"].mean()),
        "stranded_count": int(np.count_nonzero(traj["stranded"].isel(time=-1).values)),
        "steps_relaxed": int(np.count_nonzero(status == FilterStatus.RELAXED)),
        "steps_failed": n_failed,
        "failure_rate": n_failed / status.size,
    }
    if "mode" in traj:
        mode = traj["mode"].values
        for index, name in enumerate(traj["mode"].attrs["flag_meanings"].split()):
            metrics[f"mode_fraction_{name}"] = float(np.mean(mode == index))
    return metrics
