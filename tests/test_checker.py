"""The component checker finds each kind of broken component, and passes a sound one."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from gaussian_model import NoiseOptions, Rest, Sensor, build_gaussian
from tiger_model import build_tiger

from pyoppt.contracts.model import Model
from pyoppt.running import checker
from pyoppt.running.checker import check_model, check_problem
from pyoppt_example import tiger as t

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
SEEDS = range(3)  # a mismatch is found, and a sound component passes, with each


@pytest.fixture
def tiger():
    return build_tiger()


def failures(model, seed=0):
    return {(f.component.split()[0], f.check) for f in check_model(model, seed=seed).failures}


def failure(model, check, seed=0):
    """The detail of the one failing check of ``model``, which must be ``check``."""
    found = check_model(model, seed=seed).failures
    assert [f.check for f in found] == [check], [(f.check, f.detail) for f in found]
    return found[0].detail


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
    checks = {f.check for f in report.findings}
    assert {
        "single-state step agrees with step_batch",
        "single-state sample agrees with sample_batch",
        "likelihood is positive for its own samples",
        "likelihood is the sampler's density up to one constant",
        "likelihood matches the sampler's frequencies",
    } <= checks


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


# Distributions: single-state against batched, likelihood against sampler ----------------------
# Components of the one-dimensional Gaussian model (tests/gaussian_model.py), sound and not.
class Loud(Sensor):
    """sample() with twice the noise of sample_batch()."""

    def sample(self, next_state, action, rand):
        return (next_state[0] + rand.gauss(0.0, 2 * self.options.noise),)


def gaussian_likelihood(sigma):
    def likelihood_batch(self, observation, next_states, actions):
        z = (next_states[:, 0] - observation[0]) / sigma(self)
        return np.exp(-0.5 * z * z) / (sigma(self) * math.sqrt(2 * math.pi))

    return likelihood_batch


class Sharp(Sensor):
    """A Gaussian likelihood with half the sampler's sigma."""

    likelihood_batch = gaussian_likelihood(lambda self: self.options.noise / 2)


class Blunt(Sensor):
    """A Gaussian likelihood with twice the sampler's sigma."""

    likelihood_batch = gaussian_likelihood(lambda self: self.options.noise * 2)


class Box(Sensor):
    """Uniform noise of +- noise, and a uniform likelihood of half-width ``width`` noise."""

    width = 1.0

    def sample_batch(self, next_states, actions, rng):
        return next_states + rng.uniform(-1.0, 1.0, next_states.shape) * self.options.noise

    def sample(self, next_state, action, rand):
        return (next_state[0] + (2 * rand.random() - 1) * self.options.noise,)

    def likelihood_batch(self, observation, next_states, actions):
        half = self.width * self.options.noise
        return (np.abs(next_states[:, 0] - observation[0]) <= half) / (2 * half)


class NarrowBox(Box):
    width = 0.8


class Walk(Rest):
    """x' = x + N(0, 1)."""

    def step_batch(self, states, actions, rng):
        return states + rng.normal(0.0, 1.0, states.shape), {}

    def step(self, state, action, rand):
        return (state[0] + rand.gauss(0.0, 1.0),), None


class CoinWalk(Walk):
    """step() moves +-1: the mean and variance of step_batch(), another distribution."""

    def step(self, state, action, rand):
        return (state[0] + rand.choice((-1.0, 1.0)),), None


def gaussian(observation=None, transition=None, noise=1.0):
    model = build_gaussian(noise)
    parts = {}
    if observation is not None:
        parts["observation"] = observation(NoiseOptions(noise=noise), model.context)
    if transition is not None:
        parts["transition"] = transition(Rest.Options(), model.context)
    return rebuild(model, **parts)


@pytest.mark.parametrize("problem", ["rocksample_7_8.toml", "tag.toml", "movo_2arm.toml"])
def test_shipped_problems_pass(problem):
    report = check_problem(PROBLEMS / problem)
    assert report.ok, report.render()
    assert "likelihood is the sampler's density up to one constant" in {
        f.check for f in report.findings
    }


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize(
    "build",
    [
        build_tiger,
        lambda: gaussian(),
        lambda: gaussian(transition=Walk),
        lambda: gaussian(observation=Box, noise=0.5),
    ],
    ids=["tiger", "gaussian", "gaussian-walk", "uniform-box"],
)
def test_sound_components_pass(build, seed):
    report = check_model(build(), seed=seed)
    assert report.ok, report.render()


def test_checks_are_deterministic():
    model = gaussian(transition=Walk)
    assert check_model(model, seed=4).render() == check_model(model, seed=4).render()
    assert (
        check_model(model, seed=4).render()
        == check_model(gaussian(transition=Walk), seed=4).render()
    )


@pytest.mark.parametrize("seed", SEEDS)
def test_single_state_sampler_with_twice_the_noise_is_found(seed):
    detail = failure(gaussian(Loud), "single-state sample agrees with sample_batch", seed)
    assert detail.startswith(
        "sample() and sample_batch() differ on observation dimension 0 (o): KS"
    )
    assert "(1024 draws each, 64 at each of 16 states)" in detail
    spreads = re.search(
        r"sample\(\) has mean \S+ and spread (\S+), sample_batch\(\) \S+ and (\S+)$", detail
    )
    assert spreads and float(spreads[1]) > 1.6 * float(spreads[2])  # twice, about


@pytest.mark.parametrize("seed", SEEDS)
def test_single_step_that_differs_in_distribution_is_found(seed):
    # continuous: the means-only comparison this replaced passed it
    detail = failure(
        gaussian(transition=CoinWalk), "single-state step agrees with step_batch", seed
    )
    assert detail.startswith("step() and step_batch() differ on state dimension 0 (x): KS")

    # discrete: listening moves the tiger one time in five, but only in step()
    class Restless(t.TigerTransition):
        def step(self, state, action, rand):
            (side, opened), info = super().step(state, action, rand)
            if action == t.LISTEN and rand.random() < 0.2:
                side = 1 - side
            return (side, opened), info

    tiger = build_tiger()
    bad = rebuild(tiger, transition=Restless(t.TigerTransition.Options(), tiger.context))
    detail = failure(bad, "single-state step agrees with step_batch", seed)
    assert detail.startswith(
        "step() and step_batch() differ on state dimension 0 (tiger_side): chi-square"
    )
    assert "action 'listen' (0): step() drew {" in detail


@pytest.mark.parametrize("seed", SEEDS)
def test_gaussian_likelihood_with_half_the_noise_is_found(seed):
    check = "likelihood is the sampler's density up to one constant"
    detail = failure(gaussian(Sharp), check, seed)
    assert "chi-square" in detail and "as for a likelihood narrower than the noise" in detail
    detail = failure(gaussian(Blunt), check, seed)
    assert "as for a likelihood wider than the noise" in detail


@pytest.mark.parametrize("seed", SEEDS)
def test_uniform_likelihood_narrower_than_the_noise_is_found(seed):
    detail = failure(
        gaussian(NarrowBox, noise=0.5), "likelihood is positive for its own samples", seed
    )
    assert "of 2048 observations that sample_batch drew have likelihood 0" in detail


def test_discrete_likelihood_off_the_sampler_is_found(tiger):
    class Unsure(t.TigerObservation):
        """Hears right 85 times in 100 (the option) but weighs as if 60."""

        def likelihood_batch(self, observation, next_states, actions):
            w = super().likelihood_batch(observation, next_states, actions)
            return np.where(np.isclose(w, 0.85), 0.6, np.where(np.isclose(w, 0.15), 0.4, w))

    bad = rebuild(tiger, observation=Unsure(t.TigerObservation.Options(), tiger.context))
    found = {f.check: f.detail for f in check_model(bad).failures}
    detail = found["likelihood matches the sampler's frequencies"]
    assert "the likelihood normalised over those gives" in detail and "0.60" in detail


def test_statistics_match_their_tables():
    a, b = np.array([0.0, 1.0, 2.0, 3.0]), np.array([2.5, 3.5, 3.5, 4.0])
    assert checker._ks_statistic(a, b) == 0.75  # F_a(2) = 3/4, F_b(2) = 0
    assert checker._ks_statistic(a, a) == 0.0
    # chi-square upper 0.1% points: 10.83 (1 degree of freedom), 39.25 (16), 149.45 (100)
    for df, exact in ((1, 10.83), (16, 39.25), (100, 149.45)):
        assert exact <= checker._chi2_threshold(df, 1e-3) <= 1.04 * exact
    assert checker._ks_threshold(1024, 1024, 1e-3) == pytest.approx(0.0862, abs=1e-4)


# Changes: what the changing components say about them -------------------------------------------
def _tag_changes():
    from pyoppt.problem.build import build_model
    from pyoppt.problem.config import load_problem

    loaded = load_problem(PROBLEMS / "tag_changes.toml")
    return build_model(loaded, "planning"), loaded.changes


def _change_findings(report) -> dict[str, list]:
    out: dict[str, list] = {}
    for f in report.findings:
        if "change at step" in f.component:
            out.setdefault(f.check, []).append(f)
    return out


@pytest.mark.parametrize("problem", ["tag_changes.toml", "rocksample_7_8_changes.toml"])
def test_shipped_changes_pass(problem):
    report = check_problem(PROBLEMS / problem, n=64)
    assert report.ok, report.render()
    checks = _change_findings(report)
    assert "change_flags are ChangeFlag integers" in checks
    if problem.startswith("tag"):  # Tag's transition couples its steps: checked at every change
        assert len(checks["a step no flag touches stands"]) == 4


def test_flags_of_the_wrong_shape_are_found():
    model, changes = _tag_changes()
    model.heuristic.change_flags = lambda change, states: np.zeros((len(states), 2))  # type: ignore
    report = checker.check_changes(model, changes, checker.CheckReport(), n=32)
    failed = [f for f in report.failures if f.component.startswith("heuristic tag_distance")]
    assert failed and "expected (32,) or (32, 5)" in failed[0].detail


def test_a_coupling_that_draws_unflagged_steps_again_is_found():
    # a transition that forgets to flag most of what it changes would do the same
    model, changes = _tag_changes()
    model.step_after_change = lambda s, a, before, rand: model.transition_step(s, a, rand)
    report = checker.check_changes(model, changes, checker.CheckReport(), n=64)
    failed = [f for f in report.failures if f.check == "a step no flag touches stands"]
    assert failed and "unflagged steps drew another next state" in failed[0].detail
