"""The safeswarm command: the demo end to end, help, the analyse and sweep commands from the
installed console script, and the one-line, exit-status-2 convention for user errors."""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from safeswarm import graph
from safeswarm.cli import main
from safeswarm.config import SwarmParams
from safeswarm.evaluation.metrics import evaluate
from safeswarm.experiment import PlannerSpec, StudySpec, WorldSpec, run_study
from safeswarm.missions import demo_mission
from safeswarm.trajectory import read_trajectory

#: The installed console script (a console script does not put the working directory on
#: sys.path, unlike ``python -m``).
SCRIPT = shutil.which("safeswarm", path=str(Path(sys.executable).parent))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    """A finished tiny study: 3 missions of 4 vessels, 4 h, the paper's three filters."""
    out = tmp_path_factory.mktemp("run") / "run"
    spec = StudySpec(world=WorldSpec("double-gyre"), n_missions=3, n_agents=4, hours=4.0,
                     planner=PlannerSpec(dx=10_000.0, scheme="eno2"))  # fmt: skip
    run_study(spec, out, progress=False)
    return out


def _script(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run([SCRIPT, *args], capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=300)  # fmt: skip


def test_demo_mission_starts_connected_and_collision_free():
    m = demo_mission()
    p = SwarmParams()
    assert m.n_agents == 30
    assert graph.fiedler_value(m.starts, p.r_com) > 0
    d = graph.pairwise_distances(m.starts)[np.triu_indices(30, 1)]
    assert d.min() > p.r_coll


def test_demo_writes_netcdf_and_png(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    traj = read_trajectory(tmp_path / "demo_trajectory.nc")
    assert traj.sizes == {"time": 865, "agent": 30, "component": 2}
    png = (tmp_path / "demo_trajectories.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    metrics = evaluate(traj)
    assert f"{metrics['ipm']:.6g}" in printed  # the printed table is the file's metrics
    assert re.search(r"duration\s+144 h\n", printed)  # hours, not 518400 s
    assert re.search(rf"dmin_target\s+{metrics['dmin_target'] / 1e3:.6g} km\n", printed)


def test_demo_runs_behind_each_safety_layer(tmp_path):
    for name in ("lisic", "reactive"):
        out = tmp_path / name
        assert main(["demo", "--out", str(out), "--hours", "12", "--filter", name]) == 0
        traj = read_trajectory(out / "demo_trajectory.nc")
        assert traj.attrs["filter"] == name
    assert float(read_trajectory(tmp_path / "lisic" / "demo_trajectory.nc").weight.min()) > 0.25
    assert "mode" in read_trajectory(tmp_path / "reactive" / "demo_trajectory.nc")


@pytest.mark.parametrize(
    ("argv", "prog", "message"),
    [
        (["nonsense"], "safeswarm", "invalid choice: 'nonsense'"),
        (["demo", "--n-agents", "1"], "safeswarm demo", "--n-agents: must be at least 2, got 1"),
        (["demo", "--hours", "-3"], "safeswarm demo", "--hours: must be a finite number > 0"),
        (["demo", "--filter", "unknown"], "safeswarm demo", "invalid choice: 'unknown'"),
        (["compare", "--workers", "0"], "safeswarm compare", "--workers: must be at least 1"),
        (["compare", "--workers", "two"], "safeswarm compare", "invalid integer value: 'two'"),
        (["compare", "--world", "double-gyre", "--filters", "lisic,nope"], "safeswarm compare",
         "unknown filter 'nope'"),
        (["compare", "--spec", "/nonexistent/study.toml"], "safeswarm compare",
         "spec file not found"),
        (["missions", "--out", "missions.txt"], "safeswarm missions", "must end in .json"),
        (["analyse", "/nonexistent/run", "--out", "x"], "safeswarm analyse",
         "/nonexistent/run: no such run directory"),
        (["analyse", "/nonexistent/run"], "safeswarm analyse", "required: --out"),
        (["sweep", "x", "--filter", "nope", "--param", "rho=0,1"], "safeswarm sweep",
         "unknown filter 'nope'"),
        (["sweep", "x", "--filter", "lisic", "--param", "rho=0", "--param", "rho=1"],
         "safeswarm sweep", "'rho' is given twice"),
        (["sweep", "x", "--filter", "lisic", "--param", "rho=1,1"], "safeswarm sweep",
         "repeated values"),
        (["sweep", "x", "--filter", "lisic", "--param", "rho=0", "--workers", "0"],
         "safeswarm sweep", "--workers: must be at least 1"),
    ],
)  # fmt: skip
def test_a_user_error_is_one_line_on_stderr_and_exit_status_2(
    argv, prog, message, tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)  # nothing is written where the tests run
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith(f"{prog}: ") and message in captured.err
    assert captured.err.count("\n") == 1 and captured.out == ""
    assert not list(tmp_path.iterdir())  # refused before any work


@pytest.mark.parametrize("command", ["analyse", "sweep", "compare", "demo", "missions"])
def test_every_command_has_help(command, capsys):
    with pytest.raises(SystemExit) as stop:
        main([command, "--help"])
    assert stop.value.code == 0
    assert f"usage: safeswarm {command}" in capsys.readouterr().out


def test_the_command_describes_itself_in_plain_text(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    assert "``" not in text and ":mod:" not in text
    for command in ("demo", "compare", "missions", "analyse", "sweep"):
        assert command in text


def test_the_console_script_analyses_a_run_beside_a_folder_named_analysis(run_dir, tmp_path):
    assert SCRIPT is not None, "the safeswarm console script is not installed"
    # under python -m, ./analysis/figures/ shadows the package's safeswarm.analysis.figures
    # (ImportError)
    out = tmp_path / "analysis"
    (out / "figures").mkdir(parents=True)
    for attempt in ("first", "again, over the first output"):
        proc = _script("analyse", str(run_dir), "--out", "analysis", "--no-figures", cwd=tmp_path)
        assert proc.returncode == 0, (attempt, proc.stderr)
        assert proc.stdout.startswith("| setting | filter | paper | n |")
    report = (out / "README.md").read_text()
    assert f"safeswarm analyse {run_dir} --out analysis --no-figures" in report
    for name in ("summary.csv", "stats.csv", "table1.md", "table1.tex"):
        assert (out / name).is_file(), name


def test_the_console_script_reports_user_errors_in_one_line(tmp_path):
    assert SCRIPT is not None, "the safeswarm console script is not installed"
    for argv, message in (
        (["compare", "--workers", "0"], "safeswarm compare: argument --workers"),
        (["analyse", str(tmp_path / "nope"), "--out", "o"], "no such run directory"),
    ):
        proc = _script(*argv, cwd=tmp_path)
        assert proc.returncode == 2 and message in proc.stderr, proc.stderr
        assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr


def test_python_m_safeswarm_runs_the_command(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "safeswarm", "sweep", str(tmp_path / "o"),
                           "--filter", "nope", "--param", "rho=0"],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr.startswith("safeswarm sweep: unknown filter 'nope'")


@pytest.mark.parametrize(
    ("seconds", "text"),
    [(4.24, "4.2 s"), (59.94, "59.9 s"), (123.4, "2 min 03 s"), (3723.0, "1 h 02 min 03 s")],
)
def test_compare_states_its_wall_time_in_words(seconds, text):
    from safeswarm.cli.study import _duration

    assert _duration(seconds) == text


def test_ctrl_c_ends_a_command_with_one_line_and_status_130(monkeypatch, capsys):
    import safeswarm.cli.study as study

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(study, "_cmd_compare", interrupted)
    assert main(["compare", "--out", "x"]) == 130
    err = capsys.readouterr().err
    assert err == "safeswarm compare: interrupted (Ctrl-C); a study's run directory keeps every " \
        "mission it finished, and the same command resumes it\n"  # fmt: skip


INTERRUPTED_STUDY = """
n_missions = 2
n_agents = 4
hours = 2.0
settings = ["hc-hc"]
[world]
name = "double-gyre"
[planner]
dx = 10000.0
scheme = "eno2"
[[filters]]
class = "test_executors:SleepingFilter"
pid_dir = {pid_dir!r}
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="process groups, /proc")
def test_ctrl_c_in_a_terminal_stops_a_study_and_its_workers_in_one_line(tmp_path):
    """The console script, run in the tests' folder, finds a filter there by import path
    (the working directory on sys.path, as python -m); SIGUSR1 makes it print its threads'
    stacks and go on; and Ctrl-C (SIGINT to the whole process group, as a terminal sends it)
    ends main process and workers without a traceback."""
    import signal
    import time

    from test_executors import _alive

    pid_dir = tmp_path / "pids"
    pid_dir.mkdir()
    spec = tmp_path / "study.toml"
    spec.write_text(INTERRUPTED_STUDY.format(pid_dir=str(pid_dir)))
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    argv = [SCRIPT, "compare", "--spec", str(spec), "--out", str(tmp_path / "run"),
            "--workers", "2"]  # fmt: skip

    def as_from_a_terminal() -> None:  # SIGINT as a shell gives a foreground command
        signal.signal(signal.SIGINT, signal.SIG_DFL)

    # a test run in the background (``cmd &`` without job control, nohup) ignores SIGINT, and
    # a child inherits that: the command would then, rightly, ignore Ctrl-C
    proc = subprocess.Popen(argv, cwd=Path(__file__).parent, env=env, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=as_from_a_terminal)  # fmt: skip
    try:
        deadline = time.monotonic() + 240
        while len(list(pid_dir.iterdir())) < 2:
            assert proc.poll() is None, proc.communicate()[1]
            assert time.monotonic() < deadline, "the workers did not start"
            time.sleep(0.2)
        workers = [int(p.name) for p in pid_dir.iterdir()]
        os.kill(proc.pid, signal.SIGUSR1)  # prints its threads' stacks and goes on
        time.sleep(1)
        assert proc.poll() is None, "SIGUSR1 ended the command"
        os.killpg(proc.pid, signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:  # say what it was doing: its stacks, then kill it
            os.kill(proc.pid, signal.SIGUSR1)  # the command prints every thread's stack
            time.sleep(2)
            alive = [pid for pid in workers if _alive(pid)]
            os.killpg(proc.pid, signal.SIGKILL)
            _, err = proc.communicate()
            pytest.fail(f"the study did not end within 60 s of Ctrl-C (workers still alive: "
                        f"{alive}); its stderr, with its threads' stacks:\n{err}")  # fmt: skip
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert "(most recent call first)" in err  # the stacks SIGUSR1 printed
    assert err.strip().splitlines()[-1].startswith("safeswarm compare: interrupted (Ctrl-C)")
    deadline = time.monotonic() + 10
    while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [pid for pid in workers if _alive(pid)], "workers outlived the study"
