"""safeswarm.analysis.tables and safeswarm.analysis.paper_numbers: the summary's numbers, Table I in
Markdown
and LaTeX parsed back (ours, the paper's, bold and significance marks)."""

import dataclasses
import math
import re
import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest

from safeswarm.analysis.paper_numbers import (
    PAPER_LABELS,
    PAPER_SIGNIFICANT,
    PAPER_TABLE1,
    TABLE1_METRICS,
    PaperRow,
    paper_table,
)
from safeswarm.analysis.stats import compare_filters
from safeswarm.analysis.tables import TABLE1_COLUMNS, summary, table1_latex, table1_markdown
from safeswarm.experiment.rundir import normalise_results


def frame(groups: dict[tuple[str, str], dict[str, list]], failed: int = 0) -> pd.DataFrame:
    """Results rows from {(setting, filter): {column: values}} plus ``failed`` failed rows."""
    rows = []
    for (setting, name), cols in groups.items():
        n = len(next(iter(cols.values())))
        for i in range(n + failed):
            row = {"mission": i, "setting": setting, "filter": name, "error": ""}
            if i < n:
                row |= {k: v[i] for k, v in cols.items()}
            else:
                row |= {"collision": True, "ipm": 1e6, "error": "ValueError: bad"}
            rows.append(row)
    return normalise_results(pd.DataFrame(rows))


def group(coll, disc, ipm, lam, dmin_m, **extra):
    return {
        "collision": coll,
        "disconnection": disc,
        "ipm": ipm,
        "lambda2_min": lam,
        "dmin_target": dmin_m,
        "reached_fraction": [1.0] * len(coll),
        "mean_interference": [0.2] * len(coll),
        "failure_rate": [0.0] * len(coll),
        "filter_ms_per_step": [0.5] * len(coll),
        **extra,
    }


N = 12


@pytest.fixture
def results():
    rng = np.random.default_rng(7)
    groups = {}
    for s in ("hc-hc", "fc-hc"):
        groups[(s, "passthrough")] = group(
            [True] * 6 + [False] * 6, [True] * 8 + [False] * 4,
            rng.uniform(0.3, 0.5, N).tolist(), rng.uniform(0.3, 0.5, N).tolist(), [0.0] * N,
        )  # fmt: skip
        groups[(s, "reactive")] = group(
            [False] * N, [True] * 9 + [False] * 3,
            rng.uniform(0.1, 0.3, N).tolist(), rng.uniform(0.4, 0.5, N).tolist(),
            rng.uniform(0, 300, N).tolist(),
        )  # fmt: skip
        groups[(s, "lisic")] = group(
            [True] + [False] * (N - 1), [False] * N,
            rng.uniform(0.0, 0.05, N).tolist(), rng.uniform(1.0, 1.3, N).tolist(),
            rng.uniform(5e3, 7e3, N).tolist(),
        )  # fmt: skip
        groups[(s, "cbf")] = group(
            [False] * N, [False] * N, [0.5] * N, [0.2] * N, [2e4] * N,
            energy_holds_fraction=[0.75] * N,
        )  # fmt: skip
    return frame(groups, failed=1)


def test_summary_numbers_against_direct_computation(results):
    table = summary(results).set_index(["setting", "filter"])
    ok = results[results["error"] == ""]
    sample = ok[(ok["setting"] == "hc-hc") & (ok["filter"] == "reactive")]
    row = table.loc[("hc-hc", "reactive")]
    assert (row.n_missions, row.n_failed) == (N, 1)
    assert row.disconnection_rate == pytest.approx(9 / N)
    assert row.disconnection_rate_sem == pytest.approx(math.sqrt(0.75 * 0.25 / N))
    assert row.collision_rate == 0.0
    assert row.ipm_mean == pytest.approx(sample["ipm"].mean())
    assert row.ipm_sem == pytest.approx(sample["ipm"].std(ddof=1) / math.sqrt(N))
    assert row.dmin_target_km_mean == pytest.approx(sample["dmin_target"].mean() / 1000)
    assert row.dmin_target_km_sem == pytest.approx(
        sample["dmin_target"].std(ddof=1) / math.sqrt(N) / 1000
    )
    assert row.reached_fraction_mean == 1.0 and row.filter_ms_per_step_mean == 0.5
    # the failed rows (collision True, ipm 1e6) are not in the statistics
    assert table.loc[("hc-hc", "cbf"), "collision_rate"] == 0.0
    assert table.loc[("hc-hc", "cbf"), "energy_holds_fraction_mean"] == pytest.approx(0.75)
    assert list(table.index.get_level_values("filter")[:4]) == [
        "passthrough", "reactive", "lisic", "cbf"
    ]  # fmt: skip


def test_summary_has_no_energy_columns_without_them(results):
    no_energy = summary(results.drop(columns=["energy_holds_fraction"]))
    assert "energy_holds_fraction_mean" not in no_energy
    assert "energy_implication_ok_fraction_mean" not in no_energy


def parse_markdown(text: str) -> dict[tuple[str, str], dict[str, str]]:
    lines = [ln for ln in text.splitlines() if ln.startswith("|")]
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    out = {}
    for ln in lines[2:]:
        cells = dict(zip(header, (c.strip() for c in ln.strip("|").split("|")), strict=True))
        out[(cells["setting"], cells["filter"].strip("`"))] = cells
    return out


def number(cell: str) -> float:
    return float(re.sub(r"[^0-9.\-]", "", cell.replace("\\*", "")))


def test_markdown_table_has_our_numbers_the_papers_and_the_marks(results):
    table = summary(results)
    stats = compare_filters(results, "lisic", "reactive")
    md = table1_markdown(table, stats)
    cells = parse_markdown(md)
    assert len(cells) == 8
    ours = table.set_index(["setting", "filter"])
    for (setting, name), row in cells.items():
        key = (setting.lower(), name)
        for col in TABLE1_COLUMNS:
            value = number(row[f"{col.markdown} ours"])
            expected = ours.loc[key, col.summary_column] * (100 if col.percent else 1)
            assert value == pytest.approx(expected, abs=0.051 if col.percent else 0.006)
    paper = {(r.setting, r.filter): r for r in PAPER_TABLE1}
    for (setting, name), pr in paper.items():
        row = cells[(setting.upper(), name)]
        assert row["paper"] == PAPER_LABELS[name]
        for col in TABLE1_COLUMNS:
            scale = 100 if col.percent else 1
            assert number(row[f"{col.markdown} paper"]) == pytest.approx(
                getattr(pr, col.summary_column) * scale, abs=1e-9
            )
            starred = row[f"{col.markdown} paper"].endswith("\\*")
            assert starred == ((setting, name, col.summary_column) in PAPER_SIGNIFICANT)
    hc = {name: row for (s, name), row in cells.items() if s == "HC-HC"}
    # significance marks: LISIC better than RC in disconnection, IPM, lambda2; RC in d_min
    assert hc["lisic"]["Disconn. ↓ ours"].endswith("\\*")
    assert hc["lisic"]["μ(λ2_min) ↑ ours"].endswith("\\*")
    assert hc["reactive"]["μ(d_min(T)) ↓ ours"].endswith("\\*")
    assert not hc["reactive"]["Disconn. ↓ ours"].endswith("\\*")
    assert not hc["passthrough"]["Disconn. ↓ ours"].endswith("\\*")
    # bold: best of each column among our filters
    assert hc["lisic"]["μ(λ2_min) ↑ ours"].startswith("**")
    assert hc["passthrough"]["μ(d_min(T)) ↓ ours"].startswith("**")  # 0 km
    assert hc["lisic"]["Disconn. ↓ ours"].startswith("**")
    assert hc["cbf"]["Disconn. ↓ ours"].startswith("**")  # ties with LISIC at 0 %
    assert not hc["reactive"]["Disconn. ↓ ours"].startswith("**")
    # the paper's bold, as in its Table I
    assert hc["passthrough"]["μ(d_min(T)) ↓ paper"].startswith("**")
    assert hc["reactive"]["Coll. ↓ paper"].startswith("**")
    assert hc["lisic"]["μ(IPM) ↓ paper"].startswith("**")
    # a filter the paper does not have
    assert hc["cbf"]["paper"] == "—" and hc["cbf"]["Coll. ↓ paper"] == "—"
    assert hc["cbf"]["n"] == f"{N} (1 failed)"


def test_no_bold_when_all_filters_tie_and_paper_rows_of_missing_filters():
    groups = {
        ("hc-hc", f): group([False] * 3, [False] * 3, [0.0] * 3, [1.0, 2.0, 3.0], [1e3] * 3)
        for f in ("reactive", "lisic")
    }
    cells = parse_markdown(table1_markdown(summary(frame(groups))))
    assert not any("**" in cells[("HC-HC", f)]["Coll. ↓ ours"] for f in ("reactive", "lisic"))
    b = cells[("HC-HC", "passthrough")]  # not run: our cells empty, the paper's shown
    assert b["n"] == "—" and b["Coll. ↓ ours"] == "—" and b["Coll. ↓ paper"] == "68.5 %"
    assert ("FC-HC", "lisic") not in cells  # the run has no FC-HC


def latex_rows(tex: str) -> list[list[str]]:
    body = tex.split(r"\midrule", 1)[1].split(r"\bottomrule")[0]
    rows = []
    for ln in body.splitlines():
        ln = ln.strip()
        if ln.endswith(r"\\") and not ln.startswith(r"\multicolumn"):
            rows.append([c.strip() for c in ln[:-2].split("&")])
    return rows


def test_latex_table_structure_and_marks(results):
    table = summary(results)
    stats = compare_filters(results)
    tex = table1_latex(table, stats)
    assert tex.startswith(r"\begin{table}") and tex.rstrip().endswith(r"\end{table}")
    assert tex.count(r"\toprule") == tex.count(r"\bottomrule") == 1
    rows = latex_rows(tex)
    ncols = 2 + 2 * len(TABLE1_COLUMNS)
    assert all(len(r) == ncols for r in rows)
    lisic = next(r for r in rows if r[0] == "LISIC")
    # ours / paper disconnection: 0.0 % in bold with a mark; the paper's 9.9 % likewise
    assert lisic[4] == r"\textbf{0.0\%}$^{*}$" and lisic[5] == r"\textbf{9.9\%}$^{*}$"
    cbf = next(r for r in rows if r[0] == r"\texttt{cbf}")
    assert cbf[3] == "---" and cbf[1] == f"{N}"
    assert "8 failed runs are left out" in tex
    assert float(lisic[10].replace(r"\textbf{", "").split("}")[0].split("$")[0]) == pytest.approx(
        table.set_index(["setting", "filter"]).loc[("hc-hc", "lisic"), "dmin_target_km_mean"],
        abs=0.006,
    )


@pytest.mark.skipif(shutil.which("pdflatex") is None, reason="needs pdflatex")
def test_latex_fragment_compiles(results, tmp_path):
    (tmp_path / "table1.tex").write_text(table1_latex(summary(results), compare_filters(results)))
    (tmp_path / "doc.tex").write_text(
        "\\documentclass{article}\n\\usepackage{booktabs}\n\\begin{document}\n"
        "\\input{table1.tex}\n\\end{document}\n"
    )
    run = subprocess.run(
        ["pdflatex", "-interaction=nonstopmode", "-halt-on-error", "doc.tex"],
        cwd=tmp_path, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout[-2000:]
    assert "Overfull" not in run.stdout


def test_paper_numbers_are_the_papers_table():
    paper = paper_table().set_index(["setting", "filter"])
    assert tuple(c.summary_column for c in TABLE1_COLUMNS) == TABLE1_METRICS
    assert tuple(f.name for f in dataclasses.fields(PaperRow))[2:] == TABLE1_METRICS
    assert paper.loc[("hc-hc", "passthrough"), "collision_rate"] == 0.685
    assert paper.loc[("hc-hc", "lisic"), "disconnection_rate"] == 0.099
    assert paper.loc[("fc-hc", "reactive"), "disconnection_rate"] == 0.58
    assert paper.loc[("fc-hc", "lisic"), "ipm_mean"] == 0.043
    assert paper.loc[("fc-hc", "passthrough"), "dmin_target_km_mean"] == 10.55
    assert paper.loc[("hc-hc", "reactive"), "dmin_target_km_mean"] == 0.14
    assert len(paper) == 6 and len(PAPER_SIGNIFICANT) == 8
