"""A POMDP model assembled from components, with both call shapes available.

The solver and the runner never care which shape a component implements: :class:`Model` offers
the batched calls and one composed single-state ``simulate`` for the tree search, adapting
whatever a component lacks. Adapters are built once, when the model is assembled, so the hot path
is a plain chain of bound-method calls.
"""

from __future__ import annotations

import random
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from pyoppt.contracts.components import (
    Component,
    Heuristic,
    InitialBelief,
    ModelContext,
    Observation,
    Reward,
    Terminal,
    Transition,
    overrides,
)
from pyoppt.contracts.errors import PluginError

StepFn = Callable[[tuple, int, random.Random], tuple[tuple, tuple, float, bool, Any]]


def _seed_generator(rand: random.Random) -> np.random.Generator:
    # Single-state adapters of batched components need a numpy generator; derive it from the
    # caller's stream so the call stays reproducible.
    return np.random.default_rng(rand.getrandbits(64))


def _single_info(info: dict[str, np.ndarray]) -> dict[str, Any]:
    return {k: (v[0].item() if hasattr(v[0], "item") else v[0]) for k, v in info.items()}


def batch_info(infos: list[Any]) -> dict[str, np.ndarray]:
    if infos and hasattr(infos[0], "_fields"):  # a NamedTuple: one array per field
        return {k: np.array([getattr(i, k) for i in infos]) for k in infos[0]._fields}
    if not infos or not isinstance(infos[0], dict):
        return {"_single": np.array(infos, dtype=object)} if infos and infos[0] is not None else {}
    return {k: np.array([i[k] for i in infos]) for k in infos[0]}


def _unbatch_infos(info: dict[str, np.ndarray], n: int) -> list[Any]:
    if "_single" in info:
        return list(info["_single"])
    if not info:
        return [None] * n
    return [{k: v[i] for k, v in info.items()} for i in range(n)]


@dataclass
class Model:
    """The six model components of one role (planning or execution), ready to call."""

    context: ModelContext
    transition: Transition
    observation: Observation
    reward: Reward
    terminal: Terminal
    initial_belief: InitialBelief
    heuristic: Heuristic | None

    def __post_init__(self) -> None:
        self.state_space = self.transition.state_space
        self.action_space = self.transition.action_space
        self.observation_space = self.observation.observation_space
        self.discount = self.context.discount
        self._build_single()

    @property
    def components(self) -> list[Component]:
        parts = [self.transition, self.observation, self.reward, self.terminal, self.initial_belief]
        return parts + ([self.heuristic] if self.heuristic is not None else [])

    # Single-state adapters ----------------------------------------------------------------
    def _build_single(self) -> None:
        space, obs_space = self.state_space, self.observation_space
        tr, ob, rw, te = self.transition, self.observation, self.reward, self.terminal

        if overrides(tr, "step"):
            t_step = tr.step
        else:

            def t_step(s, a, rand):
                nxt, info = tr.step_batch(space.to_batch([s]), np.array([a]), _seed_generator(rand))
                return space.to_single(nxt[0]), _single_info(info)

        if overrides(ob, "sample"):
            o_sample = ob.sample
        else:

            def o_sample(s2, a, rand):
                o = ob.sample_batch(space.to_batch([s2]), np.array([a]), _seed_generator(rand))
                return obs_space.to_single(o[0])

        if overrides(rw, "reward"):
            r_value = rw.reward
        else:

            def r_value(s, a, s2, info):
                info_b = batch_info([info])
                return float(
                    rw.reward_batch(
                        space.to_batch([s]), np.array([a]), space.to_batch([s2]), info_b
                    )[0]
                )

        if overrides(te, "is_terminal"):
            t_term = te.is_terminal
        else:

            def t_term(s2, info):
                return bool(te.is_terminal_batch(space.to_batch([s2]), batch_info([info]))[0])

        reward_name = rw.name

        def step(s: tuple, a: int, rand: random.Random):
            s2, info = t_step(s, a, rand)
            r = r_value(s, a, s2, info)
            if r != r:  # NaN: the one check the hot path pays for
                raise PluginError("reward", reward_name, f"returned NaN for action {a}")
            return s2, o_sample(s2, a, rand), r, t_term(s2, info), info

        self.simulate: StepFn = step
        self.transition_step = t_step
        self.observation_sample = o_sample
        self.reward_value = r_value
        self.is_terminal = t_term

        h = self.heuristic
        if h is None:
            self.heuristic_value: Callable[[tuple], float] = lambda s: 0.0
        elif overrides(h, "value"):
            self.heuristic_value = h.value
        else:
            self.heuristic_value = lambda s: float(h.value_batch(space.to_batch([s]))[0])

    # Batched calls, adapting single-state components ---------------------------------------
    def step_batch(self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator):
        if overrides(self.transition, "step_batch"):
            return self.transition.step_batch(states, actions, rng)
        rand = random.Random(int(rng.integers(2**63)))
        out = [
            self.transition.step(self.state_space.to_single(s), int(a), rand)
            for s, a in zip(states, actions)
        ]
        return self.state_space.to_batch([o[0] for o in out]), batch_info([o[1] for o in out])

    def sample_batch(
        self, next_states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        if overrides(self.observation, "sample_batch"):
            return self.observation.sample_batch(next_states, actions, rng)
        rand = random.Random(int(rng.integers(2**63)))
        return self.observation_space.to_batch(
            [
                self.observation.sample(self.state_space.to_single(s), int(a), rand)
                for s, a in zip(next_states, actions)
            ]
        )

    def likelihood_batch(
        self, observation: np.ndarray, next_states: np.ndarray, actions: np.ndarray
    ) -> np.ndarray | None:
        """p(o | s', a) per particle, or ``None`` when the observation plugin has no likelihood."""
        if not overrides(self.observation, "likelihood_batch"):
            return None
        return np.asarray(
            self.observation.likelihood_batch(observation, next_states, actions), float
        )

    def reward_batch(self, states, actions, next_states, info) -> np.ndarray:
        if overrides(self.reward, "reward_batch"):
            return np.asarray(self.reward.reward_batch(states, actions, next_states, info), float)
        infos = _unbatch_infos(info, len(states))
        sp = self.state_space
        return np.array(
            [
                self.reward.reward(sp.to_single(s), int(a), sp.to_single(s2), i)
                for s, a, s2, i in zip(states, actions, next_states, infos)
            ],
            float,
        )

    def is_terminal_batch(self, next_states, info) -> np.ndarray:
        if overrides(self.terminal, "is_terminal_batch"):
            return np.asarray(self.terminal.is_terminal_batch(next_states, info), bool)
        infos = _unbatch_infos(info, len(next_states))
        sp = self.state_space
        return np.array(
            [self.terminal.is_terminal(sp.to_single(s2), i) for s2, i in zip(next_states, infos)],
            bool,
        )

    def initial_batch(self, n: int, rng: np.random.Generator) -> np.ndarray:
        states = np.asarray(self.initial_belief.draw_batch(n, rng))
        if states.shape != (n, self.state_space.size):
            raise PluginError(
                "initial_belief",
                self.initial_belief.name,
                f"draw_batch({n}) returned shape {states.shape}, "
                f"expected ({n}, {self.state_space.size})",
            )
        return states


def finite_or_raise(kind: str, name: str, what: str, values: np.ndarray) -> None:
    """Raise a PluginError naming the plugin when a batch holds NaN or infinite values."""
    arr = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(arr)):
        bad = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise PluginError(kind, name, f"{what} contains {bad} non-finite value(s)")
