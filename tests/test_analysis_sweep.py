"""Parameter sweeps: grid -> filter specs, a tiny real sweep, Pareto fronts and their plot."""

import json

import numpy as np
import pandas as pd
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.text import Text
from scipy import stats as sps
from statsmodels.stats.proportion import proportion_confint

from safeswarm.analysis.pareto import _front_mask, pareto_front, plot_pareto, sweep_intervals
from safeswarm.cli import main
from safeswarm.cli.study import _parse_param
from safeswarm.experiment import FilterSpec, Run, StudyError, StudySpec, WorldSpec
from safeswarm.experiment.sweep import SWEEP_SEMS, grid_filters, sweep


def _points(xy, setting=None):
    df = pd.DataFrame(np.asarray(xy, float), columns=["a", "b"])
    if setting is not None:
        df.insert(0, "setting", setting)
    return df


def _brute_front(x, y):
    """p is on the front iff no q has q <= p componentwise with one strict (O(n^2))."""
    keep = []
    for i in range(len(x)):
        if np.isnan(x[i]) or np.isnan(y[i]):
            keep.append(False)
            continue
        dominated = any(
            x[j] <= x[i] and y[j] <= y[i] and (x[j] < x[i] or y[j] < y[i])
            for j in range(len(x))
            if not (np.isnan(x[j]) or np.isnan(y[j]))
        )
        keep.append(not dominated)
    return np.array(keep, dtype=bool)


# ---- Pareto fronts ----------------------------------------------------------------------
def test_pareto_front_known_points():
    df = _points([[1, 5], [2, 3], [3, 4], [4, 1], [5, 5], [2.5, 2]])
    front = pareto_front(df, "a", "b")
    assert front.index.tolist() == [0, 1, 5, 3]  # sorted by x
    assert front["a"].tolist() == [1, 2, 2.5, 4]


def test_pareto_front_ties_and_duplicates():
    df = _points(
        [
            [1, 3],  # 0: front
            [1, 4],  # 1: same x, larger y -> dominated by 0
            [2, 3],  # 2: same y, larger x -> dominated by 0
            [0.5, 6],  # 3: front
            [0.5, 6],  # 4: exact duplicate of a front point -> also front
            [3, 5],  # 5: dominated
            [3, 5],  # 6: dominated duplicate -> also dominated
            [4, 1],  # 7: front
            [np.nan, 0],  # 8: NaN never on the front (and dominates nothing)
        ]
    )
    front = pareto_front(df, "a", "b")
    assert sorted(front.index) == [0, 3, 4, 7]
    assert front["a"].tolist() == [0.5, 0.5, 1, 4]


def test_pareto_front_is_per_setting():
    df = pd.concat(
        [_points([[1, 1], [2, 2]], "hc-hc"), _points([[2, 2], [3, 0]], "fc-hc")],
        ignore_index=True,
    )
    front = pareto_front(df, "a", "b")
    # (2, 2) is dominated in hc-hc, but not in fc-hc where (1, 1) is absent
    assert list(zip(front["setting"], front["a"], strict=True)) == [
        ("hc-hc", 1),
        ("fc-hc", 2),
        ("fc-hc", 3),
    ]


@pytest.mark.parametrize("seed", range(20))
def test_front_mask_matches_brute_force(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 40))
    # few distinct values: many ties and duplicates
    x = rng.integers(0, 6, n).astype(float)
    y = rng.integers(0, 6, n).astype(float)
    x[rng.random(n) < 0.1] = np.nan
    mask = _front_mask(x, y)
    np.testing.assert_array_equal(mask, _brute_front(x, y))
    # non-domination: no front point dominates another, every other point is dominated
    fx, fy = x[mask], y[mask]
    assert not np.any(
        (fx[:, None] <= fx) & (fy[:, None] <= fy) & ((fx[:, None] < fx) | (fy[:, None] < fy))
    )


def test_front_mask_continuous_points():
    rng = np.random.default_rng(7)
    x, y = rng.random(300), rng.random(300)
    np.testing.assert_array_equal(_front_mask(x, y), _brute_front(x, y))


# ---- grid -> filter specs ---------------------------------------------------------------
def test_duplicate_filter_names_need_labels():
    # a FilterSpec's key is its label, else its name: same name, different params collide
    same = (FilterSpec("lisic", (("rho", 0.0),)), FilterSpec("lisic", (("rho", 1.0),)))
    assert same[0].key == same[1].key
    with pytest.raises(StudyError, match="duplicate labels"):
        StudySpec(filters=same)


def test_grid_filters_one_labelled_spec_per_point():
    specs = grid_filters("lisic", {"kappa": [1, 2.5], "rho": [0, 1, -3]}, {"length_scale": 500.0})
    assert len(specs) == 6
    assert len({s.key for s in specs}) == 6
    assert specs[0].key == "lisic_kappa1_rho0"
    assert specs[-1].key == "lisic_kappa2.5_rho-3"
    assert specs[1].kwargs == {"kappa": 1, "rho": 1, "length_scale": 500.0}
    StudySpec(filters=specs)  # accepted


@pytest.mark.parametrize(
    "grid",
    [{}, {"kappa": []}, {"kappa": [1, 1.0]}, {"setting": [1]}, {"kappa": "12"}, {"rho": [np.inf]}],
)
def test_grid_filters_rejects_bad_grids(grid):
    with pytest.raises(ValueError):
        grid_filters("lisic", grid)


def test_parse_param():
    assert _parse_param("kappa=1,2.5,4") == ("kappa", [1, 2.5, 4])
    assert _parse_param("edges=mst,all") == ("edges", ["mst", "all"])


# ---- a tiny real sweep ------------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    base = StudySpec(world=WorldSpec("double-gyre"), n_missions=2, n_agents=4, hours=6.0,
                     filters=(FilterSpec("passthrough"),))  # fmt: skip
    out = tmp_path_factory.mktemp("sweep") / "run"
    grid = {"rho": [0.0, 3.0]}
    return base, grid, out, sweep(base, "lisic", grid, out, progress=False)


def test_tiny_sweep_rows(tiny):
    base, _, out, df = tiny
    assert len(df) == 2 * len(base.settings)
    assert df["setting"].tolist() == ["hc-hc", "hc-hc", "fc-hc", "fc-hc"]
    assert df["rho"].tolist() == [0.0, 3.0, 0.0, 3.0]
    assert df.attrs["params"] == ["rho"]
    assert (df["n_runs"] == 2).all() and (df["n_errors"] == 0).all()
    for col in ("disconnection_rate", "collision_rate"):
        assert df[col].between(0, 1).all()
    assert df[["dmin_target_km_mean", "ipm_mean", "lambda2_min_mean"]].notna().all().all()
    # the stored study runs exactly the grid points, on the base's missions
    stored = json.loads((out / "spec.json").read_text())
    assert [(f["name"], f["rho"], f["label"]) for f in stored["filters"]] == [
        ("lisic", 0.0, "lisic_rho0"),
        ("lisic", 3.0, "lisic_rho3"),
    ]
    results = Run.open(out).results
    assert results["mission"].nunique() == 2
    # rows agree with the raw results
    for _, row in df.iterrows():
        runs = results[
            (results["setting"] == row["setting"]) & (results["filter"] == row["filter"])
        ]
        assert row["dmin_target_km_mean"] == pytest.approx(runs["dmin_target"].mean() / 1e3)
        assert row["disconnection_rate"] == pytest.approx(
            runs["disconnection"].astype(float).mean()
        )


def test_tiny_sweep_parameters_reach_the_filter(tiny):
    _, _, out, _ = tiny
    results = Run.open(out).results
    # c1 = expit(|g| - rho): a larger rho gives a smaller safety weight
    weight = results.groupby("filter")["mean_weight"].mean()
    assert weight["lisic_rho3"] < 0.5 * weight["lisic_rho0"]
    # both points share the HJ solves of each mission and setting
    hj = results.groupby(["mission", "setting"])["hj_seconds"].nunique()
    assert (hj == 1).all()


def test_tiny_sweep_resumes(tiny):
    base, grid, out, df = tiny
    again = sweep(base, "lisic", grid, out, progress=False)
    pd.testing.assert_frame_equal(
        again.drop(columns="filter_ms_per_step"), df.drop(columns="filter_ms_per_step")
    )


def test_sweep_rejects_unknown_parameter(tmp_path):
    base = StudySpec(world=WorldSpec("double-gyre"), n_missions=1, n_agents=4, hours=6.0)
    with pytest.raises(StudyError):
        sweep(base, "lisic", {"gain": [1.0]}, tmp_path / "run", progress=False)
    with pytest.raises(StudyError):
        sweep(base, "nope", {"rho": [1.0]}, tmp_path / "run", progress=False)


def test_cli(tmp_path, capsys):
    out = tmp_path / "cli"
    argv = [str(out), "--filter", "lisic", "--param", "rho=0,3", "--n-missions", "1",
            "--n-agents", "4", "--hours", "3", "--settings", "hc-hc", "--workers", "1",
            "--world", "double-gyre"]  # fmt: skip
    assert main(["sweep", *argv]) == 0
    table = pd.read_csv(out / "sweep.csv")
    assert table["rho"].tolist() == [0, 3] and (table["setting"] == "hc-hc").all()
    assert (out / "pareto.png").stat().st_size > 0
    assert "Pareto front" in capsys.readouterr().out


# ---- the plot ---------------------------------------------------------------------------
def test_plot_pareto_groups_coinciding_points_in_one_label_without_overlaps():
    df = pd.DataFrame(
        {
            "setting": ["hc-hc"] * 6,
            "filter": [f"lisic_rho{r}" for r in range(6)],
            "rho": list(range(6)),
            "n_runs": [10] * 6,
            "dmin_target_km_mean": [0.54, 2.52, 0.54, 2.7, 9.3, 0.541],
            "disconnection_rate": [0.0] * 6,
        }
    )
    fig = plot_pareto(df)
    FigureCanvasAgg(fig).draw()
    (ax,) = fig.axes
    assert ax.get_title() == "HC-HC, 10 missions"
    # all rates 0: the axis still starts at 0, with room above for the Wilson bound of
    # 0 in 10, and says so
    _, high = proportion_confint(0, 10, alpha=0.05, method="wilson")
    assert ax.get_ylim() == pytest.approx((0.0, 1.15 * high))
    assert "all rates 0" in [t.get_text() for t in ax.texts]
    # points drawn whole on the axis line
    assert ax.collections[0].get_clip_on() is False
    labels = [t for t in ax.texts if t.get_gid() == "point-label"]
    assert sorted(t.get_text() for t in labels) == ["1,3,6", "2", "4", "5"]
    boxes = [Text.get_window_extent(t) for t in labels]  # the texts, without leader lines
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            assert not a.overlaps(b)
    (key,) = [t for t in ax.texts if t.get_gid() == "point-key"]
    assert key.get_text().splitlines()[1] == "1: rho=0"
    assert key.get_text().splitlines()[-1] == "1,3,6: 3 points at one place"


def test_plot_pareto_draws_front_and_all_points():
    df = pd.DataFrame(
        {
            "setting": ["hc-hc"] * 5 + ["fc-hc"] * 3,
            "kappa": [1, 2, 4, 1, 2, 1, 2, 4],
            "rho": [0, 0, 0, 1, 1, 0, 0, 0],
            "dmin_target_km_mean": [1.0, 2.0, 3.0, 4.0, 2.5, 1.0, 2.0, 3.0],
            "disconnection_rate": [0.5, 0.2, 0.1, 0.0, 0.3, 0.1, 0.2, 0.3],
        }
    )
    fig = plot_pareto(df)
    axes = fig.get_axes()
    assert [ax.get_title() for ax in axes] == ["HC-HC", "FC-HC"]
    # metric axes are labelled from the metric registry, with units; a rate starts at 0
    assert axes[0].get_xlabel() == "mean d_min(T) [km]"
    assert axes[0].get_ylabel() == "disconnection rate [fraction of missions]"
    assert all(ax.get_ylim()[0] == 0.0 for ax in axes)
    for ax, (_, block) in zip(axes, df.groupby("setting", sort=False), strict=True):
        (line,) = [ln for ln in ax.get_lines() if ln.get_label() == "Pareto front"]
        front = pareto_front(block)
        np.testing.assert_array_equal(line.get_xdata(), front["dmin_target_km_mean"])
        np.testing.assert_array_equal(line.get_ydata(), front["disconnection_rate"])
        assert line.get_drawstyle() == "steps-post"
        assert len(ax.collections[0].get_offsets()) == len(block)
        # points numbered by grid point, the same number in every panel
        labels = [t.get_text() for t in ax.texts if t.get_gid() == "point-label"]
        assert sorted(labels) == [str(i) for i in range(1, len(block) + 1)]
    (key,) = [t for t in axes[-1].texts if t.get_gid() == "point-key"]
    assert key.get_text().splitlines() == [
        "grid points",
        "1: kappa=1, rho=0",
        "2: kappa=2, rho=0",
        "3: kappa=4, rho=0",
        "4: kappa=1, rho=1",
        "5: kappa=2, rho=1",
    ]
    hc = pareto_front(df[df.setting == "hc-hc"])
    assert hc["kappa"].tolist() == [1, 2, 4, 1]


def _interval_bars(ax):
    """The (x, y) error-bar segments of the gid "intervals" bars of ``ax``, by direction."""
    bars = [c for c in ax.collections if c.get_gid() == "intervals"]
    segments = [np.asarray(s) for c in bars for s in c.get_segments()]
    across = [s for s in segments if s[0, 1] == s[1, 1]]  # horizontal: x intervals
    along = [s for s in segments if s[0, 0] == s[1, 0] and s[0, 1] != s[1, 1]]
    return across, along


def test_plot_pareto_draws_the_tables_95_percent_intervals():
    # 200 missions (one failed): the rate's Wilson interval of k in 199 and the mean's
    # mean +- t(0.975, 198) SEM, as Table I's cells have them
    df = pd.DataFrame(
        {
            "setting": ["hc-hc"] * 3,
            "filter": ["a", "b", "c"],
            "rho": [1, 2, 3],
            "n_runs": [200] * 3,
            "n_errors": [1] * 3,
            "dmin_target_km_mean": [1.0, 3.0, 5.0],
            "dmin_target_km_sem": [0.2, 0.3, 0.1],
            "disconnection_rate": [30 / 199, 20 / 199, 10 / 199],
        }
    )
    fig = plot_pareto(df)
    (ax,) = fig.axes
    across, along = _interval_bars(ax)
    half = sps.t.ppf(0.975, 198) * df["dmin_target_km_sem"].to_numpy()
    np.testing.assert_allclose(
        sorted((s[0, 0], s[1, 0]) for s in across),
        np.column_stack([df["dmin_target_km_mean"] - half, df["dmin_target_km_mean"] + half]),
    )
    wilson = [proportion_confint(k, 199, alpha=0.05, method="wilson") for k in (30, 20, 10)]
    np.testing.assert_allclose(sorted(((s[0, 1], s[1, 1]) for s in along), reverse=True), wilson)
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "95 % intervals (x: mean ± t SEM; y: Wilson)" in legend
    # the rate axis holds the upper bounds
    assert ax.get_ylim()[1] >= max(high for _, high in wilson)
    # the intervals are sweep_intervals', which are the tables' (cell_interval)
    low, high = sweep_intervals(df, "disconnection_rate")
    np.testing.assert_allclose(np.column_stack([low, high]), wilson)


def test_plot_pareto_draws_no_interval_a_table_cannot_give():
    # a sweep table of before the standard errors: rate intervals only, and said so
    df = pd.DataFrame(
        {
            "setting": ["hc-hc"] * 2,
            "rho": [1, 2],
            "n_runs": [40, 40],
            "n_errors": [0, 0],
            "dmin_target_km_mean": [1.0, 3.0],
            "disconnection_rate": [0.5, 0.25],
        }
    )
    ax = plot_pareto(df).axes[0]
    across, along = _interval_bars(ax)
    assert not across and len(along) == 2
    assert "95 % intervals (x: none in the table; y: Wilson)" in [
        t.get_text() for t in ax.get_legend().get_texts()
    ]
    assert sweep_intervals(df, "dmin_target_km_mean") is None
    assert sweep_intervals(df, "rho") is None  # a parameter, not a metric
    # without the counts of missions there is no interval at all
    bare = plot_pareto(df.drop(columns=["n_runs", "n_errors"])).axes[0]
    assert _interval_bars(bare) == ([], [])
    assert all("interval" not in t.get_text() for t in bare.get_legend().get_texts())


def test_sweep_tables_carry_the_standard_errors_of_the_tested_means(tiny):
    _, _, out, df = tiny
    assert SWEEP_SEMS == ("dmin_target_km_sem", "ipm_sem", "lambda2_min_sem")
    results = Run.open(out).results
    for row in df.itertuples():
        runs = results[(results["filter"] == row.filter) & (results["setting"] == row.setting)]
        dmin = runs["dmin_target"].to_numpy(float) / 1e3
        assert row.dmin_target_km_sem == pytest.approx(dmin.std(ddof=1) / np.sqrt(dmin.size))
