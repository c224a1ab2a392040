"""What the run store guarantees: one study per directory, verified parts that heal on
resume, no work lost to a directory that cannot be written, tasks generated as they are
run, and a non-zero exit status when every run of a study failed."""

import dataclasses
import json
import multiprocessing
import os
import shutil
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from itertools import islice
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pytest

from safeswarm.experiment import (
    FILTERS,
    DoubleGyreWorld,
    FilterSpec,
    PlannerSpec,
    Run,
    StudyError,
    StudySpec,
    WorldSpec,
    run_study,
)
from safeswarm.experiment import study as study_module
from safeswarm.experiment.mission_run import MissionResult
from safeswarm.experiment.rundir import TIMING_COLUMNS, RunStore
from safeswarm.experiment.rundir.store import DamagedPartWarning
from safeswarm.filters import Passthrough
from safeswarm.missions import save_missions

PLANNER = PlannerSpec(dx=10_000.0, scheme="eno2")
SMALL_TOML = """
n_agents = 4
hours = 2.0
[world]
name = "double-gyre"
[planner]
dx = 10000.0
scheme = "eno2"
"""


def small_spec(**changes) -> StudySpec:
    base = {"n_missions": 3, "n_agents": 4, "hours": 2.0, "planner": PLANNER,
            "world": WorldSpec("double-gyre")}  # fmt: skip
    return StudySpec(**{**base, **changes})


def race_spec(filter_name: str) -> StudySpec:
    """A study of one mission, one setting and one filter: as quick as a study gets."""
    return small_spec(n_missions=1, settings=("hc-hc",), filters=(FilterSpec(filter_name),))


def _identity(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=list(TIMING_COLUMNS))


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> tuple[Path, pd.DataFrame]:
    """An undamaged, finished run of :func:`small_spec` and its results."""
    out = tmp_path_factory.mktemp("reference") / "run"
    return out, run_study(small_spec(), out, progress=False)


def _copy(reference: tuple[Path, pd.DataFrame], tmp_path: Path) -> Path:
    run = tmp_path / "run"
    shutil.copytree(reference[0], run)
    return run


# ---------------------------------------------------------------- one study per directory


class InstantMissions:
    """An executor that makes up each mission's rows after a short pause: the race under
    test is the store's, so the missions need not be simulated."""

    def run(self, fn, tasks):
        for task in tasks:
            time.sleep(0.05)
            spec = task.spec
            mission = DoubleGyreWorld().mission(task.index, spec.seed, spec.n_agents,
                                                spec.duration)  # fmt: skip
            rows = [{"mission": task.index, "setting": s, "filter": f.key, "ipm": 0.0,
                     "error": ""} for s in spec.settings for f in spec.filters]  # fmt: skip
            yield MissionResult(task.index, mission, rows, {})


def _race(dirs: list[str], filter_name: str, barrier, queue) -> None:
    """One of two processes: run :func:`race_spec` on each of ``dirs``, starting each
    round together with the other process; report ``(dir, filter, outcome, detail)``."""
    for d in dirs:
        barrier.wait(timeout=120)
        try:
            df = run_study(race_spec(filter_name), d, executor=InstantMissions(), progress=False)
            queue.put((d, filter_name, "ok", sorted(set(df["filter"]))))
        except StudyError as err:
            queue.put((d, filter_name, "refused", str(err)))


def test_two_studies_racing_on_a_new_directory_one_runs_the_other_refuses(tmp_path):
    rounds = 20
    dirs = [str(tmp_path / f"run{k}") for k in range(rounds)]
    ctx = multiprocessing.get_context("fork")  # two processes at once, without imports
    barrier, queue = ctx.Barrier(2), ctx.Queue()
    procs = [ctx.Process(target=_race, args=(dirs, name, barrier, queue))
             for name in ("passthrough", "lisic")]  # fmt: skip
    for proc in procs:
        proc.start()
    outcomes = [queue.get(timeout=240) for _ in range(2 * rounds)]
    for proc in procs:
        proc.join(timeout=60)
        assert proc.exitcode == 0
    for d in dirs:
        here = [o for o in outcomes if o[0] == d]
        ok = [o for o in here if o[2] == "ok"]
        refused = [o for o in here if o[2] == "refused"]
        assert len(ok) == 1 and len(refused) == 1, here
        message = refused[0][3]
        assert "in use by another study (pid " in message or (
            "holds a different study" in message
        ), message
        run = Run.open(d)  # the directory is the winner's, spec and results alike
        assert [f.key for f in run.spec.filters] == [ok[0][1]] == ok[0][3]
        assert sorted(set(run.results["filter"])) == [ok[0][1]]


def test_a_directory_in_use_is_refused_at_once_with_the_holders_pid(tmp_path):
    run = tmp_path / "run"
    with RunStore.open(run, race_spec("passthrough"), None):
        with pytest.raises(StudyError, match=rf"in use by another study \(pid {os.getpid()}\)"):
            run_study(race_spec("passthrough"), run, progress=False)
    df = run_study(race_spec("passthrough"), run, progress=False)  # released: it runs
    assert len(df) == 1 and (df["error"] == "").all()


def test_parts_without_a_spec_are_somebody_elses_and_are_not_adopted(tmp_path):
    run = tmp_path / "run"
    run_study(race_spec("passthrough"), run, progress=False)
    (run / "spec.json").unlink()
    before = sorted(p.name for p in run.iterdir())
    with pytest.raises(StudyError, match=r"holds a study's \['parts', 'results.parquet'\] but no"):
        run_study(race_spec("lisic"), run, progress=False)
    assert sorted(p.name for p in run.iterdir()) == before  # nothing written


def test_spec_json_is_created_exclusively_never_replaced(tmp_path, monkeypatch):
    from safeswarm.experiment.rundir.layout import write_json

    spec = tmp_path / "spec.json"
    write_json(spec, {"study": "first"}, exclusive=True)
    with pytest.raises(FileExistsError):
        write_json(spec, {"study": "second"}, exclusive=True)

    def no_hard_links(src, dst):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "link", no_hard_links)  # a filesystem without hard links
    with pytest.raises(FileExistsError):
        write_json(spec, {"study": "third"}, exclusive=True)
    write_json(tmp_path / "other.json", {"study": "other"}, exclusive=True)
    assert json.loads(spec.read_text()) == {"study": "first"}
    assert json.loads((tmp_path / "other.json").read_text()) == {"study": "other"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other.json", "spec.json"]


# ------------------------------------------------------------------------ damaged parts


def _flip_a_byte_that_changes_a_value(path: Path) -> None:
    """Flip one bit of the part at ``path`` where the part still decodes, to other values."""
    data = path.read_bytes()
    original = _identity(pd.read_parquet(path))
    for k in range(len(data)):
        flipped = data[:k] + bytes([data[k] ^ 0x01]) + data[k + 1 :]
        path.write_bytes(flipped)
        try:
            changed = _identity(pd.read_parquet(path))
        except (pa.ArrowException, OSError, ValueError, KeyError, TypeError, IndexError):
            continue  # most flips make the part unreadable: try the next byte
        if changed.shape == original.shape and not changed.equals(original):
            return
    raise AssertionError(f"no single flipped bit of {path} reads back as other values")


def _truncate(run: Path) -> None:
    part = run / "parts" / "mission_00002.parquet"
    part.write_bytes(part.read_bytes()[: part.stat().st_size // 2])


def _empty(run: Path) -> None:
    (run / "parts" / "mission_00002.parquet").write_bytes(b"")


def _flip(run: Path) -> None:
    _flip_a_byte_that_changes_a_value(run / "parts" / "mission_00002.parquet")


def _delete_mission(run: Path) -> None:
    (run / "parts" / "mission_00002.json").unlink()


def _delete_checksums(run: Path) -> None:
    (run / "parts" / "mission_00002.sha256").unlink()


def _rows_of(run: Path, index: int) -> list[dict]:
    return pd.read_parquet(run / "parts" / f"mission_{index:05d}.parquet").to_dict("records")


def _rows_of_another_mission(run: Path) -> None:
    """Mission 1's rows stored, with valid checksums, as mission 2's part."""
    with RunStore.open(run, small_spec(), None) as store:
        store.write_mission(2, _rows_of(run, 1), {}, Run.open(run).missions[1])


def _rows_of_another_filter(run: Path) -> None:
    """Mission 2's part, with valid checksums, its lisic rows labelled cbf."""
    rows = [{**r, "filter": "cbf" if r["filter"] == "lisic" else r["filter"]}
            for r in _rows_of(run, 2)]  # fmt: skip
    with RunStore.open(run, small_spec(), None) as store:
        store.write_mission(2, rows, {}, Run.open(run).missions[2])


@pytest.mark.parametrize(
    "damage",
    [
        _truncate,
        _empty,
        _flip,
        _delete_mission,
        _delete_checksums,
        _rows_of_another_mission,
        _rows_of_another_filter,
    ],
)
def test_a_damaged_part_is_moved_aside_and_recomputed_on_resume(reference, tmp_path, damage):
    run = _copy(reference, tmp_path)
    damage(run)
    healed = r"part of mission 2 is damaged \(.+\); moved it to .+damaged, computing mission 2"
    with pytest.warns(DamagedPartWarning, match=healed):
        df = run_study(small_spec(), run, progress=False)
    pd.testing.assert_frame_equal(_identity(df), _identity(reference[1]))
    pd.testing.assert_frame_equal(_identity(Run.open(run).results), _identity(reference[1]))
    assert (run / "parts" / "damaged").is_dir()
    assert any((run / "parts" / "damaged").iterdir())
    with RunStore.open(run, small_spec(), None) as store:  # healed: every part verifies
        assert store.verified(3) == {0, 1, 2}


def test_a_part_damaged_before_consolidation_is_never_consolidated(reference, tmp_path):
    run = _copy(reference, tmp_path)
    with RunStore.open(run, small_spec(), None) as store:
        _empty(run)
        with pytest.warns(DamagedPartWarning), pytest.raises(StudyError, match="mission 2 again"):
            store.consolidate(3)


@pytest.mark.parametrize("text", ["{", '{"seed": 0, ', "\xff\xfe"])
def test_a_corrupt_spec_is_a_study_error_naming_the_file(reference, tmp_path, text):
    run = _copy(reference, tmp_path)
    (run / "spec.json").write_bytes(text.encode("latin-1"))
    with pytest.raises(StudyError, match=r"spec\.json: (invalid JSON|unreadable)"):
        run_study(small_spec(), run, progress=False)


def test_a_corrupt_or_missing_missions_file_is_a_study_error_naming_it(reference, tmp_path):
    missions = save_missions(Run.open(reference[0]).missions, tmp_path / "m.json")
    spec = small_spec(n_missions=2, missions_file=str(missions), settings=("hc-hc",),
                      filters=(FilterSpec("passthrough"),))  # fmt: skip
    run = tmp_path / "run"
    run_study(spec, run, progress=False)
    (run / "missions.json").write_text('{"missions": [')
    with pytest.raises(StudyError, match=r"missions\.json: invalid JSON"):
        run_study(spec, run, progress=False)
    (run / "missions.json").unlink()
    with pytest.raises(StudyError, match=r"missions\.json: missing"):
        run_study(spec, run, progress=False)


# ----------------------------------------------------------------------------- lost work

NOBODY = 65534


@contextmanager
def _without_write_access(path: Path) -> Iterator[None]:
    """Run the block unable to write into ``path`` (root writes anywhere: then as nobody)."""
    if os.geteuid() == 0:
        os.seteuid(NOBODY)
        try:
            yield
        finally:
            os.seteuid(0)
        return
    folders = [path, *(p for p in path.rglob("*") if p.is_dir())]
    for folder in folders:
        folder.chmod(0o555)
    try:
        yield
    finally:
        for folder in folders:
            folder.chmod(0o755)


def test_a_read_only_run_directory_is_refused_before_any_mission_runs(monkeypatch):
    run = Path(tempfile.mkdtemp(prefix="safeswarm-readonly-"))  # readable by nobody
    try:
        run.chmod(0o755)
        spec = small_spec(n_missions=2, settings=("hc-hc",), filters=(FilterSpec("passthrough"),))
        run_study(spec, run, progress=False)
        (run / "parts" / "mission_00001.parquet").unlink()  # one mission left to compute
        started = []
        real = study_module.run_mission

        def counted(task):
            started.append(task.index)
            return real(task)

        monkeypatch.setattr(study_module, "run_mission", counted)
        with _without_write_access(run), pytest.raises(StudyError, match="not writable"):
            run_study(spec, run, progress=False)
        assert started == []
    finally:
        shutil.rmtree(run)


# ------------------------------------------------------------------------------ streaming


class FirstTasks:
    """An executor that runs the first ``k`` tasks it is given, then stops."""

    def __init__(self, k: int) -> None:
        self.k = k

    def run(self, fn, tasks):
        for task in islice(tasks, self.k):
            yield fn(task)


def test_a_huge_study_generates_its_tasks_as_they_are_run(monkeypatch, capsys):
    built = []
    real = study_module.MissionTask

    def counting(*args, **kwargs):
        built.append(args)
        if len(built) > 100:
            raise AssertionError("run_study built the whole task list before running any")
        return real(*args, **kwargs)

    monkeypatch.setattr(study_module, "MissionTask", counting)
    spec = dataclasses.replace(race_spec("passthrough"), n_missions=100_000_000)
    with tempfile.TemporaryDirectory() as out:
        with pytest.raises(StudyError, match=r"missions \[2, 3, 4, 5, 6, 7, 8, 9, 10, 11\] are"):
            run_study(spec, out, executor=FirstTasks(2), progress=True)
        assert len(built) <= 3 and sorted(RunStore(out, spec).completed()) == [0, 1]
    assert "2/100000000" in capsys.readouterr().err  # the progress bar's total stays n


# ---------------------------------------------------------------------------- exit status


class RaisingFilter(Passthrough):
    """Raises at its first call."""

    name = "raising"

    def __call__(self, obs, u_perf):
        raise RuntimeError("boom")


def test_compare_exits_1_when_every_run_failed_and_0_when_some_did_not(
    monkeypatch, tmp_path, capsys
):
    from safeswarm.cli import main  # here: the processes of the race test import this module

    monkeypatch.setitem(FILTERS, "raising", RaisingFilter)
    spec_file = tmp_path / "small.toml"
    spec_file.write_text(SMALL_TOML)
    argv = ["compare", "--spec", str(spec_file), "--n-missions", "1", "--settings", "hc-hc",
            "--workers", "1"]  # fmt: skip
    assert main([*argv, "--filters", "raising", "--out", str(tmp_path / "all")]) == 1
    out, err = capsys.readouterr()
    assert "HC-HC" in out and "raising" in out  # the table is printed all the same
    last = err.strip().splitlines()[-1]
    assert last == (
        "safeswarm compare: every run of the study failed (1 of 1); see the error column of "
        f"{tmp_path / 'all' / 'results.parquet'} (first: RuntimeError: boom)"
    )
    assert main([*argv, "--filters", "raising,passthrough", "--out", str(tmp_path / "some")]) == 0
    assert "every run" not in capsys.readouterr().err


class LongErrorFilter(RaisingFilter):
    """Raises a long, two-line message at its first call."""

    name = "long-error"

    def __call__(self, obs, u_perf):
        raise RuntimeError("x" * 300 + "\nsecond line")


def test_compare_prints_the_whole_first_line_of_a_long_error(monkeypatch, tmp_path, capsys):
    from safeswarm.cli import main

    monkeypatch.setitem(FILTERS, "long-error", LongErrorFilter)
    spec_file = tmp_path / "small.toml"
    spec_file.write_text(SMALL_TOML)
    argv = ["compare", "--spec", str(spec_file), "--n-missions", "1", "--settings", "hc-hc",
            "--workers", "1", "--filters", "long-error"]  # fmt: skip
    assert main([*argv, "--out", str(tmp_path / "run")]) == 1
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.endswith(f"(first: RuntimeError: {'x' * 300} and 1 more lines)")


def test_results_so_far_reads_the_verified_parts_of_an_unfinished_run_and_moves_nothing(
    reference, tmp_path
):
    run = _copy(reference, tmp_path)
    (run / "results.parquet").unlink()
    (run / "parts" / "mission_00001.parquet").unlink()  # mission 1 not done
    _truncate(run)  # mission 2 damaged
    before = sorted(p.name for p in (run / "parts").iterdir())
    with pytest.warns(DamagedPartWarning, match="mission_00002.parquet: .+left out"):
        rows = Run.open(run).results_so_far()
    assert sorted(p.name for p in (run / "parts").iterdir()) == before  # read only
    expected = reference[1][reference[1]["mission"] == 0].reset_index(drop=True)
    pd.testing.assert_frame_equal(_identity(rows), _identity(expected))
    for name in ("mission_00000.parquet",):
        (run / "parts" / name).unlink()
    with pytest.raises(StudyError, match="no mission is done"), pytest.warns(DamagedPartWarning):
        Run.open(run).results_so_far()
    # a finished run: its consolidated results
    pd.testing.assert_frame_equal(Run.open(reference[0]).results_so_far(), reference[1])
