import numpy as np
import pytest
import xarray as xr

from safeswarm import graph
from safeswarm.cli import main
from safeswarm.config import SwarmParams
from safeswarm.metrics import evaluate
from safeswarm.missions import demo_mission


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
    traj = xr.load_dataset(tmp_path / "demo_trajectory.nc")
    assert traj.sizes == {"time": 865, "agent": 30, "component": 2}
    png = (tmp_path / "demo_trajectories.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    metrics = evaluate(traj)
    assert f"{metrics['ipm']:.6g}" in printed  # the printed table is the file's metrics


def test_demo_runs_behind_each_safety_layer(tmp_path):
    for name in ("lisic", "reactive"):
        out = tmp_path / name
        assert main(["demo", "--out", str(out), "--hours", "12", "--filter", name]) == 0
        traj = xr.load_dataset(out / "demo_trajectory.nc")
        assert traj.attrs["filter"] == name
    assert float(xr.load_dataset(tmp_path / "lisic" / "demo_trajectory.nc").weight.min()) > 0.25
    assert "mode" in xr.load_dataset(tmp_path / "reactive" / "demo_trajectory.nc")


def test_demo_rejects_bad_arguments(tmp_path):
    with pytest.raises(SystemExit, match="n-agents"):
        main(["demo", "--out", str(tmp_path), "--n-agents", "1"])
    with pytest.raises(SystemExit):
        main(["nonsense"])
    with pytest.raises(SystemExit):
        main(["demo", "--filter", "unknown"])
