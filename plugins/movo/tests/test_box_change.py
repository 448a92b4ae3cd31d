"""A box that appears on the table during an episode (``[[changes]]`` ``add_boxes``): the arm
collides with it, the object stops at it, the change flags, the problem file's checks, the
pybullet world and playback."""

from __future__ import annotations

import math
import random
from pathlib import Path

import numpy as np
import pytest
from movo_helpers import components, ee_pose, in_front, reach, state
from pydantic import ValidationError

from pyoppt.contracts.components import ChangeFlag
from pyoppt.problem.config import load_problem
from pyoppt_movo import box as boxes
from pyoppt_movo.box import Box, BoxChange, PlacedBox, clamp_motion
from pyoppt_movo.robot.kinematics import arm
from pyoppt_movo.scene import CLOSE, OX, OY, RIGHT_START, arm_capsules

ROOT = Path(__file__).resolve().parents[3]
BOX_PROBLEM = ROOT / "problems" / "movo_2arm_box.toml"
TOP = 0.74


def on_table(x, y, hx=0.035, hy=0.035, hz=0.08, yaw=0.0) -> Box:
    return Box(centre=(x, y, TOP + hz), half_extents=(hx, hy, hz), yaw=yaw)


def with_box(b: Box, **options):
    c = components(**options)
    c["transition"].apply_change(BoxChange(add_boxes=[b]))
    return c


def arm_gap(b: Box, q) -> float:
    pb = PlacedBox(b)
    return min(pb.capsule_gap(p0, p1, r) for p0, p1, r in arm_capsules(*arm("right").fk6(q)))


# A box 4 cm ahead of the hand at the start, in its way along the approach direction.
EE0, AX0, _ = ee_pose(RIGHT_START)
AHEAD = on_table(EE0[0] + 0.09 * AX0[0], EE0[1] + 0.09 * AX0[1], 0.03, 0.03, 0.09)


def test_a_step_into_the_box_is_a_collision_that_stops_the_arm():
    plain = components(control_noise=0.0)
    boxed = with_box(AHEAD, control_noise=0.0)
    s = state()
    assert arm_gap(AHEAD, RIGHT_START) > 0.0  # the start is free
    hits = 0
    for a in range(64):
        free, _ = plain["transition"].step(s, a, random.Random(0))
        n, info = boxed["transition"].step(s, a, random.Random(0))
        # every configuration the arm ends in is clear of the box
        assert arm_gap(AHEAD, n[6:12]) >= -0.001
        if info.box_hit:
            hits += 1
            assert n != free  # stopped short of where the free move ends
            assert arm_gap(AHEAD, free[6:12]) < 0.0 or n[6:12] != free[6:12]
            r = boxed["reward"].reward(s, a, n, info)
            r0 = plain["reward"].reward(s, a, n, info._replace(box_hit=False))
            assert r - r0 == -250.0  # one collision
        else:
            assert n == free  # away from the box nothing changes
    assert 5 <= hits < 64


def test_the_box_collision_is_the_table_collision_turned_into_the_box_frame():
    # A yawed box: the capsule gap is the axis-aligned gap of the points turned by -yaw.
    b = PlacedBox(on_table(0.9, -0.2, 0.05, 0.02, 0.1, yaw=0.6))
    rng = np.random.default_rng(3)
    p0 = rng.uniform((0.75, -0.35, 0.70), (1.05, -0.05, 1.0), (200, 3))
    p1 = p0 + rng.normal(0, 0.08, (200, 3))
    batch = b.capsule_gap_batch(p0, p1, 0.04)
    for i in range(200):
        g = b.capsule_gap(tuple(p0[i]), tuple(p1[i]), 0.04)
        assert g == pytest.approx(batch[i], abs=1e-9)
        # a point sample of the segment never lies deeper outside than the gap says
        ts = np.linspace(0, 1, 101)[:, None]
        pts = p0[i] + ts * (p1[i] - p0[i])
        loc = b.local_batch(pts)
        ex = np.maximum(np.abs(loc[:, :2]) - b.half_xy, 0.0)
        ez = np.maximum(np.maximum(b.lo[2] - loc[:, 2], loc[:, 2] - b.hi[2]), 0.0)
        dist = np.sqrt((ex**2).sum(1) + ez**2).min()
        if dist > 1e-9:
            assert g <= dist - 0.04 + 1e-9
            assert g >= dist - 0.04 - 0.01  # 101 samples of a segment under 0.5 m
    assert (batch < 0).any() and (batch > 0).any()


def test_single_and_batched_steps_agree_with_a_box():
    # No control noise: both shapes are deterministic and agree exactly, box stops included.
    b = on_table(EE0[0] + 0.08 * AX0[0], EE0[1] + 0.08 * AX0[1], 0.03, 0.05, 0.09, yaw=0.4)
    tr = with_box(b, control_noise=0.0)["transition"]
    q_near = reach(np.array([0.85, -0.25, TOP + 0.10]))
    cases = [
        state(),
        state(object_xy=in_front(RIGHT_START, 0.0, 0.08)),
        state(object_xy=(0.85, -0.18), q=q_near),
    ]
    states = np.array([c for c in cases for _ in range(64)])
    actions = np.tile(np.arange(64), len(cases))
    out, info = tr.step_batch(states, actions, np.random.default_rng(0))
    seen = 0
    for i, (s, a) in enumerate(zip(states.tolist(), actions.tolist())):
        n, one = tr.step(tuple(s), a, random.Random(0))
        assert np.allclose(out[i], n, atol=1e-9), (i, a)
        for f in ("table_hit", "left_arm_hit", "pushed", "box_hit"):
            assert bool(info[f][i]) == bool(getattr(one, f)), (i, a, f)
        seen += one.box_hit
    assert seen > 0


def test_the_object_slides_until_it_touches_the_box():
    b = PlacedBox(on_table(0.9, -0.05, 0.05, 0.02, 0.05, yaw=0.3))
    # moving straight at the box from 10 cm: it stops touching it
    x, y = clamp_motion([b], 0.9, -0.15, 0.9, -0.02, 0.0375)
    assert b.circle_gap(x, y, 0.0375) == pytest.approx(0.0, abs=1e-9)
    assert y < -0.05 and x == pytest.approx(0.9)
    # a motion that passes beside it, or moves away, is not changed
    assert clamp_motion([b], 0.80, -0.15, 0.80, -0.02, 0.0375) == (0.80, -0.02)
    assert clamp_motion([b], 0.9, -0.15, 0.9, -0.25, 0.0375) == (0.9, -0.25)
    # a corner: brute force along the path agrees
    x0, y0, x1, y1 = 0.80, -0.16, 0.98, 0.02
    x, y = clamp_motion([b], x0, y0, x1, y1, 0.0375)
    ts = np.linspace(0, 1, 20001)
    gaps = b.circle_gap_batch(x0 + ts * (x1 - x0), y0 + ts * (y1 - y0), 0.0375)
    first = ts[np.argmax(gaps < 0)]
    assert math.hypot(x - x0, y - y0) == pytest.approx(
        first * math.hypot(x1 - x0, y1 - y0), abs=2e-5
    )


def test_a_failed_grasp_does_not_push_the_object_into_a_box():
    q = RIGHT_START
    obj = in_front(q, along=0.01)
    s = state(object_xy=obj)
    plain = components(grasp_probability=0.0)
    # the box 6 cm beyond the object towards the edge, where a failed grasp pushes it (+y)
    b = on_table(obj[0], obj[1] + 0.0375 + 0.06 + 0.03, 0.15, 0.03, 0.05)
    boxed = with_box(b, grasp_probability=0.0)
    stopped = 0
    for seed in range(30):
        free, fi = plain["transition"].step(s, CLOSE, random.Random(seed))
        n, info = boxed["transition"].step(s, CLOSE, random.Random(seed))
        assert fi.grasp_attempt and info.grasp_attempt and not info.grasp_success
        gap = PlacedBox(b).circle_gap(n[OX], n[OY], 0.0375)
        assert gap >= -1e-9
        if PlacedBox(b).circle_gap(free[OX], free[OY], 0.0375) < 0:
            stopped += 1
            assert gap == pytest.approx(0.0, abs=1e-9) and n[OY] < free[OY]
        else:
            assert n == free
    assert stopped > 0


# A box at the far end of the working area, away from the arm's start.
FAR_BOX = on_table(1.02, -0.05, 0.04, 0.04, 0.10)


def test_change_flags_delete_states_in_the_box_and_flag_its_neighbours_only():
    tr = with_box(FAR_BOX)["transition"]
    q_in = reach(np.array([1.02, 0.0, TOP + 0.12]))  # the hand through the box
    q_near = reach(np.array([1.02, -0.25, TOP + 0.12]))  # the fingers 8 cm from it
    assert arm_gap(FAR_BOX, q_in) < -0.01 and 0.05 < arm_gap(FAR_BOX, q_near) < 0.1
    states = np.array(
        [
            state(object_xy=(0.72, -0.28), q=q_in),  # the arm inside
            state(object_xy=(1.02, -0.10)),  # the object overlaps the box
            state(object_xy=(0.72, -0.28), q=q_near),  # the arm one step from it
            state(object_xy=(1.02, -0.15)),  # the object one push from it
            state(object_xy=(0.72, -0.28)),  # everything far: the arm at its start
        ]
    )
    flags = tr.change_flags(BoxChange(add_boxes=[FAR_BOX]), states)
    assert flags.tolist() == [
        ChangeFlag.DELETED,
        ChangeFlag.DELETED,
        ChangeFlag.REWARD | ChangeFlag.TRANSITION,
        ChangeFlag.REWARD | ChangeFlag.TRANSITION,
        ChangeFlag.NONE,
    ]
    assert tr.impossible_batch(states).tolist() == [True, True, False, False, False]


def test_no_state_left_unflagged_moves_differently_with_the_box():
    # Soundness of the flags: from every state the flags leave alone, every action does the
    # same with and without the box, draw for draw. Arms scattered around a pose 25 cm from
    # the box, so that many lie just beyond the flags' reach.
    plain, boxed = components(), with_box(FAR_BOX)
    rng = np.random.default_rng(1)
    q0 = np.array(reach(np.array([0.95, -0.2, TOP + 0.12])))
    cases = [
        state(object_xy=(0.75, -0.25), q=tuple(q0 + rng.uniform(-0.25, 0.25, 6)))
        for _ in range(120)
    ]
    flags = boxed["transition"].change_flags(BoxChange(add_boxes=[FAR_BOX]), np.array(cases))
    untouched = [s for s, f in zip(cases, flags) if f == 0]
    assert 5 <= len(untouched) <= 30
    for s in untouched:
        for a in range(68):
            n0, i0 = plain["transition"].step(s, a, random.Random(a))
            n1, i1 = boxed["transition"].step(s, a, random.Random(a))
            assert n0 == n1 and i0 == i1


def test_a_bad_box_gives_a_clear_message_naming_the_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        f'extends = "{BOX_PROBLEM.as_posix()}"\n'
        "[[changes]]\nstep = 3\n"
        "add_boxes = [{ centre = [0.76, -0.22, 0.95], half_extents = [0.03, 0.03, 0.08] }]\n"
        "[[changes]]\nstep = 4\n"
        "add_boxes = [{ centre = [0.76, -0.22, 0.82], half_extents = [0.03, 0.0, 0.08] }]\n"
        "[[changes]]\nstep = 5\n"
        "add_boxes = [{ centre = [1.34, -0.22, 0.82], half_extents = [0.03, 0.03, 0.08] }]\n"
        "[[changes]]\nstep = 6\n"
        "add_boxes = [{ centre = [0.8, -0.2, 0.82], half_extents = [0.03, 0.03, 0.08],"
        ' yaw = "a" }]\n'
    )
    with pytest.raises(Exception) as err:
        load_problem(bad)
    text = str(err.value)
    assert "changes[0].add_boxes[0]: the box is not on the table: its bottom" in text
    assert "give centre z = 0.82" in text
    assert "changes[1].add_boxes[0].half_extents: the half extent along y is 0" in text
    assert "changes[2].add_boxes[0]: the box is not on the table: its corner" in text
    assert "changes[3].add_boxes[0].yaw" in text
    # and the model itself
    with pytest.raises(ValidationError, match="not on the table"):
        Box(centre=(0.9, -0.2, 0.80), half_extents=(0.03, 0.03, 0.03))
    with pytest.raises(ValidationError):
        Box(centre=(0.9, math.nan, 0.77), half_extents=(0.03, 0.03, 0.03))
    with pytest.raises(ValidationError):
        BoxChange(add_boxes=[])


def test_the_box_problem_resolves_and_the_change_reaches_both_models():
    loaded = load_problem(BOX_PROBLEM)
    (change,) = loaded.changes
    assert change.step == 2
    kinds = sorted(change.parts)
    assert kinds == [
        ("execution", "observation"),
        ("execution", "transition"),
        ("planning", "observation"),
        ("planning", "transition"),
    ]
    (b,) = change.parts[("planning", "transition")].add_boxes
    assert b.centre == (0.76, -0.22, 0.82) and b.half_extents == (0.035, 0.035, 0.08)


def test_rejuvenated_states_keep_out_of_the_box():
    b = on_table(0.90, -0.10, 0.02, 0.02, 0.05)
    c = components()
    ob = c["observation"]
    ob.apply_change(BoxChange(add_boxes=[b]))
    # particles beside the box; an observation right on it: redraws that land inside are
    # put back
    given = np.array([state(object_xy=(0.90, -0.16))] * 400)
    obs = np.array((0.90, -0.12) + RIGHT_START + (0.0, 0.0, 0.0))
    out = ob.consistent_states_batch(obs, given, np.random.default_rng(0))
    gaps = PlacedBox(b).circle_gap_batch(out[:, OX], out[:, OY], 0.0375)
    assert (gaps >= -0.001).all()


def test_the_world_holds_the_box_from_the_change_and_a_new_episode_clears_it():
    from pyoppt.problem.build import build

    loaded = load_problem(BOX_PROBLEM)
    built = build(loaded)
    world = built.execution.context.world
    assert boxes.world_boxes(world) == []
    before = world.render(width=160, height=120, **CAMERA).astype(int)
    (change,) = loaded.changes
    built.execution.transition.apply_change(change.parts[("execution", "transition")])
    assert boxes.world_boxes(world) == ["box_0"]
    # the world's exact (fcl) queries see it: the object is clear of it, a box inside it not
    assert world.distance("object", "box_0") > 0.05
    after = world.render(width=160, height=120, **CAMERA).astype(int)
    blue = (after[..., 2] - after[..., 0] > 60) & ~(before[..., 2] - before[..., 0] > 60)
    assert blue.sum() > 30  # the box, drawn blue, where there was none
    # the planning side never touches the world; a new episode's execution model clears it
    build(loaded, world=world)
    assert boxes.world_boxes(world) == []
    again = world.render(width=160, height=120, **CAMERA).astype(int)
    assert np.array_equal(again, before)


CAMERA = dict(target=(0.78, -0.15, 0.80), distance=1.75, yaw=-90.0, pitch=-58.0)


@pytest.fixture(scope="module")
def box_run(tmp_path_factory) -> Path:
    from pyoppt.cli import main

    out = tmp_path_factory.mktemp("movo_box") / "run"
    code = main(
        [
            "run",
            str(BOX_PROBLEM),
            "--out",
            str(out),
            "--quiet",
            "--set",
            "problem.steps=4",
            "--set",
            "solver.options.episodes=30",
            "--set",
            "problem.runs=1",
        ]
    )
    assert code == 0
    return out


def test_the_change_is_recorded_on_its_step(box_run):
    from pyoppt.running.recording import read_jsonl

    steps = read_jsonl(box_run / "steps.jsonl")
    with_changes = [s for s in steps if "changes" in s]
    assert [s["step"] for s in with_changes] == [2]
    (applied,) = with_changes[0]["changes"]["applied"]
    assert applied["add_boxes"][0]["centre"] == [0.76, -0.22, 0.82]


def test_playback_shows_the_box_from_the_step_it_appears(box_run):
    from pyoppt.lab.playback import open_playback

    pb = open_playback(box_run, 0, size=(240, 180))
    assert [len(c) for c in pb.changes] == [0, 0, 1, 1]
    figs = [pb.figure(i) for i in range(4)]
    for i, fig in enumerate(figs):
        (bel,) = [a for a in fig.axes if a.get_gid() == "belief"]
        has = [p for p in bel.patches if p.get_gid() == "box_0"]
        assert bool(has) == (i >= 2), i
    (bel,) = [a for a in figs[2].axes if a.get_gid() == "belief"]
    (poly,) = [p for p in bel.patches if p.get_gid() == "box_0"]
    ys, xs = poly.get_xy()[:, 0], poly.get_xy()[:, 1]  # the top view plots (y, x)
    assert xs.min() == pytest.approx(0.725) and ys.max() == pytest.approx(-0.185)
    # the scene: the box is in the pictures of steps 2 and 3 only
    imgs = [pb.scene_image(pb.steps[i]["state"], pb.changes[i]).astype(int) for i in range(4)]
    blue = [((im[..., 2] - im[..., 0]) > 60).sum() for im in imgs]
    assert blue[2] > blue[1] + 30 and blue[3] > blue[0] + 30
    # going back to an earlier frame takes the box away again
    assert np.array_equal(pb.scene_image(pb.steps[0]["state"], pb.changes[0]), imgs[0])


def test_a_planner_that_adapts_keeps_clear_of_the_box_where_one_that_ignores_it_does_not(
    tmp_path,
):
    # Three short episodes each (12 steps, 150 search episodes per step, 300 particles, seed
    # 1): the same true world, the box in the hand's way from step 2. Measured: adapt 4 box
    # collisions (all in one episode), ignore 18 (docs/results/changes.md has the full-length
    # comparison). About 9 CPU seconds for both.
    from pyoppt.cli import main
    from pyoppt.running.recording import read_jsonl

    hits = {}
    for mode in ("adapt", "ignore"):
        out = tmp_path / mode
        settings = {
            "problem.steps": "12",
            "problem.runs": "3",
            "solver.options.episodes": "150",
            "solver.options.min_particles": "300",
            "solver.options.on_change": mode,
            "output.save_particles": "false",
        }
        args = ["run", str(BOX_PROBLEM), "--out", str(out), "--quiet", "--seed", "1"]
        for k, v in settings.items():
            args += ["--set", f"{k}={v}"]
        assert main(args) == 0
        episodes = read_jsonl(out / "episodes.jsonl")
        assert len(episodes) == 3 and not any(e["invalidated_by_change"] for e in episodes)
        hits[mode] = sum(e["box_collisions"] for e in episodes)
    assert hits["ignore"] >= 10
    assert hits["adapt"] <= hits["ignore"] // 2


def test_the_box_decisions_agree_with_the_worlds_exact_queries():
    # MOVO's capsules against the box, and the world's python-fcl distance between the right
    # arm's URDF geometry and the box body: the same decisions, or a difference the capsule
    # model's design allows (test_world_agrees: a capsule's round ends stick out up to the
    # largest link radius, the URDF's palm rim up to PALM_RIM beyond MOVO's hand).
    pytest.importorskip("fcl")
    from pyoppt.problem.build import build
    from pyoppt_movo.robot import geometry
    from pyoppt_movo.robot.kinematics import ACTUATED_JOINT_NAMES
    from pyoppt_movo.scene import PALM_RADIUS

    loaded = load_problem(BOX_PROBLEM)
    built = build(loaded)
    world = built.execution.context.world
    b = on_table(0.90, -0.20, 0.05, 0.03, 0.09, yaw=0.5)
    built.execution.transition.apply_change(BoxChange(add_boxes=[b]))
    links = [
        f"right_{n}"
        for n in (
            "shoulder_link",
            "arm_half_1_link",
            "arm_half_2_link",
            "forearm_link",
            "wrist_spherical_1_link",
            "wrist_spherical_2_link",
            "gripper_base_link",
            "gripper_finger1_link",
            "gripper_finger2_link",
        )
    ]
    rng = np.random.default_rng(11)
    q0 = np.array(reach(np.array([0.90, -0.30, TOP + 0.12])))
    agree = hits = 0
    largest_end = max(geometry.LINK_RADIUS.values())
    palm_rim = PALM_RADIUS * (math.sqrt(2.0) - 1.0)
    try:
        for _ in range(60):
            q = q0 + rng.uniform(-0.3, 0.3, 6)
            movo = arm_gap(b, q)
            hits += movo < 0
            joints = {"robot": {f"right_{n}": float(v) for n, v in zip(ACTUATED_JOINT_NAMES, q)}}
            fcl = world.distance("robot", "box_0", links, joints=joints, max_distance=1.0)
            if (movo < 0) == (fcl < 0):
                agree += 1
            elif movo < 0:
                assert fcl <= largest_end + 1e-5, (movo, fcl)
            else:
                assert movo <= palm_rim + 1e-5, (movo, fcl)
    finally:
        boxes.sync_world(world, [])
    print("box decisions agree in", agree, "of 60;", hits, "MOVO collisions")
    assert agree >= 50 and 10 <= hits <= 50
