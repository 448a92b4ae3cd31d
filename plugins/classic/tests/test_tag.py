"""Behaviour of the Tag components, in both call shapes."""

from __future__ import annotations

import math
import random
from collections import Counter

import numpy as np
import pytest
from pydantic import ValidationError

from pyoppt.contracts.components import ModelContext
from pyoppt_classic import tag as tg

GAMMA = 0.95
NORTH, SOUTH, EAST, WEST, TAG = 0, 1, 2, 3, 4
G = tg.grid()
IDX = {c: i for i, c in enumerate(G.cells)}  # (col, row) -> cell index


def cell(col: int, row: int) -> int:
    return IDX[(col, row)]


class Parts:
    def __init__(self, **model: object) -> None:
        ctx = ModelContext(problem="t", role="planning", discount=GAMMA)

        def make(cls):
            fields = cls.Options.model_fields
            comp = cls(cls.Options(**{k: v for k, v in model.items() if k in fields}), ctx)
            ctx.components[comp.kind] = comp
            return comp

        self.tr = make(tg.TagTransition)
        ctx.state_space, ctx.action_space = self.tr.state_space, self.tr.action_space
        self.ob = make(tg.TagObservation)
        ctx.observation_space = self.ob.observation_space
        self.rw = make(tg.TagReward)
        self.te = make(tg.TagTerminal)
        self.ib = make(tg.TagInitialBelief)
        self.h = make(tg.TagDistance)

    def step(self, s, a, rand):
        s2, info = self.tr.step(s, a, rand)
        return (
            s2,
            self.ob.sample(s2, a, rand),
            self.rw.reward(s, a, s2, info),
            self.te.is_terminal(s2, info),
        )


@pytest.fixture(scope="module")
def p() -> Parts:
    return Parts()


def test_map(p: Parts) -> None:
    # the 29 free cells first, in reading order, then the 21 walls (a change may open one)
    assert G.n_free == 29 and G.n_cells == 50
    assert G.cells[:3] == ((5, 0), (6, 0), (7, 0)) and G.cells[9] == (0, 3)
    assert G.cells[28] == (9, 4) and G.cells[29] == (0, 0) and G.cells[-1] == (9, 2)
    assert p.tr.state_space.high.tolist() == [49, 49, 1]
    assert p.tr.action_space.names == ("north", "south", "east", "west", "tag")
    assert p.ob.observation_space.names == ("robot", "seen")


def test_shortest_paths_are_manhattan_on_this_map() -> None:
    for a, (ca, ra) in enumerate(G.cells[: G.n_free]):
        for b, (cb, rb) in enumerate(G.cells[: G.n_free]):
            assert G.distance[a][b] == abs(ca - cb) + abs(ra - rb)


def _next_opponent_freqs(p: Parts, s, a, n=20000, seed=0):
    rand = random.Random(seed)
    single = Counter(p.tr.step(s, a, rand)[0][1] for _ in range(n))
    nxt, _ = p.tr.step_batch(np.array([s] * n), np.full(n, a), np.random.default_rng(seed))
    batch = Counter(nxt[:, 1].tolist())
    return ({c: k / n for c, k in single.items()}, {c: k / n for c, k in batch.items()})


def _assert_dist(freqs: dict, expected: dict, n=20000) -> None:
    assert set(freqs) == set(expected)
    for c, prob in expected.items():
        assert abs(freqs[c] - prob) < 4 * math.sqrt(prob * (1 - prob) / n) + 1e-9, (c, freqs)


@pytest.mark.parametrize(
    "robot, opponent, action, expected",
    [
        # Opponent north-east of the robot: north twice, east twice.
        ((2, 4), (5, 3), WEST, {(5, 3): 0.2, (5, 2): 0.4, (6, 3): 0.4}),
        # Same row, robot to the east: north and south once, west twice; north is a wall and west
        # is off the map, so both leave the opponent in place.
        ((3, 3), (0, 3), SOUTH, {(0, 3): 0.8, (0, 4): 0.2}),
        # Same cell: all four directions once each.
        ((6, 1), (6, 1), NORTH, {(6, 1): 0.2, (6, 0): 0.2, (6, 2): 0.2, (7, 1): 0.2, (5, 1): 0.2}),
        # The opponent reacts to the robot's position before the move (same row, robot west), not
        # after it (same cell): east twice.
        ((4, 3), (5, 3), EAST, {(5, 3): 0.2, (5, 2): 0.2, (5, 4): 0.2, (6, 3): 0.4}),
    ],
)
def test_opponent_runs_away(p: Parts, robot, opponent, action, expected) -> None:
    s = (cell(*robot), cell(*opponent), 0)
    expect = {cell(*c): q for c, q in expected.items()}
    for freqs in _next_opponent_freqs(p, s, action):
        _assert_dist(freqs, expect)


def test_stay_probability_option() -> None:
    q = Parts(stay_probability=0.6)
    s = (cell(2, 4), cell(5, 3), 0)
    expect = {cell(5, 3): 0.6, cell(5, 2): 0.2, cell(6, 3): 0.2}
    for freqs in _next_opponent_freqs(q, s, WEST, seed=4):
        _assert_dist(freqs, expect)


def test_tag_on_the_opponent_ends_the_episode(p: Parts) -> None:
    c = cell(6, 3)
    rand = random.Random(1)
    for _ in range(50):  # the opponent never gets away: the tag happens in s
        assert p.step((c, c, 0), TAG, rand) == ((c, c, 1), (c, 1), 10.0, True)
    assert p.te.is_success((c, c, 1), None)
    nxt, info = p.tr.step_batch(
        np.array([[c, c, 0]] * 100), np.full(100, TAG), np.random.default_rng(0)
    )
    assert (nxt == [c, c, 1]).all()
    assert (
        p.rw.reward_batch(np.array([[c, c, 0]] * 100), np.full(100, TAG), nxt, info) == 10.0
    ).all()
    assert p.te.is_terminal_batch(nxt, info).all()


def test_tag_elsewhere_is_penalised(p: Parts) -> None:
    r, o = cell(0, 4), cell(9, 3)
    rand = random.Random(2)
    for _ in range(50):
        s2, obs, rew, done = p.step((r, o, 0), TAG, rand)
        assert s2[0] == r and s2[2] == 0 and obs == (r, 0) and rew == -10.0 and not done
        assert not p.te.is_success(s2, None)


@pytest.mark.parametrize(
    "robot, action",
    [
        ((5, 0), NORTH),  # off the map
        ((4, 3), NORTH),  # into a wall
        ((0, 3), WEST),
        ((9, 4), SOUTH),
        ((7, 1), EAST),  # wall beside the corridor
    ],
)
def test_robot_bumping_into_a_wall_stays(p: Parts, robot, action) -> None:
    s = (cell(*robot), cell(0, 4) if robot != (0, 4) else cell(9, 4), 0)
    rand = random.Random(3)
    s2, obs, rew, done = p.step(s, action, rand)
    assert s2[0] == s[0] and obs[0] == s[0] and rew == -1.0 and not done
    nxt, _ = p.tr.step_batch(np.array([s]), np.array([action]), np.random.default_rng(0))
    assert nxt[0, 0] == s[0]


def test_robot_moves(p: Parts) -> None:
    rand = random.Random(0)
    o = cell(0, 4)
    assert p.tr.step((cell(6, 3), o, 0), NORTH, rand)[0][0] == cell(6, 2)
    assert p.tr.step((cell(6, 3), o, 0), SOUTH, rand)[0][0] == cell(6, 4)
    assert p.tr.step((cell(6, 3), o, 0), EAST, rand)[0][0] == cell(7, 3)
    assert p.tr.step((cell(6, 3), o, 0), WEST, rand)[0][0] == cell(5, 3)


def test_observation_sees_the_opponent_only_in_the_same_cell(p: Parts) -> None:
    rand = random.Random(0)
    assert p.ob.sample((4, 4, 0), NORTH, rand) == (4, 1)
    assert p.ob.sample((4, 5, 0), NORTH, rand) == (4, 0)
    states = np.array([[4, 4, 0], [4, 5, 0], [3, 3, 0]])
    assert p.ob.likelihood_batch(np.array([4, 1]), states, np.zeros(3, int)).tolist() == [1, 0, 0]
    assert p.ob.likelihood_batch(np.array([3, 1]), states, np.zeros(3, int)).tolist() == [0, 0, 1]
    assert p.ob.likelihood_batch(np.array([4, 0]), states, np.zeros(3, int)).tolist() == [0, 1, 0]
    assert p.ob.sample_batch(states, np.zeros(3, int), None).tolist() == [[4, 1], [4, 0], [3, 1]]


def test_tagged_state_is_absorbing(p: Parts) -> None:
    rand = random.Random(0)
    for a in range(5):
        assert p.step((3, 7, 1), a, rand) == ((3, 7, 1), (3, 0), 0.0, True)


def _all_states() -> np.ndarray:
    n = G.n_cells
    r, o, t = np.meshgrid(np.arange(n), np.arange(n), [0, 1], indexing="ij")
    return np.stack([r.ravel(), o.ravel(), t.ravel()], axis=1)


def test_single_and_batch_agree_on_deterministic_parts(p: Parts) -> None:
    states = np.repeat(_all_states(), 5, axis=0)
    actions = np.tile(np.arange(5), len(states) // 5)
    rng = np.random.default_rng(0)
    nxt, info = p.tr.step_batch(states, actions, rng)
    rewards = p.rw.reward_batch(states, actions, nxt, info)
    done = p.te.is_terminal_batch(nxt, info)
    values = p.h.value_batch(states)
    obs = p.ob.sample_batch(nxt, actions, rng)
    rand = random.Random(0)
    for s, a, s2, r, d, v, o in zip(
        map(tuple, states.tolist()),
        actions.tolist(),
        map(tuple, nxt.tolist()),
        rewards.tolist(),
        done.tolist(),
        values.tolist(),
        map(tuple, obs.tolist()),
    ):
        assert p.rw.reward(s, a, s2, None) == r
        assert p.te.is_terminal(s2, None) == d
        assert p.h.value(s) == v
        assert p.ob.sample(s2, a, rand) == o


def test_single_and_batch_transitions_agree(p: Parts) -> None:
    n = 5000
    rng = np.random.default_rng(9)
    for s, a in [
        ((cell(6, 3), cell(6, 1), 0), WEST),
        ((cell(0, 4), cell(9, 3), 0), TAG),
        ((cell(7, 0), cell(5, 2), 0), SOUTH),
        ((cell(2, 3), cell(2, 3), 0), EAST),
    ]:
        rand = random.Random(a)
        single = Counter(p.tr.step(s, a, rand)[0] for _ in range(n))
        nxt, _ = p.tr.step_batch(np.array([s] * n), np.full(n, a), rng)
        batch = Counter(map(tuple, nxt.tolist()))
        tv = 0.5 * sum(abs(single[k] - batch[k]) for k in set(single) | set(batch)) / n
        assert tv < 0.04, (s, a, single, batch)


def test_heuristic_formula(p: Parts) -> None:
    r, o = cell(0, 4), cell(7, 0)  # 7 columns + 4 rows apart
    steps = 11 / 0.2
    expect = -(1 - GAMMA**steps) / (1 - GAMMA) + GAMMA**steps * 10
    assert p.h.value((r, o, 0)) == pytest.approx(expect, rel=1e-12)
    assert p.h.value((r, r, 0)) == 10.0
    assert p.h.value((r, o, 1)) == 0.0
    assert p.h.value_batch(np.array([[r, o, 0], [r, r, 0], [r, o, 1]])) == pytest.approx(
        [expect, 10.0, 0.0]
    )
    # The heuristic follows the model's own stay probability.
    q = Parts(stay_probability=0.5)
    assert q.h.value((r, o, 0)) == pytest.approx(tg.tapir_value(11, GAMMA, 0.5))


def test_initial_belief(p: Parts) -> None:
    b = p.ib.draw_batch(29 * 400, np.random.default_rng(0))
    assert b.shape == (29 * 400, 3) and b.dtype == np.int64 and (b[:, 2] == 0).all()
    for col in (0, 1):
        counts = np.bincount(b[:, col], minlength=29)
        assert counts.min() > 300 and counts.max() < 500


def test_options_are_validated() -> None:
    with pytest.raises(ValidationError):
        tg.TagTransition.Options(stay_probability=1.5)
    with pytest.raises(ValidationError):
        tg.TagReward.Options(tag_penalty=5)
    with pytest.raises(ValidationError):
        tg.TagTransition.Options(tag_reward=1)
    for cls in tg.COMPONENTS:
        assert all(f.description for f in cls.Options.model_fields.values()), cls


def test_a_new_wall_blocks_and_a_removed_one_opens_tapirs_way() -> None:
    from pyoppt.contracts.components import ChangeFlag
    from pyoppt_classic.common import ObstacleChange

    parts = Parts()
    tr, h = parts.tr, parts.h
    index = tg.tag_map().index
    east_of = index[(5, 3)]  # row 3, column 5: the new wall (rows 3-4, column 6) is east of it
    wall = index[(6, 3)]
    assert tr.step((east_of, 0, 0), 2, random.Random(0))[0][0] == wall
    add = ObstacleChange(add_obstacles=[(3, 6, 4, 6)])
    for c in (tr, h):
        c.apply_change(add)
    assert tr.step((east_of, 0, 0), 2, random.Random(0))[0][0] == east_of  # blocked
    flags = tr.change_flags(add, np.array([(wall, 0, 0), (0, wall, 0), (east_of, 0, 0), (0, 1, 0)]))
    deleted_and_moved = ChangeFlag.DELETED | ChangeFlag.TRANSITION
    assert flags.tolist() == [deleted_and_moved, deleted_and_moved, ChangeFlag.TRANSITION, 0]
    # a wall removed: (0, 0) becomes a cell one can reach from below, and the heuristic knows
    corner, below = index[(0, 0)], index[(0, 3)]
    assert tr.step((below, 0, 0), 0, random.Random(0))[0][0] == below
    remove = ObstacleChange(remove_obstacles=[(0, 0, 2, 0)])
    for c in (tr, h):
        c.apply_change(remove)
    assert tr.step((below, 0, 0), 0, random.Random(0))[0][0] == index[(0, 2)]
    assert h.value((corner, below, 0)) == pytest.approx(tg.tapir_value(3, GAMMA, 0.2))
    assert h.change_flags(remove, np.array([(corner, below, 0)]))[0] & ChangeFlag.HEURISTIC
