"""``python -m analysis RUN_DIR --out DIR``: statistics, tables, figures and report of a run.

Writes ``DIR/summary.csv`` (:func:`analysis.tables.summary`), ``DIR/stats.csv``
(:func:`analysis.stats.compare_filters`), ``DIR/table1.md`` and ``DIR/table1.tex`` (Table I
beside the paper's), ``DIR/figures/`` (:func:`analysis.figures.make_figures`, unless
``--no-figures``) and ``DIR/README.md`` (:func:`analysis.report.write_report`), and prints
the Markdown table. Errors end the command with exit status 2 and a one-line message.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from analysis.figures import make_figures
from analysis.report import load_run, write_report
from analysis.stats import AnalysisError, compare_filters
from analysis.tables import summary, table1_latex, table1_markdown
from safeswarm.experiment.spec import StudyError

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of ``python -m analysis``."""
    parser = argparse.ArgumentParser(
        prog="python -m analysis",
        description="Statistics, Table I beside the paper's, figures and report of a run.",
    )
    parser.add_argument("run_dir", type=Path, help="a finished run directory (results.parquet)")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument(
        "--compare",
        default="lisic,reactive",
        help="the tested pair A,B of filter keys (default: lisic,reactive, as the paper)",
    )
    parser.add_argument(
        "--alpha", type=float, default=0.05, help="significance level (default 0.05)"
    )
    parser.add_argument(
        "--discussion", type=Path, help="text file included verbatim as the discussion"
    )
    parser.add_argument("--no-figures", action="store_true", help="do not make figures")
    parser.add_argument(
        "--formats", default="png,pdf", help="figure formats, comma-separated (default: png,pdf)"
    )
    parser.add_argument(
        "--sweep",
        type=Path,
        help="sweep table (sweep.csv of python -m analysis.sweep) added to the trade-off figure",
    )
    return parser


def _pair(text: str) -> tuple[str, str]:
    names = [s.strip() for s in text.split(",") if s.strip()]
    if len(names) != 2:
        raise AnalysisError(f"--compare takes two filter keys A,B, got {text!r}")
    return names[0], names[1]


def _run(args: argparse.Namespace, argv: Sequence[str]) -> int:
    compare = _pair(args.compare)
    formats = tuple(s.strip().lower() for s in args.formats.split(",") if s.strip())
    if not formats:
        raise AnalysisError("--formats: give at least one format, e.g. png,pdf")
    if args.discussion is not None and not args.discussion.is_file():
        raise AnalysisError(f"--discussion: no such file: {args.discussion}")
    if args.sweep is not None and not args.sweep.is_file():
        raise AnalysisError(f"--sweep: no such file: {args.sweep}")
    run = load_run(args.run_dir)
    stats = compare_filters(run.results, *compare, alpha=args.alpha)  # checks the filters
    table = summary(run.results)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    table.to_csv(out / "summary.csv", index=False)
    stats.to_csv(out / "stats.csv", index=False)
    markdown = table1_markdown(table, stats)
    (out / "table1.md").write_text(markdown)
    (out / "table1.tex").write_text(table1_latex(table, stats))
    figures = None
    if not args.no_figures:
        figures = make_figures(args.run_dir, out / "figures", formats=formats, sweep=args.sweep)
    command = shlex.join(["python", "-m", "analysis", *argv])
    report = write_report(
        args.run_dir,
        out,
        figures,
        args.discussion,
        compare=compare,
        alpha=args.alpha,
        command=command,
    )
    print(markdown, end="")
    print(
        f"\nwrote {out}/: summary.csv, stats.csv, table1.md, table1.tex, {report.name}",
        file=sys.stderr,
    )
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; returns the exit status (0, or 2 with a one-line message)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    try:
        return _run(args, argv)
    except (AnalysisError, StudyError) as err:
        print(f"python -m analysis: error: {err}", file=sys.stderr)
        return 2
