"""``pyoppt playback`` on a problem without a plugin view (Tag): frames from the records alone,
the generic view, the ``pyoppt_playback_view`` hook, and the user mistakes (exit status 2)."""

from __future__ import annotations

import shutil
import types
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pyoppt import hookimpl
from pyoppt.cli import main
from pyoppt.contracts.registry import PluginManager, default_manager
from pyoppt.lab.playback import (
    GenericView,
    PlaybackError,
    PlaybackView,
    frame_text,
    open_playback,
    top_actions,
)
from pyoppt.running.recording import read_jsonl

ROOT = Path(__file__).resolve().parents[1]
TAG = str(ROOT / "problems" / "tag.toml")
SMALL = ["--size", "240x180", "--quiet"]
BUDGET = ["--set", "problem.steps=3", "--set", "solver.options.episodes=100", "--quiet"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("playback") / "tag"
    assert (
        main(
            [
                "run",
                TAG,
                "--runs",
                "2",
                "--out",
                str(out),
                *BUDGET,
                "--set",
                "output.save_particles=true",
                "--set",
                "output.max_saved_particles=40",
            ]
        )
        == 0
    )
    return out


@pytest.fixture(scope="module")
def world_run_dir(run_dir, tmp_path_factory) -> Path:
    """The same records, with a [world] added to the resolved problem: a generic scene."""
    out = tmp_path_factory.mktemp("playback") / "tag_world"
    shutil.copytree(run_dir, out)
    with open(out / "problem.toml", "a", encoding="utf-8") as f:
        f.write(
            "\n[world.bodies.box]\nbox = [0.2, 0.2, 0.2]\nposition = [0.9, -0.1, 0.8]\n"
            "color = [0.1, 0.3, 0.9, 1.0]\n"
        )
    return out


def steps_of(run_dir: Path, episode: int) -> list[dict]:
    return [s for s in read_jsonl(run_dir / "steps.jsonl") if s["episode"] == episode]


def texts(fig) -> tuple[str, str]:
    top = [t for t in fig.texts if t.get_gid() == "top_actions"]
    assert len(top) == 1
    return fig.get_suptitle(), top[0].get_text()


def axes(fig, gid: str):
    (ax,) = [a for a in fig.axes if a.get_gid() == gid]
    return ax


def test_one_png_per_recorded_step(run_dir, tmp_path):
    steps = steps_of(run_dir, 1)
    assert (
        main(
            ["playback", str(run_dir), "--episode", "1", "--png-dir", str(tmp_path / "png"), *SMALL]
        )
        == 0
    )
    pngs = sorted((tmp_path / "png").glob("*.png"))
    assert [p.name for p in pngs] == [f"step_{s['step']:03d}.png" for s in steps]
    sizes = {Image.open(p).size for p in pngs}
    assert len(sizes) == 1
    ((w, h),) = sizes
    assert w > 240 + 180 and h > 180


def test_one_gif_frame_per_recorded_step(run_dir, tmp_path):
    gif = tmp_path / "ep0.gif"
    assert main(["playback", str(run_dir), "--episode", "0", "--gif", str(gif), *SMALL]) == 0
    with Image.open(gif) as im:
        assert im.n_frames == len(steps_of(run_dir, 0))


def test_titles_and_top_actions_come_from_the_records(run_dir):
    pb = open_playback(run_dir, 0, size=(240, 180), top=3)
    steps = steps_of(run_dir, 0)
    assert len(pb) == len(steps)
    for i, rec in enumerate(steps):
        title, line = texts(pb.figure(i))
        line = " ".join(line.split())  # the line may be wrapped between entries
        assert f"step {rec['step']}" in title
        assert rec["action"] in title and pb.action_name(rec) == rec["action"]
        assert f"reward {rec['reward']:g}" in title
        ranked = rec["solver"]["action_values"][:3]
        assert top_actions(rec, 3) == ranked
        pos = [
            line.index(f"{k + 1}. {a['action']} {float(a['value']):.4g} ({a['visits']})")
            for k, a in enumerate(ranked)
        ]
        assert pos == sorted(pos)
        assert f"{len(ranked) + 1}. " not in line
        expected_title, expected_line = frame_text(rec, rec["action"], 3)
        assert title == expected_title and line == " ".join(expected_line.split())


def test_generic_view_without_a_world(run_dir):
    pb = open_playback(run_dir, 1, size=(240, 180))
    assert pb.world is None and isinstance(pb.view, GenericView)
    assert isinstance(pb.view, PlaybackView)
    rec = steps_of(run_dir, 1)[0]
    fig = pb.figure(0)
    scene = axes(fig, "scene")
    assert not scene.images and any("no [world]" in t.get_text() for t in scene.texts)
    (scatter,) = [c for c in axes(fig, "belief").collections if c.get_gid() == "particles"]
    particles = np.array(rec["particles"], float)
    expected = np.unique(particles[:, :2], axis=0)
    assert np.array_equal(np.asarray(scatter.get_offsets()), expected)
    assert f"{len(particles)} particles" in axes(fig, "belief").get_title()


def test_generic_view_renders_the_world_as_loaded(world_run_dir):
    pb = open_playback(world_run_dir, 0, size=(240, 180))
    assert pb.world is not None and isinstance(pb.view, GenericView)
    (img,) = axes(pb.figure(0), "scene").images
    rgb = np.asarray(img.get_array())
    assert rgb.shape == (180, 240, 3)
    blue = (rgb[..., 2] > 120) & (rgb[..., 0] < 80)
    assert blue.sum() > 50  # the box is in the picture


class RecordingView:
    def __init__(self):
        self.scenes, self.beliefs = [], []

    def scene(self, world, state):
        self.scenes.append(list(state))

    def draw_belief(self, ax, particles, state, record):
        self.beliefs.append((np.array(particles), list(state), record["step"]))
        ax.plot([0, 1], [0, 1], gid="from_the_plugin")


def test_a_plugin_view_from_the_hook(world_run_dir):
    view = RecordingView()
    seen = []

    @hookimpl
    def pyoppt_playback_view(problem):
        seen.append(problem.problem.name)
        return view

    @hookimpl
    def not_mine(problem):
        seen.append("asked")
        return None

    pm = PluginManager(load_entry_points=False)
    for name, impl in (("fake_view", pyoppt_playback_view), ("other_view", not_mine)):
        module = types.ModuleType(name)  # "other_view" is asked first and says None
        module.pyoppt_playback_view = impl
        pm.register_module(module)
    pb = open_playback(
        world_run_dir, 0, size=(120, 90), hook=pm.hook, registry=default_manager().registry
    )
    assert pb.view is view and seen == ["asked", "tag"]
    steps = steps_of(world_run_dir, 0)
    figs = [pb.figure(i) for i in range(len(pb))]
    assert view.scenes == [s["state"] for s in steps]
    for (particles, state, step), rec in zip(view.beliefs, steps):
        assert np.array_equal(particles, np.array(rec["particles"], float))
        assert state == rec["state"] and step == rec["step"]
    assert any(line.get_gid() == "from_the_plugin" for line in axes(figs[0], "belief").lines)


# User mistakes ---------------------------------------------------------------------------------
def test_no_such_folder(tmp_path, capsys):
    assert main(["playback", str(tmp_path / "nope"), "--gif", str(tmp_path / "a.gif")]) == 2
    err = capsys.readouterr().err
    assert "no such run folder" in err and "Traceback" not in err


def test_not_a_run_folder(tmp_path, capsys):
    assert main(["playback", str(tmp_path), "--gif", str(tmp_path / "a.gif")]) == 2
    assert "is not a run folder: it has no steps.jsonl" in capsys.readouterr().err


def test_episode_not_recorded(run_dir, tmp_path, capsys):
    assert (
        main(["playback", str(run_dir), "--episode", "7", "--png-dir", str(tmp_path / "png")]) == 2
    )
    err = capsys.readouterr().err
    assert "episode 7 is not in the records" in err and "recorded episodes: 0, 1" in err
    assert not (tmp_path / "png").exists()


def test_records_without_particles(tmp_path, capsys):
    out = tmp_path / "run"
    assert (
        main(["run", TAG, "--runs", "1", "--out", str(out), *BUDGET, "--set", "problem.steps=1"])
        == 0
    )
    capsys.readouterr()
    assert main(["playback", str(out), "--gif", str(tmp_path / "a.gif")]) == 2
    err = capsys.readouterr().err
    assert "no belief particles" in err and "output.save_particles = true" in err
    with pytest.raises(PlaybackError, match="save_particles"):
        open_playback(out)


@pytest.mark.parametrize(
    "outputs, message",
    [
        ([], "one of the arguments --gif --png-dir is required"),
        (["--gif", "a.gif", "--png-dir", "b"], "not allowed with argument"),
    ],
)
def test_gif_or_png_dir_exactly_one(run_dir, capsys, outputs, message):
    with pytest.raises(SystemExit) as exc:
        main(["playback", str(run_dir), *outputs])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
