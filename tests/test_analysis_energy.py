"""The energy check reported honestly (safeswarm.analysis.energy, the counts of
safeswarm.evaluation.theory.energy_check): pooled over steps, the implication only where it
has a case, and a filter that breaks the inequality is caught."""

import math

import numpy as np
import pandas as pd
import pytest

import safeswarm as ss
from safeswarm.analysis.energy import COUNT_COLUMNS, energy_markdown, energy_section, energy_table
from safeswarm.analysis.stats import AnalysisError
from safeswarm.config import SwarmParams
from safeswarm.evaluation.row import ENERGY_COLUMNS, result_row
from safeswarm.evaluation.theory import energy_check
from safeswarm.filters import LISIC
from safeswarm.filters.base import FilterOutput, SafetyFilter, check_inputs
from safeswarm.graph import initial_edges
from safeswarm.policies import Drift
from safeswarm.potential import PairPotential
from safeswarm.trajectory import FilterStatus

P = SwarmParams()


class Uphill(SafetyFilter):
    """A broken safety layer: it reports full safety weight (c1 = 1) but thrusts up the
    tension gradient, +U_max g_i / |g_i|, so that H grows where Eq. 10 says it must fall."""

    name = "uphill"

    def __init__(self, params: SwarmParams) -> None:
        self.params = params
        self.potential = PairPotential(params)

    def __call__(self, obs, u_perf):
        q, _ = check_inputs(obs, u_perf, self.params.u_max, self.name)
        g = self.potential.tension_gradient(q, initial_edges(q, self.params.r_com))
        norm = np.hypot(g[:, 0], g[:, 1])
        scale = np.divide(self.params.u_max, norm, out=np.zeros_like(norm), where=norm > 0)
        n = q.shape[0]
        return FilterOutput(u=g * scale[:, None], weight=np.ones(n),
                            status=np.full(n, FilterStatus.OK, dtype=np.int8))  # fmt: skip


def _fleet(filt):
    """Six vessels 3-6 km apart in still water, no performance control, 12 h."""
    rng = np.random.default_rng(3)
    grid = [[0, 0], [4000, 0], [0, 4500], [4200, 4100], [8000, 1000], [8200, 5200]]
    starts = np.array(grid, dtype=float) + rng.normal(0, 200, (6, 2))
    m = ss.Mission(t0=0.0, starts=starts, target=(1e6, 1e6), duration=12 * 3600.0)
    return ss.simulate(m, ss.ocean.UniformFlow(0.0, 0.0), Drift(), filt, P)


def test_a_filter_that_breaks_the_inequality_fails_the_check_and_lisic_does_not():
    broken = energy_check(_fleet(Uphill(P)))
    # Eq. 10 (with lambda = 1: the controls are no multiple of the recorded blend) holds in
    # still water at every vessel-step, and H_i grows where it holds
    assert broken.attrs["n_holds"] > 0
    assert broken.attrs["n_implication_failures"] > 0.5 * broken.attrs["n_holds"]
    where = broken.attrs["fraction_implication_ok_where_holds"]
    assert where == pytest.approx(1 - broken.attrs["n_implication_failures"]
                                  / broken.attrs["n_holds"])  # fmt: skip
    assert where < 0.5
    holds, dhi = broken["holds"].values, broken["dHi_dt"].values
    assert broken.attrs["n_implication_failures"] == int(np.sum(holds & (dhi > 0)))
    assert broken.attrs["n_vessel_steps"] == holds.size
    lisic = energy_check(_fleet(LISIC(P)))
    assert lisic.attrs["n_holds"] > 0 and lisic.attrs["n_implication_failures"] == 0
    assert lisic.attrs["fraction_implication_ok_where_holds"] == 1.0


def test_the_row_holds_the_counts_behind_the_fractions():
    traj = _fleet(Uphill(P))
    row, rep = result_row(traj, P), energy_check(traj, P)
    for column, attr in ENERGY_COLUMNS.items():
        a, b = row[column], rep.attrs[attr]
        assert (math.isnan(a) and math.isnan(b)) or a == b, column
    assert row["energy_holds_fraction"] == row["energy_holds_count"] / row["energy_vessel_steps"]
    assert row["energy_steps_decreased_fraction"] == pytest.approx(
        row["energy_comparable_decreased_steps"] / row["energy_comparable_steps"])  # fmt: skip


def _row(filt, vs, holds, fails, comp, pred, comp_dec, pred_dec, setting="hc-hc"):
    return {
        "setting": setting, "filter": filt, "error": "",
        "energy_vessel_steps": vs, "energy_holds_count": holds,
        "energy_implication_failures": fails, "energy_comparable_steps": comp,
        "energy_predicted_steps": pred, "energy_comparable_decreased_steps": comp_dec,
        "energy_predicted_decreased_steps": pred_dec, "energy_holds_fraction": holds / vs,
        "energy_predicted_decreased_fraction": pred_dec / pred if pred else math.nan,
    }  # fmt: skip


def test_the_table_pools_steps_and_says_vacuous_where_the_condition_never_holds():
    results = pd.DataFrame([
        _row("lisic", 100, 50, 0, 40, 10, 30, 9),
        _row("lisic", 300, 30, 3, 90, 0, 45, 0),
        _row("lisic", 100, 20, 1, 50, 2, 20, 1),
        _row("passthrough", 100, 0, 0, 40, 0, 10, 0),
        {**_row("lisic", 100, 100, 100, 10, 10, 0, 0), "error": "RuntimeError: left out"},
    ])  # fmt: skip
    table = energy_table(results).set_index("filter")
    lisic = table.loc["lisic"]
    assert lisic["runs"] == 3 and lisic["vessel_steps"] == 500
    assert lisic["holds_share"] == pytest.approx(100 / 500)  # step-weighted
    assert lisic["holds_run_mean"] == pytest.approx((0.5 + 0.1 + 0.2) / 3)  # the run mean
    assert lisic["implication_where_holds"] == pytest.approx(1 - 4 / 100)
    assert lisic["implication_failures"] == 4 and not lisic["vacuous"]
    assert lisic["predicted_share"] == pytest.approx(12 / 180)
    assert lisic["runs_with_predicted"] == 2 and lisic["predicted_steps"] == 12
    assert lisic["predicted_decreased"] == pytest.approx(10 / 12)
    assert lisic["predicted_decreased_run_mean"] == pytest.approx((0.9 + 0.5) / 2)
    # matched: the other steps of the two runs with predicted steps, (30-9 + 20-1) / (30 + 48)
    assert lisic["matched_decreased"] == pytest.approx((21 + 19) / (30 + 48))
    assert lisic["comparable_decreased"] == pytest.approx(95 / 180)
    b = table.loc["passthrough"]
    assert b["vacuous"] and math.isnan(b["implication_where_holds"])
    assert math.isnan(b["predicted_decreased"]) and math.isnan(b["matched_decreased"])
    text = energy_markdown(energy_table(results))
    assert "vacuous (Eq. 10 never held)" in text and "96.0 % (4 failed)" in text
    assert "83.3 % (run mean 70.0 %)" in text
    with pytest.raises(AnalysisError, match="no count column"):
        energy_table(results.drop(columns=list(COUNT_COLUMNS[:1])))
    assert "cannot be pooled" in energy_section(results.drop(columns=list(COUNT_COLUMNS)))
