"""Write paper/designer/confirm/study.toml: the one confirmation of the three tunes.

From each finished tune (LAYER/tune/, LAYER in lisic, cbf, gated) the trial chosen by the rule
fixed before the search (README.md): on the Pareto set, the lowest training disconnection rate,
ties broken by the lower collision rate, then the lower d_min(T), then the lower trial number.
The confirmation holds, on the 400 test missions, each tune's baseline and its chosen trial,
and the hypotheses each tune's spec declares for it (TuneSpec.confirm_spec): one study, one
family of tests (Holm over all of them at the tunes' alpha).

    python paper/designer/write_confirm.py
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pandas as pd

from safeswarm.experiment import StudySpec
from safeswarm.experiment.tune import PARETO_CSV
from safeswarm.experiment.tune_spec import TuneSpec, load_tune_spec, spec_toml

HERE = Path(__file__).resolve().parent
LAYERS = ("lisic", "cbf", "gated")
#: The order of the choice: the training scores' columns, lower first.
RULE = ("disconnection_rate", "collision_rate", "dmin_target_km_mean", "trial")


def choose(pareto: pd.DataFrame) -> int:
    """The chosen trial of a Pareto table: the first row in the order of :data:`RULE`."""
    if pareto.empty:
        raise ValueError("the tune has no Pareto set (no completed trial)")
    return int(pareto.sort_values(list(RULE)).iloc[0]["trial"])


def chosen_params(spec: TuneSpec, pareto: pd.DataFrame, trial: int) -> dict:
    """The searched parameters of ``trial`` as the Pareto table holds them (ints kept ints)."""
    row = pareto.set_index("trial").loc[trial]
    cast = {"int": int, "float": float, "choice": lambda v: v}
    return {p.name: cast[p.kind](row[p.name]) for p in spec.tune.params}


def merged(specs: list[StudySpec]) -> StudySpec:
    """One study of the confirmations ``specs``: their filters and hypotheses, in order.

    ValueError if they differ in anything but their filters and hypotheses (the missions, the
    split, the world, the planner): they must fly the same test missions.
    """
    first = specs[0]
    for s in specs[1:]:
        if dataclasses.replace(s, filters=first.filters, hypotheses=first.hypotheses) != first:
            raise ValueError("the confirmations differ beyond their filters and hypotheses")
    filters = tuple(f for s in specs for f in s.filters)
    keys = [f.key for f in filters]
    if len(set(keys)) != len(keys):
        raise ValueError(f"the merged confirmation repeats a filter key: {keys}")
    hypotheses = tuple(h for s in specs for h in s.hypotheses)
    return dataclasses.replace(first, filters=filters, hypotheses=hypotheses)


def main() -> None:
    """Choose each tune's trial and write confirm/study.toml."""
    specs, lines = [], []
    for layer in LAYERS:
        spec = load_tune_spec(HERE / layer / "tune.toml")
        pareto = pd.read_csv(HERE / layer / "tune" / PARETO_CSV)
        trial = choose(pareto)
        params = chosen_params(spec, pareto, trial)
        specs.append(spec.confirm_spec({trial: params}))
        lines.append(f"{layer}: trial {trial} of its Pareto set {sorted(pareto['trial'])}, "
                     f"{params}")  # fmt: skip
    header = [
        "The designer's confirmation (paper/designer/README.md), written by",
        "paper/designer/write_confirm.py from the three tunes' Pareto sets, before it ran:",
        *lines,
        "On the split's 400 test missions, which no trial saw; one family of declared tests.",
    ]
    out = HERE / "confirm" / "study.toml"
    out.parent.mkdir(exist_ok=True)
    out.write_text(spec_toml(merged(specs), header))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
