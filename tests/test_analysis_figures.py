"""Figures of a study: every figure end to end from a tiny run directory, and the maths
each figure draws (read back from the Axes)."""

import contextlib
import io
import shutil
from dataclasses import replace

import matplotlib.legend
import numpy as np
import pandas as pd
import pytest
import xarray as xr
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.image import imread
from matplotlib.text import Text
from statsmodels.stats.proportion import proportion_confint

from safeswarm.analysis import figures as F
from safeswarm.analysis.figures_tradeoff import DODGE_PT
from safeswarm.config import SwarmParams
from safeswarm.evaluation.theory import energy_check
from safeswarm.experiment import FilterSpec, Run, StudySpec, WorldSpec, build_world, run_study
from safeswarm.experiment.rundir import load_missions
from safeswarm.geo import LocalFrame
from safeswarm.missions import Mission
from safeswarm.potential import PairPotential
from safeswarm.trajectory import read_trajectory, trajectory_mission
from safeswarm.viz import draw_trajectories, plot_energy, plot_trajectories, trajectory_extent
from safeswarm.viz.energy import log_ticks

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SPEC = StudySpec(
    world=WorldSpec("double-gyre"),
    filters=(FilterSpec("passthrough"), FilterSpec("reactive"), FilterSpec("lisic")),
    n_missions=2,
    n_agents=4,
    hours=6.0,
    save_trajectories=True,
)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    run = tmp_path_factory.mktemp("figures") / "run"
    run_study(SPEC, run, progress=False)
    return run


@pytest.fixture(scope="module")
def made(run_dir):
    """make_figures on the tiny run: (written, stderr text, out dir)."""
    out = run_dir.parent / "figs"
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        written = F.make_figures(run_dir, out)
    return written, err.getvalue(), out


@pytest.fixture(scope="module")
def example(run_dir):
    """Passthrough and LISIC trajectories of mission 0 (hc-hc) and the truth field."""
    trajs = {
        k: read_trajectory(run_dir / "trajectories" / f"mission_00000_hc-hc_{k}.nc")
        for k in ("passthrough", "lisic")
    }
    mission = load_missions(run_dir / "missions.json")[0]
    return trajs, build_world(SPEC).truth(mission, 0, SPEC.seed)


def _drawn(fig):
    """``fig`` rendered once by Agg (its final layout)."""
    FigureCanvasAgg(fig).draw()
    return fig


def _assert_apart(artists):
    """No two of the artists' boxes (of a label: its text, without a leader line) overlap
    in display coordinates."""
    boxes = [Text.get_window_extent(a) if isinstance(a, Text) else a.get_window_extent()
             for a in artists]  # fmt: skip
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            assert not a.overlaps(b), (a, b)


def _valid(path):
    data = path.read_bytes()
    if path.suffix == ".png":
        assert data.startswith(PNG_MAGIC)
        assert imread(path).shape[0] > 100
    else:
        assert data.startswith(b"%PDF-")
        assert data.rstrip().endswith(b"%%EOF")


# --------------------------------------------------------------------------- end to end


def test_make_figures_writes_every_figure(made, run_dir):
    written, err, out = made
    has_theory = any(c in Run.open(run_dir).results for c in F.THEORY_COLUMNS)
    expected = [n for n in F.FIGURES if n != "theory" or has_theory]
    assert list(written) == expected
    for name, paths in written.items():
        assert [p.name for p in paths] == [f"{name}.png", f"{name}.pdf"]
        assert all(p.parent == out for p in paths)
        for p in paths:
            _valid(p)
    if not has_theory:
        assert "skipped theory: results have none of the columns" in err
        assert err.count("\n") == 1  # one line per skipped figure


def test_make_figures_rejects_unknown_names(run_dir, tmp_path):
    with pytest.raises(ValueError, match="unknown figure names"):
        F.make_figures(run_dir, tmp_path, names=("potential", "nonsense"))


def test_make_figures_titles_the_example_with_setting_and_reason(run_dir, tmp_path, monkeypatch):
    seen = []
    draw = F.fig_mission_example

    def spy(trajs, field, **kwargs):
        seen.append(kwargs)
        return draw(trajs, field, resolution=20, **kwargs)

    monkeypatch.setattr(F, "fig_mission_example", spy)
    F.make_figures(run_dir, tmp_path, formats=("png",), names=("example",))
    F.make_figures(run_dir, tmp_path, formats=("png",), example=1, names=("example",))
    results = Run.open(run_dir).results
    assert seen == [
        {"setting": "hc-hc", "note": F.example_note(results, "hc-hc", "passthrough", "lisic")},
        {"setting": "hc-hc", "note": "mission chosen by the caller"},
    ]


def test_example_uses_replay_when_trajectories_are_missing(run_dir, tmp_path, monkeypatch, example):
    run = tmp_path / "run"
    shutil.copytree(run_dir, run, ignore=shutil.ignore_patterns("trajectories"))
    trajs, truth = example
    calls = []

    def replay(run_dir, index, setting, filters):
        calls.append((run_dir, index, setting, list(filters)))
        return dict(trajs), truth

    monkeypatch.setattr(F, "replay", replay)
    written = F.make_figures(
        run, tmp_path / "out", formats=("png",), example=0, names=("example", "energy")
    )
    assert list(written) == ["example", "energy"]
    assert calls == [(run, 0, "hc-hc", ["passthrough", "lisic"])]  # once for both figures
    for paths in written.values():
        _valid(paths[0])


# --------------------------------------------------------------------------- Fig. 2


@pytest.mark.parametrize("kappas", [(1, 2, 4), (0.5,)])
def test_potential_curve_is_psi_with_minimum_at_half_rcom(kappas):
    params = SwarmParams()
    ax = F.fig_potential(params, kappas).axes[0]
    lines = {ln.get_gid(): ln for ln in ax.get_lines() if ln.get_gid()}
    for k in kappas:
        line = lines[f"connected-kappa-{k:g}"]
        d_km, psi = line.get_xdata(), line.get_ydata()
        assert d_km.min() == pytest.approx(params.r_coll / 1e3) and d_km.max() < params.r_com / 1e3
        expected = PairPotential(replace(params, kappa=float(k))).value(d_km * 1e3, True)
        np.testing.assert_allclose(psi, expected, rtol=1e-12)
        assert d_km[np.argmin(psi)] == pytest.approx(params.r_com / 2e3, rel=1e-12)
        # kappa R / (R/2)^2 = 4 kappa / R in units of L = 1 km
        assert psi.min() == pytest.approx(4 * k / (params.r_com / 1e3))
    off = lines["disconnected"]
    assert off.get_xdata()[0] == pytest.approx((params.r_com - params.epsilon) / 1e3)
    np.testing.assert_allclose(
        off.get_ydata(),
        np.sqrt(off.get_xdata() - (params.r_com - params.epsilon) / 1e3),
        atol=1e-12,
    )


# --------------------------------------------------------------------------- Fig. 3


def _mission(x0, target, frame=None):
    starts = np.array([[x0, 0.0], [x0 + 4000.0, 0.0], [x0, 4000.0]])
    return Mission(t0=0.0, starts=starts, target=target, target_radius=10_000.0, frame=frame)


def test_metric_missions_in_km():
    missions = [_mission(10_000.0, (80_000.0, 50_000.0)), _mission(60_000.0, (0.0, 90_000.0))]
    ax = F.fig_missions(missions).axes[0]
    starts = np.vstack([c.get_offsets() for c in ax.collections])
    np.testing.assert_allclose(starts, np.vstack([m.starts for m in missions]) / 1e3)
    circles = [(tuple(p.center), p.radius) for p in ax.patches]
    assert circles == [((80.0, 50.0), 10.0), ((0.0, 90.0), 10.0)]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x [km]", "y [km]")
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend == ["fleet starts", "target disk", "fleet-to-target link"]
    links = [ln for ln in ax.get_lines() if ln.get_gid() == "fleet-target-link"]
    assert len(links) == len(missions)
    for link, m in zip(links, missions, strict=True):
        ends = np.vstack([m.starts.mean(axis=0), m.target]) / 1e3
        np.testing.assert_allclose(link.get_xydata(), ends)


def test_mixed_missions_are_skipped():
    frame = LocalFrame(-90.0, 25.0)
    mixed = [_mission(0.0, (50_000.0, 0.0)), _mission(0.0, (50_000.0, 0.0), frame)]
    with pytest.raises(F.FigureSkipped, match="some missions have a geographic frame"):
        F.fig_missions(mixed)


@pytest.mark.slow  # the GSHHG land mask of the Gulf takes seconds
def test_geographic_missions_use_the_map():
    frame = LocalFrame(-90.0, 25.0)
    ax = F.fig_missions([_mission(0.0, (50_000.0, 0.0), frame)]).axes[0]
    assert ax.get_xlabel() == "longitude [°E]"
    lon, lat = frame.to_lonlat(0.0, 0.0)
    np.testing.assert_allclose(ax.collections[-1].get_offsets()[0], [lon, lat])


# --------------------------------------------------------------------------- tables


def _table():
    """Hand-made results: 2 filters x 2 settings x 10 missions, and one failed run."""
    rng = np.random.default_rng(1)
    rows = []
    for setting in ("hc-hc", "fc-hc"):
        for key, p_disc in (("passthrough", 0.6), ("lisic", 0.1)):
            for m in range(10):
                rows.append(
                    {
                        "mission": m, "setting": setting, "filter": key,
                        "disconnection": bool(rng.random() < p_disc),
                        "ipm": rng.uniform(0, 3), "lambda2_min": rng.uniform(0, 2),
                        "dmin_target": rng.uniform(0, 20_000),
                        "energy_holds_fraction": rng.uniform(0, 1),
                        "energy_implication_ok_fraction": rng.uniform(0.9, 1), "error": "",
                    }
                )  # fmt: skip
    failed = dict(rows[0], mission=10, disconnection=True, ipm=99.0, lambda2_min=99.0)
    failed.update(dmin_target=1e9, energy_holds_fraction=0.0, error="RuntimeError: boom")
    df = pd.DataFrame([*rows, failed])
    df["disconnection"] = df["disconnection"].astype("boolean")
    return df


def test_tradeoff_intervals_are_wilson_and_contain_the_rate():
    df = _table()
    ok = df[df["error"] == ""]
    sweep = pd.DataFrame(
        {
            "label": ["rho=2", "rho=4"],
            "disconnection_rate": [0.2, 0.3],
            "dmin_target_km_mean": [5, 7],
        }
    )
    ax = F.fig_tradeoff(df, sweep).axes[0]
    containers = {c.get_label(): c for c in ax.containers}
    assert len(containers) == 4
    for (setting, key), g in ok.groupby(["setting", "filter"]):
        c = containers[f"{key} ({setting})"]
        n, k = len(g), int(g["disconnection"].sum())
        lo, hi = proportion_confint(k, n, alpha=0.05, method="wilson")
        x, y = c.lines[0].get_xdata()[0], c.lines[0].get_ydata()[0]
        dmin = g["dmin_target"].to_numpy() / 1e3
        assert y == pytest.approx(k / n)
        assert x == pytest.approx(dmin.mean())
        (xl, _), (xh, _) = c.lines[2][0].get_segments()[0]  # x error bar
        assert (xh - xl) / 2 == pytest.approx(dmin.std(ddof=1) / np.sqrt(n))
        (_, yl), (_, yh) = c.lines[2][1].get_segments()[0]  # y error bar
        assert (yl, yh) == pytest.approx((lo, hi))
        assert yl <= y <= yh
    sw = next(c for c in ax.collections if c.get_gid() == "sweep")
    np.testing.assert_allclose(sw.get_offsets(), [[5, 0.2], [7, 0.3]])
    # axes labelled from the metric registry, d_min(T) in its display unit
    assert ax.get_xlabel() == "mean d_min(T) [km]  (± SEM)"
    assert ax.get_ylabel() == "disconnection rate [fraction of missions]  (95 % Wilson)"
    # filters differ in colour and shape, settings in fill (filled, then open), on the
    # points and in their own legends; a rate axis starts at 0
    marks = {c.get_label(): c.lines[0] for c in ax.containers}
    hc, fc = marks[f"{ok['filter'].iloc[0]} (hc-hc)"], marks[f"{ok['filter'].iloc[0]} (fc-hc)"]
    other = marks[f"{ok['filter'].iloc[-1]} (hc-hc)"]
    assert hc.get_marker() == fc.get_marker() != other.get_marker()
    assert hc.get_color() == fc.get_color() != other.get_color()
    assert fc.get_markerfacecolor() == "white" and hc.get_markerfacecolor() == hc.get_color()
    legends = [a for a in ax.get_children() if isinstance(a, matplotlib.legend.Legend)]
    titles = {lg.get_title().get_text(): [t.get_text() for t in lg.get_texts()] for lg in legends}
    assert titles["setting"] == ["HC-HC", "FC-HC"]
    assert set(titles["filter"]) == {*ok["filter"], "sweep"}
    assert ax.get_ylim()[0] == 0.0


def _sweep_labels(ax):
    return [t for t in ax.texts if t.get_gid() == "point-label"]


def test_tradeoff_numbers_sweep_points_and_groups_coinciding_ones():
    # 1-3 coincide, 5-6 coincide; 4, 7 and 8 are near 1-3 but apart from them
    sweep = pd.DataFrame(
        {
            "label": [f"p{i}" for i in range(1, 9)],
            "disconnection_rate": [0.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.0, 0.0],
            "dmin_target_km_mean": [5.0, 5.0, 5.01, 6.0, 9.0, 9.0, 5.3, 5.6],
        }
    )
    fig = _drawn(F.fig_tradeoff(_table(), sweep))
    ax = fig.axes[0]
    labels = _sweep_labels(ax)
    assert sorted(t.get_text() for t in labels) == ["1,2,3", "4", "5,6", "7", "8"]
    legends = [a for a in ax.get_children() if isinstance(a, matplotlib.legend.Legend)]
    _assert_apart(labels + legends)
    # each label next to its point: the first group's at (5, 0)
    first = next(t for t in labels if t.get_text() == "1,2,3")
    assert first.xy == (5.0, 0.0)
    (key,) = [t for t in ax.texts if t.get_gid() == "point-key"]
    lines = key.get_text().splitlines()
    assert lines[1:9] == [f"{i}: p{i}" for i in range(1, 9)]
    assert lines[9:] == ["1,2,3: 3 points at one place", "5,6: 2 points at one place"]
    # the key lies right of the axes, beside (not over) the data
    assert key.get_window_extent().x0 > ax.get_window_extent().x1


def test_tradeoff_sweep_per_setting_shares_numbers():
    sweep = pd.DataFrame(
        {
            "label": ["a", "b", "a", "b"],
            "setting": ["hc-hc", "hc-hc", "fc-hc", "fc-hc"],
            "disconnection_rate": [0.1, 0.2, 0.3, 0.4],
            "dmin_target_km_mean": [2.0, 4.0, 6.0, 8.0],
        }
    )
    ax = _drawn(F.fig_tradeoff(_table(), sweep)).axes[0]
    sweeps = [c for c in ax.collections if c.get_gid() == "sweep"]
    assert [len(c.get_offsets()) for c in sweeps] == [2, 2]
    # drawn in their setting's marker: filled for the first setting, open for the second
    assert sweeps[0].get_facecolor()[0][:3].tolist() == [0, 0, 0]
    assert sweeps[1].get_facecolor()[0][:3].tolist() == [1, 1, 1]
    assert sorted(t.get_text() for t in _sweep_labels(ax)) == ["1", "1", "2", "2"]


def test_tradeoff_sets_coinciding_points_side_by_side_without_moving_their_values():
    # B, RC and the CBF never leave the start (d_min = 0) and disconnect alike: one place
    rows = [
        {"mission": m, "setting": "hc-hc", "filter": key, "error": "",
         "disconnection": m % 4 == 0 if key != "lisic" else m % 10 == 0,
         "dmin_target": 0.0 if key != "lisic" else 5000.0 + 100.0 * m}
        for key in ("passthrough", "reactive", "cbf", "lisic")
        for m in range(40)
    ]  # fmt: skip
    df = pd.DataFrame(rows).astype({"disconnection": "boolean"})
    table = F.tradeoff_table(df)
    fig = _drawn(F.fig_tradeoff(df))
    ax = fig.axes[0]
    marks = {c.get_label().split(" ")[0]: c for c in ax.containers}
    together = ["passthrough", "reactive", "cbf"]
    # the data of the drawn points are the table's values, for the dodged points too
    for row in table.itertuples():
        line = marks[row.filter].lines[0]
        assert (line.get_xdata()[0], line.get_ydata()[0]) == (row.dmin_km_mean, row.rate)
    # each filter its own shape; on the screen the three points lie side by side, 10 pt apart
    assert len({marks[k].lines[0].get_marker() for k in marks}) == 4
    shown = {k: c.lines[0].get_transform().transform((0.0, 0.25)) for k, c in marks.items()}
    pt = fig.dpi / 72.0
    steps = np.diff([shown[k][0] for k in together])
    np.testing.assert_allclose(steps, DODGE_PT * pt)
    assert len({shown[k][1] for k in together}) == 1
    # a point alone stays where its data are; the bars move with their marker
    lisic = marks["lisic"].lines[0]
    assert lisic.get_transform() == ax.transData
    for key in together:
        bars_and_caps = [*marks[key].lines[1], *marks[key].lines[2]]
        assert bars_and_caps and all(
            a.get_transform() is marks[key].lines[0].get_transform() for a in bars_and_caps
        )
    # and a note under the axes says so, naming the points
    note = fig.get_supxlabel()
    assert "side by side" in note and "passthrough (HC-HC), reactive (HC-HC), cbf (HC-HC)" in (
        note.replace("\n", " ")
    )
    assert fig._supxlabel.get_gid() == "dodge-note"
    # a figure without coinciding points has no note
    assert _drawn(F.fig_tradeoff(_table())).get_supxlabel() == ""


def test_tradeoff_draws_groups_without_any_disconnection():
    df = _table()
    df["disconnection"] = pd.array([False] * len(df), dtype="boolean")
    table = F.tradeoff_table(df)
    assert (table["rate"] == 0).all() and (table["rate_lo"] == 0).all()
    assert (table["rate_hi"] > 0).all()
    F.fig_tradeoff(df)  # error bars must not be negative


def test_tradeoff_table_excludes_failed_runs():
    table = F.tradeoff_table(_table())
    assert set(table["n"]) == {10}
    assert table["dmin_km_mean"].max() < 20


def test_theory_bars_are_the_column_means():
    df = _table()
    ok = df[df["error"] == ""]
    fig = F.fig_theory(df)
    assert len(fig.axes) == 2
    for ax, col in zip(fig.axes, F.THEORY_COLUMNS, strict=True):
        bars = {p.get_gid(): p.get_height() for p in ax.patches if p.get_gid()}
        means = ok.groupby(["filter", "setting"])[col].mean()
        assert len(bars) == len(means) == 4
        for (key, setting), value in means.items():
            assert bars[f"{col}|{key}|{setting}"] == pytest.approx(value)


def test_theory_marks_a_vacuous_implication_and_labels_small_fractions():
    df = _table()
    ok = df["error"] == ""
    first = df.loc[ok, "filter"].iloc[0]
    never = ok & (df["filter"] == first) & (df["setting"] == "hc-hc")
    df.loc[never, "energy_holds_fraction"] = 0.0  # Eq. 10 never held: nothing to imply
    other = ok & ~never & (df["setting"] == "hc-hc")
    df.loc[other, "energy_holds_fraction"] = 0.004  # 0.4 %: must not print as 0
    fig = F.fig_theory(df)
    holds_ax, implied_ax = fig.axes
    labels = {t.get_text() for t in holds_ax.texts}
    assert "0.4 %" in labels and "0 %" in labels
    vacuous = [
        p
        for p in implied_ax.patches
        if p.get_gid() == f"energy_implication_ok_fraction|{first}|hc-hc"
    ]
    assert len(vacuous) == 1 and vacuous[0].get_hatch() == "//"
    assert "vacuous" in {t.get_text() for t in implied_ax.texts}
    assert "hatched: vacuous" in fig._suptitle.get_text()
    # no group without a case: no hatch, no note
    clean = F.fig_theory(_table())
    assert not any(p.get_hatch() for ax in clean.axes for p in ax.patches)
    assert "vacuous" not in clean._suptitle.get_text()
    assert [F.percent_label(v) for v in (0.0, 5e-4, 0.0042, 0.532, 1.0)] == [
        "0 %",
        "< 0.1 %",
        "0.42 %",
        "53.2 %",
        "100 %",
    ]


def test_theory_skipped_without_columns():
    with pytest.raises(F.FigureSkipped, match="none of the columns"):
        F.fig_theory(_table().drop(columns=list(F.THEORY_COLUMNS)))


def test_distribution_points_are_the_values():
    df = _table()
    ok = df[df["error"] == ""]
    fig = F.fig_distributions(df)
    for ax, metric in zip(fig.axes, ("ipm", "lambda2_min"), strict=True):
        points = {c.get_gid(): c.get_offsets()[:, 1] for c in ax.collections if c.get_gid()}
        assert len(points) == 4
        for (key, setting), g in ok.groupby(["filter", "setting"]):
            got = np.sort(points[f"{metric}|{key}|{setting}"])
            np.testing.assert_allclose(got, np.sort(g[metric].to_numpy()))
    assert [ax.get_ylabel() for ax in fig.axes] == ["IPM [vessels]", "λ₂ min [-]"]
    # a metric with a display unit is drawn in it (d_min(T): metres -> km)
    ax = F.fig_distributions(df, ["dmin_target"]).axes[0]
    assert ax.get_ylabel() == "d_min(T) [km]"
    g = ok[(ok["filter"] == "lisic") & (ok["setting"] == "hc-hc")]
    got = next(c for c in ax.collections if c.get_gid() == "dmin_target|lisic|hc-hc")
    np.testing.assert_allclose(np.sort(got.get_offsets()[:, 1]), np.sort(g["dmin_target"]) / 1e3)


def test_distributions_start_at_zero_and_mark_an_all_zero_panel():
    df = _table()
    df["ipm"] = 0.0
    fig = F.fig_distributions(df)
    ipm, l2 = fig.axes
    assert ipm.get_ylim() == (0.0, 1.0)
    assert [t.get_text() for t in ipm.texts] == ["all values 0"]
    ok = df[df["error"] == ""]
    assert l2.get_ylim()[0] == 0.0 and l2.get_ylim()[1] >= ok["lambda2_min"].max()
    assert not l2.texts
    assert all(c.get_clip_on() is False for c in l2.collections if c.get_gid())
    assert [ax.get_xlabel() for ax in fig.axes] == ["safety filter"] * 2
    assert "setting" in fig.get_suptitle()
    # a metric with negative values keeps its automatic limits
    df["lambda2_min"] = df["lambda2_min"] - 1.0
    assert F.fig_distributions(df).axes[1].get_ylim()[0] < -0.9


def _choice_table(rows):
    df = pd.DataFrame(
        rows, columns=["mission", "setting", "filter", "disconnection", "ipm", "error"]
    )
    df["disconnection"] = df["disconnection"].astype("boolean")
    return df


def test_choose_example_prefers_a_disconnecting_and_b_not():
    df = _choice_table(
        [
            (0, "hc-hc", "passthrough", False, 0.1, ""), (0, "hc-hc", "lisic", False, 0.0, ""),
            (1, "hc-hc", "passthrough", True, 2.0, ""), (1, "hc-hc", "lisic", True, 0.1, ""),
            (2, "hc-hc", "passthrough", True, 0.5, ""), (2, "hc-hc", "lisic", False, 0.0, ""),
            (3, "hc-hc", "passthrough", True, 3.0, ""), (3, "hc-hc", "lisic", False, 0.0, "boom"),
            (4, "fc-hc", "passthrough", True, 9.0, ""), (4, "fc-hc", "lisic", False, 0.0, ""),
        ]
    )  # fmt: skip
    assert F.choose_example_mission(df) == 2
    assert F.choose_example_mission(df, setting="fc-hc") == 4
    # without a contrasting mission: the largest IPM difference
    no_contrast = df[df["mission"] != 2]
    assert F.choose_example_mission(no_contrast) == 1
    # ties: the smallest index
    tie = _choice_table(
        [
            (5, "hc-hc", "passthrough", False, 1.0, ""), (5, "hc-hc", "lisic", False, 0.0, ""),
            (3, "hc-hc", "passthrough", False, 1.0, ""), (3, "hc-hc", "lisic", False, 0.0, ""),
        ]
    )  # fmt: skip
    assert F.choose_example_mission(tie) == 3
    with pytest.raises(ValueError, match="no mission where both"):
        F.choose_example_mission(df, b="reactive")
    # the example's title says why
    assert F.example_note(df, "hc-hc", "passthrough", "lisic") == (
        "chosen: passthrough disconnects, lisic does not; of such missions, "
        "largest IPM(passthrough) − IPM(lisic)"
    )
    assert "no mission where passthrough disconnects and lisic does not" in F.example_note(
        no_contrast, "hc-hc", "passthrough", "lisic"
    )


# --------------------------------------------------------------------------- trajectories


def test_mission_example_shares_one_extent(example):
    trajs, field = example
    fig = F.fig_mission_example(trajs, field)
    panels = [ax for ax in fig.axes if ax.get_xlabel() == "x [km]"]
    assert len(panels) == 2
    limits = {(ax.get_xlim(), ax.get_ylim()) for ax in panels}
    assert len(limits) == 1
    (x0, x1), (y0, y1) = limits.pop()
    for traj in trajs.values():
        box = trajectory_extent(traj, field)
        assert x0 <= box[0] and box[1] <= x1 and y0 <= box[2] and box[3] <= y1
        pos = traj.position.values / 1e3
        assert x0 <= pos[..., 0].min() and pos[..., 0].max() <= x1
    assert [ax.get_title().split(":")[0] for ax in panels] == ["passthrough", "lisic"]


def test_mission_example_names_mission_and_setting_with_colorbars_under_the_maps(example):
    trajs, field = example
    note = "chosen: passthrough disconnects, lisic does not"
    fig = _drawn(F.fig_mission_example(trajs, field, resolution=30, setting="fc-hc", note=note))
    title = fig.get_suptitle()
    name = trajectory_mission(trajs["lisic"]).name
    assert name and title.startswith(f"{name}, FC-HC: ") and title.endswith(f"\n{note}")
    panels = [ax for ax in fig.axes if ax.get_xlabel() == "x [km]"]
    bars = [ax for ax in fig.axes if ax not in panels]
    assert [b.get_xlabel() for b in bars] == [
        "current speed at t0 + 0.0 h [m/s]",
        "fraction of time isolated [-]",
    ]
    assert panels[0].get_ylabel() == "y [km]"
    # under their map (speed: first, isolation: last) and exactly as wide
    for panel, bar in zip(panels, bars, strict=True):
        p, b = panel.get_window_extent(), bar.get_window_extent()
        assert b.y1 < p.y0
        assert (b.x0, b.x1) == pytest.approx((p.x0, p.x1), abs=0.01 * p.width)
    # the legend's start and end markers are neutral, not one vessel's colour
    legend = panels[-1].get_legend()
    assert [t.get_text() for t in legend.get_texts()] == ["start", "end", "target disk"]
    start, end, _ = legend.legend_handles
    assert start.get_markerfacecolor() == "white" and start.get_markeredgecolor() == "k"
    assert end.get_markerfacecolor() == "0.6" and end.get_markeredgecolor() == "k"
    # without a setting or note, the title is the mission alone
    plain = F.fig_mission_example(trajs, field, resolution=20).get_suptitle()
    assert plain.startswith(f"{name}: ") and "\n" not in plain


def test_trajectory_extent_holds_positions_and_target(example):
    traj, field = example[0]["lisic"], example[1]
    x0, x1, y0, y1 = trajectory_extent(traj, field, margin=0.0)
    pos = traj.position.values / 1e3
    mission = Mission.from_json(traj.attrs["mission"])
    tx, ty = np.array(mission.target) / 1e3
    r = mission.target_radius / 1e3
    dom = field.domain
    assert x0 == pytest.approx(max(min(pos[..., 0].min(), tx - r), dom.x[0] / 1e3))
    assert x1 == pytest.approx(min(max(pos[..., 0].max(), tx + r), dom.x[1] / 1e3))
    assert y0 == pytest.approx(max(min(pos[..., 1].min(), ty - r), dom.y[0] / 1e3))
    assert y1 == pytest.approx(min(max(pos[..., 1].max(), ty + r), dom.y[1] / 1e3))


def test_plot_trajectories_is_draw_trajectories_with_colorbars(example):
    traj, field = example[0]["passthrough"], example[1]
    fig = plot_trajectories(traj, field, resolution=30)
    assert len(fig.axes) == 3  # the map and two colorbars
    ax = fig.axes[0]
    _drawn(fig)
    box = ax.get_window_extent()
    speed, iso = (c.get_window_extent() for c in fig.axes[1:])
    # both under the map, one above the other, and as wide as the map
    assert max(speed.y1, iso.y1) < box.y0 and not speed.overlaps(iso)
    for bar in (speed, iso):
        assert (bar.x0, bar.x1) == pytest.approx((box.x0, box.x1), abs=0.01 * box.width)
    paths = ax.get_lines()
    assert len(paths) == traj.sizes["agent"]
    np.testing.assert_allclose(paths[0].get_xydata(), traj.position.values[:, 0, :] / 1e3)
    assert ax.get_legend() is not None

    bare = Figure().subplots()
    extent = (20.0, 60.0, 10.0, 40.0)
    art = draw_trajectories(bare, traj, field, resolution=30, snapshot_time=3600.0, extent=extent)
    assert art.snapshot_time == 3600.0 and bare.get_legend() is None
    assert (bare.get_xlim(), bare.get_ylim()) == (extent[:2], extent[2:])
    gx, gy = np.meshgrid(np.linspace(20, 60, 30), np.linspace(10, 40, 30))
    vel = field.velocity(3600.0, np.column_stack([gx.ravel(), gy.ravel()]) * 1e3)
    np.testing.assert_allclose(art.speed.get_array().ravel(), np.hypot(*vel.T))


def test_energy_figure_draws_h(example):
    traj = example[0]["lisic"]
    fig = F.fig_energy(traj)
    np.testing.assert_allclose(fig.axes[0].get_lines()[0].get_ydata(), energy_check(traj)["H"])
    assert fig._suptitle.get_text() == "energy check: lisic"
    titled = F.fig_energy(traj, title="energy check: lisic, mission 3, HC-HC")
    assert titled._suptitle.get_text() == "energy check: lisic, mission 3, HC-HC"
    # the log axis carries at least two labelled ticks inside its range, in plain numbers
    ax = titled.axes[0]
    titled.canvas.draw()
    lo, hi = ax.get_ylim()
    shown = [
        t.get_text()
        for t in ax.get_yticklabels()
        if t.get_text() and lo <= t.get_position()[1] <= hi
    ]
    assert len(shown) >= 2 and all("$" not in t for t in shown)


def _energy_report(h):
    """An energy-check report with H = ``h`` at 10-minute steps (what plot_energy reads)."""
    n = len(h)
    return xr.Dataset(
        {"H": ("time", np.asarray(h, float)), "edges_added": ("time", np.zeros(n, int)),
         "fraction_holds": ("time", np.full(n, 0.5))},
        coords={"time": 600.0 * np.arange(n)},
        attrs={"fraction_holds": 0.5, "fraction_implication_ok": 1.0, "filter": "lisic"},
    )  # fmt: skip


def _labelled_ticks(fig):
    """The texts of the labelled major y ticks of the figure's first axes, inside its limits."""
    ax = fig.axes[0]
    FigureCanvasAgg(fig).draw()
    lo, hi = ax.get_ylim()
    return [
        t.get_text()
        for t in ax.get_yticklabels()
        if t.get_text() and lo <= t.get_position()[1] <= hi
    ]


@pytest.mark.parametrize(
    ("lo", "hi", "scale", "ticks"),
    [
        # less than a decade (paper/lattice's energy figure): 500 and 1000 alone before
        (470.0, 1100.0, "log", ["500", "600", "700", "800", "900", "1000"]),
        (500.0, 15_000.0, "log", ["500", "1000", "2000", "5000", "10000"]),
        (95.0, 310.0, "log", ["100", "200", "300"]),
        (0.01, 1e6, "log", ["0.01", "0.1", "1", "10", "100", "1000", "10000", "100000", "1e+06"]),
        # within 10 %: no three multiples of a power of ten inside; a linear axis
        (480.0, 520.0, "linear", None),
    ],
)
def test_energy_axis_has_at_least_three_labelled_ticks(lo, hi, scale, ticks):
    fig = plot_energy(_energy_report(np.geomspace(hi, lo, 40)))
    shown = _labelled_ticks(fig)
    assert fig.axes[0].get_yscale() == scale
    assert fig.axes[0].get_ylabel() == f"H [-] ({scale} scale)"
    assert len(shown) >= 3 and all("$" not in t for t in shown)
    if ticks is not None:
        assert shown == ticks


def test_log_ticks_take_the_first_multiples_that_give_three_to_ten():
    assert log_ticks(500.0, 15_000.0).tolist() == [500, 1000, 2000, 5000, 10_000]  # 1, 2, 5
    assert log_ticks(470.0, 1100.0).tolist() == [500, 600, 700, 800, 900, 1000]  # 1..9
    assert log_ticks(1e-8, 1e12).tolist() == [1e-8, 1e-5, 1e-2, 10, 1e4, 1e7, 1e10]  # every 3rd
    assert log_ticks(480.0, 520.0) is None


def test_a_pdf_saved_twice_is_the_same_file(tmp_path):
    """No creation date in the PDFs: a regenerated report changes only what changed."""
    import time

    from matplotlib.figure import Figure

    from safeswarm.viz import save_figure

    def saved(name):
        fig = Figure()
        fig.subplots().plot([0, 1], [1, 0])
        return save_figure(fig, tmp_path / name).read_bytes()

    first = saved("a.pdf")
    time.sleep(1.1)  # the PDF date has a resolution of one second
    assert saved("b.pdf") == first


def test_several_sweep_files_give_their_points_together(tmp_path):
    one, two = tmp_path / "one.csv", tmp_path / "two.csv"
    common = {"setting": ["hc-hc"]}
    pd.DataFrame(
        {
            **common,
            "filter": ["lisic_rho3"],
            "rho": [3],
            "n_runs": [200],
            "disconnection_rate": [0.1],
            "dmin_target_km_mean": [3.0],
        }
    ).to_csv(one)
    pd.DataFrame(
        {
            **common,
            "filter": ["gated_rho1"],
            "threshold": [0.05],
            "n_runs": [40],
            "disconnection_rate": [0.2],
            "dmin_target_km_mean": [1.0],
        }
    ).to_csv(two)
    points = F._read_sweep([one, two])
    assert points["label"].tolist() == ["lisic_rho3", "gated_rho1"]
    ax = _drawn(F.fig_tradeoff(_table(), points)).axes[0]
    (sw,) = [c for c in ax.collections if c.get_gid() == "sweep"]
    np.testing.assert_allclose(sw.get_offsets(), [[3.0, 0.1], [1.0, 0.2]])
    (key,) = [t for t in ax.texts if t.get_gid() == "point-key"]
    assert "40-200 missions each" in key.get_text()
