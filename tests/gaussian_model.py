"""A one-dimensional linear-Gaussian POMDP with a known posterior, for the belief update.

The state x starts as N(0, 1) and stays where it is; the one action "sense" observes
o = x + N(0, noise^2). After one observation the posterior is N(o / (1 + noise^2),
noise^2 / (1 + noise^2)).
"""

from __future__ import annotations

import math
import random

import numpy as np
from pydantic import Field

from pyoppt.contracts.components import (
    InitialBelief,
    ModelContext,
    Observation,
    Options,
    Reward,
    Terminal,
    Transition,
)
from pyoppt.contracts.model import Model
from pyoppt.contracts.spaces import ActionSpace, Dimension, Space


class Rest(Transition):
    name = "gaussian_rest"

    def __init__(self, options, context):
        super().__init__(options, context)
        self.state_space = Space.of(Dimension("x"))
        self.action_space = ActionSpace(("sense",))

    def step_batch(self, states, actions, rng):
        return states.copy(), {}

    def step(self, state, action, rand):
        return state, None


class NoiseOptions(Options):
    noise: float = Field(1.0, gt=0)


class Sensor(Observation):
    name = "gaussian_sensor"
    Options = NoiseOptions

    def __init__(self, options, context):
        super().__init__(options, context)
        self.observation_space = Space.of(Dimension("o"))

    def sample_batch(self, next_states, actions, rng):
        return next_states + rng.normal(0.0, self.options.noise, next_states.shape)

    def sample(self, next_state, action, rand: random.Random):
        return (next_state[0] + rand.gauss(0.0, self.options.noise),)

    def likelihood_batch(self, observation, next_states, actions):
        z = (next_states[:, 0] - observation[0]) / self.options.noise
        return np.exp(-0.5 * z * z) / (self.options.noise * math.sqrt(2 * math.pi))


class Cost(Reward):
    name = "gaussian_cost"

    def reward_batch(self, states, actions, next_states, info):
        return np.full(len(states), -1.0)

    def reward(self, state, action, next_state, info):
        return -1.0


class Never(Terminal):
    name = "gaussian_never"

    def is_terminal_batch(self, next_states, info):
        return np.zeros(len(next_states), bool)

    def is_terminal(self, next_state, info):
        return False


class Prior(InitialBelief):
    name = "gaussian_prior"

    def draw_batch(self, n, rng):
        return rng.normal(0.0, 1.0, (n, 1))


def build_gaussian(noise: float = 1.0) -> Model:
    ctx = ModelContext(problem="gaussian", role="planning", discount=0.95)
    tr = Rest(Rest.Options(), ctx)
    ctx.state_space, ctx.action_space = tr.state_space, tr.action_space
    ob = Sensor(NoiseOptions(noise=noise), ctx)
    ctx.observation_space = ob.observation_space
    return Model(
        ctx,
        tr,
        ob,
        Cost(Cost.Options(), ctx),
        Never(Never.Options(), ctx),
        Prior(Prior.Options(), ctx),
        None,
    )
