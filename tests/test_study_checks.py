"""Issue 13: one mission's failure stays one mission's; what can be checked is checked before
any work; no input is silently changed (types before values, named by their key)."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import ClassVar, Literal

import numpy as np
import pandas as pd
import pytest

import safeswarm.experiment.mission_run as mission_run
from safeswarm import _annotations
from safeswarm.analysis.figures import make_figures
from safeswarm.cli import _parser, main
from safeswarm.cli.study import _compare_spec
from safeswarm.config import SwarmParams
from safeswarm.experiment import (
    DoubleGyreWorld,
    FilterSpec,
    PlannerSpec,
    Run,
    StudyError,
    StudySpec,
    WorldSpec,
    check_study,
    run_study,
    spec_from_dict,
)
from safeswarm.experiment.spec import MAX_HOURS
from safeswarm.experiment.worlds import WORLDS, FileWorld, GulfWorld
from safeswarm.experiment.worlds.sampled import SampledWorld
from safeswarm.filters import (
    LISIC,
    FilterArgumentError,
    Passthrough,
    ReactiveConnectivity,
    build,
)
from safeswarm.filters.registry import check_argument_types, min_agents
from safeswarm.hjr.settings import HJSettings
from safeswarm.missions import Mission, load_missions, save_missions

PLANNER = PlannerSpec(dx=10_000.0, scheme="eno2")
H4 = 4 * 3600.0


def small_spec(**changes) -> StudySpec:
    """3 missions of 4 vessels, 4 h, a coarse ENO2 planner in the double gyre."""
    base = {"n_missions": 3, "n_agents": 4, "hours": 4.0, "planner": PLANNER,
            "world": WorldSpec("double-gyre")}  # fmt: skip
    return StudySpec(**{**base, **changes})


def _missions_file(tmp_path, missions, name="missions.json") -> str:
    return str(save_missions(missions, tmp_path / name))


def _mission(n: int = 4, spacing: float = 4000.0, **kw) -> Mission:
    starts = np.array([[60e3, 60e3]]) + spacing * np.column_stack([np.arange(n), np.zeros(n)])
    return Mission(
        t0=0.0,
        starts=starts,
        target=(120e3, 90e3),
        duration=kw.pop("duration", H4),
        target_radius=10e3,
        **kw,
    )


# --------------------------------------------------------------------- failure isolation


@dataclass(frozen=True)
class FlakyWorld(DoubleGyreWorld):
    """The double gyre, but sampling mission ``bad_sample`` and the forecast of mission
    ``bad_forecast`` raise."""

    name: ClassVar[str] = "flaky"
    bad_sample: int = -1
    bad_forecast: int = -1

    def sample(self, index, seed, n_agents, duration, hj):
        if index == self.bad_sample:
            raise RuntimeError(f"no room for mission {index}")
        return super().sample(index, seed, n_agents, duration, hj)

    def forecast(self, mission, index, seed):
        if index == self.bad_forecast:
            raise OSError(f"forecast of mission {index} unavailable")
        return super().forecast(mission, index, seed)


@pytest.fixture
def flaky(monkeypatch):
    monkeypatch.setitem(WORLDS, "flaky", FlakyWorld)


def _keys(df: pd.DataFrame) -> list[tuple]:
    return sorted(zip(df["mission"], df["setting"], df["filter"], strict=True))


def test_a_failed_sampling_is_one_missions_error_rows_and_the_study_finishes(flaky, tmp_path):
    spec = small_spec(world=WorldSpec("flaky", (("bad_sample", 1),)))
    df = run_study(spec, tmp_path / "run", progress=False)
    assert _keys(df) == sorted(
        (i, s, f)
        for i in range(3)
        for s in ("hc-hc", "fc-hc")
        for f in ("passthrough", "reactive", "lisic")
    )
    bad, good = df[df["mission"] == 1], df[df["mission"] != 1]
    assert bad["error"].eq("sampling: RuntimeError: no room for mission 1").all()
    assert bad["error_where"].str.startswith("test_study_checks.py:").all()
    assert bad["ipm"].isna().all()
    assert good["error"].eq("").all() and good["ipm"].notna().all()
    # the failure is recorded as such: no mission stands in for the one that was not sampled
    run = Run.open(tmp_path / "run")
    world = DoubleGyreWorld()
    assert run.missions == [world.mission(0, 0, 4, H4), None, world.mission(2, 0, 4, H4)]
    assert json.loads((tmp_path / "run" / "parts" / "mission_00001.json").read_text()) is None
    # a resume finds the study finished and gives the same rows
    again = run_study(spec, tmp_path / "run", progress=False)
    pd.testing.assert_frame_equal(again, df)
    # a run's missions.json with a failed sampling is no missions file
    with pytest.raises(ValueError, match=r"mission 1: expected a mission table .*got null"):
        load_missions(tmp_path / "run" / "missions.json")
    # the analysis draws the missions that were sampled
    written = make_figures(run, tmp_path / "figures", formats=("png",), names=("missions",))
    assert [p.name for p in written["missions"]] == ["missions.png"]


def test_a_failed_forecast_is_an_error_row_of_its_setting_only(flaky, tmp_path):
    spec = small_spec(
        n_missions=2,
        world=WorldSpec("flaky", (("bad_forecast", 0),)),
        filters=(FilterSpec("passthrough"), FilterSpec("lisic")),
    )
    df = run_study(spec, tmp_path, progress=False)
    assert len(df) == 2 * 2 * 2
    bad = (df["mission"] == 0) & (df["setting"] == "fc-hc")
    assert df.loc[bad, "error"].eq("forecast: OSError: forecast of mission 0 unavailable").all()
    assert df.loc[bad, "error_where"].str.contains("in forecast").all()
    assert df.loc[bad, "hj_seconds"].isna().all()
    assert df.loc[~bad, "error"].eq("").all()


def test_a_planner_that_cannot_be_built_gives_error_rows(monkeypatch, tmp_path):
    def no_planner(*args, **kwargs):
        raise ValueError("margin: too small for this fleet")

    monkeypatch.setattr(mission_run, "HJPlanner", no_planner)
    spec = small_spec(n_missions=2, filters=(FilterSpec("passthrough"),))
    df = run_study(spec, tmp_path, progress=False)
    assert len(df) == 4
    assert df["error"].eq("planner: ValueError: margin: too small for this fleet").all()
    assert df["error_where"].str.contains("in no_planner").all()


# ------------------------------------------------------------ checked before any work


def test_a_per_vessel_u_max_must_match_every_fleet(tmp_path):
    u3 = SwarmParams(u_max=[0.1, 0.1, 0.1])
    with pytest.raises(StudyError, match=r"^swarm.u_max: has 3 entries .* but n_agents = 4$"):
        check_study(small_spec(swarm=u3))
    assert check_study(small_spec(swarm=u3, n_agents=3)) is None
    path = _missions_file(tmp_path, [_mission(3), _mission(4), _mission(3)])
    with pytest.raises(StudyError, match=r"swarm.u_max: .* mission 1 of .*missions.json has 4"):
        check_study(small_spec(swarm=u3, missions_file=path, n_missions=None))
    # the study stops before it starts, not in mission 1
    with pytest.raises(StudyError, match=r"swarm\.u_max"):
        run_study(
            small_spec(swarm=u3, missions_file=path, n_missions=None),
            tmp_path / "run",
            progress=False,
        )
    assert not (tmp_path / "run").exists()


def test_the_reactive_filter_needs_three_vessels(tmp_path):
    class Custom(ReactiveConnectivity):
        pass

    assert min_agents(ReactiveConnectivity) == min_agents(Custom) == 3
    assert min_agents(LISIC) == min_agents(Passthrough) == min_agents(lambda params: None) == 1
    with pytest.raises(
        StudyError,
        match=r"filter 'reactive': needs at least 3 vessels, but "
        r"n_agents = 2",
    ):
        check_study(small_spec(n_agents=2))
    assert check_study(small_spec(n_agents=2, filters=(FilterSpec("lisic"),))) is None
    path = _missions_file(tmp_path, [_mission(3), _mission(2)])
    with pytest.raises(StudyError, match=r"filter 'reactive': .* mission 1 of .* has 2 vessels"):
        check_study(small_spec(missions_file=path, n_missions=None))


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"planner": {"scheme": "weno3"}}, "planner.scheme: expected one of ['eno2', "),
        ({"hours": 1e300}, "hours: 1e+300 is longer than the longest mission"),
        ({"planner": {"horizon": 1e300}}, "planner.horizon: 1e+300 s is longer"),
        (
            {"filters": [{"name": "reactive", "gains": [1.0, 2.0]}]},
            "filter 'reactive': filter reactive (ReactiveConnectivity): argument 'gains': "
            "expected RCGains or None, got tuple (1.0, 2.0)",
        ),
        (
            {"filters": [{"name": "lisic", "length_scale": "1000"}]},
            "argument 'length_scale': expected float, got str '1000'",
        ),
        (
            {"filters": [{"name": "mpc", "horizon": 2.5}]},
            "filter mpc (MPCFilter): argument 'horizon': expected int, got float 2.5",
        ),
        (
            {"filters": [{"name": "cbf", "skip_inactive": 1}]},
            "argument 'skip_inactive': expected bool, got int 1",
        ),
        (
            {"filters": [{"name": "cbf", "edges": "tree"}]},
            "argument 'edges': expected one of 'mst', 'all', 'lambda2', got str 'tree'",
        ),
    ],
)
def test_what_failed_every_row_at_run_time_is_refused_first(tmp_path, capsys, changes, message):
    spec = {"n_missions": 2, "n_agents": 4, "hours": 4.0, "world": {"name": "double-gyre"},
            **changes}  # fmt: skip
    spec["planner"] = {"dx": 10_000.0, "scheme": "eno2", **changes.get("planner", {})}
    path = tmp_path / "study.json"
    path.write_text(json.dumps(spec))
    with pytest.raises(StudyError) as err:
        check_study(spec_from_dict(json.loads(path.read_text())))
    assert message in str(err.value)
    # the command line refuses it too: exit status 2, one line, no run directory
    toml = tmp_path / "study.toml"
    toml.write_text(_toml(spec))
    out = tmp_path / "out"
    assert main(["compare", "--spec", str(toml), "--out", str(out)]) == 2
    stderr = capsys.readouterr().err
    assert stderr.startswith("safeswarm compare: ") and message in stderr
    assert not out.exists()


def _toml(d: dict) -> str:
    """A tiny TOML writer for the specs above (scalars, lists, tables, arrays of tables)."""

    def value(v):
        return json.dumps(v) if not isinstance(v, float) or np.isfinite(v) else str(v)

    lines, tables = [], []
    for k, v in d.items():
        if isinstance(v, dict):
            tables.append(f"[{k}]\n" + "".join(f"{a} = {value(b)}\n" for a, b in v.items()))
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            tables += [
                f"[[{k}]]\n" + "".join(f"{a} = {value(b)}\n" for a, b in e.items()) for e in v
            ]
        else:
            lines.append(f"{k} = {value(v)}")
    return "\n".join(lines) + "\n\n" + "\n".join(tables)


def test_a_missions_file_with_too_long_or_collided_missions_is_refused(tmp_path):
    long = _mission(duration=MAX_HOURS * 3600.0 * 2)
    path = _missions_file(tmp_path, [_mission(), long])
    with pytest.raises(StudyError, match=r"mission 1: duration .* longer than the longest"):
        check_study(small_spec(missions_file=path, n_missions=None))
    assert MAX_HOURS == 87_660.0  # ten years of 365.25 days
    collided = _mission(spacing=60.0)  # R_coll is 100 m
    path = _missions_file(tmp_path, [_mission(), collided], "collided.json")
    with pytest.raises(
        StudyError,
        match=r"mission 1: vessels 0 and 1 start 60 m apart, closer "
        r"than swarm.r_coll = 100 m",
    ):
        check_study(small_spec(missions_file=path, n_missions=None))
    assert len(check_study(small_spec(missions_file=path, n_missions=1))) == 1


def test_coincident_starts_are_refused_by_the_mission_itself(tmp_path):
    starts = [[0.0, 0.0], [5e3, 0.0], [1e3, 2e3], [5e3, 0.0]]
    with pytest.raises(ValueError, match=r"^starts: vessels 1 and 3 start at the same point"):
        Mission(t0=0.0, starts=starts, target=(9e3, 9e3))
    Mission(t0=0.0, starts=starts[:3], target=(9e3, 9e3))  # apart: accepted
    path = tmp_path / "m.json"
    path.write_text(json.dumps([{"t0": 0.0, "starts": starts, "target": [9e3, 9e3]}]))
    with pytest.raises(ValueError, match=r"mission 0: starts: vessels 1 and 3"):
        load_missions(path)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"starts": [["1", 0.0], [5e3, 0.0]]}, "starts: expected numbers, got str '1'"),
        ({"starts": [[True, 0.0], [5e3, 0.0]]}, "starts: expected numbers, got bool True"),
        ({"starts": np.array([["1", "2"]])}, "starts: expected numbers, got an array of dtype"),
        ({"target": ("9e3", 9e3)}, "target: expected numbers, got str '9e3'"),
        ({"t0": True}, "t0: expected a number, got bool True"),
        ({"t0": "0"}, "t0: expected a number, got str '0'"),
        ({"duration": "3600"}, "duration: expected a number, got str '3600'"),
        ({"duration": False}, "duration: expected a number, got bool False"),
        ({"target_radius": "1e4"}, "target_radius: expected a number"),
        ({"name": 7}, "name: expected a string, got int 7"),
    ],
)
def test_a_mission_checks_types_before_values(kwargs, message):
    base = {"t0": 0.0, "starts": [[0.0, 0.0], [5e3, 0.0]], "target": (9e3, 9e3)}
    with pytest.raises(ValueError, match="^" + message.replace("(", r"\(")):
        Mission(**{**base, **kwargs})


# ------------------------------------------------------------------ filter arguments


class Annotated(Passthrough):
    """A filter with one argument of every annotation kind the type check knows."""

    name = "annotated"

    def __init__(
        self,
        count: int = 1,
        scale: float = 1.0,
        flag: bool = False,
        mode: Literal["a", "b"] = "a",
        limit: float | None = None,
        pair: tuple[float, float] = (0.0, 1.0),
        sizes: tuple[int, ...] = (),
        weights: Sequence[float] = (),
        label: str = "",
        free=None,
    ) -> None:
        self.kwargs = dict(
            count=count,
            scale=scale,
            flag=flag,
            mode=mode,
            limit=limit,
            pair=pair,
            sizes=sizes,
            weights=weights,
            label=label,
            free=free,
        )


@pytest.mark.parametrize(
    ("argument", "value", "expected"),
    [
        ("count", 2.5, "expected int, got float 2.5"),
        ("count", True, "expected int, got bool True"),
        ("count", "2", "expected int, got str '2'"),
        ("scale", True, "expected float, got bool True"),
        ("scale", "1000", "expected float, got str '1000'"),
        ("flag", 1, "expected bool, got int 1"),
        ("flag", "no", "expected bool, got str 'no'"),
        ("mode", "c", "expected one of 'a', 'b', got str 'c'"),
        ("limit", "x", "expected float or None, got str 'x'"),
        ("pair", (1.0,), "expected a tuple (float, float), got tuple (1.0,)"),
        ("pair", (1.0, "2"), "expected a tuple (float, float), got tuple (1.0, '2')"),
        ("pair", 3.0, "expected a tuple (float, float), got float 3.0"),
        ("sizes", (1, 2.5), "expected a tuple of int, got tuple (1, 2.5)"),
        ("weights", "abc", "expected a list of float, got str 'abc'"),
        ("weights", [1.0, False], "expected a list of float, got list [1.0, False]"),
        ("label", 3, "expected str, got int 3"),
    ],
)
def test_build_checks_argument_types_against_the_annotations(argument, value, expected):
    with pytest.raises(FilterArgumentError) as err:
        build(Annotated, SwarmParams(), **{argument: value})
    assert str(err.value) == f"filter annotated (Annotated): argument {argument!r}: {expected}"


def test_valid_arguments_reach_the_constructor_as_given():
    given = {
        "count": 3,
        "scale": 2,
        "flag": np.True_,
        "mode": "b",
        "limit": None,
        "pair": [1, 2.5],
        "sizes": (1, 2),
        "weights": np.array([0.5, 1.0]),
        "label": "x",
        "free": object(),
    }
    built = build(Annotated, SwarmParams(), **given)
    assert all(built.kwargs[k] is v for k, v in given.items())
    # a float without a fractional part is that int; an int is a float
    assert build(Annotated, SwarmParams(), count=4.0, limit=3).kwargs["count"] == 4
    assert type(build(Annotated, SwarmParams(), count=4.0).kwargs["count"]) is int
    sizes = check_argument_types(Annotated, {"sizes": (1.0, 2)})["sizes"]
    assert sizes == (1, 2) and [type(v) for v in sizes] == [int, int]
    assert build("mpc", SwarmParams(), horizon=6.0).horizon == 6
    assert build("lisic", SwarmParams(), length_scale=500).length_scale == 500.0
    # names a **kwargs takes are the factory's business
    assert check_argument_types(lambda params, **kw: None, {"x": "y"}) == {"x": "y"}


def _options(kind: Literal["x", "y"] | None = None, level: Literal[1, 2] = 1) -> None:
    """A factory with string options (or None) and int options."""


@pytest.mark.parametrize(
    ("kwargs", "expected"),
    [
        ({"kind": "z"}, "argument 'kind': expected one of 'x', 'y' or None, got str 'z'"),
        ({"kind": "X"}, "argument 'kind': expected one of 'x', 'y' or None, got str 'X'"),
        ({"kind": 1}, "argument 'kind': expected one of 'x', 'y' or None, got int 1"),
        ({"level": 1.0}, "argument 'level': expected one of 1, 2, got float 1.0"),
        ({"level": True}, "argument 'level': expected one of 1, 2, got bool True"),
    ],
)
def test_a_literal_accepts_only_its_choices_and_the_message_lists_them(kwargs, expected):
    with pytest.raises(FilterArgumentError) as err:
        check_argument_types(_options, kwargs, "world")
    assert str(err.value) == f"world _options: {expected}"
    assert "\n" not in str(err.value)
    assert check_argument_types(_options, {"kind": "y", "level": 2}) == {"kind": "y", "level": 2}
    assert check_argument_types(_options, {"kind": None})["kind"] is None


def test_a_filter_option_names_its_choices():
    with pytest.raises(FilterArgumentError) as err:
        build("mpc", SwarmParams(), solver="gurobi")
    assert str(err.value) == (
        "filter mpc (MPCFilter): argument 'solver': expected one of 'osqp', 'casadi-osqp', "
        "'ipopt', got str 'gurobi'"
    )
    # the checker itself lives below the filters: the registry re-exports it
    assert check_argument_types is _annotations.check_argument_types


def test_check_study_names_the_filter_of_a_bad_argument():
    spec = small_spec(filters=(FilterSpec("lisic", (("clip_distance", "5"),), "close"),))
    with pytest.raises(
        StudyError,
        match=r"^filter 'close': filter lisic \(LISIC\): argument "
        r"'clip_distance': expected float or None, got str",
    ):
        check_study(spec)


# ------------------------------------------------------------------ the command line


def _compare_args(*argv: str):
    return _parser().parse_args(["compare", *argv])


def test_compare_runs_all_of_a_missions_file_unless_told_otherwise(tmp_path, capsys):
    world = DoubleGyreWorld()
    path = _missions_file(tmp_path, [world.mission(i, 0, 4, H4) for i in range(25)])
    spec = _compare_spec(_compare_args("--world", "double-gyre", "--missions", path))
    assert spec.n_missions is None and len(check_study(spec)) == 25
    spec = _compare_spec(_compare_args("--missions", path, "--n-missions", "7"))
    assert spec.n_missions == 7
    assert _compare_spec(_compare_args()).n_missions == 20  # sampled: the quick default
    with pytest.raises(SystemExit):
        main(["compare", "--help"])
    assert "(default: all of the file)" in " ".join(capsys.readouterr().out.split())


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ((("daily_forecasts", "no"),), "argument 'daily_forecasts': expected bool, got str 'no'"),
        ((("spacing", "6000"),), "argument 'spacing': expected float, got str '6000'"),
        ((("target_distance", (5e4, "x")),), "argument 'target_distance'"),
    ],
)
def test_world_parameters_are_type_checked_before_work(params, message):
    with pytest.raises(StudyError, match=f"world double-gyre .*{message}"):
        check_study(small_spec(world=WorldSpec("double-gyre", params)))


@pytest.mark.parametrize(
    ("world", "params", "message"),
    [
        ("gulf", (("fleet", "ring"),), "argument 'fleet': expected one of 'disk', 'lattice', got "
         "str 'ring'"),
        ("gulf", (("box", "all"),), "argument 'box': expected one of 'fleet', 'target', got str"),
        ("files", (("fleet", 3),), "argument 'fleet': expected one of 'disk', 'lattice', got int"),
        ("files", (("missing_forecast", "skip"),), "argument 'missing_forecast': expected one of "
         "'error', 'previous', got str 'skip'"),
    ],
)  # fmt: skip
def test_a_world_option_outside_its_choices_is_one_line_naming_them(world, params, message):
    with pytest.raises(StudyError) as err:
        check_study(small_spec(world=WorldSpec(world, params)))
    assert message in str(err.value) and "\n" not in str(err.value)


def test_the_sampled_worlds_share_their_sampling_parameters_and_checks():
    shared = {f.name for f in dataclasses.fields(SampledWorld)}
    assert {"box_half_width", "fleet", "fleet_radius", "target_radius", "box_margin"} <= shared
    for world in (GulfWorld, FileWorld):
        assert shared <= {f.name for f in dataclasses.fields(world)}
    with pytest.raises(StudyError, match=r"world\.fleet: must be one of \('disk', 'lattice'\)"):
        GulfWorld(fleet="ring")
    with pytest.raises(StudyError, match=r"world\.target_radius: must be a finite positive"):
        FileWorld(target_radius=0.0)
    for bad in (0, 2.5, True):
        with pytest.raises(StudyError, match=r"world\.fleet_draws: must be a positive integer"):
            GulfWorld(fleet_draws=bad)
    # the draw cap reaches the sampler of every fleet size
    assert (
        GulfWorld(fleet_draws=17)._sampling_settings(300, 3600.0, HJSettings(dx=4e3)).fleet_draws
        == 17
    )
    with pytest.raises(TypeError):
        GulfWorld(1)  # keyword arguments only


# --------------------------------------------------------------------- data box widening


@dataclass(frozen=True)
class GrowingWorld(DoubleGyreWorld):
    """The double gyre with a nominal data margin that doubles on :meth:`widened` up to
    ``cap`` (the mission run's widening is exercised by a patched setting run below)."""

    name: ClassVar[str] = "growing"
    margin: float = 1.0
    cap: float = 4.0

    def widened(self):
        return None if self.margin >= self.cap else replace(self, margin=2 * self.margin)


def _leaves_until(margin_needed):
    """A stand-in for mission_run._run_setting: the vessels leave the data of a world whose
    margin is below ``margin_needed``; records the margins it was called with."""
    seen = []

    def run_setting(task, setting, world, sample):
        seen.append(world.margin)
        left = world.margin < margin_needed
        row = {"mission": task.index, "setting": setting, "filter": "passthrough",
               "error": "OutOfDomainError: left" if left else "", "error_where": ""}  # fmt: skip
        return [row], {}, left

    return run_setting, seen


@pytest.mark.parametrize(("needed", "margins", "widenings", "error"), [
    (1.0, [1.0], 0, ""),  # never left: one attempt
    (3.0, [1.0, 2.0, 4.0], 2, ""),  # left twice, widened twice
    (9.0, [1.0, 2.0, 4.0], 2, "OutOfDomainError: left"),  # the cap: the error row stands
])  # fmt: skip
def test_a_mission_whose_vessels_leave_the_data_runs_again_on_a_widened_world(
    monkeypatch, needed, margins, widenings, error
):
    monkeypatch.setitem(WORLDS, "growing", GrowingWorld)
    run_setting, seen = _leaves_until(needed)
    monkeypatch.setattr(mission_run, "_run_setting", run_setting)
    spec = small_spec(world=WorldSpec("growing"), settings=("hc-hc",),
                      filters=(FilterSpec("passthrough"),))  # fmt: skip
    result = mission_run.run_mission(
        mission_run.MissionTask(spec, 0, None, dict(mission_run.FILTERS))
    )
    assert seen == margins
    assert [row["data_box_widenings"] for row in result.rows] == [widenings]
    assert [row["error"] for row in result.rows] == [error]


def test_the_gulf_world_widens_its_fleet_box_only():

    world = GulfWorld(box_margin=2.0)
    margins = []
    while world is not None:
        margins.append(world.box_margin)
        world = world.widened()
    assert margins == [2.0, 4.0, 8.0, 16.0, 32.0]  # until the margin spans the whole Gulf
    assert GulfWorld(box="target").widened() is None
    wide = GulfWorld(fleet="lattice", box_margin=3.0).widened()
    assert (wide.fleet, wide.box, wide.box_margin) == ("lattice", "fleet", 6.0)


def test_a_filter_argument_named_like_a_fleet_parameter_sets_it_for_that_filter_only():
    """``rho = 3`` on a LISIC entry: that filter's params have rho 3, the study's and the
    other filters' keep theirs; the gated layer, which takes ``rho`` itself, gets it as its
    argument; a bad value and a filter without params are refused in one line."""
    from safeswarm.experiment.builders import FILTERS as REGISTRY
    from safeswarm.experiment.builders import build_filter

    spec = StudySpec(filters=(FilterSpec("lisic"), FilterSpec("lisic", (("rho", 3.0),), "r3"),
                              FilterSpec("gated", (("rho", 3.0),))))  # fmt: skip
    plain, r3, gated = (build_filter(f, spec, REGISTRY) for f in spec.filters)
    assert plain.params.rho == spec.swarm.rho == 1.0 and r3.params.rho == 3.0
    assert r3.params.kappa == spec.swarm.kappa
    both = FilterSpec("lisic", (("kappa", 4.0), ("length_scale", 500.0), ("rho", -1.0)))
    f = build_filter(both, spec, REGISTRY)  # fleet fields to params, the rest to the class
    assert (f.params.kappa, f.params.rho, f.length_scale) == (4.0, -1.0, 500.0)
    assert f.params.r_com == spec.swarm.r_com
    assert gated.params.rho == 1.0 and gated.lisic.params.rho == 3.0
    bad = StudySpec(filters=(FilterSpec("lisic", (("rho", "three"),)),))
    with pytest.raises(StudyError, match=r"filter 'lisic': rho"):
        build_filter(bad.filters[0], bad, REGISTRY)

    class NoParams(Passthrough):
        def __init__(self) -> None:
            super().__init__()

    none = StudySpec(filters=(FilterSpec("plain", (("rho", 3.0),)),))
    with pytest.raises(StudyError, match=r"\['rho'\] are fleet parameters .* takes none"):
        build_filter(none.filters[0], none, {"plain": NoParams})
