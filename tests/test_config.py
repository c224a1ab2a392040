import re

import numpy as np
import pytest

from safeswarm.config import SimSettings, SwarmParams


def test_defaults_are_table_ii():
    p = SwarmParams()
    assert (p.u_max, p.r_com, p.r_coll, p.epsilon, p.kappa, p.rho) == (
        0.1,
        9000.0,
        100.0,
        300.0,
        2.0,
        1.0,
    )
    s = SimSettings()
    assert (s.dt, s.substep, s.n_substeps) == (600.0, 60.0, 10)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"r_com": -1.0}, "r_com"),
        ({"r_coll": 0.0}, "r_coll"),
        ({"epsilon": 9000.0}, "epsilon"),
        ({"epsilon": 9500.0}, "epsilon"),
        ({"u_max": -0.1}, "u_max"),
        ({"u_max": [0.1, np.nan]}, "u_max"),
        ({"kappa": float("inf")}, "kappa"),
        ({"rho": float("nan")}, "rho"),
        ({"r_coll": 9000.0}, "r_coll"),
    ],
)
def test_swarm_params_reject_bad_values_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}:"):
        SwarmParams(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": -600.0}, "dt"),
        ({"substep": 0.0}, "substep"),
        ({"dt": 600.0, "substep": 70.0}, "substep"),
    ],
)
def test_sim_settings_reject_bad_values(kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}:"):
        SimSettings(**kwargs)


def test_heterogeneous_u_max_and_json_round_trip():
    p = SwarmParams(u_max=[0.1, 0.2, 0.05])
    np.testing.assert_array_equal(p.u_max_array(3), [0.1, 0.2, 0.05])
    with pytest.raises(ValueError, match="u_max: has 3 entries but the fleet has 4"):
        p.u_max_array(4)
    with pytest.raises(ValueError):
        p.u_max[0] = 1.0  # read-only
    q = SwarmParams.from_json(p.to_json())
    assert q == p and q != SwarmParams()
    np.testing.assert_array_equal(SwarmParams(u_max=0.2).u_max_array(2), [0.2, 0.2])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"u_max": "0.1"}, "u_max: expected a number or a list of numbers, got str '0.1'"),
        ({"u_max": True}, "u_max: expected a number or a list of numbers, got bool True"),
        ({"u_max": ["0.1", 0.2]}, "u_max: expected numbers, got '0.1'"),
        ({"u_max": [0.1, True]}, "u_max: expected numbers, got True"),
        ({"u_max": np.array([True, False])}, "u_max: expected numbers, got bool"),
        ({"u_max": {"a": 0.1}}, "u_max: expected a number or a list of numbers, got dict"),
        ({"r_com": True}, "r_com: expected a number, got bool True"),
        ({"r_coll": "100"}, "r_coll: expected a number, got str '100'"),
        ({"kappa": np.True_}, "kappa: expected a number, got bool np.True_"),
        ({"rho": True}, "rho: expected a number, got bool True"),
        ({"rho": "1"}, "rho: expected a number, got str '1'"),
    ],
)
def test_swarm_params_check_types_before_values(kwargs, message):
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        SwarmParams(**kwargs)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"dt": True}, "dt: expected a number, got bool True"),
        ({"dt": "600"}, "dt: expected a number, got str '600'"),
        ({"substep": "60"}, "substep: expected a number, got str '60'"),
    ],
)
def test_sim_settings_check_types_before_values(kwargs, message):
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        SimSettings(**kwargs)


def test_numbers_of_any_real_type_are_accepted_and_unknown_keys_named():
    assert SwarmParams(u_max=np.float64(0.2)).u_max == 0.2
    assert SwarmParams(u_max=np.array(0.2)).u_max == 0.2
    assert SwarmParams(u_max=1, r_com=np.int64(9000)).u_max == 1.0
    np.testing.assert_array_equal(SwarmParams(u_max=(1, 2)).u_max, [1.0, 2.0])
    assert SimSettings(dt=600, substep=np.float32(60.0)).n_substeps == 10
    with pytest.raises(ValueError, match=r"^swarm: unknown keys \['r_comm'\]"):
        SwarmParams.from_dict({"r_comm": 1.0})
