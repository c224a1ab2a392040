"""The commands that read finished run directories: analyse, diagnose and candidates.

``safeswarm analyse RUN_DIR --out DIR`` writes ``DIR/summary.csv``
(:func:`safeswarm.analysis.tables.summary`), ``DIR/stats.csv``
(:func:`safeswarm.analysis.stats.compare_filters`), ``DIR/table1.md`` and ``DIR/table1.tex`` (Table
I beside the paper's), ``DIR/figures/`` (:func:`safeswarm.analysis.figures.make_figures`, unless
``--no-figures``) and ``DIR/README.md`` (:func:`safeswarm.analysis.report.write_report`), and prints
the Markdown table. A study that declares hypotheses (``[[hypotheses]]``) also gets
``DIR/hypotheses.csv`` and ``DIR/hypotheses.md``, the verdicts of
:func:`safeswarm.analysis.hypotheses.judge_run` (paired tests, Holm), printed first; the rest is
exploratory, and without ``--compare`` its tables compare the first declared pair.

A study with fault levels (``[[faults]]``, results with a ``fault`` column) gets the
robustness report instead, :func:`safeswarm.analysis.robustness.write_robustness_report` (Table I
would mix the levels): ``DIR/robustness.csv``, ``DIR/level_comparisons.csv``,
``DIR/figures/robustness.<format>`` (unless ``--no-figures``) and ``DIR/README.md``, which
compares every fault level with ``--baseline`` (default: the level ``none``, else the first),
paired by mission with Holm over the family; declared hypotheses (between layers under one
level) are judged first, as above; the command prints the robustness table. ``--compare``,
``--sweep`` and ``--beside`` are for Table I and refused there; ``--baseline`` is for fault
studies and refused otherwise.

``safeswarm diagnose RUN --missions K --out DIR`` (:func:`safeswarm.analysis.diagnose.diagnose`):
the metric definitions taken apart, collisions and forecast errors on replayed missions.

``safeswarm candidates --baseline RUN:FILTER --candidate RUN:FILTER ... [--out DIR]``
(:func:`safeswarm.analysis.candidates.candidate_table`): candidate layers against a baseline,
paired on the missions both ran (non-inferiority of the rates within ``--margin-disconnection``
and ``--margin-collision``, a lower d_min(T), Holm over the table); prints the table, and with
``--out`` writes ``candidates.md`` and ``candidates.csv``.

Bad input raises :class:`~safeswarm.analysis.stats.AnalysisError` or
:class:`~safeswarm.errors.StudyError`, which the command reports in one line.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from safeswarm.analysis.candidates import (
    MARGINS,
    Source,
    candidate_table,
    candidates_markdown,
    load_source,
)
from safeswarm.analysis.diagnose import diagnose, write_diagnosis
from safeswarm.analysis.figures import make_figures
from safeswarm.analysis.hypotheses import hypotheses_markdown, judge_run
from safeswarm.analysis.report import write_report
from safeswarm.analysis.robustness import robustness_markdown, write_robustness_report
from safeswarm.analysis.stats import AnalysisError, compare_filters
from safeswarm.analysis.tables import summary, table1_latex, table1_markdown
from safeswarm.experiment import Run
from safeswarm.experiment.rundir.results import FAULT_COLUMN

__all__ = ["DEFAULT_COMPARE", "default_pair"]

#: The tested pair of Table I when ``--compare`` is not given (as the paper: LISIC vs RC).
DEFAULT_COMPARE = "lisic,reactive"


def default_pair(filters: list[str], declared: tuple = ()) -> tuple[str, str]:
    """The pair ``analyse`` compares without ``--compare``, from what the run holds.

    The first declared hypothesis's pair; else the paper's LISIC against RC where the run has
    both; else, with the no-filter baseline B (``passthrough``), the run's first other layer
    (in the spec's order) against B.

    Raises
    ------
    AnalysisError
        None of these fits (it names the run's filters and asks for ``--compare``).
    """
    if declared:
        return declared[0].candidate, declared[0].baseline
    paper = tuple(DEFAULT_COMPARE.split(","))
    if all(name in filters for name in paper):
        return paper[0], paper[1]
    others = [name for name in filters if name != "passthrough"]
    if "passthrough" in filters and others:
        return others[0], "passthrough"
    raise AnalysisError(
        f"the run has no default pair to compare (the paper's {DEFAULT_COMPARE}, or a layer "
        f"and passthrough); its filters: {', '.join(filters) or 'none'}; give --compare A,B"
    )


def _add_analyse(parser: argparse.ArgumentParser) -> None:
    """Add the options of the analyse command to ``parser``."""
    add = parser.add_argument
    add("run_dir", type=Path, help="a finished run directory")
    add("--out", type=Path, required=True, help="output directory")
    add(
        "--compare",
        help="the tested pair A,B of filter keys (default: the first declared hypothesis's "
        f"pair, else {DEFAULT_COMPARE} as the paper where the run has both, else its first layer "
        "against passthrough; not for a study with fault levels)",
    )
    add(
        "--baseline",
        help="fault level every other level is compared with (default: 'none' if the study "
        "has it, else its first level; only for a study with fault levels)",
    )
    add("--alpha", type=float, default=0.05, help="significance level (default 0.05)")
    add("--discussion", type=Path, help="text file included verbatim as the discussion")
    add("--no-figures", action="store_true", help="do not make figures")
    add("--formats", default="png,pdf", help="figure formats, comma-separated (default: png,pdf)")
    add(
        "--sweep",
        type=Path,
        action="append",
        help="sweep.csv of safeswarm sweep, added to the trade-off figure (repeat for more)",
    )
    add(
        "--beside",
        type=Path,
        help="a second finished run directory of the same missions (e.g. more filters on the "
        "first missions), reported in its own section",
    )
    parser.set_defaults(func=_analyse)


def _pair(text: str) -> tuple[str, str]:
    names = [s.strip() for s in text.split(",") if s.strip()]
    if len(names) != 2:
        raise AnalysisError(f"--compare takes two filter keys A,B, got {text!r}")
    return names[0], names[1]


def _analyse(args: argparse.Namespace) -> int:
    """Run the analyse command on parsed options; returns the exit status 0.

    ``args.command_line`` is the command as typed, shown in the report.

    A run with fault levels gets the robustness report
    (:func:`safeswarm.analysis.robustness.write_robustness_report`), any other the Table I report.

    Raises
    ------
    AnalysisError
        Bad options: ``--compare``, ``--formats``, a missing ``--discussion`` or ``--sweep``
        file, an unknown filter or fault level, ``--alpha`` out of range, an option of the
        other kind of report.
    StudyError
        Not a run directory, or one whose study has not finished.
    """
    formats = tuple(s.strip().lower() for s in args.formats.split(",") if s.strip())
    if not formats:
        raise AnalysisError("--formats: give at least one format, e.g. png,pdf")
    if args.discussion is not None and not args.discussion.is_file():
        raise AnalysisError(f"--discussion: no such file: {args.discussion}")
    for path in args.sweep or ():
        if not path.is_file():
            raise AnalysisError(f"--sweep: no such file: {path}")
    run = Run.open(args.run_dir)
    if FAULT_COLUMN in run.results:
        return _robustness_command(run, args, formats)
    if args.baseline is not None:
        raise AnalysisError(
            f"--baseline: {args.run_dir} is not a study with fault levels (no {FAULT_COLUMN!r} "
            "column)"
        )
    declared = run.spec.hypotheses
    if args.compare is not None:
        compare = _pair(args.compare)
    else:  # the first declared pair, the paper's, or a layer against B
        keys = [f.key for f in run.spec.filters]
        compare = default_pair(keys, declared)
        if not declared and compare[1] == "passthrough" and len(keys) > 2:  # one of several
            print(f"safeswarm analyse: comparing {compare[0]} with {compare[1]} (the default "
                  "pair; --compare A,B for another)", file=sys.stderr)  # fmt: skip
    stats = compare_filters(run.results, *compare, alpha=args.alpha)  # checks the filters
    table = summary(run.results)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    written = ["summary.csv", "stats.csv", "table1.md", "table1.tex"]
    if declared:
        verdicts = judge_run(run)
        verdicts.to_csv(out / "hypotheses.csv", index=False)
        (out / "hypotheses.md").write_text(hypotheses_markdown(verdicts))
        written += ["hypotheses.csv", "hypotheses.md"]
        print("Declared hypotheses (confirmatory):\n\n" + hypotheses_markdown(verdicts))
        print("Everything below is exploratory: intervals and unadjusted tests, no verdicts.\n")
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
    print(f"\nwrote {out}/: {', '.join([*written, report.name])}", file=sys.stderr)
    return 0


def _robustness_command(run: Run, args: argparse.Namespace, formats: tuple[str, ...]) -> int:
    """The robustness report of a fault study; refuses the options of Table I."""
    given = [f"--{name}" for name in ("compare", "sweep", "beside") if getattr(args, name)]
    if given:
        raise AnalysisError(
            f"{', '.join(given)}: {args.run_dir} is a study with fault levels, whose report "
            "compares each level with --baseline per filter, not filters in Table I"
        )
    out: Path = args.out
    report = write_robustness_report(
        run, out, alpha=args.alpha, baseline=args.baseline, figures=not args.no_figures,
        formats=formats, discussion=args.discussion, command=args.command_line,
    )  # fmt: skip
    written = ["robustness.csv", "level_comparisons.csv"]
    if run.spec.hypotheses:
        print("Declared hypotheses (confirmatory):\n\n" + (out / "hypotheses.md").read_text())
        written += ["hypotheses.csv", "hypotheses.md"]
    print(robustness_markdown(pd.read_csv(out / "robustness.csv")), end="")
    written += [] if args.no_figures else [f"figures/robustness.{f}" for f in formats]
    written.append(report.name)
    print(
        f"\nwrote {out}/: {', '.join(written)} (the robustness report of a study with fault "
        "levels)",
        file=sys.stderr,
    )
    return 0


def _add_diagnose(parser: argparse.ArgumentParser) -> None:
    """Add the options of the diagnose command to ``parser``."""
    add = parser.add_argument
    add("run_dir", type=Path, help="a run directory")
    add("--missions", type=int, required=True, help="replay missions 0..K-1")
    add("--out", type=Path, required=True, help="output directory")
    add("--filters", help="comma-separated filter keys (default: all of the run's)")
    parser.set_defaults(func=_diagnose)


def _diagnose(args: argparse.Namespace) -> int:
    """Run the diagnose command on parsed options; prints the Markdown, returns 0."""
    filters = None if args.filters is None else args.filters.split(",")
    df = diagnose(args.run_dir, args.missions, filters)
    command = f"{args.prog} {args.run_dir} --missions {args.missions} --out {args.out}"
    if args.filters:
        command += f" --filters {args.filters}"
    path = write_diagnosis(df, args.out, command)
    print(path.read_text())
    return 0


def _add_candidates(parser: argparse.ArgumentParser) -> None:
    """Add the options of the candidates command to ``parser``."""
    add = parser.add_argument
    add("--baseline", required=True, help="RUN:FILTER[=LABEL]")
    add("--candidate", action="append", required=True, help="RUN:FILTER[=LABEL] (repeat)")
    add("--alpha", type=float, default=0.05, help="family-wise level, Holm (default 0.05)")
    add("--min-missions", type=int, default=200, help="pairs a verdict needs (default 200)")
    for rate, margin in MARGINS.items():
        add(
            f"--margin-{rate}",
            type=float,
            default=margin,
            help=f"non-inferiority margin of the {rate} rate, a proportion (default {margin:g})",
        )
    add("--out", type=Path, help="folder for candidates.md and candidates.csv")
    parser.set_defaults(func=_candidates)


def _candidates(args: argparse.Namespace) -> int:
    """Run the candidates command: print the table, with ``--out`` write it; returns 0."""
    base = Source.parse(args.baseline)
    table = candidate_table(
        load_source(base), [load_source(Source.parse(c)) for c in args.candidate],
        alpha=args.alpha, min_missions=args.min_missions,
        margin_disconnection=args.margin_disconnection, margin_collision=args.margin_collision,
    )  # fmt: skip
    text = candidates_markdown(table, base.label)
    print(text, end="")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "candidates.md").write_text(text)
        table.to_csv(args.out / "candidates.csv", index=False)
    return 0
