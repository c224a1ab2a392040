"""The analysis of a study's run directory: statistics, tables, figures and the reports.

Installed as ``safeswarm.analysis``; it reads run directories and is imported by no module of
the library. By topic:

- statistics: :mod:`~safeswarm.analysis.stats` (the paper's unpaired z and Welch tests between
  filters), :mod:`~safeswarm.analysis.paired` (paired tests on the same missions),
  :mod:`~safeswarm.analysis.hypotheses` (a spec's declared comparisons, judged under Holm),
  :mod:`~safeswarm.analysis.candidates` (candidate layers against a baseline),
  :mod:`~safeswarm.analysis.pareto` (Pareto fronts of a sweep);
- tables: :mod:`~safeswarm.analysis.tables` (Table I beside the paper's),
  :mod:`~safeswarm.analysis.paper_code` (the original code's metrics),
  :mod:`~safeswarm.analysis.paper_numbers` (the paper's published results);
- figures: :mod:`~safeswarm.analysis.figures` and its parts ``figures_base``,
  ``figures_metrics``, ``figures_missions``, ``figures_tradeoff``;
- reports: :mod:`~safeswarm.analysis.report` (Table I's reproduction report) and its sections
  ``report_setup``, ``report_tables``, ``report_differences``, ``report_text``,
  :mod:`~safeswarm.analysis.claims`, :mod:`~safeswarm.analysis.diagnose`,
  :mod:`~safeswarm.analysis.robustness` (fault studies, with ``robustness_tables``) and
  :mod:`~safeswarm.analysis.reproducibility` (one study on two machines).
"""
