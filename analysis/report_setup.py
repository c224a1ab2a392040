"""The set-up section of the Table I report.

The run's set-up beside the paper's, and where its rows were computed.

:func:`setup_section` gives the study's world, missions, fleet, duration, time step,
settings, filters, swarm and planner parameters beside the paper's (:data:`PAPER_SETUP`),
the provenance of the rows (``provenance.json``), for a Gulf of Mexico study how many
targets and vessel starts lie outside the basin, and the failed runs grouped by setting,
filter and place of the error.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from safeswarm.analysis.paper_numbers import PAPER_LABELS, PAPER_SETUP
from safeswarm.analysis.report_text import error_line, filter_text, start_time, world_text
from safeswarm.analysis.stats import AnalysisError
from safeswarm.analysis.tables import markdown_table
from safeswarm.experiment import Run
from safeswarm.experiment.provenance import format_provenance
from safeswarm.missions import Mission
from safeswarm.ocean.synthetic import in_gulf_basin

__all__ = ["setup_section"]


def setup_section(run: Run) -> str:
    """The "Set-up" section: the run's set-up beside the paper's.

    Then the provenance of its rows, where a Gulf study's missions lie, and its failed runs.
    """
    spec = run.spec
    filters = [filter_text(f, PAPER_LABELS.get(f.key)) for f in spec.filters]
    mission_text = f"{run.results['mission'].nunique()} (seed {spec.seed})"
    if spec.missions_file:
        mission_text += f", from {spec.missions_file}"
    rows = [
        ("world", world_text(spec.world), PAPER_SETUP["world"]),
        ("missions", mission_text, PAPER_SETUP["missions"]),
        ("fleet size", f"{spec.n_agents} vessels", PAPER_SETUP["fleet size"]),
        ("duration", f"{spec.hours} h", PAPER_SETUP["duration"]),
        (
            "time step",
            f"{spec.sim.dt} s (substep {spec.sim.substep} s)",
            PAPER_SETUP["time step"],
        ),
        ("settings", ", ".join(spec.settings), PAPER_SETUP["settings"]),
        ("filters", "; ".join(filters), PAPER_SETUP["filters"]),
        (
            "swarm",
            ", ".join(f"{k} {v}" for k, v in spec.swarm.to_dict().items()),
            PAPER_SETUP["swarm"],
        ),
        (
            "planner",
            "mt-HJR, " + ", ".join(f"{k} {v}" for k, v in spec.planner.to_dict().items()),
            "mt-HJR",
        ),
    ]
    text = "## Set-up\n\n" + markdown_table(["", "this run", "paper"], rows)
    text += "\nWhere the rows were computed (`provenance.json`):\n\n" + markdown_table(
        ["", "this run"], format_provenance(run.provenance)
    )
    if spec.world.name == "gulf":
        text += "\n" + _gulf_missions_text(run.missions)
    errors = run.results["error"].fillna("").astype(str)
    failed = run.results[errors != ""]
    text += (
        f"\nRuns: {len(run.results)} (mission x setting x filter), {len(failed)} failed "
        "(counted in the tables, left out of every statistic).\n"
    )
    if len(failed):
        text += "\n" + _failures_table(failed, run.missions)
    return text


def _gulf_missions_text(missions: Sequence[Mission | None]) -> str:
    """Where the missions of a Gulf study lie: targets and vessel starts in and out of the basin.

    Counted inside and outside :func:`safeswarm.ocean.synthetic.in_gulf_basin` (the basin west of
    Florida and north of Cuba).
    """
    sampled = [m for m in missions if m is not None]
    targets_out = starts_out = missions_out = n_starts = 0
    for m in sampled:
        if m.frame is None:
            raise AnalysisError(f"mission {m.name!r} of a Gulf study has no geographic frame")
        x = np.concatenate([[m.target[0]], m.starts[:, 0]])
        y = np.concatenate([[m.target[1]], m.starts[:, 1]])
        inside = in_gulf_basin(*m.frame.to_lonlat(x, y))
        targets_out += int(not inside[0])
        starts_out += int(np.count_nonzero(~inside[1:]))
        missions_out += int(not inside.all())
        n_starts += m.n_agents
    unsampled = len(missions) - len(sampled)
    basin = "the Gulf basin (`safeswarm.ocean.synthetic.in_gulf_basin`)"
    if missions_out == 0:
        text = (
            f"Where the missions lie: all {len(sampled)} targets and all {n_starts} vessel "
            f"starts lie inside {basin}"
        )
    else:
        text = (
            f"Where the missions lie: {targets_out} of the {len(sampled)} targets and "
            f"{starts_out} of the {n_starts} vessel starts (in {missions_out} missions) lie "
            f"outside {basin}, the others inside"
        )
    if unsampled:
        text += f"; {unsampled} missions could not be sampled (their rows carry the error)"
    return text + ".\n"


def _failures_table(failed: pd.DataFrame, missions: Sequence[Mission | None]) -> str:
    """The failed runs as Markdown, grouped by setting, filter and place of the error.

    With the first failed mission's start (UTC for a geographic mission) and the first error's first
    line (:func:`error_line`).
    """
    where = "error_where" if "error_where" in failed else "error"
    rows = []
    for (setting, name, place), group in failed.groupby(["setting", "filter", where], sort=False):
        first = group.iloc[0]
        index = int(first["mission"])
        mission = missions[index]
        start = "not sampled" if mission is None else start_time(mission)
        rows.append(
            (setting, name, error_line(str(place)), len(group), f"{index} ({start})",
             error_line(str(first["error"])))
        )  # fmt: skip
    header = ["setting", "filter", "where", "failed runs", "first failed mission", "first error"]
    return markdown_table(header, rows)
