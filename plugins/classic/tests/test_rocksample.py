"""Behaviour of the RockSample components, in both call shapes."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from pydantic import ValidationError

from pyoppt.contracts.components import ModelContext
from pyoppt_classic import rocksample as rs

GAMMA = 0.95
NORTH, SOUTH, EAST, WEST, SAMPLE, CHECK0 = 0, 1, 2, 3, 4, 5


class Parts:
    """All six components of one map, built in the core's order."""

    def __init__(self, map_name: str = "7_8", **model: object) -> None:
        ctx = ModelContext(problem="t", role="planning", discount=GAMMA)

        def make(cls):
            fields = cls.Options.model_fields
            comp = cls(
                cls.Options(map=map_name, **{k: v for k, v in model.items() if k in fields}), ctx
            )
            ctx.components[comp.kind] = comp
            return comp

        self.tr = make(rs.RockSampleTransition)
        ctx.state_space, ctx.action_space = self.tr.state_space, self.tr.action_space
        self.ob = make(rs.RockSampleObservation)
        ctx.observation_space = self.ob.observation_space
        self.rw = make(rs.RockSampleReward)
        self.te = make(rs.RockSampleTerminal)
        self.ib = make(rs.RockSampleInitialBelief)
        self.h = make(rs.RockSampleMDP)
        self.ctx = ctx
        self.t = rs.tables(map_name)

    def step(self, s, a, rand=None):
        """The composed single-state step: (next_state, observation, reward, terminal)."""
        rand = rand or random.Random(0)
        s2, info = self.tr.step(s, a, rand)
        return (
            s2,
            self.ob.sample(s2, a, rand),
            self.rw.reward(s, a, s2, info),
            self.te.is_terminal(s2, info),
        )

    def step_batch(self, s, a, seed=0):
        rng = np.random.default_rng(seed)
        states, actions = np.array([s]), np.array([a])
        s2, info = self.tr.step_batch(states, actions, rng)
        return (
            tuple(s2[0].tolist()),
            tuple(self.ob.sample_batch(s2, actions, rng)[0].tolist()),
            float(self.rw.reward_batch(states, actions, s2, info)[0]),
            bool(self.te.is_terminal_batch(s2, info)[0]),
        )


@pytest.fixture(scope="module")
def p() -> Parts:
    return Parts()


def test_maps_and_spaces(p: Parts) -> None:
    assert (p.t.n, p.t.k, p.t.start) == (7, 8, (0, 3))
    assert p.t.rocks[0] == (1, 0) and p.t.rocks[4] == (6, 3)  # reading order, row 0 on top
    big = rs.tables("11_11")
    assert (big.n, big.k, big.start) == (11, 11, (0, 5))
    assert p.tr.action_space.names[:5] == ("north", "south", "east", "west", "sample")
    assert p.tr.action_space.names[-1] == "check_7" and p.tr.action_space.n == 13
    assert p.tr.state_space.dtype == np.int64 and p.ob.observation_space.size == 1
    assert p.tr.state_space.high.tolist() == [7, 6, 255]


@pytest.mark.parametrize("s, a", [((0, 3, 5), WEST), ((4, 0, 5), NORTH), ((4, 6, 5), SOUTH)])
def test_moving_off_north_south_west_is_illegal_and_stays(p: Parts, s, a) -> None:
    for result in (p.step(s, a), p.step_batch(s, a)):
        assert result == (s, (0,), -100.0, False)


def test_legal_moves(p: Parts) -> None:
    assert p.step((2, 2, 9), NORTH)[:3] == ((2, 1, 9), (0,), 0.0)
    assert p.step((2, 2, 9), SOUTH)[0] == (2, 3, 9)
    assert p.step((2, 2, 9), EAST)[0] == (3, 2, 9)
    assert p.step((2, 2, 9), WEST)[0] == (1, 2, 9)


def test_exit_east_rewards_and_ends_successfully(p: Parts) -> None:
    s = (6, 4, 0b1011)
    for result in (p.step(s, EAST), p.step_batch(s, EAST)):
        assert result == ((7, 4, 0b1011), (0,), 10.0, True)
    assert p.te.is_success((7, 4, 0b1011), None)
    assert not p.te.is_success((6, 4, 0b1011), None)


def test_exited_state_is_absorbing(p: Parts) -> None:
    for a in range(p.tr.action_space.n):
        s2, _, r, done = p.step((7, 2, 3), a)
        assert (s2, r, done) == ((7, 2, 3), 0.0, True)


def test_sampling(p: Parts) -> None:
    x, y = p.t.rocks[4]  # rock 4 at (6, 3)
    good = (x, y, 1 << 4 | 1)
    for result in (p.step(good, SAMPLE), p.step_batch(good, SAMPLE)):
        assert result == ((x, y, 1), (0,), 10.0, False)  # +10, and the rock is now bad
    for result in (p.step((x, y, 1), SAMPLE), p.step_batch((x, y, 1), SAMPLE)):
        assert result == ((x, y, 1), (0,), -10.0, False)
    nothing = (0, 0, 255)
    for result in (p.step(nothing, SAMPLE), p.step_batch(nothing, SAMPLE)):
        assert result == (nothing, (0,), -100.0, False)


def test_custom_rewards_are_used() -> None:
    q = Parts(sample_reward=3.0, exit_reward=7.0, illegal_penalty=-5.0)
    assert q.step((0, 3, 0), WEST)[2] == -5.0
    assert q.step((6, 3, 0), EAST)[2] == 7.0
    assert q.step((6, 3, 16), SAMPLE)[2] == 3.0
    assert q.step((6, 3, 0), SAMPLE)[2] == -3.0
    assert q.h.value((6, 3, 0)) == pytest.approx(7.0)


def test_check_changes_nothing_and_reports_type(p: Parts) -> None:
    for i, (x, y) in enumerate(p.t.rocks):  # distance 0: always right
        rand = random.Random(i)
        for mask, expect in ((1 << i, (1,)), (0, (2,))):
            for _ in range(200):
                s2, o, r, done = p.step((x, y, mask), CHECK0 + i, rand)
                assert (s2, o, r, done) == ((x, y, mask), expect, 0.0, False)
        obs = p.ob.sample_batch(
            np.array([[x, y, 1 << i]] * 500), np.full(500, CHECK0 + i), np.random.default_rng(i)
        )
        assert (obs == 1).all()


def test_check_accuracy_matches_formula(p: Parts) -> None:
    s, a = (0, 6, 1 << 4), CHECK0 + 4  # rock 4 at (6, 3): distance sqrt(45)
    acc = (1 + 2 ** (-math.sqrt(45) / 20)) / 2
    n = 20000
    tol = 4 * math.sqrt(acc * (1 - acc) / n)
    rand = random.Random(7)
    single = sum(p.ob.sample(s, a, rand) == (1,) for _ in range(n)) / n
    batch = p.ob.sample_batch(np.array([s] * n), np.full(n, a), np.random.default_rng(7))
    assert abs(single - acc) < tol
    assert abs((batch[:, 0] == 1).mean() - acc) < tol
    states = np.array([s, (0, 6, 0)])
    assert p.ob.likelihood_batch(np.array([1]), states, np.full(2, a)) == pytest.approx(
        [acc, 1 - acc]
    )
    assert p.ob.likelihood_batch(np.array([2]), states, np.full(2, a)) == pytest.approx(
        [1 - acc, acc]
    )
    assert p.ob.likelihood_batch(np.array([0]), states, np.full(2, a)).tolist() == [0.0, 0.0]
    # Other actions always observe "none".
    assert p.ob.likelihood_batch(np.array([0]), states, np.array([NORTH, SAMPLE])).tolist() == [
        1,
        1,
    ]
    assert p.ob.likelihood_batch(np.array([1]), states, np.array([NORTH, SAMPLE])).tolist() == [
        0,
        0,
    ]


def _random_states(p: Parts, n: int, rng: np.random.Generator) -> np.ndarray:
    s = np.empty((n, 3), dtype=np.int64)
    s[:, 0] = rng.integers(0, p.t.n + 1, n)  # includes exited states
    s[:, 1] = rng.integers(0, p.t.n, n)
    s[:, 2] = rng.integers(0, 1 << p.t.k, n)
    rocks = rng.integers(0, p.t.k, n // 3)  # a third of them on a rock
    s[: n // 3, :2] = np.array(p.t.rocks)[rocks]
    return s


def test_single_and_batch_agree_on_deterministic_parts(p: Parts) -> None:
    rng = np.random.default_rng(3)
    states = _random_states(p, 3000, rng)
    actions = rng.integers(0, p.tr.action_space.n, len(states))
    nxt, info = p.tr.step_batch(states, actions, rng)
    rewards = p.rw.reward_batch(states, actions, nxt, info)
    done = p.te.is_terminal_batch(nxt, info)
    values = p.h.value_batch(states)
    rand = random.Random(3)
    for s, a, s2b, rb, db, vb in zip(
        states.tolist(),
        actions.tolist(),
        nxt.tolist(),
        rewards.tolist(),
        done.tolist(),
        values.tolist(),
    ):
        s = tuple(s)
        s2, inf = p.tr.step(s, a, rand)
        assert s2 == tuple(s2b)
        assert p.rw.reward(s, a, s2, inf) == rb
        assert p.te.is_terminal(s2, inf) == db
        assert p.h.value(s) == vb and type(p.h.value(s)) is float


def test_single_and_batch_observations_agree(p: Parts) -> None:
    n = 4000
    rng = np.random.default_rng(11)
    for s, a in [
        ((2, 5, 0b10000000), CHECK0 + 7),
        ((0, 0, 0b11), CHECK0 + 1),
        ((3, 3, 0), CHECK0 + 2),
        ((3, 3, 0), NORTH),
    ]:
        rand = random.Random(a)
        single = np.array([p.ob.sample(s, a, rand)[0] for _ in range(n)])
        batch = p.ob.sample_batch(np.array([s] * n), np.full(n, a), rng)[:, 0]
        for o in (0, 1, 2):
            assert abs((single == o).mean() - (batch == o).mean()) < 0.04


def test_initial_belief(p: Parts) -> None:
    b = p.ib.draw_batch(4000, np.random.default_rng(0))
    assert b.shape == (4000, 3) and b.dtype == np.int64
    assert (b[:, 0] == 0).all() and (b[:, 1] == 3).all()
    bits = (b[:, 2:3] >> np.arange(8)) & 1
    assert np.allclose(bits.mean(axis=0), 0.5, atol=0.04)


def test_mdp_heuristic_values(p: Parts) -> None:
    assert p.h.value((0, 3, 0)) == pytest.approx(10 * GAMMA**6, rel=1e-12)
    for x in range(7):  # no good rocks: walk east and exit
        assert p.h.value((x, 5, 0)) == pytest.approx(10 * GAMMA ** (7 - x - 1), rel=1e-12)
    assert p.h.value((7, 3, 255)) == 0.0
    # Rock 4 at (6, 3), on the way: 6 moves, sample (+10), exit (+10).
    assert p.h.value((0, 3, 1 << 4)) == pytest.approx(10 * GAMMA**6 + 10 * GAMMA**7)
    # Rock 0 at (1, 0): 4 moves, sample at t = 4, 5 moves to the last column, exit at t = 10.
    assert p.h.value((0, 3, 1)) == pytest.approx(10 * GAMMA**4 + 10 * GAMMA**10)
    assert p.h.value((1, 0, 1)) == pytest.approx(10 + 10 * GAMMA**6)


def test_mdp_heuristic_is_the_bellman_fixed_point_of_the_model(p: Parts) -> None:
    rng = np.random.default_rng(5)
    rand = random.Random(0)
    for s in map(tuple, _random_states(p, 300, rng).tolist()):
        if s[0] == p.t.n:
            continue
        best = -math.inf
        for a in range(p.tr.action_space.n):
            s2, inf = p.tr.step(s, a, rand)
            future = 0.0 if p.te.is_terminal(s2, inf) else p.h.value(s2)
            best = max(best, p.rw.reward(s, a, s2, inf) + GAMMA * future)
        assert p.h.value(s) == pytest.approx(best, rel=1e-12)


def test_mdp_heuristic_11_11_is_exact_enough() -> None:
    q = Parts("11_11")
    assert q.h.table.shape == (2048, 11, 11)
    assert q.h.value((0, 5, 0)) == pytest.approx(10 * GAMMA**10, rel=1e-12)
    assert q.h.value((10, 9, 0)) == pytest.approx(10.0)


def test_options_are_validated() -> None:
    ctx = ModelContext(problem="t", role="planning", discount=GAMMA)
    with pytest.raises(ValidationError):
        rs.RockSampleTransition.Options(map="5_5")
    with pytest.raises(ValidationError):
        rs.RockSampleObservation.Options(half_efficiency_distance=0)
    with pytest.raises(ValidationError):
        rs.RockSampleReward.Options(illegal_penalty=100)
    with pytest.raises(ValidationError):
        rs.RockSampleTerminal.Options(exit_reward=1)  # not a terminal option
    for cls in rs.COMPONENTS:
        assert all(f.description for f in cls.Options.model_fields.values()), cls
    assert rs.RockSampleTransition(rs.RockSampleTransition.Options(), ctx).k == 8


def test_plugin_registers_every_component() -> None:
    from pyoppt_classic import plugin

    names = {(c.kind, c.name) for c in plugin.pyoppt_register_components()}
    assert {n for _, n in names} == {
        "rocksample_transition",
        "rocksample_observation",
        "rocksample_reward",
        "rocksample_terminal",
        "rocksample_initial_belief",
        "rocksample_mdp",
        "tag_transition",
        "tag_observation",
        "tag_reward",
        "tag_terminal",
        "tag_initial_belief",
        "tag_distance",
    }


def test_legal_actions_exclude_edges_and_empty_samples():
    from pyoppt.contracts.components import ModelContext
    from pyoppt_classic.rocksample import RockSampleTransition

    ctx = ModelContext(problem="t", role="planning", discount=0.95)
    tr = RockSampleTransition(RockSampleTransition.Options(), ctx)
    names = tr.action_space.names
    at_start = {names[a] for a in tr.legal_actions((0, 3, 0))}  # west edge, no rock
    assert "west" not in at_start and "sample" not in at_start
    assert {"north", "south", "east", "check_0", "check_7"} <= at_start
    corner = {names[a] for a in tr.legal_actions((1, 0, 0))}  # rock 0 sits at (1, 0)
    assert "sample" in corner and "north" not in corner
    edge = {names[a] for a in tr.legal_actions((6, 3, 0))}  # east edge: east exits, legal
    assert "east" in edge


def test_belief_after_a_check_is_the_bayes_posterior(p: Parts) -> None:
    # At the shipped settings (1,000 particles, ucb_c 5) and 20,000 episodes, a fifth of what
    # the shipped 1 s per step gives, the search has brought about as many states through
    # "check rock i, good" as the update propagates. They passed that observation once;
    # weighting them by its likelihood again made the posterior 0.982 where 0.949 is right.
    # Held against the exact posterior of the belief the update started from, over 8 seeds.
    from pyoppt.contracts.model import Model
    from pyoppt.solvers.abt import ABT

    model = Model(p.ctx, p.tr, p.ob, p.rw, p.te, p.ib, p.h)
    errors, used = [], []
    for seed in range(8):
        solver = ABT(ABT.Options(episodes=20000, ucb_c=5.0, min_particles=1000), model)
        solver.reset(np.random.default_rng(seed))
        before = solver.belief()
        x, y = int(before[0, 0]), int(before[0, 1])
        i = seed % p.t.k
        acc = p.ob._acc[i][y][x]
        prior = np.mean((before[:, 2] >> i) & 1)
        exact = prior * acc / (prior * acc + (1 - prior) * (1 - acc))
        solver.plan(90)
        stats = solver.update(CHECK0 + i, rs.OBS_GOOD)
        used.append(stats["belief_search_states"])
        errors.append(np.mean((solver.belief()[:, 2] >> i) & 1) - exact)
    assert np.mean(used) > 500  # the search's own states took part
    assert abs(np.mean(errors)) < 0.01
