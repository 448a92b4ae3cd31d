"""Each behaviour of the MOVO wall model, as the spec states it."""

from __future__ import annotations

import math
import random
from collections import Counter

import numpy as np
import pytest
from movo_helpers import components, ee_pose, in_front, reach, state

from pyoppt_movo.collision import capsule_vertical_cylinder
from pyoppt_movo.scene import (
    CLOSE,
    GRASP,
    GRIPPER,
    OPEN,
    OX,
    OY,
    RIGHT_START,
    WALL,
    WALL_CONFIG,
    WALL_DOWN,
    WALL_UP,
    arm_capsules,
)
from pyoppt_movo.transition import StepInfo

LIMIT = 0.1025


@pytest.fixture(scope="module")
def c():
    return components()


def run(tr, s, action, n, seed=0):
    rand = random.Random(seed)
    return [tr.step(s, action, rand) for _ in range(n)]


# Grasp window --------------------------------------------------------------------------------
def test_grasp_window_accepts_and_rejects_the_right_poses(c):
    tr = c["transition"]
    ee, ax, cl = ee_pose(RIGHT_START)
    ok = lambda xy: tr.in_window(xy[0], xy[1], ee, ax, cl)  # noqa: E731
    assert ok(in_front(RIGHT_START, 0.0)) and ok(in_front(RIGHT_START, 0.029))
    assert ok(in_front(RIGHT_START, -0.007)) and ok(in_front(RIGHT_START, 0.01, 0.014))
    assert not ok(in_front(RIGHT_START, 0.031))  # too far beyond the grasp point
    assert not ok(in_front(RIGHT_START, -0.008))  # too far short of it
    assert not ok(in_front(RIGHT_START, 0.01, 0.016))  # too far sideways
    xy = in_front(RIGHT_START, 0.01)
    low = (ee[0], ee[1], 0.74 + 0.049)
    high = (ee[0], ee[1], 0.74 + 0.181)
    assert not tr.in_window(*xy, low, ax, cl) and not tr.in_window(*xy, high, ax, cl)
    tilt = math.sin(math.radians(16))
    tilted = (ax[0], ax[1], tilt)
    assert not tr.in_window(*xy, ee, tilted, cl)
    assert not tr.in_window(*xy, ee, ax, (cl[0], cl[1], tilt))


# Grasps ---------------------------------------------------------------------------------------
def test_grasp_succeeds_with_probability_p_inside_the_window():
    tr = components(grasp_probability=0.8)["transition"]
    s = state(object_xy=in_front(RIGHT_START, 0.01))
    outs = run(tr, s, CLOSE, 2000)
    rate = np.mean([n[GRASP] for n, _ in outs])
    assert rate == pytest.approx(0.8, abs=0.03)
    assert all(n[GRIPPER] == 1 and i.grasp_attempt for n, i in outs)


PUSH_DRAWS = 4000  # each share's standard error is at most 0.008; the tolerance is 0.03


def push_shares(tr, s, n=PUSH_DRAWS):
    """Shares of the failed-grasp pushes robot-wards (-x), straight and away (+x) from ``s``,
    and the set of y moves seen."""
    x0, y0 = s[OX], s[OY]
    outs = run(tr, s, CLOSE, n, seed=7)
    assert not any(n_[GRASP] for n_, _ in outs)
    dx = Counter(round(n_[OX] - x0, 4) for n_, _ in outs)
    assert set(dx) <= {-0.08, 0.0, 0.08}
    return (dx[-0.08] / n, dx[0.0] / n, dx[0.08] / n), {round(n_[OY] - y0, 4) for n_, _ in outs}


def test_a_failed_grasp_pushes_the_object_one_cell_towards_the_edge():
    # The default split, (1/4, 1/2, 1/4): the seed's tables. A tolerance of 0.03 on each share
    # can not pass for the seed text's 1/3 each (0.083 and 0.167 away).
    tr = components(grasp_probability=0.0)["transition"]
    assert tr.options.push_split == (0.25, 0.5, 0.25)
    shares, dy = push_shares(tr, state(object_xy=in_front(RIGHT_START, 0.01)))
    assert dy == {0.08}  # always one cell towards the edge
    assert shares == pytest.approx((0.25, 0.5, 0.25), abs=0.03)
    assert all(abs(target - 1 / 3) > 0.03 for target in (0.25, 0.5, 0.25))


@pytest.mark.parametrize("split", [(0.1, 0.2, 0.7), (1 / 3, 1 / 3, 1 / 3), (0.0, 1.0, 0.0)])
def test_the_failed_grasp_push_follows_the_push_split(split):
    tr = components(grasp_probability=0.0, push_split=split)["transition"]
    shares, dy = push_shares(tr, state(object_xy=in_front(RIGHT_START, 0.01)))
    assert dy == {0.08}
    assert shares == pytest.approx(split, abs=0.03)
    if split == (0.0, 1.0, 0.0):
        assert shares == (0.0, 1.0, 0.0)  # a zero share is never drawn


@pytest.mark.parametrize("bad", [(0.5, 0.5, 0.5), (0.5, 0.5), (-0.1, 0.6, 0.5), "even"])
def test_a_bad_push_split_is_refused_with_what_it_must_be(bad):
    from pydantic import ValidationError

    from pyoppt_movo.components import MovoMarkovChain
    from pyoppt_movo.transition import MovoWall

    for options in (MovoWall.Options, MovoMarkovChain.Options):
        with pytest.raises(ValidationError, match="three non-negative numbers summing to 1"):
            options(push_split=bad)


def test_close_outside_the_window_only_closes_the_hand(c):
    s = state(object_xy=(1.0, -0.2))
    n, info = c["transition"].step(s, CLOSE, random.Random(0))
    assert n[GRIPPER] == 1 and not info.grasp_attempt and (n[OX], n[OY]) == (1.0, -0.2)


def test_open_releases(c):
    n, _ = c["transition"].step(state(gripper=1, grasp=1), OPEN, random.Random(0))
    assert n[GRIPPER] == 0 and n[GRASP] == 0


@pytest.fixture(scope="module")
def q_near_wall():
    # The grasp point over a spot one cell from the lowered wall, hand level.
    ee, _, _ = ee_pose(RIGHT_START)
    return reach(np.array([0.88, 0.07, ee[2]]))


def test_support_probability_applies_next_to_the_wall(q_near_wall):
    tr = components(grasp_probability=0.5, support_probability=0.95)["transition"]
    xy = in_front(q_near_wall, 0.01)
    assert xy[1] > LIMIT - 0.08  # within one cell of the wall limit
    with_wall = np.mean([n[GRASP] for n, _ in run(tr, state(xy, q_near_wall, wall=1), CLOSE, 2000)])
    no_wall = np.mean([n[GRASP] for n, _ in run(tr, state(xy, q_near_wall, wall=0), CLOSE, 2000)])
    assert with_wall == pytest.approx(0.95, abs=0.02)
    assert no_wall == pytest.approx(0.5, abs=0.04)


def test_a_failed_grasp_by_the_wall_moves_along_it_or_stays(q_near_wall):
    tr = components(grasp_probability=0.5, support_probability=0.0)["transition"]
    x0, y0 = in_front(q_near_wall, 0.01)
    outs = run(tr, state((x0, y0), q_near_wall, wall=1), CLOSE, 900)
    moves = Counter((round(n[OX] - x0, 4), round(n[OY] - y0, 4)) for n, _ in outs)
    assert set(moves) == {(0.0, 0.0), (-0.08, 0.0), (0.08, 0.0)}
    # along the wall with the same split as the chain's wall column: stays half the time
    shares, dy = push_shares(tr, state((x0, y0), q_near_wall, wall=1))
    assert dy == {0.0}
    assert shares == pytest.approx((0.25, 0.5, 0.25), abs=0.03)


# The wall -------------------------------------------------------------------------------------
def test_the_wall_blocks_the_object(c):
    tr = c["transition"]
    # Lowering the wall onto an object beyond it puts it back on the robot's side.
    n, _ = tr.step(state(object_xy=(0.9, 0.095)), WALL_DOWN, random.Random(0))
    assert n[WALL] == 1 and tuple(n[12:18]) == WALL_CONFIG and n[OY] == 0.095
    n, _ = tr.step(state(object_xy=(0.9, 0.15)), WALL_DOWN, random.Random(0))
    assert n[OY] == pytest.approx(LIMIT)
    # An arm that sweeps the object towards the edge cannot push it through the lowered wall:
    # find a push that carries the object past the wall line with the wall up, then repeat it
    # with the wall down.
    ee, _, _ = ee_pose(RIGHT_START)
    q = reach(np.array([0.90, 0.06, ee[2]]))
    found = None
    for side in np.linspace(-0.09, 0.09, 19):
        for along in (-0.06, 0.0, 0.06):
            xy = in_front(q, along, side)
            if not 0.07 < xy[1] < LIMIT:
                continue
            for action in range(64):
                n_up, i_up = tr.step(state(xy, q, wall=0), action, random.Random(0))
                if i_up.pushed and n_up[OY] > LIMIT:
                    found = (xy, action)
                    break
            if found:
                break
        if found:
            break
    assert found, "no sweep pushed the object past the wall line"
    xy, action = found
    n_down, i_down = tr.step(state(xy, q, wall=1), action, random.Random(0))
    assert i_down.pushed and n_down[OY] == pytest.approx(LIMIT)
    n, _ = tr.step(state(wall=1), WALL_UP, random.Random(0))
    assert n[WALL] == 0


def test_the_wall_clamps_the_belief_particles():
    from pyoppt.contracts.model import Model
    from pyoppt.solvers.abt import ABT

    parts = components()
    model = Model(
        parts["context"],
        parts["transition"],
        parts["observation"],
        parts["reward"],
        parts["terminal"],
        parts["initial_belief"],
        parts["heuristic"],
    )
    solver = ABT(
        ABT.Options(
            episodes=50,
            min_particles=500,
            ucb_c=500.0,
            max_observation_distance=0.03,
            replenish_target=0.2,
        ),
        model,
    )
    solver.reset(np.random.default_rng(0))
    # A belief spread across the edge: half the particles beyond the wall line.
    b = solver.belief()
    b[:, OY] = np.random.default_rng(1).uniform(0.06, 0.16, len(b))
    solver.root.particles = [tuple(r) for r in b.tolist()]
    true = state(object_xy=(0.9, 0.1))
    nxt, _ = parts["transition"].step(true, WALL_DOWN, random.Random(0))
    obs = parts["observation"].sample(nxt, WALL_DOWN, random.Random(1))
    solver.plan(40)
    solver.update(WALL_DOWN, obs)
    after = solver.belief()
    assert after[:, OY].max() <= LIMIT + 1e-12
    assert np.all(after[:, WALL] == 1)


# Collisions and pushing -----------------------------------------------------------------------
def test_the_arm_pushes_the_object_it_sweeps_into(c):
    tr = c["transition"]
    # Put the object against the outside of a finger, then sweep the hand sideways into it.
    q = RIGHT_START
    frames_free = None
    for action in range(64):
        for side in (0.08, -0.08):
            xy = in_front(q, 0.0, side)
            s = state(object_xy=xy, q=q)
            n, info = tr.step(s, action, random.Random(0))
            if info.pushed:
                moved = math.hypot(n[OX] - xy[0], n[OY] - xy[1])
                assert moved > 0.001
                r = c["reward"].reward(s, action, n, info)
                assert r <= -50 - 250
                frames_free = True
                break
        if frames_free:
            break
    assert frames_free, "no arm action pushed an object placed against the fingers"


# Issue 16's stall (the map's cell (0.82, -0.26), the ball, seed 1, episode 3): a failed grasp
# at step 9 pushed the object one cell robot-wards, under the wrist, and the planner waited
# there to the step limit, every arm move having pushed it. The wall is down.
INSIDE_THE_ARM = state(
    object_xy=(0.8088 - 0.08, -0.2336 + 0.08),
    q=(-0.3046, -1.21, -1.2726, 0.2757, 1.2866, -1.4164),
    wall=1,
)


def test_only_a_sweep_into_the_object_pushes_it(c):
    # The spec's push is a sweep into the object. A part of the arm that already touches it
    # and does not go deeper moves along it or away; one that goes deeper pushes it.
    tr, rw = c["transition"], c["reward"]
    s = INSIDE_THE_ARM
    q = tuple(s[6:12])
    z0, z1 = tr._obj_z
    gaps = [
        capsule_vertical_cylinder(p0, p1, r, s[OX], s[OY], z0, z1, tr.options.object_radius)[0]
        for p0, p1, r in arm_capsules(*tr._fk(q))
    ]
    assert min(gaps) < -0.01  # a centimetre and more inside the arm
    free, pushing = [], []
    for a in range(64):
        n, info = tr.step(s, a, random.Random(a))
        (pushing if info.pushed else free).append((a, n, info))
    assert len(free) >= 16 and len(pushing) >= 16
    for a, n, info in free:  # the object stays, and no collision is charged
        assert (n[OX], n[OY]) == (s[OX], s[OY])
        assert rw.reward(s, a, n, info) > -250
    for a, n, info in pushing:
        assert math.hypot(n[OX] - s[OX], n[OY] - s[OY]) > 1e-4
        assert rw.reward(s, a, n, info) <= -50 - 250
    # coming back in, every joint the other way, is a sweep into it
    back = [tr.step(n, a ^ 0b111111, random.Random(a))[1].pushed for a, n, _ in free]
    assert sum(back) >= 0.8 * len(back)


def test_table_collisions_stop_the_arm_and_are_penalised(c):
    tr, rw = c["transition"], c["reward"]
    ee, _, _ = ee_pose(RIGHT_START)
    q = reach(np.array([0.85, -0.3, 0.74 + 0.065]))  # the fingertips just above the table
    s = state(object_xy=(1.05, -0.28), q=q)
    hits = []
    for action in range(64):
        n, info = tr.step(s, action, random.Random(0))
        if info.table_hit:
            hits.append((action, n, info))
    assert hits, "no arm action drove the hand into the table"
    action, n, info = hits[0]
    # stopped at the last free substep: the table was never entered
    assert not tr._hits(_caps(n), 0)[0]
    assert rw.reward(s, action, n, info) <= -50 - 250


def _caps(s):
    from pyoppt_movo.robot.kinematics import arm

    return arm_capsules(*arm("right").fk6(s[6:12]))


def test_left_arm_collisions_are_detected_and_penalised(c):
    tr, rw = c["transition"], c["reward"]
    ee, _, _ = ee_pose(RIGHT_START)
    q = reach(np.array([0.95, 0.095, 0.80]))  # the hand right under the lowered wall's forearm
    s = state(object_xy=(0.75, -0.25), q=q, wall=1)
    hit = [(a, *tr.step(s, a, random.Random(0))) for a in range(64)]
    hit = [h for h in hit if h[2].left_arm_hit]
    assert hit, "no arm action ran into the lowered left arm"
    a, n, info = hit[0]
    assert rw.reward(s, a, n, info) <= -50 - 250
    # With the wall up the same motion is free of the left arm.
    n, info = tr.step(state(object_xy=(0.75, -0.25), q=q, wall=0), a, random.Random(0))
    assert not info.left_arm_hit


# Observation ----------------------------------------------------------------------------------
def test_observation_likelihood_is_zero_outside_the_noise_box(c):
    ob = c["observation"]
    s = np.array([state()])
    o = np.array(ob.sample(state(), 0, random.Random(0)), float)
    assert ob.likelihood_batch(o, s, np.array([0]))[0] > 0
    for dim, shift in ((0, 0.031), (1, -0.031), (2, 0.051), (7, -0.051)):
        far = o.copy()
        far[dim] = s[0][[0, 1, 6, 7, 8, 9, 10, 11][dim]] + shift
        assert ob.likelihood_batch(far, s, np.array([0]))[0] == 0
    flipped = o.copy()
    flipped[8] = 1.0  # wall flag disagrees
    assert ob.likelihood_batch(flipped, s, np.array([0]))[0] == 0


# Terminal and reward --------------------------------------------------------------------------
def test_the_object_leaving_the_working_area_ends_the_episode():
    parts = components(grasp_probability=0.0)
    tr, te, rw = parts["transition"], parts["terminal"], parts["reward"]
    ee, _, _ = ee_pose(RIGHT_START)
    q = reach(np.array([0.88, 0.05, ee[2]]))
    xy = in_front(q, 0.01)
    s = state(xy, q, wall=0)
    n, info = tr.step(s, CLOSE, random.Random(0))
    assert n[OY] > 0.10 and info.out_of_bounds
    assert te.is_terminal(n, info) and not te.is_success(n, info)
    assert rw.reward(s, CLOSE, n, info) <= -50 - 250
    # resting against the lowered wall is inside
    n, info = tr.step(state((0.9, 0.15), wall=0), WALL_DOWN, random.Random(0))
    assert not info.out_of_bounds and not te.is_terminal(n, info)


def blank_info(**kw) -> StepInfo:
    ee, ax, cl = ee_pose(RIGHT_START)
    base = dict(
        table_hit=False,
        left_arm_hit=False,
        pushed=False,
        grasp_attempt=False,
        grasp_success=False,
        out_of_bounds=False,
        ee=ee,
        approach=ax,
        closing=cl,
        ee_down=-1.0,
    )
    base.update(kw)
    return StepInfo(**base)


@pytest.mark.parametrize(
    "case,expected",
    [
        ("plain", -50),
        ("grasp", -50 + 2000),
        ("table", -50 - 250),
        ("left", -50 - 250),
        ("push", -50 - 250),
        ("two_collisions", -50 - 500),
        ("close_fails", -50),  # not on the failing CLOSE itself
        ("closed_empty", -50 - 700),  # the next action, if it is not OPEN
        ("closed_then_open", -50),
        ("open_grasped", -50 - 250),
        ("behind", -50 - 200),
        ("edge", -50 - 200),
        ("not_level", -50 - 100),
        ("out", -50 - 250),
    ],
)
def test_every_reward_line_fires_in_its_case_and_only_then(c, case, expected):
    rw = c["reward"]
    front = in_front(RIGHT_START, 0.05)
    s = state(object_xy=front)
    n = list(s)
    action, info = 0, blank_info()
    if case == "grasp":
        n[GRIPPER], n[GRASP], action = 1, 1, CLOSE
        info = blank_info(grasp_attempt=True, grasp_success=True)
    elif case == "table":
        info = blank_info(table_hit=True)
    elif case == "left":
        info = blank_info(left_arm_hit=True)
    elif case == "push":
        info = blank_info(pushed=True)
    elif case == "two_collisions":
        info = blank_info(table_hit=True, pushed=True)
    elif case == "close_fails":
        n[GRIPPER], action = 1, CLOSE
        info = blank_info(grasp_attempt=True)
    elif case == "closed_empty":
        s = state(object_xy=front, gripper=1)
        n = list(s)
    elif case == "closed_then_open":
        s = state(object_xy=front, gripper=1)
        n, action = list(state(object_xy=front)), OPEN
    elif case == "open_grasped":
        s = state(object_xy=front, gripper=1, grasp=1)
        n, action = list(state(object_xy=front)), OPEN
    elif case == "behind":
        bx, by = in_front(RIGHT_START, -0.05)
        n[OX], n[OY] = bx, by
    elif case == "edge":
        ee, ax, _ = ee_pose(RIGHT_START)
        # far along the approach axis and past y = 0.02
        t = (0.05 - ee[1]) / ax[1]
        n[OX], n[OY] = ee[0] + t * ax[0], ee[1] + t * ax[1]
    elif case == "not_level":
        info = blank_info(ee_down=-math.cos(0.25))
    elif case == "out":
        info = blank_info(out_of_bounds=True)
    assert rw.reward(s, action, tuple(n), info) == expected


def test_the_closed_empty_penalty_falls_after_a_failed_close_unless_open_follows():
    """The seed: -700 "for the case where the gripper is closed without a grasp, and the robot
    does not immediately execute the openGripper action". A failing CLOSE costs a step; the step
    after costs -700 more unless it is OPEN; the same for the batched reward."""
    from pyoppt_movo.transition import single_info

    parts = components(grasp_probability=0.0)
    tr, rw = parts["transition"], parts["reward"]
    ee, _, _ = ee_pose(RIGHT_START)
    q = reach(np.array([0.88, -0.10, ee[2]]))  # the window inside the working area
    xy = in_front(q, 0.01)
    s = state(object_xy=xy, q=q)
    closed, info = tr.step(s, CLOSE, random.Random(0))
    assert not info.out_of_bounds
    assert info.grasp_attempt and not info.grasp_success and closed[GRIPPER] == 1
    assert rw.reward(s, CLOSE, closed, info) == -50.0  # the miss itself: a step
    opened, info = tr.step(closed, OPEN, random.Random(0))
    assert rw.reward(closed, OPEN, opened, info) == -50.0  # reopened at once
    for a in (0, 17, WALL_DOWN):  # anything else: -700 on top of what the same step costs open
        nxt, info = tr.step(closed, a, random.Random(1))
        hand_open = closed[:GRIPPER] + (0.0,) + closed[GRIPPER + 1 :]  # the same, hand open
        nxt_open, info_open = tr.step(hand_open, a, random.Random(1))
        assert nxt_open[:GRIPPER] == nxt[:GRIPPER]
        extra = rw.reward(closed, a, nxt, info) - rw.reward(hand_open, a, nxt_open, info_open)
        assert extra == -700.0
    nxt, info = tr.step(state(wall=1, gripper=1), WALL_UP, random.Random(0))
    assert rw.reward(state(wall=1, gripper=1), WALL_UP, nxt, info) == -50.0 - 700.0
    # a grasp is not empty: OPEN is charged for releasing it, nothing else for the closed hand
    held = state(object_xy=xy, q=q, gripper=1, grasp=1)
    nxt, info = tr.step(held, OPEN, random.Random(0))
    assert rw.reward(held, OPEN, nxt, info) == -50.0 - 250.0

    # The batched reward, row by row, on the same cases and random others.
    rng = np.random.default_rng(3)
    base = [s, closed, state(wall=1, gripper=1), held, state(object_xy=(0.9, 0.05))]
    actions = [CLOSE, OPEN, 0, 17, WALL_DOWN, WALL_UP]
    states = np.array(
        [b for b in base for _ in actions] + [base[i] for i in rng.integers(5, size=40)]
    )
    acts = np.array(actions * len(base) + list(rng.choice(actions, size=40)))
    nxt_b, info_b = tr.step_batch(states, acts, np.random.default_rng(0))
    batch = rw.reward_batch(states, acts, nxt_b, info_b)
    single = [
        rw.reward(
            tuple(states[i].tolist()),
            int(acts[i]),
            tuple(nxt_b[i].tolist()),
            single_info(info_b, i),
        )
        for i in range(len(states))
    ]
    np.testing.assert_array_equal(batch, single)
    closed_rows = (states[:, GRIPPER] == 1) & (states[:, GRASP] == 0) & (acts != OPEN)
    assert closed_rows.sum() >= 10 and np.all(batch[closed_rows] <= -750.0)
    fails = (states[:, GRIPPER] == 0) & (acts == CLOSE)
    assert fails.any() and np.all(batch[fails] > -700.0)  # no CLOSE pays it


# Heuristics -----------------------------------------------------------------------------------
def test_markov_chain_heuristic_is_the_table_minus_the_approach_cost(c):
    from pyoppt_movo.markov_chain import cell_of, value_table

    h = c["heuristic"]  # the defaults are the spec's formula, term for term
    s = state(object_xy=(0.9, -0.1))
    ee, _, _ = ee_pose(RIGHT_START)
    d = math.hypot(0.9 - ee[0], -0.1 - ee[1])
    row, col = cell_of(0.9, -0.1)
    expected = value_table(0.8, False)[row, col] - 50 * d / 0.037
    assert h.value(s) == pytest.approx(expected)
    assert h.value(state(object_xy=(0.9, -0.1), wall=1)) > h.value(s) - 1e-9
    assert h.value(state(grasp=1)) == 0.0


def test_window_distance_measures_to_the_grasp_window_centre(c):
    from pyoppt_movo.components import MovoMarkovChain

    h = MovoMarkovChain(MovoMarkovChain.Options(distance="window"), c["context"])
    tr = c["transition"]
    centre = in_front(RIGHT_START, along=0.01125)
    s = state(object_xy=centre)
    assert tr.in_window(centre[0], centre[1], *ee_pose(RIGHT_START))
    assert h.approach_distance(s) == pytest.approx(0.0, abs=1e-9)
    side = state(object_xy=in_front(RIGHT_START, along=0.01125, side=0.03))
    assert h.approach_distance(side) == pytest.approx(0.03, abs=1e-6)
    assert h.window_offset(s) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert h.window_offset(side) == pytest.approx((0.0, 0.03), abs=1e-6)
    # the spec's distance sees the sideways object as no farther than one 3 cm ahead; the
    # window distance tells that the one ahead is nearly graspable (0.019 from the centre)
    ahead = state(object_xy=in_front(RIGHT_START, along=0.03))
    assert h.approach_distance(ahead) == pytest.approx(0.03 - 0.01125, abs=1e-6)
    assert h.value(ahead) > h.value(side)
    # a tilted hand is farther from a grasp than a level one at the same place
    tilted = list(s)
    tilted[10] += 0.6  # wrist_spherical_2 and wrist_3 tip the hand's axes out of the horizontal
    tilted[11] += 0.6
    assert h.approach_distance(tuple(tilted)) > h.approach_distance(s)


def test_failed_attempt_cost_charges_every_failed_attempt_of_the_chain():
    from pyoppt_movo.markov_chain import chain, value_table

    for p in (0.8, 0.5):
        for wall in (False, True):
            res = chain(p, wall)
            base = value_table(p, wall)
            assert np.allclose(
                value_table(p, wall, failed_attempt_cost=750.0),
                base - 750.0 * (res.t - res.p_success),
            )
    # failures cost more where they are likely: the wall gains most for a slippery object
    gain = value_table(0.5, True, failed_attempt_cost=750.0) - value_table(
        0.5, False, failed_attempt_cost=750.0
    )
    assert np.all(gain > value_table(0.5, True) - value_table(0.5, False) - 1e-9)


def test_a_hand_closed_on_nothing_still_owes_the_failed_attempts_reopening(c):
    from pyoppt_movo.components import MovoMarkovChain

    k50 = MovoMarkovChain(MovoMarkovChain.Options(failed_attempt_cost=50.0), c["context"])
    for xy, wall in (((0.9, -0.1), 0), ((0.9, 0.05), 1)):
        hand_open, closed = state(xy, wall=wall), state(xy, wall=wall, gripper=1)
        assert k50.value(closed) == pytest.approx(k50.value(hand_open) - 50.0)
        assert c["heuristic"].value(closed) == c["heuristic"].value(hand_open)  # k = 0: the spec
    assert k50.value(state(gripper=1, grasp=1)) == 0.0
    batch = np.array([state(), state(gripper=1), state(wall=1, gripper=1)])
    np.testing.assert_array_equal(
        k50.value_batch(batch), [k50.value(tuple(s)) for s in batch.tolist()]
    )


def test_rejuvenation_keeps_a_resting_objects_belief_spread():
    from pyoppt.contracts.model import Model
    from pyoppt.solvers.abt.belief_update import particle_filter

    parts = components()
    model = Model(
        parts["context"],
        parts["transition"],
        parts["observation"],
        parts["reward"],
        parts["terminal"],
        parts["initial_belief"],
        parts["heuristic"],
    )
    truth = state(object_xy=(0.9, -0.1))
    # a collapsed belief: every particle holds the true object position, 1 mm from nothing else
    prev = [truth] * 200
    rand = random.Random(0)
    nxt, _ = parts["transition"].step(truth, 0, rand)
    obs = parts["observation"].sample(nxt, 0, random.Random(1))
    for rejuvenation, expect_spread in ((0.0, False), (0.3, True)):
        out = particle_filter(
            model, prev, 0, obs, [], 200, 2, np.random.default_rng(0), rejuvenation=rejuvenation
        )
        b = np.array(out.particles)
        xy = np.unique(b[:, :2], axis=0)
        assert (len(xy) > 40) == expect_spread
        lik = parts["observation"].likelihood_batch(np.array(obs), b, np.zeros(len(b), int))
        assert np.all(lik > 0)  # nothing the observation rules out
        # redrawn objects stay within the particles' own extent widened by object_margin
        assert np.all(np.abs(b[:, :2] - [0.9, -0.1]) <= 0.005 + 1e-12)
        if expect_spread:
            assert out.stats["belief_rejuvenated"] == 60


def test_the_cone_charges_a_hand_alongside_the_object_the_way_round(c):
    from pyoppt_movo.components import MovoMarkovChain

    plain, cone = (
        MovoMarkovChain(MovoMarkovChain.Options(distance="window", cone=k), c["context"])
        for k in (0.0, 1.0)
    )
    # 1 cm ahead of the window centre, 10 cm sideways: 0.1 - 0.015 - (0.01 + 0.01875) short of
    # the cone, counted twice
    beside = state(object_xy=in_front(RIGHT_START, along=0.01125 + 0.01, side=0.10))
    short = 0.10 - 0.015 - (0.01 + 0.01875)
    assert cone.approach_distance(beside) - plain.approach_distance(beside) == pytest.approx(
        2 * short, abs=1e-6
    )
    # inside the cone, and inside the window itself, nothing changes
    for along, side in ((0.20, 0.05), (0.01125, 0.014), (0.0, 0.0)):
        s = state(object_xy=in_front(RIGHT_START, along=along, side=side))
        assert cone.approach_distance(s) == pytest.approx(plain.approach_distance(s), abs=1e-12)


# A hand the planner parked alongside the tube in the wall study (far key cell, seed 1, step 20):
# every arm action that does not push the tube leaves the window distance a local minimum.
PARKED = dict(object_xy=(0.9158, -0.2670), q=(-0.1785, -1.3263, -1.2715, 0.1685, 1.2444, -1.4234))


def test_with_the_cone_a_greedy_descent_leaves_the_parking_place_for_the_window(c):
    from pyoppt_movo.components import MovoMarkovChain
    from pyoppt_movo.scene import N_ARM_ACTIONS

    tr = components(control_noise=0.0)["transition"]
    rand = random.Random(0)

    def descend(h, s, steps=25):
        d = h.approach_distance(s)
        for _ in range(steps):
            if tr.in_window(s[0], s[1], *ee_pose(s[6:12])):
                return True
            moves = []
            for a in range(N_ARM_ACTIONS):
                s2, info = tr.step(s, a, rand)
                if not (info.pushed or info.table_hit or info.left_arm_hit):
                    moves.append((h.approach_distance(s2), s2))
            best, s2 = min(moves, key=lambda m: m[0])
            if best >= d:
                return False  # stuck: no move gets closer
            d, s = best, s2
        return False

    start = state(**PARKED)
    for k, reaches in ((0.0, False), (1.0, True)):
        h = MovoMarkovChain(MovoMarkovChain.Options(distance="window", cone=k), c["context"])
        assert descend(h, start) is reaches


def test_distance_heuristic_decays_with_distance(c):
    h = c["distance"]
    near, far = state(object_xy=in_front(RIGHT_START, 0.0)), state(object_xy=(1.05, 0.05))
    assert h.value(near) == pytest.approx(2000.0, rel=1e-3)
    assert h.value(far) < h.value(near)


def test_a_sparse_posterior_is_topped_up_from_the_observation():
    from pyoppt.contracts.model import Model
    from pyoppt.solvers.abt import ABT

    parts = components()
    model = Model(
        parts["context"],
        parts["transition"],
        parts["observation"],
        parts["reward"],
        parts["terminal"],
        parts["initial_belief"],
        parts["heuristic"],
    )
    solver = ABT(
        ABT.Options(
            episodes=30,
            min_particles=300,
            ucb_c=50.0,
            replenish_rounds=1,
            max_observation_distance=0.03,
            replenish_target=0.5,
        ),
        model,
    )
    solver.reset(np.random.default_rng(0))
    truth = state(object_xy=(0.92, -0.08))  # 2 cm off the prior's centre
    nxt, _ = parts["transition"].step(truth, 0, random.Random(0))
    obs = parts["observation"].sample(nxt, 0, random.Random(2))
    solver.plan(40)
    stats = solver.update(0, obs)
    assert stats["belief_event"] in ("replenished_from_observation", "rebuilt_from_observation")
    assert stats["belief_unique"] > 150  # not a handful of particles copied 300 times
    b = solver.belief()
    lik = parts["observation"].likelihood_batch(np.array(obs), b, np.zeros(len(b), int))
    assert np.all(lik > 0)  # every particle agrees with what was seen


def test_batched_transition_matches_the_single_state_step():
    # Without control noise both shapes are deterministic and must agree exactly, collisions,
    # stops and pushes included.
    tr = components(control_noise=0.0)["transition"]
    ee, _, _ = ee_pose(RIGHT_START)
    q_table = reach(np.array([0.85, -0.3, 0.74 + 0.065]))
    q_wall = reach(np.array([0.95, 0.095, 0.80]))
    cases = [
        state(),
        state(object_xy=in_front(RIGHT_START, 0.0, 0.08)),
        state(object_xy=in_front(RIGHT_START, 0.0, -0.08)),
        state(object_xy=(1.05, -0.28), q=q_table),
        state(object_xy=(0.75, -0.25), q=q_wall, wall=1),
        INSIDE_THE_ARM,
    ]
    states = np.array([c for c in cases for _ in range(64)])
    actions = np.tile(np.arange(64), len(cases))
    out, info = tr.step_batch(states, actions, np.random.default_rng(0))
    flags = Counter()
    for i, (s, a) in enumerate(zip(states.tolist(), actions.tolist())):
        n, one = tr.step(tuple(s), a, random.Random(0))
        assert np.allclose(out[i], n, atol=1e-9), (i, a)
        for f in ("table_hit", "left_arm_hit", "pushed", "out_of_bounds"):
            assert bool(info[f][i]) == bool(getattr(one, f)), (i, a, f)
            flags[f] += bool(getattr(one, f))
        assert np.allclose(info["ee"][i], one.ee, atol=1e-9)
    assert flags["table_hit"] and flags["left_arm_hit"] and flags["pushed"]  # all paths ran


def test_tree_groups_observations_by_object_position_and_flags_only(c):
    from pyoppt.solvers.abt.grouping import make_grouping

    g = make_grouping(c["observation"].observation_space, 0.03)
    assert g.continuous
    children: dict = {}
    base = (0.90, -0.10) + (0.1,) * 6 + (0.0, 0.0, 0.0)
    g.add_child(children, base, "node")
    other_encoders = (0.90, -0.10) + (0.9,) * 6 + (0.0, 0.0, 0.0)
    near = (0.92, -0.11) + (0.1,) * 6 + (0.0, 0.0, 0.0)
    far = (0.94, -0.10) + (0.1,) * 6 + (0.0, 0.0, 0.0)
    wall = (0.90, -0.10) + (0.1,) * 6 + (1.0, 0.0, 0.0)
    assert g.find_child(children, other_encoders) == "node"  # encoders never split the tree
    assert g.find_child(children, near) == "node"  # within 0.03 m
    assert g.find_child(children, far) is None  # 0.04 m away
    assert g.find_child(children, wall) is None  # a flag differs


def test_legal_actions_leave_out_the_no_ops_but_keep_the_wait(c):
    tr = c["transition"]
    names = tr.action_space.names
    up_open = {names[a] for a in tr.legal_actions(state())}
    assert "close" in up_open and "wall_down" in up_open
    assert "open" in up_open  # the wait: the one action that moves no arm
    assert "wall_up" not in up_open
    down_closed = {names[a] for a in tr.legal_actions(state(wall=1, gripper=1))}
    assert "open" in down_closed and "wall_up" in down_closed
    assert "close" not in down_closed and "wall_down" not in down_closed
    assert len(up_open) == 67
    assert len(components(wall_actions=False)["transition"].legal_actions(state())) == 66
    nowait = components(wait=False)["transition"]
    assert "open" not in {names[a] for a in nowait.legal_actions(state())}
    assert len(nowait.legal_actions(state())) == 66


def test_open_with_the_hand_open_only_spends_a_step(c):
    tr, rw = c["transition"], c["reward"]
    s = state()
    nxt, info = tr.step(s, OPEN, random.Random(0))
    assert nxt == s
    assert rw.reward(s, OPEN, nxt, info) == -50.0


def test_wall_moves_cost_the_wall_move_option_and_nothing_else_does():
    from movo_helpers import context

    from pyoppt_movo.components import MovoReward

    tr = components()["transition"]
    plain, costly = (MovoReward(MovoReward.Options(wall_move=v), context()) for v in (0.0, -10.0))
    for s, a in (
        (state(), WALL_DOWN),
        (state(wall=1), WALL_UP),
        (state(), 0),
        (state(), OPEN),
        (state(), CLOSE),
    ):
        nxt, info = tr.step(s, a, random.Random(0))
        extra = costly.reward(s, a, nxt, info) - plain.reward(s, a, nxt, info)
        assert extra == (-10.0 if a in (WALL_DOWN, WALL_UP) else 0.0)


def test_the_wait_cost_option_charges_open_with_the_hand_open_and_nothing_else():
    from movo_helpers import context

    from pyoppt_movo.components import MovoReward

    tr = components()["transition"]
    plain, costly = (MovoReward(MovoReward.Options(wait_cost=v), context()) for v in (0.0, -25.0))
    for s, a, charged in (
        (state(), OPEN, True),  # the wait
        (state(gripper=1), OPEN, False),  # reopening an empty hand is no wait
        (state(), WALL_DOWN, False),
        (state(), 0, False),
        (state(), CLOSE, False),
        (state(gripper=1), 5, False),
    ):
        nxt, info = tr.step(s, a, random.Random(0))
        extra = costly.reward(s, a, nxt, info) - plain.reward(s, a, nxt, info)
        assert extra == (-25.0 if charged else 0.0), (s, a)


@pytest.mark.parametrize(
    "object_margin, joint_margin, sharp", [(0.0001, 0.0002, True), (0.005, 0.02, False)]
)
def test_waiting_sharpens_the_object_belief_unless_the_margins_put_a_floor_under_it(
    object_margin, joint_margin, sharp
):
    """Fifteen OPEN waits with the tube at rest. Under uniform noise the posterior is the
    intersection of the boxes seen, well inside +-1 cm by then; each redraw's margin widens the
    belief again, and the wide margins of before held it near +-2.4 cm (2 sqrt(a m))."""
    from pyoppt.contracts.model import Model
    from pyoppt.solvers.abt.belief_update import particle_filter
    from pyoppt_movo.components import MovoSensors

    parts = components()
    sensors = MovoSensors(
        MovoSensors.Options(object_margin=object_margin, joint_margin=joint_margin),
        parts["context"],
    )
    model = Model(
        parts["context"],
        parts["transition"],
        sensors,
        parts["reward"],
        parts["terminal"],
        parts["initial_belief"],
        parts["heuristic"],
    )
    rng, rand = np.random.default_rng(0), random.Random(0)
    belief = [tuple(s) for s in parts["initial_belief"].draw_batch(500, rng)]
    truth = belief[0]
    for _ in range(15):
        obs = sensors.sample(truth, OPEN, rand)
        belief = particle_filter(
            model, belief, OPEN, obs, [], 500, 10, rng, target=0.2, rejuvenation=0.2
        ).particles
    xy = np.array(belief)[:, :2]
    assert np.all((xy.min(0) <= truth[:2]) & (truth[:2] <= xy.max(0)))  # the truth stays in
    width = np.ptp(xy, axis=0).max()
    assert (width < 0.015) if sharp else (width > 0.03)


def _wait_and_filter(sensors, n_waits: int, seed: int):
    """OPEN waits with the truth drawn apart from the belief, as in a run (a truth that is one
    of the particles would stay consistent for ever and hide a collapse). Yields, per wait, the
    belief, the truth and the exact posterior box of the joints: the resting arm's encoder boxes
    intersected with the initial belief's extent."""
    from pyoppt.contracts.model import Model
    from pyoppt.solvers.abt.belief_update import particle_filter

    parts = components()
    model = Model(
        parts["context"],
        parts["transition"],
        sensors,
        parts["reward"],
        parts["terminal"],
        parts["initial_belief"],
        parts["heuristic"],
    )
    rng, rand = np.random.default_rng(seed), random.Random(seed)
    truth = tuple(parts["initial_belief"].draw_batch(1, np.random.default_rng(1000 + seed))[0])
    belief = [tuple(s) for s in parts["initial_belief"].draw_batch(1000, rng)]
    lo, hi = np.array(belief)[:, 6:12].min(0), np.array(belief)[:, 6:12].max(0)
    e = sensors.options.encoder_noise
    for _ in range(n_waits):
        obs = sensors.sample(truth, OPEN, rand)
        lo, hi = np.maximum(lo, np.array(obs[2:8]) - e), np.minimum(hi, np.array(obs[2:8]) + e)
        belief = particle_filter(
            model, belief, OPEN, obs, [], 1000, 10, rng, target=0.2, rejuvenation=0.2
        ).particles  # as movo_2arm.toml sets ABT
        yield np.array(belief), np.array(truth), (lo, hi)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_joint_belief_of_a_waiting_arm_keeps_the_exact_posterior_spread(seed):
    """A waiting arm has no control noise, so only rejuvenation keeps the joint belief spread.
    Redrawing just the joints the encoders ruled out let resampling copy the rest down to one
    value within about 13 waits, often not the truth (the truth left the belief's extent in 53
    of 240 waits). Redrawing all of them keeps the truth inside and the spread near the exact
    posterior's, uniform on the intersection of the encoder boxes."""
    from pyoppt_movo.components import MovoSensors

    sensors = MovoSensors(MovoSensors.Options(), components()["context"])
    outside, ratios = 0, []
    for k, (belief, truth, (lo, hi)) in enumerate(_wait_and_filter(sensors, 25, seed)):
        j = belief[:, 6:12]
        outside += not np.all((j.min(0) <= truth[6:12]) & (truth[6:12] <= j.max(0)))
        if k >= 14:
            assert len({tuple(r) for r in j.round(9)}) > 100  # no collapse to a few values
            ratios.append(np.std(j, axis=0).mean() / ((hi - lo) / math.sqrt(12)).mean())
    assert outside <= 2
    assert 0.8 < np.mean(ratios) < 1.8
