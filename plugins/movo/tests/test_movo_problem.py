"""The MOVO problem files, its world, its episode records and its heuristic-table command.
(The wall study's experiment files are tested with the study, studies/wall_behaviour/tests.)"""

from __future__ import annotations

import json
import random
from pathlib import Path

import numpy as np
import pytest
from movo_helpers import components, context, state

from pyoppt.cli import main
from pyoppt.problem.config import load_problem
from pyoppt.running.recording import read_jsonl
from pyoppt_movo.components import BeliefOptions, MovoInitialBelief
from pyoppt_movo.scene import CLOSE, OPEN, WALL_DOWN

ROOT = Path(__file__).resolve().parents[3]
MOVO = ROOT / "problems" / "movo_2arm.toml"


def test_episode_metrics_number_steps_from_zero():
    parts = components()
    tr, te = parts["transition"], parts["terminal"]
    rand = random.Random(0)
    s = state()
    trajectory = []
    for a in (0, 5, WALL_DOWN, OPEN, CLOSE, 3):
        n, info = tr.step(s, a, rand)
        info = info._replace(table_hit=False, left_arm_hit=False, pushed=(a == 5))
        if a == 3:
            info = info._replace(table_hit=True, left_arm_hit=True)
        trajectory.append(
            {
                "state": s,
                "action": a,
                "next_state": n,
                "observation": None,
                "reward": 0.0,
                "info": info,
            }
        )
        s = n
    m = te.episode_metrics(trajectory)
    assert m["wall_down_step"] == 2 and m["first_close_step"] == 4
    assert m["grasped"] is False and m["out_of_bounds"] is False
    assert m["object_start_xy"] == [0.9, -0.1] and m["collisions"] == 3
    # what any MOVO user reads of an episode; the wall study adds its own fields with its
    # package (studies/wall_behaviour)
    assert set(m) == {
        "wall_down_step",
        "first_close_step",
        "wall_at_first_close",
        "wall_actions",
        "grasped",
        "out_of_bounds",
        "collisions",
        "box_collisions",
        "object_start_xy",
    }
    empty = te.episode_metrics(
        [
            {
                "state": state(),
                "action": 0,
                "next_state": state(),
                "observation": None,
                "reward": 0.0,
                "info": tr.step(state(), 0, rand)[1],
            }
        ]
    )
    assert empty["wall_down_step"] is None and empty["first_close_step"] is None


def test_variants_hold_only_what_they_change():
    base = load_problem(MOVO)
    ball = load_problem(ROOT / "problems" / "movo_2arm_ball.toml")
    nowall = load_problem(ROOT / "problems" / "movo_2arm_nowall.toml")
    dist = load_problem(ROOT / "problems" / "movo_2arm_distance.toml")
    assert ball.options["planning"]["transition"].grasp_probability == 0.5
    assert ball.options["planning"]["heuristic"].grasp_probability == 0.5  # shared via [model]
    assert base.options["planning"]["transition"].grasp_probability == 0.8
    assert nowall.options["planning"]["transition"].wall_actions is False
    assert nowall.options["execution"]["transition"].wall_actions is False
    assert dist.classes["planning"]["heuristic"].name == "movo_distance"
    for p in (ball, nowall, dist):
        assert p.data["solver"] == base.data["solver"]


def test_the_push_split_is_one_model_value_for_the_transition_and_the_chain():
    from pyoppt_movo import markov_chain as mc

    base = load_problem(MOVO)
    assert base.data["model"]["push_split"] == [0.25, 0.5, 0.25]
    for role in ("planning", "execution"):
        assert base.options[role]["transition"].push_split == (0.25, 0.5, 0.25)
    assert base.options["planning"]["heuristic"].push_split == (0.25, 0.5, 0.25)
    other = load_problem(MOVO, ["model.push_split=[0.1, 0.2, 0.7]"])
    assert other.options["planning"]["transition"].push_split == (0.1, 0.2, 0.7)
    assert other.options["planning"]["heuristic"].push_split == (0.1, 0.2, 0.7)
    assert mc.chain(0.8, False, split=(0.1, 0.2, 0.7)).split == (0.1, 0.2, 0.7)
    # A leaf with the hand closed on nothing is charged the step that reopens it (the reward's
    # -700 falls only if OPEN does not follow); a failed attempt of the chain costs that step
    # and, with reach, the way back to the window (docs/movo.md, "Reach").
    heuristic = base.options["planning"]["heuristic"]
    assert heuristic.reopen_cost == -base.options["execution"]["reward"].step == 50
    assert heuristic.reach and heuristic.failed_attempt_cost == 350


@pytest.mark.parametrize(
    "bad,says",
    [
        ("[0.5, 0.5, 0.5]", "(sum 1.5)"),
        ("[0.5, 0.5]", "got 2 numbers"),
        ("[-0.5, 1, 0.5]", "got [-0.5, 1.0, 0.5]"),
    ],
)
def test_a_bad_push_split_in_the_problem_file_says_what_it_must_be(capsys, bad, says):
    assert main(["check", str(MOVO), "--set", f"model.push_split={bad}"]) != 0
    err = capsys.readouterr()
    text = err.out + err.err
    for where in ("planning.transition.options.push_split", "planning.heuristic.options"):
        assert where in text
    assert "push_split must be three non-negative numbers summing to 1" in text and says in text


def test_object_xy_moves_the_prior_and_the_true_start(tmp_path):
    out = tmp_path / "edge"
    assert (
        main(
            [
                "run",
                str(MOVO),
                "--runs",
                "1",
                "--out",
                str(out),
                "--quiet",
                "--set",
                "problem.steps=2",
                "--set",
                "solver.options.episodes=20",
                "--set",
                "solver.options.min_particles=100",
                "--set",
                "planning.initial_belief.options.object_xy=[0.9,0.06]",
            ]
        )
        == 0
    )
    (ep,) = read_jsonl(out / "episodes.jsonl")
    x, y = ep["object_start_xy"]
    assert abs(x - 0.9) <= 0.03 and abs(y - 0.06) <= 0.03
    steps = read_jsonl(out / "steps.jsonl")
    particles = np.array(steps[0]["particles"])
    assert abs(particles[:, 1].mean() - 0.06) < 0.01
    for key in ("wall_down_step", "first_close_step", "grasped", "out_of_bounds", "collisions"):
        assert key in ep


def test_the_world_holds_robot_table_and_object():
    from pyoppt.problem.build import make_world
    from pyoppt_movo.robot.kinematics import ACTUATED_JOINT_NAMES, EE, arm
    from pyoppt_movo.scene import RIGHT_START, WALL_CONFIG

    world = make_world(load_problem(MOVO))
    assert set(world.bodies) == {"robot", "table", "object"}
    world.set_joints("robot", ["right_" + j for j in ACTUATED_JOINT_NAMES], RIGHT_START)
    world.set_joints("robot", ["left_" + j for j in ACTUATED_JOINT_NAMES], WALL_CONFIG)
    pos, _ = world.link_pose("robot", "right_ee_link")
    assert pos == pytest.approx(arm("right").fk6(RIGHT_START)[0][EE], abs=1e-6)
    # The lowered wall lies just above the table, and the object stands on it.
    for link in ("left_forearm_link", "left_wrist_spherical_2_link", "left_gripper_base_link"):
        assert 0 < world.distance("robot", "table", link_a=link) < 0.02
    assert world.distance("object", "table") == pytest.approx(0.0, abs=2e-3)
    img = world.render(width=120, height=90)
    red = (img[..., 0] > 150) & (img[..., 1] < 60) & (img[..., 2] < 60)
    assert red.sum() > 5


def test_heuristic_table_command_prints_the_chain(capsys):
    from pyoppt_movo.markov_chain import value_table

    assert (
        main(["movo", "heuristic-table", "--p", "0.5", "--wall", "down", "--format", "json"]) == 0
    )
    rows = json.loads(capsys.readouterr().out)
    assert np.allclose(rows, value_table(0.5, True)) and len(rows) == 5


def test_a_start_by_the_area_border_is_drawn_inside_the_area_and_uniform_on_what_is_left():
    ctx = context()
    area_x, area_y = BeliefOptions().area_x, BeliefOptions().area_y
    # 0.025 m from the far corner: an uncut +-0.03 box would start 1 in 12 draws out of bounds
    near = MovoInitialBelief(BeliefOptions(object_xy=(1.08, -0.275)), ctx)
    s = near.draw_batch(20_000, np.random.default_rng(3))
    assert s[:, 0].max() <= area_x[1] and s[:, 1].min() >= area_y[0]
    assert s[:, 0].min() == pytest.approx(1.05, abs=1e-3) and s[:, 1].max() == pytest.approx(
        -0.245, abs=1e-3
    )
    # uniform on the cut box: x on 1.05..1.10, mean 1.075, y on -0.30..-0.245, mean -0.2725
    assert s[:, 0].mean() == pytest.approx(1.075, abs=1e-3)
    assert s[:, 1].mean() == pytest.approx(-0.2725, abs=1e-3)
    # away from the border nothing changes, not even the draws
    mid = MovoInitialBelief(BeliefOptions(object_xy=(0.9, -0.1)), ctx)
    u = np.random.default_rng(5).uniform(-1, 1, (50, 2))
    np.testing.assert_array_equal(
        mid.draw_batch(50, np.random.default_rng(5))[:, :2], np.array([0.9, -0.1]) + u * 0.03
    )


def test_a_start_outside_the_working_area_says_where_the_area_is(capsys):
    assert (
        main(["check", str(MOVO), "--set", "planning.initial_belief.options.object_xy=[1.2, 0]"])
        != 0
    )
    err = capsys.readouterr()
    text = err.out + err.err
    assert "planning.initial_belief.options" in text
    assert "object_xy [1.2, 0.0] is outside the working area (x 0.7..1.1, y -0.3..0.1)" in text
