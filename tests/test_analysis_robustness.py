"""The robustness report of a study with fault levels (safeswarm.analysis.robustness)."""

import math

import numpy as np
import pandas as pd
import pytest
from matplotlib.colors import to_hex
from scipy.stats import binomtest
from statsmodels.stats.proportion import proportion_confint

from safeswarm.analysis.figures_base import CATEGORICAL
from safeswarm.analysis.paired import newcombe_interval
from safeswarm.analysis.robustness import (
    NOT_SEEN,
    fig_robustness,
    level_comparisons,
    level_sentence,
    robustness_table,
    write_robustness_report,
)
from safeswarm.analysis.stats import AnalysisError

#: Levels deliberately not in alphabetical order: the spec's order must be kept.
LEVELS = ["none", "noise_sigma200", "actuation_thrust_tau600"]
KINDS = [frozenset(), frozenset({"noise"}), frozenset({"actuation"})]


def _results(counts, n=10, settings=("fc-hc", "hc-hc"), failed=0):
    """Rows with ``counts[(setting, level, filter)] = (disconnections, collisions)`` among n
    successful missions (each mission's d_min(T) = 1000 (i + 1) m, reached i / n), plus
    ``failed`` failed rows per group that disconnected and collided (to be left out)."""
    rows = []
    for setting in settings:
        for level in LEVELS:
            for key in ("passthrough", "lisic"):
                k_disc, k_coll = counts.get((setting, level, key), (0, 0))
                for i in range(n + failed):
                    ok = i < n
                    rows.append({
                        "mission": i, "setting": setting, "fault": level, "filter": key,
                        "disconnection": i < k_disc if ok else True,
                        "collision": i < k_coll if ok else True,
                        "dmin_target": 1000.0 * (i + 1) if ok else np.nan,
                        "reached_fraction": i / n if ok else np.nan,
                        "error": "" if ok else "RuntimeError: boom",
                    })  # fmt: skip
    return pd.DataFrame(rows)


def test_the_table_counts_rates_with_wilson_intervals_per_setting_level_and_filter():
    counts = {("hc-hc", "noise_sigma200", "lisic"): (3, 1), ("fc-hc", "none", "lisic"): (10, 0)}
    table = robustness_table(_results(counts, failed=2))
    assert list(table["setting"].unique()) == ["hc-hc", "fc-hc"]  # SETTINGS order
    assert list(table["fault"].unique()) == LEVELS  # the given order, not sorted
    assert list(table["filter"].unique()) == ["passthrough", "lisic"]
    assert len(table) == 2 * 3 * 2 and (table["n"] == 10).all() and (table["n_failed"] == 2).all()
    row = table[(table["setting"] == "hc-hc") & (table["fault"] == "noise_sigma200")
                & (table["filter"] == "lisic")].iloc[0]  # fmt: skip
    assert (row["disconnections"], row["collisions"]) == (3, 1)
    assert row["disconnection_rate"] == 0.3 and row["collision_rate"] == 0.1
    for col, k in (("disconnection", 3), ("collision", 1)):
        lo, hi = proportion_confint(k, 10, alpha=0.05, method="wilson")
        assert row[f"{col}_lo"] == pytest.approx(lo, abs=1e-12)
        assert row[f"{col}_hi"] == pytest.approx(hi, abs=1e-12)
    km = np.arange(1, 11, dtype=float)
    assert row["dmin_km_mean"] == pytest.approx(km.mean())
    assert row["dmin_km_sem"] == pytest.approx(km.std(ddof=1) / math.sqrt(10))
    assert row["reached_fraction_mean"] == pytest.approx(0.45)
    # rates 0 and 1: the interval holds the rate exactly
    for rate in table["disconnection_rate"], table["collision_rate"]:
        assert set(rate) >= {0.0}
    assert (table["disconnection_lo"] <= table["disconnection_rate"]).all()
    assert (table["disconnection_rate"] <= table["disconnection_hi"]).all()
    assert table["disconnection_rate"].max() == 1.0
    # alpha widens or narrows the interval
    wide = robustness_table(_results(counts), alpha=0.01)
    assert (wide["disconnection_hi"] >= table["disconnection_hi"] - 1e-12).all()


def test_the_table_keeps_a_given_level_order_and_refuses_other_levels():
    order = [LEVELS[2], LEVELS[0], LEVELS[1]]
    table = robustness_table(_results({}), levels=order)
    assert list(table["fault"].unique()) == order
    with pytest.raises(AnalysisError, match="not those of the results"):
        robustness_table(_results({}), levels=LEVELS[:2])
    with pytest.raises(AnalysisError, match="fault levels"):
        robustness_table(_results({}).drop(columns="fault"))


def test_the_figure_has_a_line_per_filter_over_the_levels_in_order_from_zero():
    counts = {
        ("hc-hc", "noise_sigma200", "lisic"): (3, 1),
        ("fc-hc", "none", "passthrough"): (5, 2),
    }
    fig = fig_robustness(_results(counts), levels=LEVELS, kinds=KINDS)
    axes = np.array(fig.axes[: 2 * 2]).reshape(2, 2)  # rows: disconnection, collision
    for r, rate in enumerate(("disconnection", "collision")):
        for c, setting in enumerate(("hc-hc", "fc-hc")):
            ax = axes[r, c]
            lines = {ln.get_gid(): ln for ln in ax.get_lines() if ln.get_gid()}
            assert set(lines) == {f"{rate}|{setting}|passthrough", f"{rate}|{setting}|lisic"}
            for i, key in enumerate(("passthrough", "lisic")):
                line = lines[f"{rate}|{setting}|{key}"]
                assert to_hex(line.get_color()) == to_hex(CATEGORICAL[i])  # as the other figures
                y = np.asarray(line.get_ydata(), float)
                # none - noise joined; actuation (another kind) apart: a NaN gap before it
                assert np.isnan(y).sum() == 1 and np.isnan(y[2])
            assert ax.get_ylim()[0] == 0.0
            assert "missions" in axes[0, c].get_title() and "10" in axes[0, c].get_title()
            assert setting.upper() in axes[0, c].get_title()
        assert "[fraction of missions]" in axes[r, 0].get_ylabel()
        assert rate in axes[r, 0].get_ylabel()
    ticks = [t.get_text().replace("\n", "") for t in axes[1, 0].get_xticklabels()]
    assert ticks == LEVELS
    assert "fault level" in axes[1, 0].get_xlabel()
    hc_lisic = axes[0, 0].get_lines()
    assert any(np.isclose(np.asarray(ln.get_ydata(), float), 0.3).any() for ln in hc_lisic)


def _paired_results(level_events, base_events, n):
    """Rows of one setting, levels ``none`` and ``noise_sigma200``: ``lisic`` disconnects on
    the missions in the given sets (collides on none), ``passthrough`` flies both levels alike
    (every outcome equal, mission by mission), so that it does not see the fault."""
    rows = []
    for level, events in (("none", base_events), ("noise_sigma200", level_events)):
        for i in range(n):
            common = {"mission": i, "setting": "hc-hc", "fault": level, "error": "",
                      "dmin_target": 1000.0 * (i + 1), "reached_fraction": 0.5}  # fmt: skip
            rows.append(common | {"filter": "passthrough", "disconnection": i % 3 == 0,
                                  "collision": i % 4 == 0})  # fmt: skip
            rows.append(common | {"filter": "lisic", "disconnection": i in events,
                                  "collision": False})  # fmt: skip
    return pd.DataFrame(rows)


def test_each_level_is_compared_paired_by_mission_with_mcnemar_newcombe_and_holm():
    # 40 missions: 3 with the event under both levels, 9 only under the fault, 2 only without
    both, only_level, only_base = set(range(3)), set(range(3, 12)), set(range(12, 14))
    results = _paired_results(both | only_level, both | only_base, n=40)
    table = level_comparisons(results, "none")
    lisic = table[table["filter"] == "lisic"].set_index("metric")
    row = lisic.loc["disconnection"]
    assert (row["n"], row["count"], row["base_count"]) == (40, 12, 5)
    assert (row["discordant_level"], row["discordant_base"]) == (9, 2)
    assert row["difference"] == pytest.approx(7 / 40)
    # independently: the exact McNemar test of "higher under the fault" is a binomial test
    # of the 9 of 11 discordant missions against 1/2
    assert row["p_higher"] == pytest.approx(binomtest(9, 11, 0.5, alternative="greater").pvalue)
    low, high = newcombe_interval(3, 9, 2, 26, 0.05)
    assert (row["diff_lo"], row["diff_hi"]) == pytest.approx((low, high))
    assert row["diff_lo"] < 7 / 40 < row["diff_hi"]
    # no discordant missions: p = 1, a test all the same
    assert lisic.loc["collision", "p_higher"] == 1.0 and lisic.loc["collision", "note"] == ""
    # passthrough's rows are the same under the fault: not seen, not tested
    unseen = table[table["filter"] == "passthrough"]
    assert (unseen["note"] == NOT_SEEN).all() and unseen["p_higher"].isna().all()
    # Holm over the tested rows (here two), by hand: sorted p times (m - i), running maximum
    tested = table[table["p_higher"].notna()].sort_values("p_higher")
    by_hand = np.maximum.accumulate(np.minimum(1.0, tested["p_higher"] * [2, 1]))
    np.testing.assert_allclose(tested["p_holm"], by_hand)
    assert bool(row["higher"]) == (row["p_holm"] < 0.05)
    # the sentences
    sentence = level_sentence(table[table["filter"] == "lisic"], "without faults", alpha=0.05)
    assert sentence.startswith("Under `noise_sigma200`, `lisic` disconnects in 30.0 % ")
    assert "of 40 missions against 12.5 % [" in sentence and "without faults" in sentence
    assert f"D = +17.5 pt [{100 * low:+.1f}, {100 * high:+.1f}], 9/2 discordant" in sentence
    assert f"p = {row['p_higher']:.2g}, Holm {row['p_holm']:.2g}" in sentence
    quiet = level_sentence(unseen, "without faults")
    assert quiet == f"Under `noise_sigma200`, `passthrough` is not tested ({NOT_SEEN})."
    # one mission's d_min(T) differs: the filter sees the fault, and is tested
    moved = results.copy()
    moved.loc[(moved["filter"] == "passthrough") & (moved["fault"] == "noise_sigma200")
              & (moved["mission"] == 5), "dmin_target"] = 1.0  # fmt: skip
    seen = level_comparisons(moved, "none")
    assert seen.loc[seen["filter"] == "passthrough", "p_higher"].notna().all()
    # a failed run leaves its mission out of the pairs
    failed = results.copy()
    failed.loc[(failed["filter"] == "lisic") & (failed["mission"] == 3)
               & (failed["fault"] == "none"), "error"] = "RuntimeError: boom"  # fmt: skip
    fewer = level_comparisons(failed, "none")
    assert fewer.loc[(fewer["filter"] == "lisic"), "n"].tolist() == [39, 39]
    with pytest.raises(AnalysisError, match="baseline fault level 'gnss'"):
        level_comparisons(results, "gnss")


FAULT_STUDY = """
n_missions = 2
n_agents = 4
hours = 1.0
settings = ["hc-hc"]
filters = ["passthrough", "lisic"]
[world]
name = "double-gyre"
[planner]
dx = 10000.0
scheme = "eno2"

[[faults]]

[[faults]]
noise = { sigma = 200.0 }
"""


@pytest.fixture(scope="module")
def fault_run(tmp_path_factory):
    from safeswarm.experiment import load_spec, run_study

    root = tmp_path_factory.mktemp("faults")
    (root / "study.toml").write_text(FAULT_STUDY)
    run_study(load_spec(root / "study.toml"), root / "run", progress=False)
    return root / "run"


def test_analyse_writes_the_robustness_report_of_a_fault_study(fault_run, tmp_path, capsys):
    from safeswarm.cli import main
    from safeswarm.experiment import Run

    out = tmp_path / "report"
    assert main(["analyse", str(fault_run), "--out", str(out), "--formats", "png"]) == 0
    captured = capsys.readouterr()
    assert "robustness report" in captured.err and "| `noise_sigma200` |" in captured.out
    csv = pd.read_csv(out / "robustness.csv", keep_default_na=False)
    expected = robustness_table(Run.open(fault_run).results)
    assert list(csv["fault"]) == list(expected["fault"]) == ["none", "none", "noise_sigma200",
                                                             "noise_sigma200"]  # fmt: skip
    np.testing.assert_allclose(csv["disconnection_hi"], expected["disconnection_hi"])
    assert (out / "figures" / "robustness.png").stat().st_size > 10_000
    pairs = pd.read_csv(out / "level_comparisons.csv", keep_default_na=False)
    assert set(pairs["fault"]) == {"noise_sigma200"} and set(pairs["metric"]) == {
        "disconnection",
        "collision",
    }
    readme = (out / "README.md").read_text()
    assert f"`safeswarm analyse {fault_run} --out {out} --formats png`" in readme
    assert "| `noise_sigma200` | noise: sigma = 200.0 |" in readme
    assert "| `none` | no faults |" in readme
    assert "![" in readme and "(figures/robustness.png)" in readme
    for key in ("passthrough", "lisic"):
        assert f"Under `noise_sigma200`, `{key}` disconnects in" in readme
    assert "without faults" in readme and not (out / "table1.md").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--compare", "lisic,passthrough"], "--compare: "),
        (["--baseline", "gnss"], "baseline fault level 'gnss'"),
        (["--alpha", "0.7"], "alpha must be in"),
    ],
)
def test_analyse_refuses_options_that_a_fault_study_cannot_take(
    fault_run, tmp_path, capsys, args, message
):
    from safeswarm.cli import main

    argv = ["analyse", str(fault_run), "--out", str(tmp_path / "o"), "--no-figures", *args]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_the_baseline_can_be_another_level(fault_run, tmp_path):
    from safeswarm.cli import main

    out = tmp_path / "o"
    argv = ["analyse", str(fault_run), "--out", str(out), "--no-figures", "--baseline",
            "noise_sigma200"]  # fmt: skip
    assert main(argv) == 0
    readme = (out / "README.md").read_text()
    assert "Under `none`, `lisic`" in readme and "under `noise_sigma200`" in readme
    assert "--no-figures --baseline noise_sigma200`" in readme  # the command as typed
    assert not (out / "figures").exists()
    # without a command, the report states the one that regenerates it
    path = write_robustness_report(fault_run, tmp_path / "p", baseline="noise_sigma200",
                                   figures=False)  # fmt: skip
    command = f"safeswarm analyse {fault_run} --out {tmp_path / 'p'} --alpha 0.05"
    assert f"`{command} --baseline noise_sigma200 --no-figures`" in path.read_text()
