"""Tiger: state (tiger_side, opened), actions listen / open_left / open_right.

``tiger_side`` is 0 (left) or 1 (right); ``opened`` is 0 while both doors are shut, 1 once the
safe door was opened and 2 once the tiger's was; either opening ends the episode. Each component
offers the batched numpy methods and the fast single-state ones.
"""

from __future__ import annotations

import random

import numpy as np
from pydantic import Field

from pyoppt.contracts.components import (
    Heuristic,
    InitialBelief,
    Observation,
    Options,
    Reward,
    Terminal,
    Transition,
)
from pyoppt.contracts.spaces import ActionSpace, Dimension, Space

LISTEN, OPEN_LEFT, OPEN_RIGHT = 0, 1, 2


class TigerTransition(Transition):
    """Tiger: opening a door ends the episode; listening changes nothing."""

    reads_state = ("tiger_side", "opened")

    name = "tiger_transition"

    def __init__(self, options, context):
        super().__init__(options, context)
        self.state_space = Space.of(
            Dimension("tiger_side", 0, 1, discrete=True), Dimension("opened", 0, 2, discrete=True)
        )
        self.action_space = ActionSpace(("listen", "open_left", "open_right"))

    def step_batch(self, states, actions, rng):
        nxt = states.copy()
        safe = np.where(states[:, 0] == 1, OPEN_LEFT, OPEN_RIGHT)
        nxt[:, 1] = np.where(actions == LISTEN, states[:, 1], np.where(actions == safe, 1, 2))
        return nxt, {}

    def step(self, state, action, rand):
        if action == LISTEN:
            return state, None
        safe = OPEN_LEFT if state[0] == 1 else OPEN_RIGHT
        return (state[0], 1 if action == safe else 2), None


class SensorOptions(Options):
    accuracy: float = Field(
        0.85, ge=0.5, le=1.0, description="probability of hearing the tiger on its true side"
    )


class TigerObservation(Observation):
    """Tiger: after listening, hear left (0) or right (1); opening a door observes 2."""

    reads_state = ("tiger_side", "opened")

    name = "tiger_observation"
    Options = SensorOptions

    def __init__(self, options, context):
        super().__init__(options, context)
        self.observation_space = Space.of(Dimension("heard", 0, 2, discrete=True))
        self.accuracy = options.accuracy

    def sample_batch(self, next_states, actions, rng):
        correct = rng.random(len(next_states)) < self.accuracy
        heard = np.where(correct, next_states[:, 0], 1 - next_states[:, 0])
        return np.where(actions == LISTEN, heard, 2).reshape(-1, 1)

    def likelihood_batch(self, observation, next_states, actions):
        o = int(observation[0])
        if o == 2:
            return (actions != LISTEN).astype(float)
        hit = np.where(next_states[:, 0] == o, self.accuracy, 1 - self.accuracy)
        return np.where(actions == LISTEN, hit, 0.0)

    def sample(self, next_state, action, rand: random.Random):
        if action != LISTEN:
            return (2,)
        side = next_state[0]
        return (side,) if rand.random() < self.accuracy else (1 - side,)


class RewardOptions(Options):
    listen_cost: float = Field(-1.0, le=0, description="reward of listening")
    treasure: float = Field(10.0, description="reward of opening the door without the tiger")
    tiger: float = Field(-100.0, description="reward of opening the tiger's door")


class TigerReward(Reward):
    """Tiger: -1 to listen, +10 for the safe door, -100 for the tiger's."""

    reads_state = ("tiger_side", "opened")

    name = "tiger_reward"
    Options = RewardOptions

    def reward_batch(self, states, actions, next_states, info):
        o = self.options
        opened = next_states[:, 1]
        return np.where(
            actions == LISTEN, o.listen_cost, np.where(opened == 1, o.treasure, o.tiger)
        )

    def reward(self, state, action, next_state, info):
        o = self.options
        if action == LISTEN:
            return o.listen_cost
        return o.treasure if next_state[1] == 1 else o.tiger


class TigerTerminal(Terminal):
    """Tiger: a door opened ends the episode; the safe door is a success."""

    success_means = "opened the safe door"

    reads_state = ("tiger_side", "opened")

    name = "tiger_terminal"

    def is_terminal_batch(self, next_states, info):
        return next_states[:, 1] != 0

    def is_terminal(self, next_state, info):
        return next_state[1] != 0

    def is_success(self, next_state, info):
        return next_state[1] == 1


class TigerBelief(InitialBelief):
    """Tiger: behind either door with probability 1/2."""

    reads_state = ("tiger_side", "opened")

    name = "tiger_initial_belief"

    def draw_batch(self, n, rng):
        return np.stack([rng.integers(2, size=n), np.zeros(n, dtype=np.int64)], axis=1)


class TigerHeuristic(Heuristic):
    """Tiger: the value of listening forever, a pessimistic but safe leaf estimate."""

    reads_state = ("tiger_side", "opened")

    name = "tiger_listen_value"

    def value(self, state):
        return 0.0 if state[1] else -1.0 / (1.0 - self.context.discount)

    def value_batch(self, states):
        return np.where(states[:, 1] != 0, 0.0, -1.0 / (1.0 - self.context.discount))
