"""``pyoppt playback`` of a real (tiny) MOVO run: frames, the posed scene, the top-view belief."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as pb
import pytest
from PIL import Image

from pyoppt.cli import main
from pyoppt.lab.playback import PlaybackView, open_playback
from pyoppt.problem.config import load_problem
from pyoppt.running.recording import read_jsonl
from pyoppt_movo.playback import WALL_Y, MovoView, pyoppt_playback_view
from pyoppt_movo.robot.kinematics import EE, arm
from pyoppt_movo.scene import HOME, OX, OY, QL, QR, WALL, WALL_CONFIG

ROOT = Path(__file__).resolve().parents[3]
MOVO = ROOT / "problems" / "movo_2arm.toml"
W, H = 240, 180


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("movo_playback") / "run"
    assert (
        main(
            [
                "run",
                str(MOVO),
                "--out",
                str(out),
                "--quiet",
                "--set",
                "problem.steps=3",
                "--set",
                "solver.options.episodes=30",
                "--set",
                "problem.runs=1",
            ]
        )
        == 0
    )
    return out


@pytest.fixture(scope="module")
def playback(run_dir):
    return open_playback(run_dir, 0, size=(W, H))


def steps(run_dir: Path) -> list[dict]:
    return read_jsonl(run_dir / "steps.jsonl")


def axes(fig, gid: str):
    (ax,) = [a for a in fig.axes if a.get_gid() == gid]
    return ax


def test_png_dir_and_gif_hold_one_frame_per_step(run_dir, tmp_path):
    n = len(steps(run_dir))
    assert n >= 1
    assert (
        main(
            [
                "playback",
                str(run_dir),
                "--episode",
                "0",
                "--png-dir",
                str(tmp_path / "png"),
                "--size",
                f"{W}x{H}",
                "--quiet",
            ]
        )
        == 0
    )
    assert len(list((tmp_path / "png").glob("step_*.png"))) == n
    assert (
        main(
            [
                "playback",
                str(run_dir),
                "--episode",
                "0",
                "--gif",
                str(tmp_path / "e.gif"),
                "--size",
                f"{W}x{H}",
                "--quiet",
            ]
        )
        == 0
    )
    with Image.open(tmp_path / "e.gif") as im:
        assert im.n_frames == n


def test_the_hook_answers_for_movo_wall_only():
    view = pyoppt_playback_view(problem=load_problem(MOVO))
    assert isinstance(view, MovoView) and isinstance(view, PlaybackView)
    assert pyoppt_playback_view(problem=load_problem(ROOT / "problems" / "tag.toml")) is None


def test_titles_and_top_actions_come_from_the_records(run_dir, playback):
    assert isinstance(playback.view, MovoView)
    for i, rec in enumerate(steps(run_dir)):
        fig = playback.figure(i)
        title = fig.get_suptitle()
        assert rec["action"] in title and f"reward {rec['reward']:g}" in title
        (top,) = [t for t in fig.texts if t.get_gid() == "top_actions"]
        line = " ".join(top.get_text().split())
        for k, a in enumerate(rec["solver"]["action_values"][:5]):
            assert f"{k + 1}. {a['action']} {float(a['value']):.4g} ({a['visits']})" in line


def test_belief_scatter_holds_exactly_the_saved_particles(run_dir, playback):
    for i, rec in enumerate(steps(run_dir)):
        bel = axes(playback.figure(i), "belief")
        (scatter,) = [c for c in bel.collections if c.get_gid() == "particles"]
        particles = np.array(rec["particles"], float)
        # Top view: horizontal y (increasing to the left), vertical x.
        assert np.array_equal(np.asarray(scatter.get_offsets()), particles[:, [OY, OX]])
        assert bel.xaxis_inverted() and not bel.yaxis_inverted()
        (obj,) = [c for c in bel.collections if c.get_gid() == "object"]
        assert np.allclose(obj.get_offsets(), [[rec["state"][OY], rec["state"][OX]]])
        (grasp,) = [c for c in bel.collections if c.get_gid() == "grasp_point"]
        ee = arm("right").fk6(rec["state"][QR])[0][EE]
        assert np.allclose(grasp.get_offsets(), [[ee[1], ee[0]]])


def test_wall_line_is_solid_when_down_and_dashed_when_up(playback, run_dir):
    from matplotlib.figure import Figure

    rec = steps(run_dir)[0]
    styles = {}
    for wall in (0, 1):
        s = list(rec["state"])
        s[WALL] = float(wall)
        ax = Figure().add_subplot()
        playback.view.draw_belief(ax, np.array(rec["particles"]), s, rec)
        (line,) = [ln for ln in ax.lines if ln.get_gid() == "wall"]
        assert set(line.get_xdata()) == {WALL_Y}
        styles[wall] = line.get_linestyle()
    assert styles == {0: "--", 1: "-"}


def project(points, camera: dict) -> np.ndarray:
    """Pixel (column, row) of world points in a World.render picture of W x H."""
    view = np.array(
        pb.computeViewMatrixFromYawPitchRoll(
            list(camera["target"]), camera["distance"], camera["yaw"], camera["pitch"], 0, 2
        )
    )
    proj = np.array(pb.computeProjectionMatrixFOV(50, W / H, 0.05, 10.0))
    m = proj.reshape(4, 4).T @ view.reshape(4, 4).T
    out = []
    for p in points:
        q = m @ np.array([*p, 1.0])
        q = q[:3] / q[3]
        out.append(((q[0] + 1) / 2 * W, (1 - q[1]) / 2 * H))
    return np.array(out)


def test_scene_shows_the_wall_down_or_up(playback, run_dir):
    rec = steps(run_dir)[0]
    up, down = list(rec["state"]), list(rec["state"])
    up[QL], up[WALL] = HOME, 0.0
    down[QL], down[WALL] = WALL_CONFIG, 1.0
    img_up = playback.scene_image(up).astype(int)
    img_down = playback.scene_image(down).astype(int)
    assert img_up.shape == (H, W, 3)
    # Where the lowered left arm lies (forearm to hand, projected into the picture).
    frames, _ = arm("left").fk6(WALL_CONFIG)
    px = project(frames[4:], playback.camera)
    (c0, r0), (c1, r1) = px.min(0) - 4, px.max(0) + 4
    assert 0 <= c0 < c1 <= W and 0 <= r0 < r1 <= H
    diff = np.abs(img_up - img_down).sum(-1)
    region = diff[int(r0) : int(r1), int(c0) : int(c1)]
    assert (region > 60).mean() > 0.3
    outside = (diff.sum() - region.sum()) / (diff.size - region.size)
    assert region.mean() > 5 * max(1.0, outside)


def test_rendering_leaves_the_shared_world_as_it_was(playback, run_dir):
    world = playback.world

    def pose():
        base = world.pb.getBasePositionAndOrientation(
            world.body("object"), physicsClientId=world.client
        )
        return np.concatenate(
            [
                world.link_pose("robot", "left_ee_link")[0],
                world.link_pose("robot", "right_ee_link")[0],
                base[0],
            ]
        )

    before = pose()
    s = list(steps(run_dir)[0]["state"])
    s[QL], s[WALL], s[OX] = WALL_CONFIG, 1.0, 1.0
    playback.scene_image(s)
    assert np.allclose(pose(), before)
