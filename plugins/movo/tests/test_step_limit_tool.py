"""plugins/movo/tools/movo_step_limit.py: its counts against what the records say, on a small
real MOVO run and on a hand-written folder whose every count is known."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from movo_helpers import components, in_front, load_tool, reach, state

from pyoppt.cli import main as pyoppt_main

ROOT = Path(__file__).resolve().parents[3]
BALL = ROOT / "problems" / "movo_2arm_ball.toml"
tool = load_tool("movo_step_limit")

#: The right arm reaching a level grasp point 10 cm over the table, and a ball just in front of
#: it, so that an 8-step episode can grasp (from the problem's own start it cannot).
Q = reach(np.array([0.86, -0.14, 0.84]))
LIMIT = 8


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("movo") / "run"
    belief = "planning.initial_belief.options"
    sets = [
        "solver.options.episodes=60",
        f"problem.steps={LIMIT}",
        "solver.options.min_particles=100",
        f"{belief}.right_start=[{', '.join(f'{v:.4f}' for v in Q)}]",
        f"{belief}.object_xy=[{', '.join(f'{v:.4f}' for v in in_front(Q, along=0.012))}]",
        f"{belief}.object_error=0.01",
        f"{belief}.joint_error=0.005",
    ]
    args = ["run", str(BALL), "--runs", "6", "--seed", "1", "--out", str(out), "--quiet"]
    assert pyoppt_main(args + [a for s in sets for a in ("--set", s)]) == 0
    return out


def _lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_the_summary_of_a_real_run_agrees_with_its_records(run, capsys):
    episodes = _lines(run / "episodes.jsonl")
    steps = _lines(run / "steps.jsonl")
    by_episode = {
        e["episode"]: [s for s in steps if s["episode"] == e["episode"]] for e in episodes
    }
    inside = components()["observation"].in_window_batch(np.array([s["state"] for s in steps]))
    closes = [s["action"] == "close" for s in steps]
    waits = [s["action"] == "open" and s["state"][19] == 0 for s in steps]
    first_close = [
        next((s["step"] for s in by_episode[e["episode"]] if s["action"] == "close"), -1)
        for e in episodes
    ]
    grasps = [e for e in episodes if e["success"]]
    for e in grasps:  # a grasp ends its episode with a CLOSE on the object in the window
        last = by_episode[e["episode"]][-1]
        assert last["action"] == "close" and last["terminal"] and last["next_state"][20] == 1
        assert len(by_episode[e["episode"]]) == e["steps"]

    assert tool.main([str(run)]) is None  # the limit from the folder's problem.toml
    got = json.loads(capsys.readouterr().out)
    assert got["episodes"] == len(episodes) == 6
    assert got["grasped"] == len(grasps)
    assert got["steps_at_grasp"] == sorted(e["steps"] for e in grasps)
    assert got[f"grasped_in_steps_{LIMIT - 2}_{LIMIT}"] == sum(e["steps"] >= 6 for e in grasps)
    assert got["first_close"] == sorted(first_close)
    assert got["first_close_at_last_step"] == first_close.count(LIMIT - 1)
    ran_out = [len(s) == LIMIT and not s[-1]["terminal"] for s in by_episode.values()]
    assert got["ran_out"] == sum(ran_out)
    assert got["closes"] == sum(closes)
    assert got["closes_with_the_object_outside_the_window"] == sum(
        c and not i for c, i in zip(closes, inside)
    )
    assert got["waits"] == sum(waits)
    assert got["waits_with_the_object_in_the_window"] == sum(w and i for w, i in zip(waits, inside))
    returns = [sum(s["discounted_reward"] for s in by_episode[e["episode"]]) for e in episodes]
    assert got["mean_discounted_return"] == pytest.approx(np.mean(returns), abs=0.051)
    # the run is one the counts mean something on: grasps, failed CLOSEs, a CLOSE beside the
    # ball, episodes that ran out (seed 1 gives all of these; the budget fixes the records)
    assert 0 < len(grasps) < got["closes"]
    assert got["closes_with_the_object_outside_the_window"] > 0
    assert 0 < got["ran_out"] < len(episodes)
    # every grasp's CLOSE had the ball in the window
    assert got["closes_with_the_object_outside_the_window"] <= got["closes"] - len(grasps)


IN = state(object_xy=in_front(Q, along=0.012), q=Q)
OUT = state(object_xy=in_front(Q, along=0.10), q=Q)
CLOSED = state(object_xy=in_front(Q, along=0.10), q=Q, gripper=1)
ARM, OPEN, CLOSE = 0, 64, 65


def _step(episode: int, step: int, action: int, s: tuple) -> dict:
    return {"run": "hand-s1", "episode": episode, "step": step, "action_index": action, "state": s}


def _episode(episode: int, steps: int, success: bool, terminated: bool, **more) -> dict:
    return {
        "run": "hand-s1",
        "episode": episode,
        "steps": steps,
        "success": success,
        "terminated": terminated,
        **more,
    }


@pytest.fixture
def by_hand(tmp_path) -> Path:
    """Three episodes of a 6-step limit: one that runs out after two waits beside the ball, a
    CLOSE beside it and a wait in the window; one that grasps at the last step; one that pushes
    the ball out of bounds at the last step (terminal, no grasp: it did not run out)."""
    folder = tmp_path / "hand"
    folder.mkdir()
    (folder / "problem.toml").write_text("[problem]\nname = 'hand'\nsteps = 6\n")
    episodes = [
        _episode(0, 6, False, False, first_close_step=2, discounted_return=-100.0),
        _episode(1, 6, True, True, first_close_step=5, discounted_return=1500.0),
        _episode(2, 6, False, True, first_close_step=None, discounted_return=-300.0),
    ]
    episodes[2]["out_of_bounds"] = True
    steps = [
        _step(0, 0, OPEN, OUT),  # wait, outside
        _step(0, 1, OPEN, OUT),  # wait, outside: two in a row
        _step(0, 2, CLOSE, OUT),  # a CLOSE beside the ball
        _step(0, 3, OPEN, CLOSED),  # reopens: no wait
        _step(0, 4, OPEN, IN),  # wait in the window
        _step(0, 5, ARM, IN),
        _step(1, 0, ARM, OUT),
        _step(1, 1, OPEN, OUT),  # one wait outside: no stall
        _step(1, 2, ARM, IN),
        _step(1, 3, OPEN, IN),  # wait in the window
        _step(1, 4, ARM, IN),
        _step(1, 5, CLOSE, IN),  # the grasp
    ] + [_step(2, i, ARM, OUT) for i in range(6)]
    text = "".join(json.dumps(s) + "\n" for s in steps)
    # a line a kill cut short, and a step line a change invalidated (no action): both left out
    text = text.replace("\n", "\n" + json.dumps({"episode": 2, "step": 0, "state": OUT}) + "\n", 1)
    (folder / "steps.jsonl").write_text(text + '{"run": "hand-s1", "episo')
    (folder / "episodes.jsonl").write_text("".join(json.dumps(e) + "\n" for e in episodes))
    return folder


def test_the_hand_written_states_lie_where_they_say():
    inside = components()["observation"].in_window_batch(np.array([IN, OUT, CLOSED]))
    assert inside.tolist() == [True, False, False]


def test_every_count_of_a_hand_written_folder(by_hand):
    got = tool.summary(by_hand, None, 2)
    assert got == {
        "run": str(by_hand),
        "episodes": 3,
        "grasped": 1,
        "steps_at_grasp": [6],
        "grasped_in_steps_4_6": 1,
        "first_close": [-1, 2, 5],
        "first_close_at_last_step": 1,
        "ran_out": 1,  # not the one that went out of bounds at the last step
        "out_of_bounds": 1,
        "closes": 2,
        "closes_with_the_object_outside_the_window": 1,
        "waits": 5,
        "waits_with_the_object_in_the_window": 2,
        "stalled_2_waits": 1,
        "mean_discounted_return": 366.7,
    }
    assert tool.summary(by_hand, None, 3)["stalled_3_waits"] == 0
    # --limit overrides the folder's limit
    longer = tool.summary(by_hand, 7, 2)
    assert longer["ran_out"] == 0 and longer["grasped_in_steps_5_7"] == 1
    assert longer["first_close_at_last_step"] == 0


def test_help_and_a_folder_without_records(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        tool.main(["--help"])
    assert exit_.value.code == 0
    assert "--limit" in capsys.readouterr().out
    for folder, says in [
        (tmp_path, "no episodes.jsonl"),
        (tmp_path / "missing", "no episodes.jsonl"),
    ]:
        with pytest.raises(SystemExit) as exit_:
            tool.main([str(folder)])
        message = exit_.value.code
        assert isinstance(message, str) and "\n" not in message and says in message
    (tmp_path / "episodes.jsonl").write_text("")
    (tmp_path / "steps.jsonl").write_text("")
    with pytest.raises(SystemExit, match="no finished episode"):
        tool.main([str(tmp_path)])
    (tmp_path / "episodes.jsonl").write_text(json.dumps({"episode": 0}) + "\n")
    with pytest.raises(SystemExit, match="give --limit"):
        tool.main([str(tmp_path)])
