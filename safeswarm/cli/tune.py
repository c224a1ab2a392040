"""The command that tunes one layer on training missions: ``safeswarm tune``.

``safeswarm tune SPEC --out DIR [--confirm K[,K2...]] [--workers N | --dask ADDRESS]``
(:func:`safeswarm.experiment.tune.tune`): the multi-objective search of the tune spec
``SPEC`` (:mod:`safeswarm.experiment.tune_spec`: a study spec with ``[split]`` and
``[tune]``), every trial a resumable study on the split's training missions in
``DIR/trials/<k>/``; run again, it resumes a killed tune. Writes ``DIR/trials.csv``,
``DIR/pareto.csv`` and ``DIR/pareto.png`` and prints the Pareto set. With ``--confirm`` it
also writes ``DIR/confirm.toml`` (:func:`safeswarm.experiment.tune.write_confirm`): the
chosen trials against the baseline on the test missions, with declared hypotheses, for
``safeswarm compare --spec DIR/confirm.toml`` and ``safeswarm analyse``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from safeswarm.cli._args import _at_least
from safeswarm.experiment import make_executor
from safeswarm.experiment.tune import (
    PARETO_CSV,
    PARETO_PNG,
    TRIALS_CSV,
    tune,
    write_confirm,
)
from safeswarm.experiment.tune_spec import load_tune_spec


def _trials(text: str) -> list[int]:
    """An argparse type: ``K[,K2...]``, trial numbers."""
    parts = [v.strip() for v in text.split(",") if v.strip()]
    if not parts or not all(v.isdigit() for v in parts):
        raise argparse.ArgumentTypeError(f"expected trial numbers K[,K2...], got {text!r}")
    return [int(v) for v in parts]


def _add_tune(parser: argparse.ArgumentParser) -> None:
    """Add the options of the tune command to ``parser``."""
    add = parser.add_argument
    add("spec", help="tune spec (TOML): a study spec with [split] and [tune] tables")
    add("--out", default="tune_out", help="tune directory, resumable (default: tune_out)")
    add("--confirm", type=_trials, metavar="K[,K2...]",
        help="also write DIR/confirm.toml: these trials against the baseline on the test "
             "missions, with declared hypotheses")  # fmt: skip
    add("--workers", type=_at_least(1), help="worker processes (default: all cores; 1: serial)")
    add("--dask", metavar="ADDRESS", help="run on a Dask scheduler, or 'local' for a LocalCluster")
    parser.set_defaults(func=_cmd_tune)


def _cmd_tune(args: argparse.Namespace) -> int:
    """Run or resume the tune, print its Pareto set, write the confirmation if asked; 0."""
    spec = load_tune_spec(args.spec)
    out = Path(args.out)
    result = tune(spec, out, executor=make_executor(args.workers, args.dask))
    done = int((result.trials["state"] == "COMPLETE").sum())
    directions = ", ".join(f"{m.summary_column} ({m.better} is better)" for m in spec.tune.metrics)
    with pd.option_context("display.width", 200, "display.max_columns", 50):
        print(f"safeswarm tune: {done} of {len(result.trials)} trials completed on "
              f"{spec.split.train} training missions; Pareto set ({directions}):")  # fmt: skip
        print(result.pareto_table.drop(columns=["state", "error"]).to_string(index=False))
    print("\n".join(f"wrote {out / name}" for name in (TRIALS_CSV, PARETO_CSV, PARETO_PNG)))
    if args.confirm is not None:
        path = write_confirm(spec, result, args.confirm, out)
        print(f"wrote {path}: run it with safeswarm compare --spec {path} --out RUN, then "
              "safeswarm analyse RUN --out REPORT")  # fmt: skip
    return 0
