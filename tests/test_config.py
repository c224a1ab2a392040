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
