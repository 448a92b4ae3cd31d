"""The step limit and the ball (issue 16, section 2; docs/results/movo.md, "The step-limit
effect").

In the wall study's fourth sweep 60 of the ball's 163 grasps came at step 40, the last one, and
58 of those 60 episodes closed the hand there for the first time. These tests hold what that
turned out to be: the limit never counts as a success (an episode that runs out is a failure;
a success is a grasp), the planner knows how many steps are left (at the last one a CLOSE is
worth its immediate reward and nothing else is worth anything), and the cause, the reward
before issue 16, which charged -700 on the failing CLOSE itself: with it the planner waits
beside a ball that is mostly in the grasp window and closes only when the limit cuts the
future off; with the seed's reward (-700 only on a step after a failed CLOSE that does not
reopen the hand) it closes at once. (The emulated old model changes the reward and the
heuristic's failed-attempt cost, as d760b21 and 534eb7f changed them; the push split and the
rest are today's.)"""

from __future__ import annotations

import json
import random
from pathlib import Path

import numpy as np
import pytest
from movo_helpers import in_front, reach, state

from pyoppt.cli import main
from pyoppt.contracts.model import Model
from pyoppt.problem.build import build
from pyoppt.problem.config import load_problem
from pyoppt_movo.components import MovoMarkovChain, MovoReward
from pyoppt_movo.scene import CLOSE, GRASP, GRIPPER, OPEN

ROOT = Path(__file__).resolve().parents[3]
BALL = ROOT / "problems" / "movo_2arm_ball.toml"


def test_an_episode_that_runs_out_of_steps_is_no_success(tmp_path):
    out = tmp_path / "run"
    sets = ["problem.steps=3", "solver.options.episodes=30", "solver.options.min_particles=100"]
    args = ["run", str(BALL), "--runs", "1", "--seed", "1", "--out", str(out), "--quiet"]
    assert main(args + [a for s in sets for a in ("--set", s)]) == 0
    (episode,) = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    # three steps from the start cannot reach the ball: the limit ends the episode, unsuccessful
    assert episode["steps"] == 3
    assert episode["success"] is False and episode["terminated"] is False
    assert episode["grasped"] is False


class RewardBeforeIssue16(MovoReward):
    """The reward as it was until issue 16: -700 whenever the *next* state has the hand closed
    on nothing and the action is not OPEN, so on the failing CLOSE itself."""

    def reward(self, state, action, next_state, info):
        r = super().reward(state, action, next_state, info)
        o = self.options
        if state[GRIPPER] == 1 and not state[GRASP] and action != OPEN:
            r -= o.closed_empty  # the seed's term, taken back
        if next_state[GRIPPER] == 1 and not next_state[GRASP] and action != OPEN:
            r += o.closed_empty
        return r


class HeuristicBeforeIssue16(MovoMarkovChain):
    """The chain with k = 750, as the problem file set it with that reward, which valued a
    leaf whose hand is closed on nothing as an open one (the reward charged the miss)."""

    def value(self, state):
        v = super().value(state)
        if state[GRIPPER] and not state[GRASP]:
            v += self._reopen
        return v


#: The ball's heuristic option as the problem file set it until issue 16.
OLD_HEURISTIC = "planning.heuristic.options.failed_attempt_cost=750.0"


def planner(old: bool, episodes: int = 6300):
    sets = [f"solver.options.episodes={episodes}", "solver.options.action_values_reported=68"]
    loaded = load_problem(BALL, sets + ([OLD_HEURISTIC] if old else []))
    built = build(loaded)
    if old:
        m = built.planning
        reward = RewardBeforeIssue16(m.reward.options, m.context)
        heuristic = HeuristicBeforeIssue16(m.heuristic.options, m.context)
        planning = Model(
            context=m.context,
            transition=m.transition,
            observation=m.observation,
            reward=reward,
            terminal=m.terminal,
            initial_belief=m.initial_belief,
            heuristic=heuristic,
        )
        solver = type(built.solver)(built.solver.options, planning)
        return solver, planning
    return built.solver, built.planning


def ball_in_the_window_mostly(n: int = 1000, seed: int = 0) -> list[tuple]:
    """A belief over a ball resting in front of a level hand in the centre cell, the wall down
    (so that lowering it is no longer a choice): the hand known (as after a few waits), the
    ball uniform over +-1 cm around a point 1.5 cm beyond the grasp point and 0.9 cm to the
    side, so that 79 % of it lies in the grasp window (3.75 cm deep, 3 cm wide). The ball is
    two columns from the wall, where p stays 0.5. Run from the far key cell at 6,300 search
    episodes a step, the code before issue 16 passed over beliefs like this one (0.6 to 0.9 of
    the particles in the window) for 15 steps and more (docs/results/movo.md)."""
    q = reach(np.array([0.86, -0.14, 0.74 + 0.10]))
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        xy = in_front(
            q, along=0.015 + rng.uniform(-0.01, 0.01), side=0.009 + rng.uniform(-0.01, 0.01)
        )
        out.append(state(object_xy=xy, q=q, wall=1))
    return out


def in_window_share(model, particles) -> float:
    from pyoppt_movo import compiled

    tr = model.transition
    inside = 0
    for s in particles:
        ee, ax, cl, _ = compiled.pose(s[6:12])
        inside += tr.in_window(s[0], s[1], ee, ax, cl)
    return inside / len(particles)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_with_the_seeds_reward_the_planner_closes_on_the_ball_at_once(seed):
    solver, model = planner(old=False)
    particles = ball_in_the_window_mostly()
    assert 0.75 < in_window_share(model, particles) < 0.85
    solver.reset(np.random.default_rng(seed), particles)
    action, stats = solver.plan(40)  # the first step: the limit is 40 steps away
    assert action == CLOSE, stats["action_values"][:3]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_with_the_reward_before_issue_16_it_waits_until_the_last_step(seed):
    solver, model = planner(old=True)
    particles = ball_in_the_window_mostly()
    solver.reset(np.random.default_rng(seed), particles)
    action, stats = solver.plan(40)
    values = {v["action"]: v["value"] for v in stats["action_values"]}
    assert action != CLOSE and values["close"] < max(values.values())
    # the last step: nothing after it, so only the CLOSE's own reward counts (0.5 x 79 % of
    # +2000, -700 when it fails, -50: about 320), and every other action is worth its -50
    solver.reset(np.random.default_rng(seed), particles)
    action, stats = solver.plan(1)
    assert action == CLOSE
    others = [v["value"] for v in stats["action_values"] if v["action"] != "close"]
    assert max(others) == pytest.approx(-50.0)


def _after_a_failed_close(n: int = 600, seed: int = 0):
    """A belief over the ball beside the window, as a CLOSE that left the hand empty and the
    ball where it was leaves it: the ball uniform over +-1 cm around a point 1.5 cm beyond the
    grasp point and 1.2 cm to the side, the hand known to +-1 mrad, split into the states with
    the ball outside the window (the ones that CLOSE left) and those inside; and an observation
    of it."""
    from movo_helpers import components

    sensors = components()["observation"]
    q = np.array(reach(np.array([0.86, -0.14, 0.74 + 0.10])))
    rng = random.Random(seed)
    rows = []
    for _ in range(n):
        qi = tuple(q + np.array([rng.uniform(-0.001, 0.001) for _ in range(6)]))
        xy = in_front(
            q, along=0.015 + rng.uniform(-0.01, 0.01), side=0.012 + rng.uniform(-0.01, 0.01)
        )
        rows.append(state(object_xy=xy, q=qi))
    rows = np.array(rows)
    inside = sensors.in_window_batch(rows)
    centre = in_front(q, along=0.015, side=0.012)
    observation = np.concatenate([centre, q, [0.0, 0.0, 0.0]])
    return sensors, rows[~inside], rows[inside], observation


def test_redrawn_states_stay_on_their_side_of_the_grasp_window():
    from pyoppt_movo.components import MovoSensors

    sensors, outside, inside, o = _after_a_failed_close()
    assert len(outside) > 100 and len(inside) > 100
    rng = np.random.default_rng(1)
    made = sensors.consistent_states_batch(o, outside, rng)
    assert not sensors.in_window_batch(made).any()
    made = sensors.consistent_states_batch(o, inside, rng)
    assert sensors.in_window_batch(made).all()
    # without it the uniform redraw puts a share of the ruled-out states back into the window
    # (the planner then closed and reopened the hand every other step beside the ball)
    blind = MovoSensors(MovoSensors.Options(keep_window_side=False), sensors.context)
    share = blind.in_window_batch(blind.consistent_states_batch(o, outside, rng)).mean()
    assert share > 0.1
    # and the redraw still spreads the states over the observation's box cut to their extent
    made = sensors.consistent_states_batch(o, outside, rng)
    assert made[:, 0].std() > 0.5 * outside[:, 0].std()
