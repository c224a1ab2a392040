"""The analyse command: statistics, tables, figures and report of a finished run.

``safeswarm analyse RUN_DIR --out DIR`` (also ``python -m analysis RUN_DIR --out DIR``;
:mod:`safeswarm.cli` builds both from :func:`add_arguments` and :func:`run_command`) writes
``DIR/summary.csv`` (:func:`analysis.tables.summary`), ``DIR/stats.csv``
(:func:`analysis.stats.compare_filters`), ``DIR/table1.md`` and ``DIR/table1.tex`` (Table I
beside the paper's), ``DIR/figures/`` (:func:`analysis.figures.make_figures`, unless
``--no-figures``) and ``DIR/README.md`` (:func:`analysis.report.write_report`), and prints
the Markdown table. Bad input raises :class:`~analysis.stats.AnalysisError` or
:class:`~safeswarm.experiment.StudyError`, which the command reports in one line.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from analysis.figures import make_figures
from analysis.report import write_report
from analysis.stats import AnalysisError, compare_filters
from analysis.tables import summary, table1_latex, table1_markdown
from safeswarm.experiment import Run
from safeswarm.experiment.results import FAULT_COLUMN

__all__ = ["add_arguments", "run_command"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of the analyse command to ``parser``."""
    add = parser.add_argument
    add("run_dir", type=Path, help="a finished run directory")
    add("--out", type=Path, required=True, help="output directory")
    add(
        "--compare",
        default="lisic,reactive",
        help="the tested pair A,B of filter keys (default: lisic,reactive, as the paper)",
    )
    add("--alpha", type=float, default=0.05, help="significance level (default 0.05)")
    add("--discussion", type=Path, help="text file included verbatim as the discussion")
    add("--no-figures", action="store_true", help="do not make figures")
    add("--formats", default="png,pdf", help="figure formats, comma-separated (default: png,pdf)")
    add("--sweep", type=Path, help="sweep.csv of safeswarm sweep, added to the trade-off figure")
    add(
        "--beside",
        type=Path,
        help="a second finished run directory of the same missions (e.g. more filters on the "
        "first missions), reported in its own section",
    )


def _pair(text: str) -> tuple[str, str]:
    names = [s.strip() for s in text.split(",") if s.strip()]
    if len(names) != 2:
        raise AnalysisError(f"--compare takes two filter keys A,B, got {text!r}")
    return names[0], names[1]


def run_command(args: argparse.Namespace) -> int:
    """Run the analyse command on parsed options (``args.command_line``: the command as
    typed, shown in the report); returns the exit status 0.

    Raises
    ------
    AnalysisError
        Bad options: ``--compare``, ``--formats``, a missing ``--discussion`` or ``--sweep``
        file, an unknown filter, ``--alpha`` out of range.
    StudyError
        Not a run directory, or one whose study has not finished.
    """
    compare = _pair(args.compare)
    formats = tuple(s.strip().lower() for s in args.formats.split(",") if s.strip())
    if not formats:
        raise AnalysisError("--formats: give at least one format, e.g. png,pdf")
    if args.discussion is not None and not args.discussion.is_file():
        raise AnalysisError(f"--discussion: no such file: {args.discussion}")
    if args.sweep is not None and not args.sweep.is_file():
        raise AnalysisError(f"--sweep: no such file: {args.sweep}")
    run = Run.open(args.run_dir)
    if FAULT_COLUMN in run.results:
        raise AnalysisError(
            f"{args.run_dir}: a study with fault levels (column {FAULT_COLUMN!r}); the report "
            "compares filters per setting with the paper's Table I and would mix the levels: "
            "use safeswarm.experiment.table.summary, which groups by fault level"
        )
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
        figures = make_figures(run, out / "figures", formats=formats, sweep=args.sweep)
    report = write_report(
        run, out, figures, args.discussion, compare=compare, alpha=args.alpha,
        command=args.command_line, beside=args.beside,
    )  # fmt: skip
    print(markdown, end="")
    print(
        f"\nwrote {out}/: summary.csv, stats.csv, table1.md, table1.tex, {report.name}",
        file=sys.stderr,
    )
    return 0
