"""plugins/movo/tools/movo_close_value.py: the value of closing against the heuristic's value of
a state in the grasp window, on states placed by hand."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
from movo_helpers import in_front, load_tool, reach, state

from pyoppt.problem.build import build_model
from pyoppt.problem.config import load_problem
from pyoppt_movo.scene import CLOSE

ROOT = Path(__file__).resolve().parents[3]
PROBLEM = ROOT / "problems" / "movo_2arm.toml"
tool = load_tool("movo_close_value")

#: a level hand 10 cm over the table, with the tube 1.2 cm beyond its grasp point (in the window)
Q = reach(np.array([0.86, -0.14, 0.84]))
IN = state(object_xy=in_front(Q, along=0.012), q=Q)
OUT = state(object_xy=in_front(Q, along=0.08), q=Q)


def model(*sets: str):
    return build_model(load_problem(PROBLEM, list(sets)), "planning")


def test_a_sure_grasp_is_worth_its_reward_and_step():
    m = model("model.grasp_probability=1.0")
    assert tool.lookahead(m, IN, CLOSE, 20) == 2000.0 - 50.0


def test_a_dearer_failed_attempt_brings_the_heuristic_down_to_closing():
    states = [IN, state(object_xy=in_front(Q, along=0.0, side=0.01), q=Q)]
    over, lead = {}, {}
    for k in (50.0, 350.0):
        m = model(
            "planning.heuristic.options.reach=true",
            f"planning.heuristic.options.failed_attempt_cost={k}",
            "planning.heuristic.options.reopen_cost=50.0",
        )
        o, w = tool.gaps(m, states, 100)
        over[k], lead[k] = np.mean(o), min(w)
    # the heuristic's value of the state falls, the value of closing hardly moves
    assert over[350.0] < over[50.0] - 50.0
    assert lead[350.0] > lead[50.0] + 50.0


def test_only_open_hands_with_the_object_in_the_window_are_taken(tmp_path):
    shutil.copy(PROBLEM, tmp_path / "problem.toml")
    closed = list(IN)
    closed[19] = 1.0
    recs = [OUT, IN, tuple(closed), IN]
    lines = [json.dumps({"episode": 0, "step": i, "state": list(s)}) for i, s in enumerate(recs)]
    (tmp_path / "steps.jsonl").write_text("\n".join(lines) + "\n")
    assert tool.window_states(tmp_path, 5) == [IN, IN]
    assert tool.window_states(tmp_path, 1) == [IN]
