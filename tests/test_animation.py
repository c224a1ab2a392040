"""Animations of missions: link states from hand-computed positions, a tiny GIF reopened with
PIL (frames, size, title, shared extent), and ``safeswarm demo --animate`` / ``safeswarm
replay`` from the command line on a tiny run directory."""

import io
from pathlib import Path

import numpy as np
import pytest
from matplotlib.collections import LineCollection
from matplotlib.colors import to_hex, to_rgb
from PIL import Image

import safeswarm as ss
from safeswarm.cli import main
from safeswarm.experiment import FilterSpec, PlannerSpec, StudySpec, WorldSpec, run_study
from safeswarm.filters import LISIC, Passthrough
from safeswarm.ocean import DoubleGyre
from safeswarm.policies import StraightToTarget
from safeswarm.trajectory import trajectory_dataset
from safeswarm.viz import trajectory_extent
from safeswarm.viz.animation import (
    LINK_STYLE,
    LinkState,
    MissionFrames,
    animate_missions,
    ffmpeg_available,
    link_states,
    nearest_palette_index,
    shared_extent,
)

PARAMS = ss.SwarmParams()  # R_com 9000 m, R_coll 100 m
FIELD = DoubleGyre()
#: Four vessels in the west gyre, 2 h from t0 = 2 h (13 recorded instants, 600 s apart).
MISSION = ss.Mission(
    t0=7200.0,
    starts=np.array([[95e3, 120e3], [99e3, 120e3], [95e3, 124e3], [99e3, 124e3]]),
    target=(150e3, 60e3),
    target_radius=10e3,
    duration=2 * 3600.0,
)


@pytest.fixture(scope="module")
def trajs():
    policy = StraightToTarget(PARAMS.u_max)
    return {
        "passthrough": ss.simulate(MISSION, FIELD, policy, Passthrough(), PARAMS),
        "lisic": ss.simulate(MISSION, FIELD, policy, LISIC(PARAMS), PARAMS),
    }


def test_link_states_of_a_hand_computed_configuration():
    # d01 = 5000 (a link), d12 = 8000 > 0.8 R_com = 7200 (near breaking), d02 = 9434 > R_com
    xy = np.array([[0.0, 0.0], [5000.0, 0.0], [5000.0, 8000.0]])
    links = link_states(xy, PARAMS.r_com, PARAMS.r_coll)
    np.testing.assert_array_equal(links.i, [0, 1])
    np.testing.assert_array_equal(links.j, [1, 2])
    np.testing.assert_array_equal(links.state, [LinkState.LINKED, LinkState.STRETCHED])
    np.testing.assert_array_equal(links.segments, [[xy[0], xy[1]], [xy[1], xy[2]]])


def test_link_states_at_the_boundaries():
    # d01 = R_coll collides (as in the metrics), d02 = 0.8 R_com is still linked, d12 =
    # hypot(100, 7200) > 0.8 R_com is near breaking, d03 = R_com is no link
    xy = np.array([[0.0, 0.0], [100.0, 0.0], [0.0, 7200.0], [0.0, -9000.0]])
    links = link_states(xy, PARAMS.r_com, PARAMS.r_coll)
    pairs = {
        (int(i), int(j)): LinkState(s)
        for i, j, s in zip(links.i, links.j, links.state, strict=True)
    }
    assert pairs == {
        (0, 1): LinkState.COLLIDING,
        (0, 2): LinkState.LINKED,
        (1, 2): LinkState.STRETCHED,
    }
    assert link_states(np.zeros((1, 2)), 9000.0, 100.0).segments.shape == (0, 2, 2)


def test_a_tiny_gif_has_the_frames_and_size_asked_for(trajs, tmp_path):
    calls = []
    path = tmp_path / "out" / "tiny.mp4"
    paths = animate_missions(trajs, FIELD, path, frames=5, fps=5, resolution=12, dpi=50,
                             progress=lambda *a: calls.append(a))  # fmt: skip
    assert paths[0] == tmp_path / "out" / "tiny.gif"
    assert len(paths) == 1 + ffmpeg_available()
    with Image.open(paths[0]) as gif:
        assert gif.n_frames == 5
        size = MissionFrames(trajs, FIELD, frames=5, resolution=12).figure.get_size_inches()
        assert gif.size == tuple(int(v * 50) for v in size)  # as Agg: truncated
        assert gif.info["duration"] == 200  # ms per frame at 5 fps
    assert calls[-1] == (5 * len(paths), 5 * len(paths))


def test_each_frame_is_titled_with_the_hours_since_the_mission_start(trajs):
    movie = MissionFrames(trajs, FIELD, frames=3, resolution=8)
    np.testing.assert_array_equal(movie.times, [7200.0, 10800.0, 14400.0])
    assert movie.figure.get_suptitle() == "t = 0.0 h"
    movie.update(1)
    assert movie.figure.get_suptitle() == "t = 1.0 h"
    links = link_states(trajs["lisic"].position.values[6], PARAMS.r_com, PARAMS.r_coll)
    title = movie.figure.axes[1].get_title()
    assert title.startswith(f"lisic: {len(links.i)} links")


def test_the_panels_share_the_union_of_their_extents():
    times = np.array([0.0, 600.0])
    west = np.broadcast_to([[[40e3, 100e3], [44e3, 100e3]]], (2, 2, 2))
    east = west + np.array([120e3, -60e3])
    mission = ss.Mission(t0=0.0, starts=west[0], target=(100e3, 100e3), target_radius=5e3,
                         duration=600.0)  # fmt: skip
    pair = {name: trajectory_dataset(times, pos, params=PARAMS, mission=mission)
            for name, pos in (("west", west), ("east", east))}  # fmt: skip
    extent = shared_extent(pair, FIELD)
    a, b = (trajectory_extent(t, FIELD) for t in pair.values())
    assert extent == (a[0], b[1], b[2], a[3])  # west reaches further west and north
    movie = MissionFrames(pair, FIELD, resolution=8)
    for ax in movie.figure.axes[:2]:
        np.testing.assert_allclose([*ax.get_xlim(), *ax.get_ylim()], extent)


def test_demo_animates_the_filter_beside_the_passthrough(tmp_path, capsys):
    argv = ["demo", "--out", str(tmp_path), "--n-agents", "4", "--hours", "2", "--filter",
            "lisic", "--animate", "--frames", "3"]  # fmt: skip
    assert main(argv) == 0
    assert f"wrote {tmp_path / 'demo.gif'}" in capsys.readouterr().out
    with Image.open(tmp_path / "demo.gif") as gif:
        assert gif.n_frames == 3


@pytest.fixture(scope="module", params=[False, True], ids=["replayed", "saved"])
def run_dir(request, tmp_path_factory) -> Path:
    """A tiny finished study: 2 missions of 4 vessels, 2 h, in the double gyre, HC-HC."""
    out = tmp_path_factory.mktemp("run") / "run"
    spec = StudySpec(world=WorldSpec("double-gyre"), n_missions=2, n_agents=4, hours=2.0,
                     filters=(FilterSpec("passthrough"), FilterSpec("lisic")),
                     settings=("hc-hc",), planner=PlannerSpec(dx=10_000.0, scheme="eno2"),
                     save_trajectories=request.param)  # fmt: skip
    run_study(spec, out, progress=False)
    return out


def test_replay_writes_the_gif_of_a_mission(run_dir, tmp_path, capsys):
    argv = ["replay", str(run_dir), "--mission", "1", "--out", str(tmp_path), "--frames", "4"]
    assert main(argv) == 0
    gif = tmp_path / "mission1_hc-hc.gif"
    captured = capsys.readouterr()
    assert f"wrote {gif}" in captured.out
    saved = (run_dir / "trajectories").is_dir()
    assert ("replaying mission 1 (hc-hc) behind passthrough, lisic" in captured.err) != saved
    with Image.open(gif) as image:
        assert image.n_frames == 4


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--mission", "0", "--setting", "fc-hc"],
         "setting 'fc-hc' is not in the study; known: hc-hc"),
        (["--mission", "2"], "mission 2 is not in the study (0..1)"),
        (["--mission", "-1"], "mission -1 is not in the study (0..1)"),
        (["--mission", "0", "--filters", "passthrough,cbf"],
         "filters ['cbf'] are not in the study; known: passthrough,lisic"),
    ],
)  # fmt: skip
def test_replay_refuses_bad_input_in_one_line(run_dir, tmp_path, capsys, args, message):
    assert main(["replay", str(run_dir), "--out", str(tmp_path), *args]) == 2
    captured = capsys.readouterr()
    assert captured.err == f"safeswarm replay: {message}\n" and captured.out == ""
    assert not list(tmp_path.iterdir())


def _busy_scene():
    """Two panels of 24 vessels drifting for 3 h, with links of every state in every frame.

    Vessels 0 and 1 stay 60 m apart (a collision), 5 and 6 8 km apart (near breaking); the rest
    are scattered at random over 30 km.
    """
    rng = np.random.default_rng(0)
    times = np.arange(19) * 600.0
    start = np.array([90e3, 100e3]) + rng.uniform(-15e3, 15e3, (24, 2))
    start[1], start[6] = start[0] + [60.0, 0.0], start[5] + [0.0, 8000.0]
    pos = start + rng.normal(0.0, 300.0, (len(times), 24, 2)).cumsum(axis=0)
    pos[:, 1], pos[:, 6] = pos[:, 0] + [60.0, 0.0], pos[:, 5] + [0.0, 8000.0]
    mission = ss.Mission(t0=0.0, starts=pos[0], target=(120e3, 80e3), target_radius=5e3,
                         duration=times[-1])  # fmt: skip
    return {
        name: trajectory_dataset(times, p, params=PARAMS, mission=mission)
        for name, p in (("a", pos), ("b", pos[:, ::-1]))
    }


def test_each_link_state_has_its_own_colour_and_line_style_in_every_frame_and_the_legend():
    scene = _busy_scene()
    movie = MissionFrames(scene, FIELD, frames=4, resolution=12)
    styles = list(LINK_STYLE.values())
    assert len({s.color for s in styles}) == len({s.linestyle for s in styles}) == len(LinkState)
    (legend,) = movie.figure.legends
    texts = [t.get_text() for t in legend.get_texts()]
    handles = dict(zip(texts, legend.legend_handles, strict=True))
    for style in styles:
        assert to_hex(handles[style.label].get_color()) == style.color.lower()
        assert handles[style.label].get_linestyle() == style.linestyle
    collision = LINK_STYLE[LinkState.COLLIDING].color.lower()
    assert to_hex(handles["collision"].get_markeredgecolor()) == collision  # the ring
    for k in range(len(movie.times)):
        movie.update(k)
        for ax, (key, traj) in zip(movie.figure.axes, scene.items(), strict=False):
            at = int(np.searchsorted(traj.time.values, movie.times[k], side="right")) - 1
            links = link_states(traj.position.values[at], PARAMS.r_com, PARAMS.r_coll)
            drawn = {c.get_gid(): c for c in ax.collections}
            for state, style in LINK_STYLE.items():
                c = drawn[f"links|{state.name}"]
                assert np.count_nonzero(links.state == state) > 0, (key, k, state)
                np.testing.assert_allclose(
                    c.get_segments(), links.segments[links.state == state] / 1e3
                )
                assert [to_hex(x) for x in c.get_edgecolor()] == [style.color.lower()]
                assert c.get_linestyle() == [_dash(style.linestyle, c.get_linewidth()[0])]
            assert [to_hex(x) for x in drawn["rings"].get_edgecolor()] == [collision]


def _dash(linestyle, width):
    """The (offset, dashes) a LineCollection stores for ``linestyle`` at ``width``."""
    probe = LineCollection([], linestyles=linestyle, linewidths=width)
    return probe.get_linestyle()[0]


def test_a_gif_keeps_each_link_colour_exactly_in_every_frame(tmp_path):
    # Pillow's own palette per frame merged the rare colours of a busy frame: there the
    # collision's pixels (links, rings, its legend entry) took another colour
    scene = _busy_scene()
    frames, dpi = 4, 60
    (gif_path,) = animate_missions(scene, FIELD, tmp_path / "busy.gif", frames=frames,
                                   resolution=40, dpi=dpi)[:1]  # fmt: skip
    movie = MissionFrames(scene, FIELD, frames=frames, resolution=40)
    width, height = (int(v * dpi) for v in movie.figure.get_size_inches())
    with Image.open(gif_path) as gif:
        for k in range(frames):
            movie.update(k)
            buf = io.BytesIO()
            movie.figure.savefig(buf, format="rgba", dpi=dpi)
            raw = np.frombuffer(buf.getvalue(), np.uint8).reshape(height, width, 4)[..., :3]
            gif.seek(k)
            shown = np.asarray(gif.convert("RGB"))
            for style in LINK_STYLE.values():
                colour = np.round(255 * np.array(to_rgb(style.color))).astype(np.uint8)
                drawn = (raw == colour).all(axis=2)
                assert drawn.sum() > 0, (k, style.label)
                assert (shown[drawn] == colour).all(), (k, style.label)


def test_nearest_palette_index_maps_palette_colours_to_themselves():
    palette = np.array([[0, 114, 178], [0, 113, 178], [255, 255, 255], [10, 10, 10]], np.uint8)
    rgb = np.array([[[0, 114, 178], [0, 113, 178], [250, 250, 250], [0, 0, 0], [0, 114, 177]]],
                   np.uint8)  # fmt: skip
    np.testing.assert_array_equal(nearest_palette_index(rgb, palette), [[0, 1, 2, 3, 0]])
