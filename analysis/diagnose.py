"""Why our Table I cells differ from the paper's, on replayed missions of a run.

The metric definitions taken apart, where collisions happen, and how wrong the forecasts are.

``safeswarm diagnose RUN --missions K --out DIR`` (:func:`diagnose`, :func:`write_diagnosis`)
replays missions 0..K-1 of a run directory (:func:`safeswarm.experiment.replay`; the
trajectories are those of the study) and writes ``DIR/diagnosis.csv`` (one row per mission,
setting and filter) and ``DIR/diagnosis.md`` (the tables below). It measures three things.

Metric definitions, one ingredient at a time
    The paper's text (:func:`safeswarm.evaluation.metrics.evaluate`) and the authors' notebooks
    (:mod:`safeswarm.evaluation.paper_code`) define disconnection and lambda2_min on different
    graphs. :data:`VARIANTS` goes from one to the other, switching one ingredient per step::

        ``text``      G(q(t_k), R_com): metric distances |q_i - q_j| in the mission frame, every
                      recorded instant (600 s), threshold R_com; disconnected iff the graph has
                      more than one connected component at some instant; lambda2 the Fiedler
                      value (0 on a disconnected graph).
        ``hourly``    as ``text``, on the instants t_0 + 3600 s k only.
        ``r_eps``     as ``hourly``, threshold R_com - eps.
        ``degrees``   as ``r_eps``, with the notebook distance d_nb (east-west gaps scaled by
                      cos(lat) of the latitude in degrees read as radians).
        ``notebook``  as ``degrees``, lambda2 the second smallest *distinct* eigenvalue, and
                      disconnected iff its minimum < 1e-20 (the notebook's rule; a disconnected
                      graph whose zero eigenvalues come out exactly equal counts as connected).

    ``text`` reproduces the stored ``disconnection`` and ``lambda2_min``; ``notebook`` the
    stored ``paper_code_*`` columns (except that the notebook also cuts a trajectory at the
    first stranding: the table flags rows where that matters).

Collisions
    For each run with a pair closer than R_coll: the first such instant, whether one vessel
    of that pair is inside the target disk then, whether both had already been inside it by
    then, and the hours since the later of the two first arrivals.

Forecast error
    In FC-HC, along the run's own vessel positions at every recorded instant:
    e = |v_forecast(t, q) - v_truth(t, q)| (the forecast the predictive filters see, the
    issue valid at t) against |v_truth|, as root mean squares over vessel-instants.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr
from scipy.sparse.csgraph import connected_components
from tqdm import tqdm

from safeswarm.analysis.stats import AnalysisError
from safeswarm.analysis.tables import markdown_table
from safeswarm.config import SwarmParams
from safeswarm.evaluation.paper_code import (
    DISCONNECTION_THRESHOLD,
    distinct_lambda2,
    hourly_mask,
    notebook_distances,
)
from safeswarm.experiment import Run, build_world, replay
from safeswarm.graph import algebraic_connectivity, connectivity_tol, pairwise_distances
from safeswarm.trajectory import trajectory_mission, trajectory_params

__all__ = ["VARIANTS", "Variant", "diagnose", "write_diagnosis"]


@dataclass(frozen=True)
class Variant:
    """One graph definition of disconnection and lambda2_min (module doc)."""

    name: str
    hourly: bool
    r_eps: bool
    degrees: bool
    distinct: bool
    label: str


#: From the paper's text to the notebooks' definition, one ingredient per step.
VARIANTS: tuple[Variant, ...] = (
    Variant("text", False, False, False, False, "paper's text: 9 km, metric distance, 10 min"),
    Variant("hourly", True, False, False, False, "+ hourly samples"),
    Variant("r_eps", True, True, False, False, "+ threshold R_com - eps (8.7 km)"),
    Variant("degrees", True, True, True, False, "+ the notebook's degree distance"),
    Variant("notebook", True, True, True, True, "+ distinct-eigenvalue lambda2 (notebooks)"),
)


def _graph_metrics(
    q: np.ndarray, t: np.ndarray, traj: xr.Dataset, params: SwarmParams
) -> dict[str, float]:
    """``disconnection_<v>`` and ``lambda2_min_<v>`` for each :data:`VARIANTS` entry."""
    frame = trajectory_mission(traj).frame
    if frame is not None:
        lon, lat = frame.to_lonlat(q[..., 0], q[..., 1])
    n = q.shape[1]
    out: dict[str, float] = {}
    for v in VARIANTS:
        radius = params.r_com - params.epsilon if v.r_eps else params.r_com
        keys = np.flatnonzero(hourly_mask(t)) if v.hourly else np.arange(t.size)
        lam2 = []
        for k in keys:
            if v.degrees and frame is not None:
                d = notebook_distances(lon[k], lat[k])
            else:
                d = pairwise_distances(q[k])
            adj = d < radius
            np.fill_diagonal(adj, False)
            if v.distinct:
                lam2.append(distinct_lambda2(adj))
            elif connected_components(adj, directed=False)[0] > 1:
                lam2.append(0.0)
            elif np.array_equal(adj, adj.T):
                lam2.append(float(algebraic_connectivity(adj.astype(float))))
            else:  # the degree distance is not symmetric: L of the directed graph
                laplacian = np.diag(adj.sum(axis=1)) - adj
                lam2.append(max(float(np.sort(np.linalg.eigvals(laplacian).real)[1]), 0.0))
        low = float(np.min(lam2)) if not np.any(np.isnan(lam2)) else math.nan
        limit = DISCONNECTION_THRESHOLD if v.distinct else connectivity_tol(n)
        out[f"disconnection_{v.name}"] = math.nan if math.isnan(low) else float(low <= limit)
        out[f"lambda2_min_{v.name}"] = abs(low) if v.distinct else low
    return out


def _collision(q: np.ndarray, t: np.ndarray, traj: xr.Dataset, r_coll: float) -> dict:
    """The first instant with a pair closer than ``r_coll``, and where the pair stood then.

    Its time, whether one of the two is inside the target disk then, whether both had been inside it
    by then, and the hours since the later of their first arrivals.
    """
    mission = trajectory_mission(traj)
    inside = np.linalg.norm(q - mission.target_xy, axis=2) <= mission.target_radius
    n = q.shape[1]
    iu, ju = np.triu_indices(n, k=1)
    for k in range(t.size):
        gaps = np.linalg.norm(q[k, iu] - q[k, ju], axis=1)
        hit = np.flatnonzero(gaps <= r_coll)
        if hit.size:
            i, j = iu[hit[0]], ju[hit[0]]
            arrived = inside[: k + 1, [i, j]].any(axis=0)
            later = max(int(np.argmax(inside[:, i])), int(np.argmax(inside[:, j])))
            return {
                "collision_hours": (t[k] - t[0]) / 3600.0,
                "collision_in_target": bool(inside[k, [i, j]].any()),
                "collision_after_arrival": bool(arrived.all()),
                "collision_hours_after_arrival": (
                    (t[k] - t[later]) / 3600.0 if arrived.all() else math.nan
                ),
            }
    return {
        "collision_hours": math.nan,
        "collision_in_target": math.nan,
        "collision_after_arrival": math.nan,
        "collision_hours_after_arrival": math.nan,
    }


def _forecast_error(q: np.ndarray, t: np.ndarray, truth, forecast) -> dict[str, float]:
    """RMS of |v_forecast - v_truth| and of |v_truth| over the vessel-instants [m/s]."""
    err, speed = [], []
    for k in range(t.size):
        vt = np.asarray(truth.velocity(float(t[k]), q[k]), float)
        vf = np.asarray(forecast.velocity(float(t[k]), q[k]), float)
        err.append(np.sum((vf - vt) ** 2, axis=1))
        speed.append(np.sum(vt**2, axis=1))
    return {
        "forecast_rmse": float(np.sqrt(np.mean(np.concatenate(err)))),
        "truth_rms_speed": float(np.sqrt(np.mean(np.concatenate(speed)))),
    }


def diagnose(
    run_dir: str | Path | Run,
    missions: int,
    filters: Sequence[str] | None = None,
    progress: bool = True,
) -> pd.DataFrame:
    """Replay missions 0..``missions``-1 of a run in every setting and measure (module doc).

    Parameters
    ----------
    run_dir : path or Run
        A run directory (finished or not; the missions replayed must be in it).
    missions : int
        Number of missions, from mission 0.
    filters : sequence of str, optional
        Filter keys (default: every filter of the study).
    progress : bool
        Show a progress bar.

    Returns
    -------
    DataFrame
        One row per mission, setting and filter: ``mission``, ``setting``, ``filter``, the
        stored ``disconnection``, ``lambda2_min``, ``paper_code_disconnection``,
        ``paper_code_lambda2_min`` and ``collision`` of that run, ``stranded`` (a vessel
        stranded before the end: the notebook cut the trajectory there), the
        ``disconnection_<variant>`` / ``lambda2_min_<variant>`` columns of :data:`VARIANTS`,
        the collision columns and, in FC-HC, ``forecast_rmse`` and ``truth_rms_speed``
        [m/s].

    Raises
    ------
    AnalysisError
        ``missions`` not in 1..(missions of the run).
    """
    run = run_dir if isinstance(run_dir, Run) else Run.open(run_dir)
    if not 1 <= missions <= run.n_missions:
        raise AnalysisError(f"diagnose: missions must be in 1..{run.n_missions}, got {missions}")
    stored = run.results.set_index(["mission", "setting", "filter"])
    world = build_world(run.spec)
    rows = []
    jobs = [(i, s) for i in range(missions) for s in run.spec.settings]
    for index, setting in tqdm(jobs, desc="replaying", unit="run", disable=not progress):
        trajs, truth = replay(run, index, setting, filters)
        forecast = None
        for key, traj in trajs.items():
            params = trajectory_params(traj)
            q = np.asarray(traj["position"].transpose("time", "agent", "component").values)
            t = np.asarray(traj["time"].values, float)
            row = {"mission": index, "setting": setting, "filter": key}
            have = stored.loc[(index, setting, key)]
            for col in ("collision", "disconnection", "lambda2_min"):
                row[col] = have[col]
                row[f"paper_code_{col}"] = have.get(f"paper_code_{col}", math.nan)
            row["stranded"] = bool(np.asarray(traj["stranded"].values).any())
            row |= _graph_metrics(q, t, traj, params)
            row |= _collision(q, t, traj, params.r_coll)
            if setting != "hc-hc":
                if forecast is None:
                    mission = trajectory_mission(traj)
                    forecast = world.forecast(mission, index, run.spec.seed).filters
                row |= _forecast_error(q, t, truth, forecast)
            rows.append(row)
    return pd.DataFrame(rows)


def _pct(x: pd.Series) -> str:
    x = x.dropna().astype(float)
    return f"{100 * x.mean():.1f} %" if len(x) else "—"


def write_diagnosis(df: pd.DataFrame, out: str | Path, command: str = "") -> Path:
    """Write ``out/diagnosis.csv`` and ``out/diagnosis.md`` from :func:`diagnose`'s frame.

    The Markdown holds three tables: disconnection rate and mean lambda2_min per :data:`VARIANTS`
    step; where collisions happen; forecast error. Returns the Markdown path.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    df.to_csv(out / "diagnosis.csv", index=False)
    n = df["mission"].nunique()
    groups = df.groupby(["setting", "filter"], sort=False)
    lines = [
        f"# Table I cells taken apart: {n} replayed missions\n",
        f"Made by `{command}`.\n" if command else "",
        "## Disconnection rate and mean lambda2_min, one definition ingredient at a time\n",
        "Each row switches one ingredient from the line above (`analysis/diagnose.py`). "
        "`stored` columns: the study's own rows of the same runs (text definition and "
        "notebook definition), which the first and last steps must reproduce.\n",
    ]
    head = ["setting", "filter", *(v.label for v in VARIANTS), "stored text", "stored notebook"]
    body = []
    for (setting, key), g in groups:
        body.append(
            [setting.upper(), f"`{key}`"]
            + [
                f"{_pct(g[f'disconnection_{v.name}'])} / {g[f'lambda2_min_{v.name}'].mean():.3g}"
                for v in VARIANTS
            ]
            + [
                f"{_pct(g['disconnection'])} / {g['lambda2_min'].mean():.3g}",
                f"{_pct(g['paper_code_disconnection'])} / "
                f"{g['paper_code_lambda2_min'].abs().mean():.3g}",
            ]
        )
    lines.append(_md_rows(head, body))
    lines.append(
        "\nCells: disconnection rate / mean lambda2_min. Runs with a stranded vessel (the "
        f"notebook cut them at the stranding): {int(df['stranded'].sum())} of {len(df)}.\n"
    )
    lines.append("## Where collisions happen\n")
    body = []
    for (setting, key), g in groups:
        hit = g.dropna(subset=["collision_hours"])
        after = hit["collision_after_arrival"].astype(bool)
        body.append(
            [
                setting.upper(),
                f"`{key}`",
                f"{len(hit)} of {len(g)}",
                f"{hit['collision_in_target'].astype(bool).sum()} of {len(hit)}"
                if len(hit)
                else "—",
                f"{after.sum()} of {len(hit)}" if len(hit) else "—",
                f"{hit['collision_hours'].median():.0f} h" if len(hit) else "—",
                f"{hit.loc[after, 'collision_hours_after_arrival'].median():.1f} h"
                if after.any()
                else "—",
            ]
        )
    lines.append(
        _md_rows(
            [
                "setting",
                "filter",
                "runs with a collision",
                "a vessel of the pair inside the target",
                "both vessels had reached the target",
                "median first collision",
                "median time after the later arrival",
            ],
            body,
        )
    )
    fc = df.dropna(subset=["forecast_rmse"]) if "forecast_rmse" in df else df.iloc[:0]
    if len(fc):
        lines.append("\n## Forecast error along the vessels (FC-HC)\n")
        per_run = fc.groupby(["mission", "filter"])[["forecast_rmse", "truth_rms_speed"]]
        body = []
        for key, g in per_run.mean().groupby(level="filter", sort=False):
            body.append(
                [
                    f"`{key}`",
                    f"{g['forecast_rmse'].median():.3f}",
                    f"{g['forecast_rmse'].quantile(0.9):.3f}",
                    f"{g['truth_rms_speed'].median():.3f}",
                ]
            )
        lines.append(
            _md_rows(
                [
                    "filter",
                    "median over missions of the RMS forecast error [m/s]",
                    "90th percentile [m/s]",
                    "median RMS current speed [m/s]",
                ],
                body,
            )
        )
    path = out / "diagnosis.md"
    path.write_text("\n".join(line for line in lines if line) + "\n")
    return path


def _md_rows(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    return markdown_table(header, rows).rstrip("\n")
