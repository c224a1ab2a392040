"""What a study says on stderr while it starts (safeswarm.experiment.startup): the one-off
preparation the main process does, with its time, and the progress bar's note on what the
first missions do; nothing of it without progress."""

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import pytest

from safeswarm.experiment import PlannerSpec, StudySpec, WorldSpec, run_study
from safeswarm.experiment.executors import ProcessExecutor, SerialExecutor
from safeswarm.experiment.startup import first_note, running_note, startup_workers
from safeswarm.experiment.worlds import WORLDS
from safeswarm.experiment.worlds.double_gyre import DoubleGyreWorld
from safeswarm.experiment.worlds.sampled import SampledWorld

PLANNER = PlannerSpec(dx=10_000.0, scheme="eno2")


@dataclass(frozen=True)
class PreparedWorld(DoubleGyreWorld, SampledWorld):
    """The double gyre's missions, as a world whose missions come from a sampler: building
    the sampler appends a line to the file ``marker`` (the missions never build it)."""

    name: ClassVar[str] = "prepared"
    marker: str = ""

    def _new_sampler(self, n_agents, duration, hj):
        with Path(self.marker).open("a") as fh:
            fh.write(f"sampler for {n_agents} vessels, {duration:g} s\n")

    def _bounds(self, mission):
        raise AssertionError("the double gyre's missions have no data box")

    def _sampler_box(self, mission):
        return None


class InlineWorkers:
    """Runs the tasks in this process, one after the other, but says it has 2 workers (as a
    process pool would)."""

    workers = 2

    def run(self, fn, tasks):
        for task in tasks:
            yield fn(task)


@pytest.fixture
def prepared(monkeypatch, tmp_path):
    monkeypatch.setitem(WORLDS, "prepared", PreparedWorld)
    marker = tmp_path / "sampler.txt"
    spec = StudySpec(world=WorldSpec("prepared", (("marker", str(marker)),)), n_missions=3,
                     n_agents=4, hours=4.0, planner=PLANNER)  # fmt: skip
    return spec, marker


def frames(err: str) -> list[str]:
    """The lines of stderr and every redraw of the progress bar, in order."""
    return [part.strip() for line in err.split("\n") for part in line.split("\r") if part.strip()]


def test_the_start_up_is_said_with_progress_on(prepared, tmp_path, capfd):
    spec, marker = prepared
    run_study(spec, tmp_path / "run", executor=SerialExecutor(), progress=True)
    out, err = capfd.readouterr()
    assert out == ""
    shown = frames(err)
    # the preparation in the main process, one line with its time, before the bar
    prep = [f for f in shown if f.startswith("safeswarm: preparing the coast-distance raster")]
    assert len(prep) == 1 and prep[0].endswith(" s") and " ready in " in prep[0]
    assert shown.index(prep[0]) < next(i for i, f in enumerate(shown) if f.startswith("missions"))
    assert marker.read_text() == "sampler for 4 vessels, 14400 s\n"  # built once, here
    # the bar names the mission running now, the first with this process's start-up
    assert any(
        "sampling and running mission 0 (with start-up: land tiles, compiled kernels)" in f
        for f in shown
    )
    assert any(f.endswith("sampling and running mission 2]") for f in shown)


def test_nothing_extra_is_printed_with_progress_off(prepared, tmp_path, capfd):
    spec, marker = prepared
    run_study(spec, tmp_path / "run", executor=SerialExecutor(), progress=False)
    assert capfd.readouterr() == ("", "")
    assert marker.read_text() == "sampler for 4 vessels, 14400 s\n"  # prepared all the same


def test_a_resumed_study_with_nothing_left_prepares_nothing(prepared, tmp_path, capfd):
    spec, marker = prepared
    run_study(spec, tmp_path / "run", progress=False)
    marker.unlink()
    run_study(spec, tmp_path / "run", progress=True)
    assert not marker.exists()
    assert "preparing" not in capfd.readouterr().err


def test_workers_starting_up_are_named_until_each_has_returned_a_mission(prepared, tmp_path, capfd):
    spec, _ = prepared
    run_study(spec, tmp_path / "run", executor=InlineWorkers(), progress=True)
    shown = [f for f in frames(capfd.readouterr().err) if f.startswith("missions")]
    note = "2 workers starting up (imports, land tiles, compiled kernels), then sampling and "
    assert any(f"{note}running missions from 0" in f and "0/3" in f for f in shown)
    assert not any(note in f for f in shown if "2/3" in f or "3/3" in f)  # cleared after 2


def test_notes_per_executor_and_world():
    pool = ProcessExecutor(3)
    assert startup_workers(pool) == 3 and startup_workers(SerialExecutor()) == 1
    gyre = DoubleGyreWorld()
    assert first_note(pool, gyre, 5, sampled=False) == (
        "3 workers starting up (imports, compiled kernels), then running missions from 5"
    )
    assert first_note(SerialExecutor(), gyre, 4, sampled=True) == (
        "sampling and running mission 4 (with start-up: compiled kernels)"
    )
    assert running_note(7, sampled=False) == "running mission 7"
