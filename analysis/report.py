"""The reproduction report of Table I: ``README.md`` from a run directory.

:func:`write_report` writes, in order: the set-up beside the paper's and the provenance of
the rows (:mod:`safeswarm.analysis.report_setup`), our Table I beside the paper's
(:func:`safeswarm.analysis.tables.table1_markdown`), the significance tests, Table I with the
original notebooks' metrics, a second run beside the first and the further metrics
(:mod:`safeswarm.analysis.report_tables`), the figures, an automatic check of the paper's
qualitative claims on our numbers (:mod:`safeswarm.analysis.claims`), the places where our numbers
differ from the paper's (:mod:`safeswarm.analysis.report_differences`), a free-text discussion and
the command that regenerates it all (:func:`regenerate_command`). :func:`check_claims`,
:data:`CLAIM_COLUMNS` and :data:`REACHED_GAP` are importable from here too.
"""

from __future__ import annotations

import shlex
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType

from safeswarm.analysis.claims import CLAIM_COLUMNS, check_claims, claims_section
from safeswarm.analysis.energy import energy_section
from safeswarm.analysis.hypotheses import hypotheses_markdown, judge_run
from safeswarm.analysis.paper_code import write_paper_code_summary
from safeswarm.analysis.paper_numbers import PAPER_CITATION
from safeswarm.analysis.report_differences import REACHED_GAP, differences_section
from safeswarm.analysis.report_setup import setup_section
from safeswarm.analysis.report_tables import (
    beside_section,
    check_same_missions,
    further_section,
    paper_code_section,
    stats_section,
)
from safeswarm.analysis.report_text import figure_links
from safeswarm.analysis.stats import AnalysisError, compare_filters
from safeswarm.analysis.tables import summary, table1_markdown
from safeswarm.experiment import Run

__all__ = [
    "CLAIM_COLUMNS",
    "FIGURE_CAPTIONS",
    "REACHED_GAP",
    "check_claims",
    "regenerate_command",
    "write_report",
]

#: One-line captions of the figures of :func:`safeswarm.analysis.figures.make_figures`, by key.
FIGURE_CAPTIONS: MappingProxyType[str, str] = MappingProxyType(
    {
        "potential": "The pair potential psi(d) for several kappa (paper Fig. 2).",
        "missions": "The missions of this run on a map (paper Fig. 3).",
        "distributions": "IPM and lambda2_min per filter and setting over the missions "
        "(paper Fig. 4).",
        "tradeoff": "Disconnection rate against mean d_min(T) per filter and setting, "
        "with intervals.",
        "theory": "Fraction of vessel-steps meeting the energy-decrease inequality (Eq. 10) "
        "and its implication.",
        "example": "One mission, filters side by side (paper Fig. 5).",
        "energy": "Tension energy H(t) of one trajectory and the Eq. 10 check over time.",
    }
)


def _figures_section(
    figures: Mapping[str, Sequence[Path]] | None, out_dir: Path, captions: Mapping[str, str]
) -> str:
    """The "Figures" section: each figure's PNGs shown under its caption, other formats linked."""
    if figures is None:
        return "## Figures\n\nNo figures (made with `--no-figures`).\n"
    if not figures:
        return "## Figures\n\nThe figures module made no figures for this run.\n"
    parts = ["## Figures"]
    for key, paths in figures.items():
        caption = captions.get(key) or FIGURE_CAPTIONS.get(key) or key.replace("_", " ")
        pngs, others = figure_links(paths, out_dir)
        for png in pngs:
            parts.append(f"![{caption}]({png})\n\n*{caption}*")
        if not pngs:
            parts.append(f"*{caption}*")
        if others:
            parts.append("Also: " + ", ".join(f"[{Path(o).name}]({o})" for o in others))
    return "\n\n".join(parts) + "\n"


def regenerate_command(
    run_dir: str | Path,
    out_dir: str | Path,
    *,
    compare: tuple[str, str] = ("lisic", "reactive"),
    alpha: float = 0.05,
    discussion: str | Path | None = None,
    figures: bool = True,
    formats: Sequence[str] = ("png",),
) -> str:
    """The ``safeswarm analyse`` command line that writes this report."""
    argv = ["safeswarm", "analyse", str(run_dir), "--out", str(out_dir)]
    argv += ["--compare", ",".join(compare), "--alpha", f"{alpha:g}"]
    if isinstance(discussion, Path):
        argv += ["--discussion", str(discussion)]
    if not figures:
        argv.append("--no-figures")
    elif tuple(formats) != ("png",):
        argv += ["--formats", ",".join(formats)]
    return shlex.join(argv)


def _hypotheses_section(run: Run) -> str:
    """The verdicts of the run's declared hypotheses (empty if it declares none)."""
    if not run.spec.hypotheses:
        return ""
    return (
        "## Declared hypotheses (confirmatory)\n\n"
        "Declared in the spec before the first mission (`spec.json`); everything after this "
        "section is exploratory (unadjusted tests, no verdicts).\n\n"
        + hypotheses_markdown(judge_run(run))
    )


def write_report(
    run: Run | str | Path,
    out_dir: str | Path,
    figures: dict[str, list[Path]] | None = None,
    discussion: str | Path | None = None,
    *,
    compare: tuple[str, str] = ("lisic", "reactive"),
    alpha: float = 0.05,
    captions: Mapping[str, str] | None = None,
    command: str | None = None,
    beside: Run | str | Path | None = None,
) -> Path:
    """Write ``out_dir/README.md``, the reproduction report of a run directory.

    Parameters
    ----------
    run : Run or path
        A finished run directory (opened with :meth:`safeswarm.experiment.Run.open`).
    out_dir : path
        Where the report goes (created); figure links are relative to it.
    figures : dict of str to list of Path, optional
        Figure key -> files (from :func:`safeswarm.analysis.figures.make_figures`); PNGs are shown,
        other formats linked. None: the report says figures were skipped.
    discussion : str or Path, optional
        Free text: a :class:`~pathlib.Path` is read and included verbatim, a ``str`` is the
        text itself.
    compare : (str, str)
        The tested pair (filter keys), default LISIC against RC as the paper.
    alpha : float
        Significance level of the one-sided tests.
    captions : mapping, optional
        Figure key -> one-line caption (default: :data:`FIGURE_CAPTIONS`, else the key).
    command : str, optional
        The command line shown under "Regenerate" (default: :func:`regenerate_command`).
    beside : Run or path, optional
        A second finished run directory of the same world (e.g. further filters on the
        first missions), shown in its own section with its Table I.

    Returns
    -------
    Path
        The written ``README.md``.

    Raises
    ------
    StudyError
        Not a run directory, or one whose study has not finished.
    AnalysisError
        Unknown filter in ``compare``, unreadable discussion file.
    """
    run = run if isinstance(run, Run) else Run.open(run)
    if beside is not None:
        beside = beside if isinstance(beside, Run) else Run.open(beside)
        check_same_missions(run, beside)
    out = Path(out_dir)
    stats = compare_filters(run.results, *compare, alpha=alpha)
    summary_df = summary(run.results)
    claims = check_claims(run.results, alpha=alpha)
    discussion_text: str | None
    if isinstance(discussion, Path):
        try:
            discussion_text = discussion.read_text()
        except OSError as err:
            raise AnalysisError(f"discussion file {discussion}: {err.strerror}") from err
    else:
        discussion_text = discussion
    if command is None:
        command = regenerate_command(
            run.root, out_dir, compare=compare, alpha=alpha, discussion=discussion,
            figures=figures is not None,
        )  # fmt: skip
    sections = [
        f"# Reproduction of the paper's Table I from `{run.root}`\n\n"
        f"Generated from the run directory `{run.root}` by `{command}`. "
        f"The paper is {PAPER_CITATION} (Table I, Sec. V-B and V-C); B = `passthrough`, "
        "RC = `reactive`, LISIC = `lisic`.\n",
        setup_section(run),
        _hypotheses_section(run),
        "## Table I: ours beside the paper's\n\n" + table1_markdown(summary_df, stats),
        stats_section(stats),
        paper_code_section(run.results, compare, alpha),
        beside_section(beside, compare, alpha) if beside is not None else "",
        further_section(summary_df),
        energy_section(run.results),
        _figures_section(figures, out, captions or {}),
        claims_section(claims, alpha, summary_df),
        differences_section(run, summary_df, claims),
        "## Discussion\n\n"
        + (discussion_text.rstrip() + "\n" if discussion_text else "(none given)\n"),
        "## Regenerate\n\n```bash\n" + command + "\n```\n",
    ]
    out.mkdir(parents=True, exist_ok=True)
    write_paper_code_summary(run.results, out)  # summary_paper_code.csv, if the runs have it
    path = out / "README.md"
    path.write_text("\n".join(section for section in sections if section))
    return path
