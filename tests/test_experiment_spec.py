"""Study spec (TOML, round trips), bad input rejected before any work, double-gyre world."""

import json

import numpy as np
import pytest

from safeswarm import graph
from safeswarm.cli import _parser, main
from safeswarm.cli.study import _base_spec, _compare_spec
from safeswarm.config import SwarmParams
from safeswarm.experiment import (
    DoubleGyreWorld,
    FilterSpec,
    PlannerSpec,
    StudyError,
    StudySpec,
    WorldSpec,
    check_study,
    load_spec,
    spec_from_dict,
)
from safeswarm.experiment.spec import DEFAULT_WORLD
from safeswarm.experiment.spec_tables import PLANNER_HJ_FIELDS
from safeswarm.hjr.settings import HJSettings
from safeswarm.missions import Mission
from safeswarm.ocean.forecasts import IssuedForecast

#: The analytic double gyre, the quick world of these tests (a spec's default is the Gulf).
GYRE = WorldSpec("double-gyre")

TOML = """
seed = 7
n_missions = 3
n_agents = 9
hours = 12
settings = ["fc-hc"]

[world]
name = "double-gyre"
forecast_error = 0.2
target_distance = [60000.0, 90000.0]

[[filters]]
name = "passthrough"

[[filters]]
name = "lisic"
label = "lisic-500m"
length_scale = 500.0

[swarm]
r_com = 8000.0

[sim]
dt = 300.0
substep = 60.0

[planner]
dx = 5000.0
scheme = "eno2"
target_interior = "flat"
"""


def test_toml_spec_is_parsed_once_into_frozen_dataclasses(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text(TOML)
    spec = load_spec(path)
    assert spec.seed == 7 and spec.n_missions == 3 and spec.n_agents == 9
    assert spec.hours == 12.0 and spec.duration == 12 * 3600.0
    assert spec.settings == ("fc-hc",)
    assert spec.world == WorldSpec(
        "double-gyre", (("forecast_error", 0.2), ("target_distance", (60000.0, 90000.0)))
    )
    assert spec.filters[1] == FilterSpec("lisic", (("length_scale", 500.0),), "lisic-500m")
    assert [f.key for f in spec.filters] == ["passthrough", "lisic-500m"]
    assert spec.swarm == SwarmParams(r_com=8000.0)
    assert spec.sim.dt == 300.0
    assert spec.planner == PlannerSpec(dx=5000.0, scheme="eno2", target_interior="flat")
    assert spec.planner.hj(4000.0).target_interior == "flat"
    # the stored form (spec.json) gives back an equal spec
    assert spec_from_dict(json.loads(json.dumps(spec.to_dict()))) == spec
    assert spec_from_dict(StudySpec().to_dict()) == StudySpec()
    with pytest.raises(AttributeError):
        spec.seed = 1  # frozen


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"n_misions": 3}, "unknown spec keys ['n_misions']"),
        ({"settings": ["hc-hc", "fc-fc"]}, "settings: unknown or repeated"),
        ({"filters": ["lisic", "lisic"]}, "duplicate labels"),
        ({"filters": []}, "at least one filter"),
        ({"filters": [{"name": "lisic", "label": "a/b"}]}, "must be letters, digits"),
        ({"filters": [{"name": "cbf", "fallback": {"name": "lisic"}}]}, "nested tables"),
        ({"n_missions": 0}, "n_missions: must be a positive integer"),
        ({"hours": -1.0}, "hours: must be a finite positive"),
        ({"seed": -3}, "seed: must be a non-negative"),
        ({"planner": {"dx": -1.0}}, "planner.dx"),
        ({"swarm": {"r_com": 90.0, "epsilon": 10.0}}, "r_coll: must be smaller than r_com"),
        ({"sim": {"dt": 600.0, "substep": 70.0}}, "integer multiple"),
        ({"planner": {"grid": 3}}, "planner: unknown keys ['grid']; known: ['dx'"),
    ],
)
def test_bad_spec_entries_are_rejected_with_their_name(data, message):
    with pytest.raises(StudyError, match=message.replace("[", r"\[").replace("]", r"\]")):
        spec_from_dict(data)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"save_trajectories": "no"}, "save_trajectories: expected true or false, got 'no'"),
        ({"save_trajectories": 1}, "save_trajectories: expected true or false, got 1"),
        ({"n_missions": True}, "n_missions: expected an integer, got true"),
        ({"n_missions": 3.0}, "n_missions: expected an integer, got 3.0"),
        ({"n_agents": 4.5}, "n_agents: expected an integer, got 4.5"),
        ({"seed": True}, "seed: expected an integer, got true"),
        ({"hours": True}, "hours: expected a number, got true"),
        ({"hours": "48"}, "hours: expected a number, got '48'"),
        ({"hours": 1e300}, "hours: 1e+300 is longer than the longest mission (MAX_HOURS = 87660"),
        ({"missions_file": 5}, "missions_file: expected a string (a path), got 5"),
        ({"settings": "hc-hc"}, "settings: expected a list of strings, got 'hc-hc'"),
        ({"settings": ["hc-hc", 3]}, "settings: expected a list of strings, got ['hc-hc', 3]"),
        ({"filters": 3}, "filters: expected a list of filter tables, got 3"),
        ({"filters": "lisic"}, "filters: expected a list of filter tables, got 'lisic'"),
        ({"filters": [{"name": 3}]}, "filters[0].name: expected a string, got 3"),
        ({"filters": [{"name": "lisic", "label": 2}]}, "filters[0].label: expected a string"),
        ({"world": {"name": 3}}, "world.name: expected a string, got 3"),
        ({"world": 3}, "world: expected a table, got 3"),
        ({"swarm": {"u_max": "0.1"}}, "swarm.u_max: expected a number or a list of numbers"),
        ({"swarm": {"u_max": ["0.1", 0.2]}}, "swarm.u_max: expected numbers, got '0.1'"),
        ({"swarm": {"u_max": True}}, "swarm.u_max: expected a number or a list of numbers"),
        ({"swarm": {"r_com": True}}, "swarm.r_com: expected a number, got bool True"),
        ({"swarm": {"kappa": "2"}}, "swarm.kappa: expected a number, got str '2'"),
        (
            {"swarm": {"r_comm": 1.0}},
            "swarm: unknown keys ['r_comm'] (did you mean 'r_com'?); known: ['u_max'",
        ),
        ({"sim": {"dt": "600"}}, "sim.dt: expected a number, got str '600'"),
        ({"sim": {"substep": False}}, "sim.substep: expected a number, got bool False"),
        ({"sim": {"step": 60.0}}, "sim: unknown keys ['step']"),
        ({"planner": {"dx": "5000"}}, "planner.dx: expected a number, got '5000'"),
        ({"planner": {"margin": True}}, "planner.margin: expected a number, got true"),
        (
            {"planner": {"scheme": "weno3"}},
            "planner.scheme: expected one of ['eno2', 'upwind1', 'weno5', 'weno5-shared'], got "
            "'weno3'",
        ),
        ({"planner": {"scheme": 5}}, "planner.scheme: expected a string, got 5"),
        (
            {"planner": {"target_interior": "hollow"}},
            "planner.target_interior: expected one of ('profile', 'flat'), got 'hollow'",
        ),
        ({"planner": {"horizon": 1e300}}, "planner.horizon: 1e+300 s is longer than the longest"),
    ],
)
def test_spec_types_are_checked_before_values_and_named(data, message):
    with pytest.raises(StudyError) as err:
        spec_from_dict(data)
    assert message in str(err.value)


def test_a_spec_without_a_world_runs_in_the_gulf_as_compare_and_sweep_do(tmp_path, capsys):
    """One default world, DEFAULT_WORLD (the synthetic Gulf): a spec file without ``[world]``
    or without its ``name``, ``WorldSpec()`` and ``StudySpec()``, and ``safeswarm compare``
    and ``safeswarm sweep`` without ``--spec`` or ``--world``; their help says so."""
    assert DEFAULT_WORLD == "gulf"
    path = tmp_path / "study.toml"
    path.write_text('n_agents = 4\n[world]\nfleet = "lattice"\n')
    assert load_spec(path).world == WorldSpec("gulf", (("fleet", "lattice"),))
    path.write_text("n_agents = 4\n")
    assert load_spec(path).world == spec_from_dict({}).world == StudySpec().world
    assert StudySpec().world == WorldSpec() == WorldSpec(DEFAULT_WORLD)
    parse = _parser().parse_args
    sweep = ["sweep", "out", "--filter", "lisic", "--param", "rho=0,1"]
    assert _compare_spec(parse(["compare"])).world == WorldSpec(DEFAULT_WORLD)
    assert _base_spec(parse(sweep)).world == WorldSpec(DEFAULT_WORLD)
    assert _base_spec(parse([*sweep, "--spec", str(path)])).world == WorldSpec(DEFAULT_WORLD)
    for command, others in (("compare", ", double-gyre or files"), ("sweep", " or double-gyre")):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        shown = " ".join(capsys.readouterr().out.split())
        assert f"--world WORLD world: {DEFAULT_WORLD} (default){others}" in shown


def test_valid_spec_values_are_kept_as_given():
    spec = spec_from_dict({"hours": 12, "save_trajectories": True, "swarm": {"u_max": [0.1, 1]}})
    assert spec.hours == 12.0 and isinstance(spec.hours, float) and spec.save_trajectories is True
    np.testing.assert_array_equal(spec.swarm.u_max, [0.1, 1.0])
    assert StudySpec(settings=["fc-hc"], filters=[FilterSpec("lisic")]).settings == ("fc-hc",)
    assert spec_from_dict({"hours": 87_660.0}).hours == 87_660.0  # ten years: the bound


def test_missing_or_broken_spec_files_are_named(tmp_path):
    with pytest.raises(StudyError, match="spec file not found"):
        load_spec(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("seed = = 1\n")
    with pytest.raises(StudyError, match=r"bad.toml: invalid TOML"):
        load_spec(bad)


def _missions_file(tmp_path, missions):
    path = tmp_path / "missions.json"
    path.write_text(json.dumps([m.to_dict() for m in missions]))
    return str(path)


def test_check_study_rejects_names_parameters_and_missions(tmp_path):
    with pytest.raises(StudyError, match=r"unknown filter 'nope'; known: \['cbf'"):
        check_study(StudySpec(world=GYRE, filters=(FilterSpec("nope"),)))
    with pytest.raises(StudyError, match="unknown world 'atlantis'"):
        check_study(StudySpec(world=WorldSpec("atlantis")))
    with pytest.raises(StudyError, match=r"unknown keys \['spin'\] for world 'double-gyre'"):
        check_study(StudySpec(world=WorldSpec("double-gyre", (("spin", 1.0),))))
    with pytest.raises(StudyError, match=r"world.forecast_error"):
        check_study(StudySpec(world=WorldSpec("double-gyre", (("forecast_error", 2.0),))))
    with pytest.raises(StudyError, match=r"filter 'lisic'.*length_scale"):
        check_study(
            StudySpec(world=GYRE, filters=(FilterSpec("lisic", (("length_scale", -1.0),)),))
        )
    with pytest.raises(StudyError, match="missions file not found"):
        check_study(StudySpec(world=GYRE, missions_file=str(tmp_path / "none.json")))
    inside = Mission(t0=0.0, starts=[[50e3, 50e3], [54e3, 50e3]], target=(120e3, 90e3))
    outside = Mission(t0=0.0, starts=[[-5e3, 50e3], [4e3, 50e3]], target=(120e3, 90e3))
    path = _missions_file(tmp_path, [inside, outside])
    with pytest.raises(StudyError, match=r"mission 1: .*outside the field's domain"):
        check_study(StudySpec(world=GYRE, missions_file=path))
    lisic = (FilterSpec("lisic"),)  # two vessels: too few for the reactive filter
    first = StudySpec(world=GYRE, missions_file=path, n_missions=1, filters=lisic)
    assert check_study(first) == [inside]
    with pytest.raises(StudyError, match="n_missions = 5 but"):
        check_study(StudySpec(world=GYRE, missions_file=path, n_missions=5))
    far_target = Mission(t0=0.0, starts=[[50e3, 50e3]], target=(250e3, 90e3))
    with pytest.raises(StudyError, match="target: 1 position"):
        check_study(StudySpec(world=GYRE, missions_file=_missions_file(tmp_path, [far_target])))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--settings", "hc-hc,xx"], "settings: unknown"),
        (["--world", "atlantis"], "unknown world 'atlantis'"),
        (["--missions", "does-not-exist.json"], "missions file not found"),
        (["--n-missions", "0"], "n_missions: must be a positive integer"),
    ],
)
def test_compare_refuses_a_bad_study_before_any_work(tmp_path, capsys, argv, message):
    out = tmp_path / "run"
    assert main(["compare", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("safeswarm compare: ") and message in err and err.count("\n") == 1
    assert not out.exists()


def test_double_gyre_missions_are_seeded_connected_and_inside():
    world, params = DoubleGyreWorld(), SwarmParams()
    missions = [world.mission(i, 3, 30, 144 * 3600.0) for i in range(40)]
    assert world.mission(5, 3, 30, 144 * 3600.0) == missions[5]
    assert world.mission(5, 4, 30, 144 * 3600.0) != missions[5]
    assert len({m.to_json() for m in missions}) == 40
    for m in missions:
        world.check_mission(m)
        assert m.n_agents == 30 and m.duration == 144 * 3600.0 and m.target_radius == 10e3
        assert 0.0 <= m.t0 < world.period
        assert graph.fiedler_value(m.starts, params.r_com) > 1e-6
        d = graph.pairwise_distances(m.starts)[np.triu_indices(30, 1)]
        assert d.min() == pytest.approx(4000.0)
        assert np.all((m.starts >= 5e3 - 1e-6) & (m.starts <= 195e3 + 1e-6))
        gap = np.linalg.norm(m.target_xy - m.starts.mean(axis=0))
        assert 50e3 - 1e-6 <= gap <= 120e3 + 1e-6
        assert np.all((m.target_xy >= 10e3) & (m.target_xy <= 190e3))
    angles = [np.arctan2(*(m.starts[1] - m.starts[0])[::-1]) for m in missions]
    assert np.ptp(np.mod(angles, np.pi / 2)) > 0.5  # orientations vary


def test_double_gyre_forecasts_are_perturbed_and_deterministic():
    world = DoubleGyreWorld()
    m = world.mission(0, 0, 4, 48 * 3600.0)
    truth = world.truth(m, 0, 0)
    xy = np.array([[40e3, 70e3], [150e3, 120e3]])
    fc = world.forecast(m, 0, 0)
    assert fc.planner is fc.filters
    assert not np.allclose(fc.filters.velocity(1e4, xy), truth.velocity(1e4, xy))
    np.testing.assert_array_equal(
        world.forecast(m, 0, 0).filters.velocity(1e4, xy), fc.filters.velocity(1e4, xy)
    )
    assert not np.allclose(world.forecast(m, 1, 0).filters.velocity(1e4, xy),
                           fc.filters.velocity(1e4, xy))  # fmt: skip
    daily = DoubleGyreWorld(daily_forecasts=True).forecast(m, 0, 0)
    assert isinstance(daily.filters, IssuedForecast) and callable(daily.planner)
    day0, day1 = daily.planner(43_200.0), daily.planner(129_600.0)
    assert not np.allclose(day0.velocity(1e5, xy), day1.velocity(1e5, xy))
    np.testing.assert_array_equal(daily.filters.velocity(1e5, xy), day0.velocity(1e5, xy))
    np.testing.assert_array_equal(daily.filters.velocity(1.3e5, xy), day1.velocity(1.3e5, xy))


@pytest.mark.parametrize("name", ["target_interior", "boundary", "near_obstacles"])
def test_each_hj_option_of_the_planner_is_checked_and_reaches_the_settings(name):
    with pytest.raises(StudyError, match=rf"planner\.{name}: expected one of \("):
        spec_from_dict({"planner": {name: "nonsense"}})
    other = {"target_interior": "flat", "boundary": "extrapolate", "near_obstacles": "scheme"}
    planner = spec_from_dict({"planner": {name: other[name]}}).planner
    assert getattr(planner.hj(4000.0), name) == other[name]


SPEC_LAYERS = """
from safeswarm.filters import SafetyFilter
from safeswarm.filters.base import Passthrough
from safeswarm.filters.cbf import CBFQP


class Named(Passthrough):
    name = "named-layer"

    def __init__(self, params=None, gain: float = 1.0) -> None:
        super().__init__(params)
        self.gain = gain


class Unnamed(Passthrough):
    pass


class MyCBF(CBFQP):  # inherits CBFQP's name "cbf": not used as its label
    pass


def make_layer(params) -> SafetyFilter:
    return Named(params)


NOT_A_FILTER = 3


class Abstract(SafetyFilter):
    pass
"""


@pytest.fixture
def spec_layers(tmp_path, monkeypatch):
    (tmp_path / "spec_layers.py").write_text(SPEC_LAYERS)
    monkeypatch.syspath_prepend(str(tmp_path))
    return "spec_layers"


def test_a_filter_class_by_import_path_is_parsed_labelled_and_round_trips(spec_layers, tmp_path):
    path = tmp_path / "study.toml"
    path.write_text(
        '[[filters]]\nclass = "spec_layers:Named"\ngain = 2.0\n\n'
        '[[filters]]\nclass = "spec_layers:Named"\nlabel = "named-3"\ngain = 3.0\n\n'
        '[[filters]]\nclass = "spec_layers:Unnamed"\n\n'
        '[[filters]]\nclass = "spec_layers:MyCBF"\n\n'
        '[[filters]]\nclass = "spec_layers:make_layer"\n\n'
        '[[filters]]\nname = "cbf"\n'
    )
    spec = load_spec(path)
    assert [f.key for f in spec.filters] == ["named-layer", "named-3", "unnamed", "mycbf",
                                             "make_layer", "cbf"]  # fmt: skip
    first = spec.filters[0]
    assert (first.class_path, first.name, first.kwargs) == ("spec_layers:Named", "", {"gain": 2.0})
    d = json.loads(json.dumps(spec.to_dict()))  # as spec.json stores it
    assert d["filters"][0] == {"class": "spec_layers:Named", "gain": 2.0, "label": "named-layer"}
    assert d["filters"][-1] == {"name": "cbf"}
    assert spec_from_dict(d) == spec
    stored = {"filters": [{"class": "spec_layers:Named", "label": "named-layer"}]}
    assert FilterSpec(class_path="spec_layers:Named") == spec_from_dict(stored).filters[0]
    # a string entry with a colon is a class too; two entries of a class need labels
    listed = spec_from_dict({"filters": ["spec_layers:Unnamed", "lisic"]})
    assert [f.key for f in listed.filters] == ["unnamed", "lisic"]
    with pytest.raises(StudyError, match=r"duplicate labels \['named-layer', 'named-layer'\]"):
        spec_from_dict(
            {"filters": ["spec_layers:Named", {"class": "spec_layers:Named", "gain": 2}]}
        )
    assert check_study(StudySpec(world=GYRE, filters=spec.filters[:3], n_agents=4)) is None


@pytest.mark.parametrize(
    ("path", "message"),
    [
        ("no_such_pkg.layers:Layer", r"'no_such_pkg.layers:Layer': no module named 'no_such_pkg'"),
        ("spec_layers:Missing", r"'spec_layers:Missing': 'spec_layers' has no attribute 'Missing'"),
        ("spec_layers:NOT_A_FILTER", r"'spec_layers:NOT_A_FILTER': int 3 is not a SafetyFilter"),
        ("spec_layers:Abstract", r"'spec_layers:Abstract': Abstract is abstract"),
        ("json:dumps", r"'json:dumps': function .* not a SafetyFilter subclass"),
        ("spec layers:Named", r"'spec layers:Named': expected an import path"),
    ],
)
def test_a_bad_import_path_is_refused_at_check_study_naming_it(spec_layers, path, message):
    # a class with a label is not imported when the spec is built
    labelled = StudySpec(world=GYRE, filters=(FilterSpec(class_path=path, label="mine"),))
    with pytest.raises(StudyError, match=message):
        check_study(labelled)
    with pytest.raises(StudyError, match=message):  # no label: imported for the default
        spec_from_dict({"filters": [{"class": path}]})


def test_name_and_class_are_one_or_the_other():
    with pytest.raises(StudyError, match=r"filters\[0\]: expected a table with a 'name' or"):
        spec_from_dict({"filters": [{"name": "lisic", "class": "a:B"}]})
    with pytest.raises(StudyError, match="give either 'name'"):
        FilterSpec()
    with pytest.raises(StudyError, match=r"name 'a.b:C' is an import path: write class"):
        FilterSpec("a.b:C")
    with pytest.raises(StudyError, match=r"class 'lisic': expected an import path"):
        FilterSpec(class_path="lisic")
    with pytest.raises(StudyError, match=r"filters\[0\].class: expected a string"):
        spec_from_dict({"filters": [{"class": 3}]})


def test_compare_takes_a_filter_class_by_import_path(spec_layers, tmp_path, capsys):
    small = tmp_path / "small.toml"
    small.write_text('n_agents = 3\nhours = 2.0\nsettings = ["hc-hc"]\n'
                     '[world]\nname = "double-gyre"\n'
                     '[planner]\ndx = 10000.0\nscheme = "eno2"\n')  # fmt: skip
    argv = ["compare", "--spec", str(small), "--n-missions", "1", "--out", str(tmp_path / "run")]
    assert main([*argv, "--filters", "passthrough,spec_layers:Named"]) == 0
    assert "named-layer" in capsys.readouterr().out
    assert main([*argv[:-1], str(tmp_path / "bad"), "--filters", "spec_layers:Nope"]) == 2
    err = capsys.readouterr().err
    assert "'spec_layers:Nope': 'spec_layers' has no attribute 'Nope'" in err


def test_the_planner_takes_its_hj_defaults_from_the_solver_settings():
    planner, solver = PlannerSpec(), HJSettings()
    assert all(getattr(planner, name) == getattr(solver, name) for name in PLANNER_HJ_FIELDS)
    assert planner.hj(4000.0) == HJSettings(dx=4000.0)
