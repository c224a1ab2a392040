"""safeswarm.analysis.report and the analyse command (``safeswarm analyse``):
the report end to end from a tiny study, the claim checks, figure links, and clear errors
for bad input."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import safeswarm.cli.analyse as cli
from safeswarm.analysis.paper_numbers import PAPER_CLAIMS
from safeswarm.analysis.report import CLAIM_COLUMNS, check_claims, write_report
from safeswarm.analysis.stats import AnalysisError
from safeswarm.cli import main
from safeswarm.experiment import (
    FilterSpec,
    PlannerSpec,
    Run,
    StudyError,
    StudySpec,
    WorldSpec,
    run_study,
)
from safeswarm.experiment.rundir import normalise_results
from safeswarm.geo import LocalFrame
from safeswarm.missions import Mission

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    """A finished 2-mission study (4 vessels, 6 h, double gyre, the paper's three filters)."""
    out = tmp_path_factory.mktemp("run")
    spec = StudySpec(
        world=WorldSpec("double-gyre"),
        n_missions=2,
        n_agents=4,
        hours=6.0,
        filters=(FilterSpec("passthrough"), FilterSpec("reactive"), FilterSpec("lisic")),
        planner=PlannerSpec(dx=10_000.0, scheme="eno2"),
    )
    run_study(spec, out, progress=False)
    return out


def test_report_end_to_end_without_figures(run_dir, tmp_path):
    path = write_report(run_dir, tmp_path / "rep", None, "Our words, verbatim: *as written*.")
    assert path == tmp_path / "rep" / "README.md"
    text = path.read_text()
    for heading in (
        "## Set-up",
        "## Table I: ours beside the paper's",
        "## Statistics: `lisic` against `reactive`",
        "## Further metrics",
        "## Figures",
        "## Agreement with the paper's claims",
        "## Where our numbers differ from the paper's",
        "## Discussion",
        "## Regenerate",
    ):
        assert heading in text
    assert "| fleet size | 4 vessels | 30 vessels |" in text
    assert "| missions | 2 (seed 0) |" in text
    assert "2 missions instead of 1000" in text
    assert "No figures" in text
    assert "Our words, verbatim: *as written*." in text
    assert f"safeswarm analyse {run_dir} --out {tmp_path / 'rep'}" in text
    assert "--no-figures" in text
    # Table I rows of the three filters, with the paper's numbers beside
    assert "| HC-HC | `passthrough` | B | 2 | " in text and "68.5 %" in text
    # the paper's p-values appear beside ours
    assert "LISIC better, p = 6.3e-69" in text and "RC better, p < 1e-40" in text


def test_report_reads_the_discussion_file_and_links_figures(run_dir, tmp_path):
    out = tmp_path / "rep"
    (out / "figures").mkdir(parents=True)
    png, pdf = out / "figures" / "distributions.png", out / "figures" / "distributions.pdf"
    png.write_bytes(b"\x89PNG\r\n")
    pdf.write_bytes(b"%PDF")
    notes = tmp_path / "discussion.md"
    notes.write_text("Line one.\n\n- a bullet with `code`\n")
    text = write_report(
        run_dir, out, {"distributions": [png, pdf], "custom_plot": [png]}, notes
    ).read_text()
    assert "Line one.\n\n- a bullet with `code`\n" in text
    assert "](figures/distributions.png)" in text and "(paper Fig. 4)" in text
    assert "[distributions.pdf](figures/distributions.pdf)" in text
    assert "![custom plot](figures/distributions.png)" in text  # caption from the key
    assert f"--discussion {notes}" in text


def test_report_errors(run_dir, tmp_path):
    with pytest.raises(AnalysisError, match="unknown filter 'cbf'"):
        write_report(run_dir, tmp_path / "x", compare=("cbf", "lisic"))
    with pytest.raises(AnalysisError, match="discussion file"):
        write_report(run_dir, tmp_path / "x", discussion=tmp_path / "missing.md")
    with pytest.raises(StudyError, match="no such run directory"):
        write_report(tmp_path / "nothing", tmp_path / "x")
    half = tmp_path / "half"
    half.mkdir()
    shutil.copy(run_dir / "spec.json", half / "spec.json")
    with pytest.raises(StudyError, match=r"no results\.parquet"):
        write_report(half, tmp_path / "x")


def frame(groups):
    rows = []
    for (setting, name), cols in groups.items():
        n = len(next(iter(cols.values())))
        for i in range(n):
            row = {"mission": i, "setting": setting, "filter": name, "error": ""}
            rows.append(row | {k: v[i] for k, v in cols.items()})
    return normalise_results(pd.DataFrame(rows))


def paper_like(n: int = 40, lisic_disconnections: int = 4) -> pd.DataFrame:
    """Results shaped like the paper's Table I (both settings), with some noise."""
    rng = np.random.default_rng(11)

    def g(coll, disc, ipm, lam, dmin_km):
        return {
            "collision": [True] * coll + [False] * (n - coll),
            "disconnection": [True] * disc + [False] * (n - disc),
            "ipm": rng.normal(ipm, 0.01, n).tolist(),
            "lambda2_min": rng.normal(lam, 0.02, n).tolist(),
            "dmin_target": rng.normal(dmin_km * 1e3, 50.0, n).clip(0).tolist(),
        }

    groups = {}
    for s, b_dmin, rc_dmin, l_dmin in (("hc-hc", 0, 0.3, 6), ("fc-hc", 10.5, 10.9, 14)):
        groups[(s, "passthrough")] = g(27, 20, 0.4, 0.39, b_dmin)
        groups[(s, "reactive")] = g(0, 18, 0.2, 0.42, rc_dmin)
        groups[(s, "lisic")] = g(1, lisic_disconnections, 0.05, 1.15, l_dmin)
    return frame(groups)


def test_the_papers_own_numbers_satisfy_its_claims():
    claims = check_claims(paper_like())
    assert list(claims.columns) == list(CLAIM_COLUMNS)
    assert len(claims) == len(PAPER_CLAIMS)
    assert (claims["paper"] == "yes").all(), claims.loc[claims["paper"] != "yes", "claim"]


def test_claims_on_numbers_shaped_like_the_papers_agree():
    claims = check_claims(paper_like())
    assert (claims["agree"] == "yes").all(), claims.loc[claims["agree"] != "yes"].to_string()


def test_a_claim_that_fails_on_our_numbers_is_reported_as_disagreeing():
    claims = check_claims(paper_like(lisic_disconnections=25)).set_index(["claim", "setting"])
    row = claims.loc[("LISIC has a significantly lower disconnection rate than RC", "hc-hc")]
    assert (row.paper, row.ours, row.agree) == ("yes", "no", "no")
    assert "LISIC 62.5 % vs RC 45.0 %" in row.ours_detail and "p = " in row.ours_detail
    assert "p = 6.3e-69" in row.paper_detail


def test_claims_on_missing_filters_are_not_applicable():
    res = paper_like()
    claims = check_claims(res[res["filter"] != "passthrough"])
    b = claims[claims["claim"].str.contains(r"\bB\b")]
    assert len(b) > 0 and (b["ours"] == "n/a").all() and (b["agree"] == "n/a").all()


def test_cli_end_to_end_subprocess(run_dir, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "safeswarm", "analyse", str(run_dir), "--out", str(out),
         "--no-figures"],
        capture_output=True, text=True, cwd=ROOT, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("| setting | filter | paper | n |")
    for name in ("summary.csv", "stats.csv", "table1.md", "table1.tex", "README.md"):
        assert (out / name).is_file(), name
    summary = pd.read_csv(out / "summary.csv")
    assert len(summary) == 6 and (summary["n_missions"] == 2).all()
    stats = pd.read_csv(out / "stats.csv")
    assert len(stats) == 10 and set(stats["filter_a"]) == {"lisic"}
    assert (out / "table1.md").read_text() == proc.stdout


def test_cli_errors_are_one_line_and_nonzero(run_dir, tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "safeswarm", "analyse", str(tmp_path / "nope"),
         "--out", str(tmp_path / "o")],
        capture_output=True, text=True, cwd=ROOT, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 2 and proc.stderr.startswith("safeswarm analyse: ")
    assert proc.stderr.strip().count("\n") == 0 and "no such run directory" in proc.stderr


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--compare", "lisic,mpc"], "unknown filter 'mpc'"),
        (["--compare", "lisic"], "two filter keys"),
        (["--alpha", "0.9"], "alpha must be in"),
        (["--discussion", "/nonexistent/notes.md"], "--discussion: no such file"),
    ],
)
def test_cli_refuses_bad_arguments(run_dir, tmp_path, capsys, args, message):
    argv = [str(run_dir), "--out", str(tmp_path / "o"), "--no-figures", *args]
    status = main(["analyse", *argv])
    err = capsys.readouterr().err
    assert status == 2 and message in err and err.count("\n") == 1
    assert err.startswith("safeswarm analyse: ")


def test_cli_without_results_parquet(run_dir, tmp_path, capsys):
    half = tmp_path / "half"
    half.mkdir()
    shutil.copy(run_dir / "spec.json", half / "spec.json")
    assert main(["analyse", str(half), "--out", str(tmp_path / "o"), "--no-figures"]) == 2
    assert "no results.parquet" in capsys.readouterr().err


def test_cli_calls_the_figures_module(run_dir, tmp_path, monkeypatch, capsys):
    calls = []

    def make_figures(run, out, formats, sweep):
        assert isinstance(run, Run)  # the command opens the run directory once
        calls.append((run.root, Path(out), tuple(formats), sweep))
        Path(out).mkdir(parents=True)
        paths = [Path(out) / f"tradeoff.{f}" for f in formats]
        for p in paths:
            p.write_bytes(b"x")
        return {"tradeoff": paths}

    monkeypatch.setattr(cli, "make_figures", make_figures)
    out = tmp_path / "o"
    sweep = tmp_path / "sweep.csv"
    sweep.write_text("label,disconnection_rate,dmin_target_km_mean\n")
    assert main(["analyse", str(run_dir), "--out", str(out), "--sweep", str(sweep)]) == 0
    assert calls == [(run_dir, out / "figures", ("png", "pdf"), [sweep])]  # default formats
    text = (out / "README.md").read_text()
    assert "](figures/tradeoff.png)" in text and "[tradeoff.pdf](figures/tradeoff.pdf)" in text
    assert f"safeswarm analyse {run_dir} --out {out} --sweep {sweep}" in text
    capsys.readouterr()


def test_report_shows_table1_with_the_notebooks_metrics_and_a_run_beside(run_dir, tmp_path):
    # a second study of the same missions with one more filter, on the first mission only
    beside = tmp_path / "beside"
    spec = Run.open(run_dir).spec
    run_study(
        StudySpec(world=spec.world, n_missions=1, n_agents=4, hours=6.0, planner=spec.planner,
                  filters=(*spec.filters, FilterSpec("cbf"))),
        beside, progress=False,
    )  # fmt: skip
    text = write_report(run_dir, tmp_path / "rep", beside=beside).read_text()
    section = text.split("## Table I with the original notebooks' metrics")[1].split("\n## ")[0]
    # the notebooks' numbers of the same runs: here lambda2_min is |fiedler_min| of the
    # hourly R_com - eps graph, which a hand computation of the rows reproduces
    results = Run.open(run_dir).results
    from safeswarm.analysis.paper_code import paper_code_results

    kept = paper_code_results(results)
    fc_lisic = kept[(kept["setting"] == "fc-hc") & (kept["filter"] == "lisic")]
    shown = f"{fc_lisic['lambda2_min'].mean():.3g}"
    row = next(line for line in section.splitlines() if line.startswith("| FC-HC | `lisic`"))
    assert shown in row
    # in 6 h B brings no vessel to the target: every HC-HC mission is dropped, rows stay
    assert "| HC-HC | `lisic` | LISIC | 0 |" in section
    # ... and its cells are checked against the paper's on their own intervals (the
    # dropped HC-HC rows have none)
    assert "lies outside our 95 % confidence interval" in section
    assert "(0 cells; 0 inside; 0 without" not in section
    assert (tmp_path / "rep" / "summary_paper_code.csv").is_file()
    beside_part = text.split("## Beside it: `beside`, 1 missions, filters")[1].split("\n## ")[0]
    assert "| HC-HC | `cbf` | — | 1 |" in beside_part
    assert "With the original notebooks' metrics:" in beside_part
    # a run of other missions is refused
    other = tmp_path / "other"
    run_study(StudySpec(world=spec.world, n_missions=1, n_agents=4, hours=6.0, seed=5,
                        planner=spec.planner, filters=spec.filters), other,
              progress=False)  # fmt: skip
    with pytest.raises(AnalysisError, match=r"differs from .* in \['seed'\]"):
        write_report(run_dir, tmp_path / "rep2", beside=other)


@pytest.mark.parametrize("k", [0, 3, 200])
def test_wilson_interval_of_a_cell_matches_the_closed_form_and_is_exact_at_the_ends(k):
    from safeswarm.analysis.stats import cell_interval
    from safeswarm.evaluation.metrics import METRICS

    metric = METRICS["collision"]
    n, z = 200, 1.959963984540054
    row = pd.Series({"n_missions": n, metric.summary_column: k / n})
    low, high = cell_interval(row, metric)
    p = k / n
    centre = (p + z**2 / (2 * n)) / (1 + z**2 / n)
    half = z / (1 + z**2 / n) * np.sqrt(p * (1 - p) / n + z**2 / (4 * n**2))
    assert low == pytest.approx(centre - half, abs=1e-12)
    assert high == pytest.approx(centre + half, abs=1e-12)
    # a published 0 % (or 100 %) lies inside the interval of 0 of n (n of n): exactly
    assert (low == 0.0) == (k == 0) and (high == 1.0) == (k == n)


# ---------------------------------------------------------------------------------------
# the report's statements from small results tables (no study run)


def fake_run(tmp_path: Path, results: pd.DataFrame, missions=None, world: str = "double-gyre"):
    """A :class:`Run` of ``results`` (and ``missions``) without a run directory behind it."""
    filters = tuple(FilterSpec(f) for f in dict.fromkeys(results["filter"]))
    spec = StudySpec(world=WorldSpec(world), n_missions=int(results["mission"].nunique()),
                     n_agents=3, hours=6.0, filters=filters)  # fmt: skip
    run = Run(tmp_path / "run", spec)
    run.results = results  # cached properties: set, not read from disk
    if missions is not None:
        run.missions = missions
    return run


def collisions(n: int, rates: dict[str, int], reached: dict[str, float] | None = None):
    """Results of both settings with ``rates[filter]`` colliding missions out of ``n``."""
    rng = np.random.default_rng(3)
    groups = {}
    for setting in ("hc-hc", "fc-hc"):
        for f, k in rates.items():
            groups[(setting, f)] = {
                "collision": [True] * k + [False] * (n - k),
                "disconnection": rng.random(n) < 0.3,
                "ipm": rng.normal(0.2, 0.01, n).tolist(),
                "lambda2_min": rng.normal(0.4, 0.02, n).tolist(),
                "dmin_target": rng.normal(3e3, 50.0, n).tolist(),
                "reached_fraction": [(reached or {}).get(f, 0.9)] * n,
            }
    return frame(groups)


def lowest_collision_statements(text: str) -> list[str]:
    """Every statement of the report on our numbers that names who has the lowest collision
    rate: the sentence of the claims section (one part per setting), the "ours" cell of the
    claim row and the claim's line among those not reproduced."""
    found = []
    for line in text.splitlines():
        if "Lowest collision rate among this run's filters: " in line:
            tail = line.split("Lowest collision rate among this run's filters: ")[1]
            found += [part.split(" ", 1)[1] for part in tail.removesuffix(".").split("; ")]
        elif line.startswith("| RC has the lowest collision rate |"):
            found.append(line.split(" | ")[4].split("lowest: ")[1])
        elif line.startswith("- RC has the lowest collision rate"):
            found.append(line.split("lowest: ")[1])
    return found


def test_every_statement_on_the_lowest_collision_rate_names_the_table_s_filter(tmp_path):
    results = collisions(40, {"passthrough": 20, "reactive": 0, "lisic": 2})
    text = write_report(fake_run(tmp_path, results), tmp_path / "rep").read_text()
    statements = lowest_collision_statements(text)
    assert len(statements) == 4  # two settings: the sentence and the claim row of each
    assert all(s == "RC (0.0 %)" for s in statements), statements
    claims = check_claims(results).set_index(["claim", "setting"])
    assert (claims.loc["RC has the lowest collision rate", "ours"] == "yes").all()
    assert "LISIC (" not in " ".join(statements)
    # Table I sets RC alone in bold
    assert "| HC-HC | `reactive` | RC | 40 | **0.0 %**" in text
    assert "| HC-HC | `lisic` | LISIC | 40 | 5.0 % |" in text


def test_a_tie_at_the_lowest_collision_rate_is_said_as_a_tie(tmp_path):
    results = collisions(40, {"passthrough": 20, "reactive": 0, "lisic": 0})
    text = write_report(fake_run(tmp_path, results), tmp_path / "rep").read_text()
    statements = lowest_collision_statements(text)
    # the sentence and claim row of each setting, and the claim among those not reproduced
    assert len(statements) == 6
    assert all(s == "RC and LISIC, both 0.0 %" for s in statements), statements
    claims = check_claims(results).set_index(["claim", "setting"])
    # RC shares the lowest rate: "RC has the lowest" is not what our numbers show, and
    # "RC has a lower collision rate than LISIC" neither; both details say it is a tie
    row = claims.loc[("RC has the lowest collision rate", "hc-hc")]
    assert (row.ours, row.agree) == ("no", "no")
    lower = claims.loc[("RC has a (slightly) lower collision rate than LISIC", "hc-hc")]
    assert lower.ours == "no" and "RC 0.0 % vs LISIC 0.0 % (a tie)" in lower.ours_detail
    assert "| HC-HC | `reactive` | RC | 40 | **0.0 %**" in text
    assert "| HC-HC | `lisic` | LISIC | 40 | **0.0 %**" in text


def test_extreme_text_names_ties_and_values_that_round_alike():
    from safeswarm.analysis.report_text import extreme_text
    from safeswarm.evaluation.metrics import METRICS

    rate = METRICS["collision"]
    assert extreme_text({"passthrough": 0.2, "reactive": 0.0}, rate, True) == "RC (0.0 %)"
    three = {"passthrough": 0.0, "reactive": 0.0, "lisic": 0.0}
    assert extreme_text(three, rate, True) == "B, RC and LISIC, all 0.0 %"
    assert extreme_text({"reactive": 0.0, "lisic": 0.0004}, rate, True) == (
        "RC (0.0 %); LISIC's 0.0 % is higher before rounding"
    )
    assert extreme_text({"reactive": 0.1, "cbf": 0.3}, rate, False) == "cbf (30.0 %)"


def test_the_report_says_how_many_fewer_vessels_a_safety_filter_brings_in(tmp_path):
    reached = {"passthrough": 0.99, "reactive": 0.97, "lisic": 0.57}
    results = collisions(10, {"passthrough": 5, "reactive": 0, "lisic": 1}, reached)
    text = write_report(fake_run(tmp_path, results), tmp_path / "rep").read_text()
    section = text.split("## Where our numbers differ from the paper's")[1].split("\n## ")[0]
    assert "**The mission cost the paper's table does not show.**" in section
    assert "- HC-HC: B 99.0 %, RC 97.0 %, LISIC 57.0 %." in section
    assert (
        "LISIC brings 42.0 percentage points fewer of its vessels to the target than B "
        "(57.0 % against 99.0 %, 58 % of B's)."
    ) in section
    assert "RC brings" not in section  # 2 points: not markedly fewer
    # no reached fractions in the results: no paragraph
    bare = write_report(
        fake_run(tmp_path, results.drop(columns="reached_fraction")), tmp_path / "rep2"
    ).read_text()
    assert "The mission cost" not in bare


def test_failed_runs_show_the_whole_first_line_and_the_start_in_utc(tmp_path):
    from safeswarm.analysis.report_text import start_time

    frame_ = LocalFrame(-90.0, 25.0)
    t0 = 1637755200.0  # 2021-11-24 12:00 UTC
    inside = Mission(t0=t0, starts=np.array([[0.0, 0.0], [500.0, 0.0], [0.0, 500.0]]),
                     target=(20_000.0, 0.0), frame=frame_)  # fmt: skip
    atlantic = frame_.to_xy(np.array([-75.0]), np.array([28.0]))  # east of Florida
    target = (float(atlantic[0][0]), float(atlantic[1][0]))
    outside = Mission(t0=t0 + 90.0, starts=inside.starts, target=target, frame=frame_)
    assert start_time(inside) == "2021-11-24 12:00 UTC"
    assert start_time(outside) == "2021-11-24 12:01:30 UTC"
    analytic = Mission(t0=7200.0, starts=inside.starts, target=(0.0, 1e4))
    assert start_time(analytic) == "t0 = 7200 s (2.0 h)"

    results = collisions(2, {"passthrough": 0, "reactive": 0, "lisic": 0})
    long = "ValueError: " + "the solver said x_1 | y <bad> " * 8
    lisic = (results["filter"] == "lisic") & (results["setting"] == "fc-hc")
    results.loc[lisic & (results["mission"] == 1), ["error", "error_where"]] = (
        f"{long}\nsecond line\nthird line", "lisic.py:10 in <lambda>",
    )  # fmt: skip
    run = fake_run(tmp_path, results, [inside, outside], world="gulf")
    text = write_report(run, tmp_path / "rep").read_text()
    row = next(line for line in text.splitlines() if line.startswith("| fc-hc | lisic |"))
    escaped = long.replace("_", r"\_").replace("<", r"\<").replace(">", r"\>")
    assert escaped.replace("|", r"\|") + " (and 2 more lines) |" in row  # whole, escaped
    assert "| 1 (2021-11-24 12:01:30 UTC) |" in row
    assert r"lisic.py:10 in \<lambda\>" in row
    assert len(re.split(r"(?<!\\)\|", row)) == 8  # six cells: no pipe broke the row
    assert "Where the missions lie: 1 of the 2 targets and 0 of the 6 vessel starts " in text
    assert "(in 1 missions) lie outside the Gulf basin" in text


def test_the_default_pair_fits_what_the_run_holds():
    from safeswarm.experiment.hypotheses import Hypothesis

    assert cli.default_pair(["passthrough", "reactive", "lisic"]) == ("lisic", "reactive")
    assert cli.default_pair(["passthrough", "half"]) == ("half", "passthrough")
    declared = (Hypothesis("cbf", "lisic", "collision", "superiority", 3),)
    assert cli.default_pair(["lisic", "cbf"], declared) == ("cbf", "lisic")
    with pytest.raises(AnalysisError, match=r"its filters: lisic, cbf; give --compare A,B"):
        cli.default_pair(["lisic", "cbf"])
    assert cli.default_pair(["passthrough", "cbf", "mpc"]) == ("cbf", "passthrough")
    with pytest.raises(AnalysisError, match="its filters: cbf, mpc"):
        cli.default_pair(["cbf", "mpc"])


def test_analyse_on_a_run_without_rc_compares_its_layer_with_b(tmp_path, capsys):
    from safeswarm.experiment import FilterSpec

    filters = (FilterSpec("passthrough"), FilterSpec("lisic"))
    planner = PlannerSpec(dx=10_000.0, scheme="eno2")
    spec = StudySpec(world=WorldSpec("double-gyre"), n_missions=2, n_agents=4, hours=2.0,
                     filters=filters, planner=planner)  # fmt: skip
    run_study(spec, tmp_path / "run", progress=False)
    out = tmp_path / "report"
    assert main(["analyse", str(tmp_path / "run"), "--out", str(out), "--no-figures"]) == 0
    stats = pd.read_csv(out / "stats.csv")
    assert set(stats["filter_a"]) == {"lisic"} and set(stats["filter_b"]) == {"passthrough"}
    status = main(["analyse", str(tmp_path / "run"), "--out", str(out), "--no-figures",
                   "--compare", "passthrough,lisic"])  # fmt: skip
    assert status == 0, capsys.readouterr().err


BROKEN_LAYER = """
from safeswarm.filters import SafetyFilter


class Broken(SafetyFilter):
    name = "broken"

    def __init__(self, params):
        self.params = params

    def __call__(self, obs, u_perf):
        raise RuntimeError("broken on purpose")
"""


def test_analyse_compares_a_pair_when_another_layer_failed_every_run(tmp_path, monkeypatch, capsys):
    """A layer whose every run failed leaves no mission under the notebooks' rule (missions
    without a successful run of every filter are dropped): the report still compares the pair
    asked for, says that its notebook table has no tests, and the default pair is the first
    layer against B."""
    from safeswarm.experiment import FilterSpec

    (tmp_path / "report_layers.py").write_text(BROKEN_LAYER)
    monkeypatch.syspath_prepend(str(tmp_path))
    filters = (FilterSpec("passthrough"), FilterSpec("lisic"),
               FilterSpec(class_path="report_layers:Broken"))  # fmt: skip
    planner = PlannerSpec(dx=10_000.0, scheme="eno2")
    spec = StudySpec(world=WorldSpec("double-gyre"), n_missions=2, n_agents=4, hours=2.0,
                     filters=filters, planner=planner)  # fmt: skip
    run_study(spec, tmp_path / "run", progress=False)
    out = tmp_path / "report"
    status = main(["analyse", str(tmp_path / "run"), "--out", str(out), "--no-figures",
                   "--compare", "passthrough,lisic"])  # fmt: skip
    assert status == 0, capsys.readouterr().err
    assert "so this table has no tests" in (out / "README.md").read_text()
    assert main(["analyse", str(tmp_path / "run"), "--out", str(out), "--no-figures"]) == 0
    assert "comparing lisic with passthrough (the default pair" in capsys.readouterr().err
    stats = pd.read_csv(out / "stats.csv")
    assert set(stats["filter_a"]) == {"lisic"} and set(stats["filter_b"]) == {"passthrough"}
