"""compiled.actions_to_window, the exact count of arm actions to the grasp window that the
heuristic's reach_offset is measured against, and plugins/movo/tools/movo_reach_counts.py."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
from movo_helpers import load_tool
from test_reach import HI6, LO6, clip, compiled_reach, near_states, win_array

from pyoppt_movo import compiled

ROOT = Path(__file__).resolve().parents[3]
PROBLEM = ROOT / "problems" / "movo_2arm.toml"
tool = load_tool("movo_reach_counts")
WIN, LO, HI = win_array(), np.array(LO6), np.array(HI6)


def exact(s, k_max: int) -> int:
    return int(compiled.actions_to_window(np.array(s[6:12], float), s[0], s[1], WIN, LO, HI, k_max))


def moved(s, action: int, delta=0.05) -> tuple:
    d = [delta if (action >> j) & 1 else -delta for j in range(6)]
    return s[:6] + clip([a + b for a, b in zip(s[6:12], d)]) + s[12:]


def away_from_limits(s, slack=0.25) -> bool:
    # clipping once (the kernel) and once a step (a walk) agree away from the joint limits
    return all(lo + slack < v < hi - slack for v, lo, hi in zip(s[6:12], LO6, HI6))


def test_up_to_two_it_is_the_reach_count():
    for s in near_states(150, seed=21):
        assert min(exact(s, 4), 3) == compiled_reach(s, exact=True)


def test_one_action_less_from_the_best_next_state():
    # the count is a shortest path: from a state k actions away, some action leads to a state
    # k - 1 away, and none to one nearer
    checked = {3: 0, 4: 0}
    for s in near_states(400, seed=22):
        if not away_from_limits(s):
            continue
        k = exact(s, 4)
        if k not in checked or checked[k] >= 4:
            continue
        assert min(exact(moved(s, a), 4) for a in range(64)) == k - 1
        checked[k] += 1
    assert checked == {3: 4, 4: 4}


def test_none_within_k_max_is_k_max_plus_one():
    far = near_states(1, seed=23)[0]
    far = (far[0] + 0.5,) + far[1:]  # half a metre beyond the hand
    assert exact(far, 3) == 4


def test_the_heuristic_count_and_its_error():
    assert tool.heuristic_count(2.5, 2, 2.0) == 2.0
    assert tool.heuristic_count(0.5, 3, 2.0) == 3.0  # the count is at least 3
    assert tool.heuristic_count(2.5, 3, 2.0) == 4.5
    rows = [(2.0, 4), (3.0, 5), (1.0, 2), (4.0, 7)]  # the 2 is left out; 7 is "> k_max 6"
    # offset 0: |3 - 4|, |3 - 5|, and 7 - 4 for the last, whose count is 7 at the least;
    # offset 2: 0, 0, and 7 - 6
    assert tool.errors(rows, 6, [0.0, 2.0]) == {0.0: 2.0, 2.0: 1.0 / 3.0}
    assert tool.errors([(8.0, 7)], 6, [0.0]) == {0.0: 0.0}  # 8 steps: no shortfall of 7
    lines = tool.table(rows, 6)
    assert lines[1].split()[:2] == ["1-2", "1"] and lines[-1].split()[-1] == "1"


def test_a_recorded_run_is_read_with_open_hands_only(tmp_path, capsys):
    shutil.copy(PROBLEM, tmp_path / "problem.toml")
    states = [s for s in near_states(40, seed=24) if 3 <= exact(s, 4) <= 4][:2]
    closed = list(states[0])
    closed[19] = 1.0
    recs = [*states, tuple(closed)]
    lines = [
        json.dumps({"episode": 0, "step": i, "action": "open", "state": list(s)})
        for i, s in enumerate(recs)
    ]
    (tmp_path / "steps.jsonl").write_text("\n".join(lines) + "\n")
    got = tool.counts(tmp_path, 50.0, 4, [])
    assert [n for _, n in got] == [exact(s, 4) for s in states]
    tool.main([str(tmp_path), "--k-max", "4", "--max-length", "50", "--offsets", "0,2"])
    out = capsys.readouterr().out
    assert out.startswith("2 states with the hand open")
    assert "reach_offset 2: mean |heuristic count - exact|" in out
