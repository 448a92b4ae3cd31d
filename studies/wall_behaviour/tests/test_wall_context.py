"""Claim 3's episode fields: where the object and the belief were when the wall came down, and
what the robot did after a push towards the edge."""

from __future__ import annotations

from wall_helpers import STUDY  # noqa: F401 - the study's package on the path

from pyoppt_movo.scene import CLOSE, OPEN, OX, OY, WALL, WALL_DOWN, WALL_UP
from pyoppt_wall_study.context import FIELDS, wall_context

ARM = 0
FAR, NEARER = (0.90, -0.26), (0.90, -0.18)  # columns 0 and 1
CENTRE, EDGEWARD, EDGE = (0.90, -0.10), (0.90, -0.02), (0.90, 0.06)  # columns 2, 3 and 4


def s(xy, wall=0) -> list[float]:
    out = [0.0] * 21
    out[OX], out[OY] = xy
    out[WALL] = wall
    return out


def episode(*steps):
    """steps: (action, object before, object after, belief mean before); the wall starts up, and
    WALL-DOWN and WALL-UP move it."""
    states, actions, nexts, beliefs = [], [], [], []
    wall = 0
    for action, before, after, belief in steps:
        states.append(s(before, wall))
        wall = 1 if action == WALL_DOWN else 0 if action == WALL_UP else wall
        nexts.append(s(after, wall))
        actions.append(action)
        beliefs.append(None if belief is None else s(belief))
    return wall_context(states, actions, nexts, beliefs)


def test_no_wall_and_no_push_leave_every_field_empty():
    f = episode((ARM, CENTRE, CENTRE, CENTRE), (CLOSE, CENTRE, CENTRE, CENTRE))
    assert set(f) == set(FIELDS) and all(v is None for v in f.values())


def test_a_push_into_the_next_column_then_the_wall_before_the_next_close():
    f = episode(
        (ARM, CENTRE, CENTRE, CENTRE),
        (CLOSE, CENTRE, EDGEWARD, CENTRE),
        (OPEN, EDGEWARD, EDGEWARD, EDGEWARD),
        (WALL_DOWN, EDGEWARD, EDGEWARD, EDGEWARD),
        (CLOSE, EDGEWARD, EDGEWARD, EDGEWARD),
    )
    assert (f["push_step"], f["push_column"], f["wall_after_push"]) == (1, 3, True)
    assert (f["object_column_at_wall"], f["belief_column_at_wall"]) == (3, 3)


def test_a_close_after_the_push_with_the_wall_still_up_is_no_answer_to_it():
    f = episode(
        (CLOSE, CENTRE, EDGEWARD, CENTRE),
        (OPEN, EDGEWARD, EDGEWARD, EDGEWARD),
        (CLOSE, EDGEWARD, EDGEWARD, EDGEWARD),
        (WALL_DOWN, EDGEWARD, EDGEWARD, EDGEWARD),
    )
    assert (f["push_step"], f["wall_after_push"]) == (0, False)
    assert f["object_column_at_wall"] == 3


def test_a_push_that_ends_the_episode_leaves_no_step_to_answer():
    f = episode((ARM, CENTRE, CENTRE, CENTRE), (CLOSE, EDGEWARD, EDGE, EDGEWARD))
    assert (f["push_step"], f["push_column"], f["wall_after_push"]) == (1, 4, None)


def test_only_pushes_with_the_wall_up_and_towards_the_edge_count():
    # away from the edge (column 3 to 2), then along the lowered wall: neither is a push
    f = episode(
        (ARM, EDGEWARD, CENTRE, EDGEWARD),
        (WALL_DOWN, CENTRE, CENTRE, CENTRE),
        (CLOSE, CENTRE, EDGEWARD, CENTRE),
        (CLOSE, EDGEWARD, EDGEWARD, EDGEWARD),
    )
    assert f["push_step"] is None and f["wall_after_push"] is None


def test_the_belief_can_be_nearer_the_edge_than_the_object():
    f = episode((ARM, CENTRE, CENTRE, CENTRE), (WALL_DOWN, CENTRE, CENTRE, EDGEWARD))
    assert (f["object_column_at_wall"], f["belief_column_at_wall"]) == (2, 3)
    assert episode((WALL_DOWN, CENTRE, CENTRE, None))["belief_column_at_wall"] is None


def test_a_wall_taken_back_before_the_grasp_is_no_answer_to_the_push():
    f = episode(
        (CLOSE, CENTRE, EDGEWARD, CENTRE),
        (OPEN, EDGEWARD, EDGEWARD, EDGEWARD),
        (WALL_DOWN, EDGEWARD, EDGEWARD, EDGEWARD),
        (WALL_UP, EDGEWARD, EDGEWARD, EDGEWARD),
        (CLOSE, EDGEWARD, EDGEWARD, EDGEWARD),
    )
    assert (f["push_step"], f["wall_after_push"]) == (0, False)


def test_a_wall_lowered_and_raised_before_the_push_leaves_it_to_count():
    f = episode(
        (WALL_DOWN, CENTRE, CENTRE, CENTRE),
        (WALL_UP, CENTRE, CENTRE, CENTRE),
        (CLOSE, CENTRE, EDGEWARD, CENTRE),
        (OPEN, EDGEWARD, EDGEWARD, EDGEWARD),
        (WALL_DOWN, EDGEWARD, EDGEWARD, EDGEWARD),
    )
    # no CLOSE after the push: the wall at the end answers it
    assert (f["push_step"], f["push_column"], f["wall_after_push"]) == (2, 3, True)
    assert f["object_column_at_wall"] == 2  # the first WALL-DOWN, before the push


def test_a_push_at_the_last_step_of_the_horizon_is_not_answered_either_way():
    f = episode((ARM, CENTRE, CENTRE, CENTRE), (ARM, CENTRE, EDGEWARD, CENTRE))
    assert (f["push_step"], f["push_column"], f["wall_after_push"]) == (1, 3, None)


def test_only_the_first_push_counts():
    f = episode(
        (CLOSE, FAR, NEARER, FAR),
        (OPEN, NEARER, NEARER, NEARER),
        (CLOSE, NEARER, CENTRE, NEARER),
        (OPEN, CENTRE, CENTRE, CENTRE),
        (WALL_DOWN, CENTRE, CENTRE, CENTRE),
    )
    assert (f["push_step"], f["push_column"], f["wall_after_push"]) == (0, 1, False)
