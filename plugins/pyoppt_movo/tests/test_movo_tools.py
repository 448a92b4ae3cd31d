"""The MOVO analysis tools under tools/, on records written here."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

from pyoppt_movo.scene import OX, OY

ROOT = Path(__file__).resolve().parents[3]


def _tool(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _state(x: float, y: float) -> list[float]:
    s = [0.0] * 21
    s[OX], s[OY] = x, y
    return s


def test_late_walls_are_told_apart_by_what_came_before(tmp_path):
    tool = _tool("movo_late_walls")
    centre, edgeward = (0.90, -0.10), (0.90, -0.02)  # columns 2 and 3; column 4 is the edge
    episodes = {
        0: [("wall_down", centre, centre)],  # at step 0: not late
        1: [("arm_+-----", centre, centre), ("close", edgeward, edgeward),  # the CLOSE pushed
            ("wall_down", edgeward, edgeward)],
        2: [("arm_+-----", centre, centre), ("open", centre, edgeward),  # belief off, edgeward
            ("wall_down", centre, edgeward)],
        3: [("arm_+-----", centre, centre), ("wall_down", centre, centre), ("close", centre,
                                                                           centre)],
        4: [("arm_+-----", centre, centre), ("close", centre, centre)],  # no wall at all
    }
    with open(tmp_path / "steps.jsonl", "w") as f:
        for ep, steps in episodes.items():
            for i, (action, obj, belief) in enumerate(steps):
                f.write(json.dumps({"episode": ep, "step": i, "action": action,
                                    "state": _state(*obj),
                                    "particles": [_state(*belief)] * 3}) + "\n")
    found = {r["episode"]: r for r in tool.late_walls(tmp_path)}
    assert sorted(found) == [1, 2, 3]
    assert found[1]["why"] == "pushed towards the edge" and found[1]["first_close"] == 1
    assert abs(found[1]["moved_m"] - 0.08) < 1e-9
    assert found[2]["why"] == "believed nearer the edge" and found[2]["first_close"] is None
    assert found[3]["why"].startswith("neither") and found[3]["wall_step"] == 1
