"""The designer's confirmation writer (paper/designer/write_confirm.py): the choice rule fixed
before the search, and the merge of the three tunes' confirmations into one family."""

import dataclasses
import importlib.util
from pathlib import Path

import pandas as pd
import pytest

from safeswarm.experiment.tune_spec import load_tune_spec

DESIGNER = Path(__file__).resolve().parents[1] / "paper" / "designer"


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("designer_confirm", DESIGNER / "write_confirm.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_choice_is_the_lowest_disconnection_then_collision_then_dmin(script):
    pareto = pd.DataFrame({
        "trial": [4, 1, 7, 2],
        "disconnection_rate": [0.10, 0.05, 0.05, 0.05],
        "collision_rate": [0.0, 0.01, 0.0, 0.0],
        "dmin_target_km_mean": [1.0, 0.5, 3.0, 2.0],
    })  # fmt: skip
    assert script.choose(pareto) == 2  # 1 collides more; of 7 and 2, 2 is nearer the target
    assert script.choose(pareto.assign(dmin_target_km_mean=1.0)) == 2  # then the lower number
    with pytest.raises(ValueError, match="no Pareto set"):
        script.choose(pareto.iloc[:0])


def test_the_merged_confirmation_is_one_family_on_the_test_missions(script):
    specs, tunes = [], []
    for k, layer in enumerate(script.LAYERS):
        tune = load_tune_spec(DESIGNER / layer / "tune.toml")
        params = {p.name: p.low for p in tune.tune.params}
        tunes.append(tune)
        specs.append(tune.confirm_spec({k: params}))
    merged = script.merged(specs)
    assert [f.key for f in merged.filters] == [
        "lisic", "lisic_trial0", "cbf", "cbf_trial1", "gated_rho3", "gated_trial2"]  # fmt: skip
    assert merged.split.only == "test" and merged.split.test == 400
    assert len(merged.hypotheses) == 9  # 3 chosen layers x 3 objectives, each over both settings
    for tune, h in zip([t for t in tunes for _ in range(3)], merged.hypotheses, strict=True):
        assert h.baseline == tune.baseline_filter().key and h.n_missions == 400
    other = dataclasses.replace(specs[1], seed=99)
    with pytest.raises(ValueError, match="differ beyond"):
        script.merged([specs[0], other])
    with pytest.raises(ValueError, match="repeats a filter key"):
        script.merged([specs[0], specs[0]])


def test_the_chosen_parameters_keep_their_kind(script):
    tune = load_tune_spec(DESIGNER / "cbf" / "tune.toml")
    pareto = pd.DataFrame({"trial": [3], "gamma": [0.25], "collision_margin": [120.5],
                           "connectivity_margin": [800.0]})  # fmt: skip
    got = script.chosen_params(tune, pareto, 3)
    assert got == {"gamma": 0.25, "collision_margin": 120.5, "connectivity_margin": 800.0}
    assert all(type(v) is float for v in got.values())


def _tune_tables(spec, disconnection):
    """A fake tune's trials and Pareto tables: trial k has the training rate disconnection[k]."""
    k = len(disconnection)
    trials = pd.DataFrame({
        "trial": range(k), "state": ["COMPLETE"] * k,
        **{p.name: [p.low] * k for p in spec.tune.params},
        "disconnection_rate": disconnection, "collision_rate": [0.0] * k,
        "dmin_target_km_mean": [1.0 + j for j in range(k)],
    })  # fmt: skip
    return trials, trials.copy()


def _verdicts(keys, failing, worse=None):
    """A fake verdict table; ``worse`` (key, metric): that claim's interval lies above zero."""
    rows = []
    claims = {"disconnection": "non-inferiority", "collision": "non-inferiority",
              "dmin_target": "superiority"}  # fmt: skip
    for key, baseline in keys:
        for metric, value in (("disconnection", 0.12), ("collision", 0.0), ("dmin_target", 900.0)):
            for setting in ("hc-hc", "fc-hc"):
                low = 0.02 if (key, metric) == worse else -0.01
                rows.append({"setting": setting, "candidate": key, "baseline": baseline,
                             "metric": metric, "claim": claims[metric], "better": "lower",
                             "n": 400, "candidate_value": value,
                             "baseline_value": value, "difference": 0.0, "low": low,
                             "high": 0.03, "margin": 0.03, "p_holm": 0.01, "alpha": 0.05,
                             "verdict": "not supported" if (key, metric) in (failing, worse)
                             else "supported"})  # fmt: skip
    return pd.DataFrame(rows)


def test_the_designer_discussion_reads_its_tables():
    spec = importlib.util.spec_from_file_location("designer_text", DESIGNER / "write_discussion.py")
    text = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(text)
    tunes = {}
    for layer in ("lisic", "cbf", "gated"):
        tune = load_tune_spec(DESIGNER / layer / "tune.toml")
        tunes[layer] = (tune, *_tune_tables(tune, [0.30, 0.125, 0.20]))
    keys = [(f"{layer}_trial1", tunes[layer][0].baseline_filter().key) for layer in tunes]
    every = text.render(tunes, _verdicts(keys, None))
    assert "Chosen: trial 1" in every and "12.5 %" in every and "30.0 %" in every
    assert "18 one-sided paired tests" in every
    assert "Confirmed on every declared claim: LISIC, the CBF-QP, the gated layer." in every
    one = text.render(tunes, _verdicts(keys, ("cbf_trial1", "collision")))
    assert "Confirmed on every declared claim: LISIC, the gated layer." in one
    assert "*The CBF-QP (`cbf_trial1` against `cbf`): not every claim holds.*" in one
    assert "18 of the 18 declared tests are supported" in every
    assert "16 of the 18 declared tests are supported" in one  # both settings fail
    assert "other way" not in every and "other way" not in one
    worse = text.render(tunes, _verdicts(keys, None, ("gated_trial1", "dmin_target")))
    assert "16 of the 18 declared tests are supported" in worse
    assert (
        "for `gated_trial1` in HC-HC, `gated_trial1` in FC-HC the whole 90 % interval of D "
        "in d_min(T) lies on the worse side of zero"
    ) in worse
