"""safeswarm.analysis.diagnose: each metric-definition ingredient on hand-made trajectories, the two
ends of the chain against the study's own rows, collisions and forecast error."""

from __future__ import annotations

import math

import numpy as np
import pytest

from safeswarm import SwarmParams
from safeswarm.analysis.diagnose import (
    VARIANTS,
    _collision,
    _forecast_error,
    _graph_metrics,
    diagnose,
    write_diagnosis,
)
from safeswarm.analysis.stats import AnalysisError
from safeswarm.experiment import FilterSpec, PlannerSpec, StudySpec, WorldSpec, run_study
from safeswarm.geo import LocalFrame
from safeswarm.missions import Mission
from safeswarm.ocean import UniformFlow
from safeswarm.trajectory import trajectory_dataset

PARAMS = SwarmParams()  # R_com 9 km, eps 300 m, R_coll 100 m
FRAME = LocalFrame(-90.0, 25.0)
H = 3600.0


def traj_xy(times, pos, *, frame=FRAME, target=(50e3, 0.0), radius=11e3):
    times = np.asarray(times, float)
    pos = np.asarray(pos, float)
    mission = Mission(t0=float(times[0]), starts=pos[0], target=target, target_radius=radius,
                      duration=max(float(times[-1] - times[0]), H), frame=frame)  # fmt: skip
    return trajectory_dataset(times, pos, params=PARAMS, mission=mission)


def graph(times, pos, **kw):
    traj = traj_xy(times, pos, **kw)
    return _graph_metrics(np.asarray(pos, float), np.asarray(times, float), traj, PARAMS)


def two(gap_xy):
    """Two vessels, the second at ``gap_xy`` [m] from the first, at one instant."""
    return np.array([[[0.0, 0.0], list(gap_xy)]])


def test_variant_chain_starts_at_the_text_and_ends_at_the_notebooks():
    assert [v.name for v in VARIANTS] == ["text", "hourly", "r_eps", "degrees", "notebook"]
    last = VARIANTS[-1]
    assert last.hourly and last.r_eps and last.degrees and last.distinct
    assert not any((VARIANTS[0].hourly, VARIANTS[0].r_eps, VARIANTS[0].degrees))


def test_threshold_ingredient_a_gap_between_r_com_minus_eps_and_r_com():
    # 8.85 km north-south: linked at 9 km, not at 8.7 km; degrees keep north-south gaps
    m = graph([0.0], two((0.0, 8850.0)))
    assert m["disconnection_text"] == 0.0 and m["disconnection_hourly"] == 0.0
    assert m["lambda2_min_text"] == pytest.approx(2.0)  # one edge: L eigenvalues 0, 2
    assert m["disconnection_r_eps"] == 1.0 and m["lambda2_min_r_eps"] == 0.0


def test_degree_ingredient_hides_an_east_west_gap():
    # 30 km east-west: far apart in metres, ~0.5 km in the notebook's distance at lat 25
    m = graph([0.0], two((30e3, 0.0)))
    assert m["disconnection_r_eps"] == 1.0
    assert m["disconnection_degrees"] == 0.0 and m["lambda2_min_degrees"] == pytest.approx(2.0)


def test_hourly_ingredient_misses_a_break_between_hours():
    times = [0.0, 600.0, H]
    pos = np.array([[[0, 0], [0, 5e3]], [[0, 0], [0, 12e3]], [[0, 0], [0, 5e3]]], float)
    m = graph(times, pos)
    assert m["disconnection_text"] == 1.0 and m["lambda2_min_text"] == 0.0
    assert m["disconnection_hourly"] == 0.0


def test_distinct_ingredient_counts_an_isolated_vessel_beside_a_pair_as_connected():
    # a linked pair and a vessel 20 km north: L has eigenvalues 0, 0, 2; the second
    # *distinct* one is 2 > 1e-20, so the notebook calls the fleet connected
    pos = np.array([[[0.0, 0.0], [0.0, 1e3], [0.0, 21e3]]])
    m = graph([0.0], pos)
    assert m["disconnection_degrees"] == 1.0 and m["lambda2_min_degrees"] == 0.0
    assert m["disconnection_notebook"] == 0.0 and m["lambda2_min_notebook"] == pytest.approx(2.0)


def test_collision_location_and_time_after_arrival():
    # target at the origin: vessel 0 inside from t0, vessel 1 arrives at 2 h, they touch at 3 h
    times = np.arange(5) * H
    y1 = np.array([30e3, 20e3, 5e3, 50.0, 3e3])
    pos = np.zeros((5, 2, 2))
    pos[:, 1, 1] = y1
    traj = traj_xy(times, pos, target=(0.0, 0.0), radius=11e3)
    c = _collision(pos, times, traj, PARAMS.r_coll)
    assert c["collision_hours"] == 3.0 and c["collision_in_target"]
    assert c["collision_after_arrival"] and c["collision_hours_after_arrival"] == 1.0
    none = _collision(pos[:2], times[:2], traj_xy(times[:2], pos[:2]), PARAMS.r_coll)
    assert math.isnan(none["collision_hours"])


def test_forecast_error_of_a_uniform_offset_is_the_offset():
    times = np.arange(3) * H
    pos = np.zeros((3, 4, 2))
    truth, forecast = UniformFlow(0.3, 0.4), UniformFlow(0.3, 0.1)
    e = _forecast_error(pos, times, truth, forecast)
    assert e["forecast_rmse"] == pytest.approx(0.3) and e["truth_rms_speed"] == pytest.approx(0.5)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    spec = StudySpec(
        world=WorldSpec("double-gyre"), n_missions=2, n_agents=5, hours=8.0,
        filters=(FilterSpec("passthrough"), FilterSpec("lisic")),
        planner=PlannerSpec(dx=10_000.0, scheme="eno2"),
    )  # fmt: skip
    run_study(spec, out, progress=False)
    return out


def test_diagnosis_reproduces_the_studys_rows_at_both_ends(run_dir, tmp_path):
    df = diagnose(run_dir, 2, progress=False)
    assert len(df) == 2 * 2 * 2  # missions x settings x filters
    # the first variant is the stored text definition, the last the stored notebook one
    assert (df["disconnection_text"] == df["disconnection"].astype(float)).all()
    np.testing.assert_allclose(df["lambda2_min_text"], df["lambda2_min"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(
        df["lambda2_min_notebook"], df["paper_code_lambda2_min"].abs(), rtol=1e-9, atol=1e-12
    )
    assert (df["disconnection_notebook"] == df["paper_code_disconnection"].astype(float)).all()
    assert (df["collision_hours"].notna() == df["collision"].astype(bool)).all()
    assert df.loc[df["setting"] == "fc-hc", "forecast_rmse"].gt(0).all()
    path = write_diagnosis(df, tmp_path / "d", "the command")
    text = path.read_text()
    assert "Made by `the command`" in text and "## Where collisions happen" in text
    assert (tmp_path / "d" / "diagnosis.csv").is_file()
    with pytest.raises(AnalysisError, match=r"missions must be in 1\.\.2"):
        diagnose(run_dir, 3, progress=False)
