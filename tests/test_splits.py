"""Training and test missions (safeswarm.experiment.splits): the split is fixed by seed,
disjoint and of the declared sizes whatever side a study runs, changes no mission, and a
study of one side runs exactly that side's missions; specs without a split are unchanged."""

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest

from safeswarm.errors import StudyError
from safeswarm.evaluation.row import result_row
from safeswarm.experiment import (
    FilterSpec,
    PlannerSpec,
    Run,
    StudySpec,
    WorldSpec,
    load_spec,
    replay,
    run_study,
    spec_from_dict,
)
from safeswarm.experiment.hypotheses import Hypothesis
from safeswarm.experiment.rundir.results import TIMING_COLUMNS
from safeswarm.experiment.splits import MissionSplit, mission_split


def _spec(**changes) -> StudySpec:
    base = {"world": WorldSpec("double-gyre"), "filters": (FilterSpec("lisic"),),
            "settings": ("hc-hc",), "n_agents": 3, "hours": 2.0,
            "planner": PlannerSpec(dx=10_000.0, scheme="eno2")}  # fmt: skip
    return StudySpec(**{**base, **changes})


def test_the_split_is_deterministic_disjoint_and_of_the_declared_sizes():
    split = MissionSplit(train=200, test=400)
    train, test = split.indices("train", 0), split.indices("test", 0)
    assert (len(train), len(test)) == (200, 400)
    assert not set(train) & set(test) and sorted(train + test) == list(range(600))
    assert list(train) == sorted(train) and list(test) == sorted(test)
    again = MissionSplit(train=200, test=400)  # a new object, the cache cleared: the same draw
    from safeswarm.experiment import splits

    splits._sides.cache_clear()
    splits._indices.cache_clear()
    assert again.indices("train", 0) == train and again.sides(0) == split.sides(0)
    assert split.indices("train", 1) != train  # another study seed, another split
    assert MissionSplit(200, 400, seed=1).indices("train", 0) == split.indices("train", 1)
    assert split.indices(None, 0) == tuple(range(600))


def test_the_side_of_a_mission_does_not_depend_on_the_side_a_study_runs():
    sides = {
        only: MissionSplit(5, 7, seed=3, only=only).sides(0) for only in (None, "train", "test")
    }
    assert sides[None] == sides["train"] == sides["test"]
    for only in ("train", "test"):
        split = MissionSplit(5, 7, seed=3, only=only)
        pool = [split.pool_index(k, 0) for k in range(split.count())]
        assert pool == list(split.indices(only, 0))
        assert all(sides[None][i] == only for i in pool)
    assert MissionSplit(5, 7, only="test").count() == 7 and MissionSplit(5, 7).count() == 12


def test_a_spec_without_a_split_is_unchanged():
    spec = _spec(n_missions=4)
    assert "split" not in spec.to_dict() and spec.split is None
    assert [spec.pool_index(i) for i in range(4)] == [0, 1, 2, 3] and spec.n_sampled == 4
    assert StudySpec().n_sampled == 10  # DEFAULT_N_MISSIONS
    split = _spec(split=MissionSplit(3, 2, only="test"))
    assert split.to_dict()["split"] == {"train": 3, "test": 2, "only": "test"}
    assert spec_from_dict(json.loads(json.dumps(split.to_dict()))) == split
    assert split.n_sampled == 2


def test_a_split_is_read_from_toml(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text('[world]\nname = "double-gyre"\n\n[split]\ntrain = 3\ntest = 4\nseed = 9\n'
                    'only = "train"\n')  # fmt: skip
    assert load_spec(path).split == MissionSplit(3, 4, seed=9, only="train")


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"train": 3}, r"split: missing keys \['test'\]"),
        (
            {"train": 3, "test": 2, "onlyy": "test"},
            r"unknown keys \['onlyy'\].*did you mean 'only'",
        ),
        ({"train": 0, "test": 2}, "split.train: must be at least 1"),
        ({"train": 3, "test": 2.0}, "split.test: expected an integer"),
        ({"train": 3, "test": 2, "only": "validation"}, "split.only: expected one of"),
        ({"train": 3, "test": 2, "seed": -1}, "split.seed: must be a non-negative"),
    ],
)
def test_a_bad_split_is_refused_in_one_line(table, message):
    with pytest.raises(StudyError, match=message):
        mission_split(table)


def test_a_split_fixes_the_number_of_missions():
    with pytest.raises(StudyError, match="n_missions: 4 is not the split's pool of train"):
        _spec(n_missions=4, split=MissionSplit(3, 2))
    assert _spec(n_missions=5, split=MissionSplit(3, 2)).n_sampled == 5
    declared = Hypothesis("lisic", "passthrough", "disconnection", "superiority", 3)
    filters = (FilterSpec("lisic"), FilterSpec("passthrough"))
    with pytest.raises(StudyError, match="is more than the study's 2 missions"):
        _spec(filters=filters, split=MissionSplit(3, 2, only="test"), hypotheses=(declared,))
    _spec(filters=filters, split=MissionSplit(2, 3, only="test"), hypotheses=(declared,))


@pytest.fixture(scope="module")
def pool(tmp_path_factory):
    """A study of the whole pool of 5 missions without a split, and one of its test side."""
    root = tmp_path_factory.mktemp("splits")
    whole = run_study(_spec(n_missions=5), root / "whole", progress=False)
    test = _spec(split=MissionSplit(3, 2, seed=2, only="test"))
    assert test.split.indices("test", 0) == (1, 3)  # not the first missions of the pool
    return root, whole, test, run_study(test, root / "test", progress=False)


def _same_rows(a: pd.DataFrame, b: pd.DataFrame) -> None:
    timing = list(TIMING_COLUMNS)
    pd.testing.assert_frame_equal(
        a.drop(columns=timing).reset_index(drop=True), b.drop(columns=timing).reset_index(drop=True)
    )


def test_a_study_of_one_side_runs_exactly_its_missions_and_changes_none(pool):
    root, whole, spec, test = pool
    indices = spec.split.indices("test", spec.seed)
    assert test["mission"].tolist() == [0, 1] and len(indices) == 2
    run, full = Run.open(root / "test"), Run.open(root / "whole")
    assert run.n_missions == 2 and run.spec == spec
    for k, i in enumerate(indices):  # mission k of the test side is the pool's mission i
        assert run.missions[k] == full.missions[i]
    train = [m for i, m in enumerate(full.missions) if i not in indices]
    assert not any(m == t for m in run.missions for t in train)
    expected = whole[whole["mission"].isin(indices)].copy()
    expected["mission"] = expected["mission"].map({i: k for k, i in enumerate(indices)})
    _same_rows(test, expected)


def test_a_replay_of_a_side_flies_its_pool_mission(pool):
    root, _, spec, test = pool
    trajs, _ = replay(root / "test", 1, "hc-hc")
    row = result_row(trajs["lisic"], spec.swarm)
    assert row["dmin_target"] == pytest.approx(test.loc[1, "dmin_target"], rel=1e-12)


def test_a_resume_under_another_split_is_refused(pool):
    root, _, spec, _ = pool
    other = dataclasses.replace(spec, split=MissionSplit(3, 2, seed=5, only="test"))
    with pytest.raises(StudyError, match=r"spec differs in \['split'\]"):
        run_study(other, root / "test", progress=False)


def test_a_missions_file_is_split_as_its_pool(pool, tmp_path):
    root, whole, _, _ = pool
    spec = _spec(missions_file=str(root / "whole" / "missions.json"),
                 split=MissionSplit(3, 2, seed=3, only="train"))  # fmt: skip
    rows = run_study(spec, tmp_path / "run", progress=False)
    indices = spec.split.indices("train", spec.seed)
    assert indices == (1, 2, 3)
    run = Run.open(tmp_path / "run")
    full = Run.open(root / "whole").missions
    assert [m for m in run.missions] == [full[i] for i in indices]
    expected = whole[whole["mission"].isin(indices)].copy()
    expected["mission"] = expected["mission"].map({i: k for k, i in enumerate(indices)})
    _same_rows(rows, expected)
    short = dataclasses.replace(spec, split=MissionSplit(5, 3, only="train"))
    with pytest.raises(StudyError, match=r"split: train \+ test = 8 but .* holds 5"):
        run_study(short, tmp_path / "short", progress=False)
    assert np.all(np.isfinite(rows["dmin_target"]))


def test_a_side_draws_its_forecasts_and_faults_as_its_pool_missions(tmp_path):
    """FC-HC forecasts and fault realisations are drawn by the pool's index too."""
    d = _spec(n_missions=4, settings=("fc-hc",)).to_dict()
    d["faults"] = [{"noise": {"sigma": 200.0}}]
    whole = spec_from_dict(d)
    side = dataclasses.replace(
        whole, n_missions=None, split=MissionSplit(2, 2, seed=3, only="test")
    )
    indices = side.split.indices("test", side.seed)
    assert indices == (0, 3)
    rows = run_study(side, tmp_path / "side", progress=False)
    expected = run_study(whole, tmp_path / "whole", progress=False)
    expected = expected[expected["mission"].isin(indices)].copy()
    expected["mission"] = expected["mission"].map({i: k for k, i in enumerate(indices)})
    _same_rows(rows, expected)
