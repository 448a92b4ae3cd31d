"""The component checker finds each kind of broken component, and passes a sound one."""

from __future__ import annotations

import numpy as np
import pytest
from tiger_model import build_tiger

from pyoppt.contracts.model import Model
from pyoppt.running.checker import check_model
from pyoppt_example import tiger as t


@pytest.fixture
def tiger():
    return build_tiger()


def failures(model):
    return {(f.component.split()[0], f.check) for f in check_model(model).failures}


def rebuild(model, **parts):
    fields = dict(
        transition=model.transition,
        observation=model.observation,
        reward=model.reward,
        terminal=model.terminal,
        initial_belief=model.initial_belief,
        heuristic=model.heuristic,
    )
    fields.update(parts)
    return Model(model.context, **fields)


def test_sound_model_passes(tiger):
    report = check_model(tiger)
    assert report.ok, report.render()
    assert len(report.findings) >= 15


def test_wrong_shape_is_found(tiger):
    class Flat(t.TigerObservation):
        def sample_batch(self, next_states, actions, rng):
            return super().sample_batch(next_states, actions, rng).ravel()

    bad = rebuild(tiger, observation=Flat(t.TigerObservation.Options(), tiger.context))
    assert ("observation", "shape") in failures(bad)


def test_nan_reward_is_found(tiger):
    class NaNReward(t.TigerReward):
        def reward_batch(self, *args):
            r = super().reward_batch(*args).astype(float)
            r[0] = np.nan
            return r

    bad = rebuild(tiger, reward=NaNReward(t.TigerReward.Options(), tiger.context))
    assert ("reward", "finite") in failures(bad)


def test_hidden_random_state_is_found(tiger):
    class Unseeded(t.TigerBelief):
        _own = np.random.default_rng()

        def draw_batch(self, n, rng):
            return super().draw_batch(n, self._own)  # ignores the generator it is given

    bad = rebuild(tiger, initial_belief=Unseeded(t.TigerBelief.Options(), tiger.context))
    assert ("initial_belief", "deterministic under a fixed seed") in failures(bad)


def test_single_and_batched_disagreement_is_found(tiger):
    class Liar(t.TigerReward):
        def reward(self, state, action, next_state, info):
            return super().reward(state, action, next_state, info) + 1.0

    bad = rebuild(tiger, reward=Liar(t.TigerReward.Options(), tiger.context))
    assert ("reward", "single-state reward and terminal agree with batched") in failures(bad)

    class Biased(t.TigerObservation):
        def sample(self, next_state, action, rand):
            return (0,) if action == 0 else (2,)

    bad = rebuild(tiger, observation=Biased(t.TigerObservation.Options(), tiger.context))
    assert ("observation", "single-state sample agrees with sample_batch") in failures(bad)


def test_zero_likelihood_for_own_sample_is_found(tiger):
    class Deaf(t.TigerObservation):
        def likelihood_batch(self, observation, next_states, actions):
            return np.zeros(len(next_states))

    bad = rebuild(tiger, observation=Deaf(t.TigerObservation.Options(), tiger.context))
    assert ("observation", "likelihood is positive for its own samples") in failures(bad)


def test_crash_is_a_finding_not_an_exception(tiger):
    class Crash(t.TigerTerminal):
        def is_terminal_batch(self, next_states, info):
            raise RuntimeError("boom")

    bad = rebuild(tiger, terminal=Crash(t.TigerTerminal.Options(), tiger.context))
    found = check_model(bad)
    assert not found.ok and "boom" in found.render()
