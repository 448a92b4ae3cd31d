"""RockSample in a changing world: TAPIR's obstacle semantics, and ABT adapting to them."""

from __future__ import annotations

import json
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pyoppt.contracts.components import ChangeFlag
from pyoppt.problem.build import build_model
from pyoppt.problem.config import load_problem
from pyoppt.solvers.abt import ABT
from pyoppt.solvers.abt.history import values_from_histories
from pyoppt.solvers.abt.tree import child_nodes, count_nodes
from pyoppt_classic import rocksample as rs

ROOT = Path(__file__).resolve().parents[3]
PROBLEM = ROOT / "problems" / "rocksample_7_8_changes.toml"
NORTH, SOUTH, EAST, WEST, SAMPLE = 0, 1, 2, 3, 4


def change(add=(), remove=()) -> rs.RockSampleChange:
    return rs.RockSampleChange(add_obstacles=list(add), remove_obstacles=list(remove))


@pytest.fixture
def model():
    return build_model(load_problem(ROOT / "problems" / "rocksample_7_8.toml"), "planning")


def test_a_new_obstacle_blocks_moves_at_the_illegal_move_cost(model):
    tr, rw = model.transition, model.reward
    s = (3, 0, 0)  # x = column 3, y = row 0, next to TAPIR's (row 0, column 4)
    assert tr.step(s, EAST, random.Random(0))[0] == (4, 0, 0)
    assert EAST in tr.legal_actions(s)
    c = change(add=[(0, 4, 0, 4)])
    tr.apply_change(c)
    rw.apply_change(c)
    assert tr.step(s, EAST, random.Random(0))[0] == s  # blocked, as by a wall
    assert rw.reward(s, EAST, s, None) == -100.0
    assert EAST not in tr.legal_actions(s)
    batch = tr.step_batch(np.array([s]), np.array([EAST]), np.random.default_rng(0))[0]
    assert tuple(batch[0]) == s
    # removed again, the cell is free ground
    c = change(remove=[(0, 4, 0, 4)])
    tr.apply_change(c)
    rw.apply_change(c)
    assert tr.step(s, EAST, random.Random(0))[0] == (4, 0, 0)


def test_a_rock_an_obstacle_covered_is_gone_for_good(model):
    tr, rw = model.transition, model.reward
    x, y = tr.tables.rocks[0]
    state = (x, y, 1)  # on rock 0, which is good
    assert SAMPLE in tr.legal_actions(state)
    for c in (change(add=[(y, x, y, x)]), change(remove=[(y, x, y, x)])):
        tr.apply_change(c)
        rw.apply_change(c)
    assert SAMPLE not in tr.legal_actions(state)
    assert tr.step(state, SAMPLE, random.Random(0))[0] == state
    assert rw.reward(state, SAMPLE, state, None) == -100.0  # sampling empty ground


def test_change_flags_are_tapirs(model):
    states = np.array([(4, 0, 0), (3, 0, 0), (5, 1, 7), (6, 6, 0)])
    add = change(add=[(0, 4, 0, 4)])
    model.transition.apply_change(add)
    flags = model.transition.change_flags(add, states)
    assert flags.tolist() == [ChangeFlag.DELETED, 0, 0, 0]  # only inside the new obstacle
    remove = change(remove=[(0, 4, 0, 4)])
    model.transition.apply_change(remove)
    flags = model.transition.change_flags(remove, states)
    # inside and next to it (diagonals too), the moves are different now
    assert flags.tolist() == [ChangeFlag.TRANSITION] * 3 + [0]


def test_the_mdp_heuristic_is_solved_again_on_the_new_map(model):
    h = model.heuristic
    state = (0, 3, 0)
    before = h.value(state)
    wall = change(add=[(0, 1, 6, 1)])  # column 1 walled off: the exit is out of reach
    h.apply_change(wall)
    assert h.value(state) < before
    flags = h.change_flags(wall, np.array([state, (6, 3, 0)]))
    assert flags[0] & ChangeFlag.HEURISTIC and not flags[1] & ChangeFlag.HEURISTIC


def _histories_follow_the_model(solver: ABT) -> None:
    """Every step of every history is what the (deterministic) model does now, and no state
    of any history or of the belief lies in an obstacle."""
    model = solver.model
    obstacles = model.transition._obstacles
    for p in solver.root.particles:
        assert (p[0], p[1]) not in obstacles
    for start, steps, _value in solver.histories:
        state = start
        for _node, entry, r, _child, s2 in steps:
            nxt, _ = model.transition.step(state, entry[2], random.Random(0))
            assert (state[0], state[1]) not in obstacles
            assert r == model.reward_value(state, entry[2], nxt, None)
            if s2 is not None:
                assert s2 == nxt
                state = s2


@pytest.mark.parametrize("backup", ["mean", "max"])
def test_adapt_revises_the_histories_a_change_touches_and_keeps_the_rest(model, backup):
    solver = ABT(ABT.Options(episodes=3000, ucb_c=5.0, min_particles=500, backup=backup), model)
    solver.reset(np.random.default_rng(4))
    solver.plan(90)
    before = {id(h[1]): h for h in solver.histories}
    # an obstacle just east of the start (row 3, column 1) and one far away
    changes = [
        (c, change(add=[(3, 1, 3, 1), (0, 6, 0, 6)]))
        for c in (model.transition, model.reward, model.heuristic)
    ]
    stats = solver.model_changes(changes, 90)
    assert stats["histories_revised"] > 0 and stats["histories_deleted"] == 0
    assert stats["histories_untouched"] == 3000 - stats["histories_revised"]
    assert len(solver.histories) == 3000
    assert solver._tree_size == count_nodes(solver.root)  # kept without a walk
    untouched = sum(id(h[1]) in before for h in solver.histories)
    assert 0 < untouched < 3000  # some histories never went near the obstacles
    _histories_follow_the_model(solver)
    expected = values_from_histories(solver.root, solver.histories, model.discount, backup == "max")
    stack = [solver.root]
    while stack:
        node = stack.pop()
        for e in node.entries:
            assert e[1] > 0 and e[0] == pytest.approx(expected[id(e)], abs=1e-9)
            stack.extend(c for _k, c in child_nodes(e))
    # the root's legal actions follow the new map: east is blocked
    assert EAST not in solver.root.untried
    solver.plan(90)  # and the search goes on
    _histories_follow_the_model(solver)


def test_adapt_deletes_the_histories_and_particles_a_new_obstacle_swallows(model):
    solver = ABT(ABT.Options(episodes=500, ucb_c=5.0, min_particles=300), model)
    solver.reset(np.random.default_rng(0))
    solver.plan(90)
    start = solver.root.particles[0][:2]  # every particle shares the robot's cell
    cell = (start[1], start[0], start[1], start[0])
    changes = [(c, change(add=[cell])) for c in (model.transition, model.reward)]
    stats = solver.model_changes(changes, 90)
    assert stats["histories_deleted"] == 500 and stats["particles_deleted"] == 300
    assert solver._tree_size == count_nodes(solver.root) == 1
    assert stats["belief_event"].startswith("every particle deleted")


def test_rebuild_keeps_the_possible_particles_and_starts_a_fresh_tree(model):
    solver = ABT(
        ABT.Options(episodes=500, ucb_c=5.0, min_particles=300, on_change="rebuild"), model
    )
    solver.reset(np.random.default_rng(0))
    solver.plan(90)
    old_root = solver.root
    stats = solver.model_changes([(model.transition, change(add=[(0, 6, 0, 6)]))], 90)
    assert solver.root is not old_root and not solver.root.entries and not solver.histories
    assert len(solver.root.particles) == 300 and stats["particles_deleted"] == 0
    assert stats["histories_dropped"] == 500


def test_ignore_plans_with_the_old_model(model):
    solver = ABT(ABT.Options(episodes=200, ucb_c=5.0, min_particles=100, on_change="ignore"), model)
    solver.reset(np.random.default_rng(0))
    solver.plan(90)
    solver.model_changes([(model.transition, change(add=[(0, 4, 0, 4)]))], 90)
    assert model.transition.step((3, 0, 0), EAST, random.Random(0))[0] == (4, 0, 0)


def test_a_run_with_tapirs_changes_records_them_and_the_world_changes_too(tmp_path):
    out = tmp_path / "run"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "pyoppt.cli",
            "run",
            str(PROBLEM),
            "--runs",
            "3",
            "--seed",
            "1",
            "--out",
            str(out),
            "--quiet",
            "--set",
            "solver.options.episodes=300",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    steps = [json.loads(line) for line in (out / "steps.jsonl").read_text().splitlines()]
    episodes = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    changed = {(s["episode"], s["step"]): s["changes"] for s in steps if "changes" in s}
    for e in episodes:
        reached = max(s["step"] for s in steps if s["episode"] == e["episode"])
        for t in (3, 5, 9, 12, 18):
            if t <= reached:
                assert (e["episode"], t) in changed
        assert "invalidated_by_change" in e
    first = changed[(0, 3)]
    assert first["applied"] == [{"add_obstacles": [[0, 4, 0, 4]]}]
    assert first["solver"]["on_change"] == "adapt" and "change_cpu_s" in first["solver"]
    # the true robot never stands in an obstacle that is there
    obstacles_at = {
        3: {(4, 0)},
        5: {(1, 1), (2, 1), (3, 1)},
        9: {(1, 4), (2, 4), (3, 4)},
        12: {(6, 2)},
    }
    for s in steps:
        if "next_state" not in s:
            continue
        blocked = set().union(*(cells for t, cells in obstacles_at.items() if t <= s["step"]))
        if s["step"] >= 18:
            blocked -= {(4, 0), (6, 2)}
        assert tuple(s["next_state"][:2]) not in blocked
