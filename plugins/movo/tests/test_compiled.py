"""The compiled single-state path (pyoppt_movo.compiled) against the plain-Python reference it
replaces in the tree search: the same numbers, bit for bit, on random states and every action.

The reference is the code as it was: ``MovoWall.step_reference`` (plain-Python forward
kinematics, capsule checks and push), and the heuristic with ``reference_pose`` (the generated
Python forward kinematics) in place of the compiled pose. Equality is ``==`` on tuples of
floats: no tolerance.
"""

from __future__ import annotations

import random
from collections import Counter
from pathlib import Path

import pytest
from movo_helpers import components, reach, state

from pyoppt_movo import compiled
from pyoppt_movo.components import MovoMarkovChain, reference_pose
from pyoppt_movo.robot import make_fk_compiled
from pyoppt_movo.robot.kinematics import arm
from pyoppt_movo.scene import HOME, N_ARM_ACTIONS, RIGHT_START, WALL_CONFIG
from pyoppt_movo.transition import INFO_FIELDS


def random_states(n: int, seed: int) -> list[tuple]:
    """States around the start, around a hand low over the table and around the lowered wall,
    with the object anywhere near the working area: every collision path runs."""
    rs = random.Random(seed)
    q_table = reach((0.85, -0.3, 0.74 + 0.065))
    q_wall = reach((0.95, 0.095, 0.80))
    out = []
    for i in range(n):
        base = (RIGHT_START, q_table, q_wall)[i % 3]
        spread = rs.choice((0.05, 0.3, 1.0))
        q = tuple(v + rs.uniform(-spread, spread) for v in base)
        wall = int(i % 3 == 2 or rs.random() < 0.3)
        s = list(state(object_xy=(rs.uniform(0.6, 1.2), rs.uniform(-0.45, 0.2)), q=q, wall=wall))
        s[19] = float(rs.random() < 0.2)  # gripper
        out.append(tuple(s))
    return out


@pytest.mark.parametrize("options", [{}, {"control_noise": 0.0, "substeps": 5}])
def test_compiled_arm_move_is_the_reference_step(options):
    c = components(**options)
    tr, rw, term = c["transition"], c["reward"], c["terminal"]
    flags: Counter = Counter()
    seeds = random.Random(7)
    for s in random_states(150, seed=3):
        for a in range(tr.action_space.n):
            seed = seeds.getrandbits(64)
            r_new, r_ref = random.Random(seed), random.Random(seed)
            n_new, i_new = tr.step(s, a, r_new)
            n_ref, i_ref = tr.step_reference(s, a, r_ref)
            assert n_new == n_ref, (s, a)
            assert tuple(i_new) == tuple(i_ref), (s, a)
            assert type(i_new) is type(i_ref)
            assert r_new.random() == r_ref.random()  # the same numbers drawn
            assert rw.reward(s, a, n_new, i_new) == rw.reward(s, a, n_ref, i_ref)
            assert term.is_terminal(n_new, i_new) == term.is_terminal(n_ref, i_ref)
            if a < N_ARM_ACTIONS:
                for f in ("table_hit", "left_arm_hit", "pushed", "out_of_bounds"):
                    flags[f] += bool(getattr(i_ref, f))
    # every path of the arm move ran, many times
    assert flags["table_hit"] > 100 and flags["left_arm_hit"] > 20 and flags["pushed"] > 100
    assert flags["out_of_bounds"] > 100


def test_with_boxes_on_the_table_the_step_is_the_reference():
    from pyoppt_movo.box import Box, BoxChange

    tr = components()["transition"]
    box = Box(centre=(0.95, -0.2, 0.74 + 0.05), half_extents=(0.05, 0.05, 0.05))
    tr.apply_change(BoxChange(add_boxes=[box]))
    for s in random_states(6, seed=5):
        for a in range(0, N_ARM_ACTIONS, 7):
            n1, i1 = tr.step(s, a, random.Random(1))
            n2, i2 = tr.step_reference(s, a, random.Random(1))
            assert (n1, tuple(i1)) == (n2, tuple(i2))


def test_compiled_pose_is_the_python_forward_kinematics():
    rs = random.Random(11)
    lo, hi = arm("right").lower6, arm("right").upper6
    for _ in range(3000):
        q = tuple(rs.uniform(a, b) for a, b in zip(lo, hi))
        assert compiled.pose(q) == reference_pose(q)
    for q in (RIGHT_START, HOME, WALL_CONFIG):
        assert compiled.pose(tuple(q)) == reference_pose(tuple(q))


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"distance": "window", "cone": 1.0, "failed_attempt_cost": 50.0},
        {"distance": "window", "grasp_probability": 0.5},
    ],
)
def test_heuristic_values_are_the_reference(options):
    ctx = components()["context"]
    fast = MovoMarkovChain(MovoMarkovChain.Options(**options), ctx)
    ref = MovoMarkovChain(MovoMarkovChain.Options(**options), ctx)
    ref._pose = reference_pose
    for s in random_states(600, seed=13):
        assert fast.value(s) == ref.value(s), s
        assert fast.approach_distance(s) == ref.approach_distance(s)


def test_info_fields_are_unchanged():
    # the compiled step fills StepInfo positionally
    assert INFO_FIELDS == (
        "table_hit",
        "left_arm_hit",
        "pushed",
        "grasp_attempt",
        "grasp_success",
        "out_of_bounds",
        "ee",
        "approach",
        "closing",
        "ee_down",
        "box_hit",
    )


def test_generated_forward_kinematics_module_is_up_to_date():
    # after a URDF change: python -m pyoppt_movo.robot.make_fk_compiled
    assert make_fk_compiled.FK_MODULE.read_text() == make_fk_compiled.fk_module_source()


def _sample_reference(ob, s, rand):
    """movo_sensors.sample as it was (a generator expression for the encoders)."""
    a, e = ob.options.object_noise, ob.options.encoder_noise
    r = rand.random
    return (
        (s[0] + (2 * r() - 1) * a, s[1] + (2 * r() - 1) * a)
        + tuple(s[6 + j] + (2 * r() - 1) * e for j in range(6))
        + (s[18], s[19], s[20])
    )


def test_observation_sample_is_the_reference():
    ob = components()["observation"]
    for i, s in enumerate(random_states(300, seed=17)):
        r1, r2 = random.Random(i), random.Random(i)
        assert ob.sample(s, 0, r1) == _sample_reference(ob, s, r2)
        assert r1.random() == r2.random()


def test_a_planned_episode_is_the_one_the_reference_plans(tmp_path, monkeypatch):
    # End to end: ABT at a fixed budget, once on the compiled path and once on the reference
    # (MovoWall.step_reference for every step, the Python pose in the heuristic): the same
    # actions, states, observations, rewards and root action values with their visit counts.
    from pyoppt.cli import main
    from pyoppt.running.recording import read_jsonl
    from pyoppt_movo.transition import MovoWall

    problem = Path(__file__).resolve().parents[3] / "problems" / "movo_2arm.toml"

    def run(out):
        args = ["run", str(problem), "--runs", "1", "--out", str(out), "--quiet"]
        for s in ("problem.steps=3", "solver.options.episodes=300"):
            args += ["--set", s]
        assert main(args) == 0
        keys = ("action", "state", "next_state", "observation", "reward")
        return [
            ({k: r[k] for k in keys}, r["solver"]["action_values"])
            for r in read_jsonl(out / "steps.jsonl")
        ]

    fast = run(tmp_path / "compiled")
    calls = Counter()

    def step(self, *args):
        calls["step"] += 1
        return MovoWall.step_reference(self, *args)

    def pose(q):
        calls["pose"] += 1
        return reference_pose(q)

    monkeypatch.setattr(MovoWall, "step", step)
    monkeypatch.setattr(compiled, "pose", pose)
    ref = run(tmp_path / "reference")
    assert calls["step"] > 900 and calls["pose"] > 300  # the reference planned it
    assert len(fast) == 3 and fast == ref
