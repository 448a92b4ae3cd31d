"""The MOVO analysis tools under tools/, on records written here."""

from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path

import pytest

from pyoppt.running.recording import read_jsonl
from pyoppt_movo.scene import CLOSE, OX, OY, WALL, WALL_DOWN

ROOT = Path(__file__).resolve().parents[3]


def _tool(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _state(x: float, y: float, wall: int = 0) -> list[float]:
    s = [0.0] * 21
    s[OX], s[OY], s[WALL] = x, y, wall
    return s


def _old_sweep(root: Path) -> Path:
    """A sweep of one combination recorded before episode records had the claim-3 fields:
    episode 0 pushes the object into column 3 with a CLOSE and then lowers the wall; the
    belief of episode 1 is a column nearer the edge than the object when its wall comes down."""
    centre, edgeward = (0.90, -0.10), (0.90, -0.02)  # columns 2 and 3; column 4 is the edge
    folder = root / "runs" / "0000"
    folder.mkdir(parents=True)
    key = "planning.initial_belief.options.object_xy"
    (root / "sweep.json").write_text(json.dumps({
        "spec": {"grid": [[key, ["[0.9, -0.1]"]]]},
        "combinations": [{"id": "0000", "values": {key: "[0.9, -0.1]"}, "seed": 1,
                          "folder": "runs/0000"}]}))
    (folder / "status.json").write_text(json.dumps({"id": "0000", "state": "done"}))
    episodes = {0: [(0, centre, centre, centre), (CLOSE, centre, edgeward, centre),
                    (WALL_DOWN, edgeward, edgeward, edgeward)],
                1: [(0, centre, centre, centre), (WALL_DOWN, centre, centre, edgeward)]}
    with open(folder / "steps.jsonl", "w") as f, open(folder / "episodes.jsonl", "w") as e:
        for ep, steps in episodes.items():
            wall = 0
            for i, (action, before, after, belief) in enumerate(steps):
                state = _state(*before, wall)
                wall = 1 if action == WALL_DOWN else wall
                # older records: no belief_mean, only the saved particles
                f.write(json.dumps({"run": "r", "episode": ep, "step": i, "action_index": action,
                                    "state": state, "next_state": _state(*after, wall),
                                    "particles": [_state(*belief)] * 3}) + "\n")
            e.write(json.dumps({"run": "r", "episode": ep, "steps": len(steps),
                                "wall_down_step": len(steps) - 1}) + "\n")
    return root


def test_wall_context_is_added_to_old_records_and_results_csv(tmp_path):
    tool = _tool("movo_wall_context")
    sweep = _old_sweep(tmp_path / "sweep")
    assert tool.write(sweep) == (1, 2)
    eps = {e["episode"]: e for e in read_jsonl(sweep / "runs" / "0000" / "episodes.jsonl")}
    assert (eps[0]["push_step"], eps[0]["push_column"], eps[0]["wall_after_push"]) == (1, 3, True)
    assert (eps[0]["object_column_at_wall"], eps[0]["belief_column_at_wall"]) == (3, 3)
    assert (eps[1]["object_column_at_wall"], eps[1]["belief_column_at_wall"]) == (2, 3)
    assert eps[1]["push_step"] is None and eps[0]["wall_down_step"] == 2  # the rest kept
    with open(sweep / "results.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["episode"], r["push_column"], r["wall_after_push"]) for r in rows] == [
        ("0", "3", "True"), ("1", "", "")]
    assert tool.write(sweep) == (1, 0)  # a second pass finds them and agrees


def test_wall_context_refuses_a_record_that_disagrees(tmp_path, capsys):
    tool = _tool("movo_wall_context")
    sweep = _old_sweep(tmp_path / "sweep")
    path = sweep / "runs" / "0000" / "episodes.jsonl"
    lines = path.read_text().splitlines()
    path.write_text("\n".join([json.dumps({**json.loads(lines[0]), "push_column": 4}),
                               lines[1]]) + "\n")
    before = path.read_text()
    with pytest.raises(SystemExit, match="push_column is 4 in episodes.jsonl but 3"):
        tool.write(sweep)
    assert path.read_text() == before and not (sweep / "results.csv").exists()
    # after a change of definition, --replace keeps the recomputed fields
    assert tool.write(sweep, replace=True) == (1, 2)
    assert read_jsonl(path)[0]["push_column"] == 3


def test_wall_context_checks_what_an_archive_keeps_steps_for(tmp_path):
    tool = _tool("movo_wall_context")
    sweep = _old_sweep(tmp_path / "sweep")
    tool.write(sweep)
    folder = sweep / "runs" / "0000"
    steps = [line for line in (folder / "steps.jsonl").read_text().splitlines()
             if json.loads(line)["episode"] == 1]
    (folder / "steps.jsonl").write_text("\n".join(steps) + "\n")  # as archive_sweep --steps 0000:1
    records, gained, checked = tool.amended(folder)
    assert (len(records), gained, checked) == (2, 0, 1)
    lines = (folder / "episodes.jsonl").read_text().splitlines()
    bare = {k: v for k, v in json.loads(lines[0]).items() if k not in tool.FIELDS}
    (folder / "episodes.jsonl").write_text(json.dumps(bare) + "\n" + lines[1] + "\n")
    with pytest.raises(SystemExit, match="neither the fields nor step records"):
        tool.amended(folder)
