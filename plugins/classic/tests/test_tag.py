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
    assert flags.shape == (4, 5)  # per action
    assert np.all(flags[:2] & ChangeFlag.DELETED) and not np.any(flags[2:] & ChangeFlag.DELETED)
    # beside the wall only the move into it changed; far away nothing did
    assert flags[2].tolist() == [0, 0, ChangeFlag.TRANSITION, 0, 0]
    assert flags[3].tolist() == [0] * 5
    # the heuristic says nothing about transitions
    assert not np.any(h.change_flags(add, np.array([(east_of, 0, 0)])) & ChangeFlag.TRANSITION)
    # a wall removed: (0, 0) becomes a cell one can reach from below, and the heuristic knows
    corner, below = index[(0, 0)], index[(0, 3)]
    assert tr.step((below, 0, 0), 0, random.Random(0))[0][0] == below
    remove = ObstacleChange(remove_obstacles=[(0, 0, 2, 0)])
    for c in (tr, h):
        c.apply_change(remove)
    assert tr.step((below, 0, 0), 0, random.Random(0))[0][0] == index[(0, 2)]
    assert h.value((corner, below, 0)) == pytest.approx(tg.tapir_value(3, GAMMA, 0.2))
    assert h.change_flags(remove, np.array([(corner, below, 0)]))[0] & ChangeFlag.HEURISTIC


def _outcomes(walls: frozenset, state: tuple, action: int, stay: float) -> Counter:
    """The distribution of the next state, from the outcome table (not the grid's arrays)."""
    out = tg.outcome_table(walls)[state][action]
    dist: Counter = Counter()
    dist[out[0]] += stay
    for s2 in out[1:5]:
        dist[s2] += (1.0 - stay) / 4
    return Counter({k: round(v, 12) for k, v in dist.items()})


def test_per_action_flags_are_exactly_the_steps_whose_outcomes_moved() -> None:
    """Every state and action, over TAPIR's whole tag-changes sequence: TRANSITION is flagged
    exactly where the next state's distribution differs before and after, and DELETED where the
    robot or the opponent is inside a new wall."""
    from pyoppt.contracts.components import ChangeFlag
    from pyoppt_classic.common import ObstacleChange, rectangle_cells

    tr = Parts().tr
    n = tr.grid.n_cells
    states = np.array([(r, o, t) for r in range(n) for o in range(n) for t in (0, 1)])
    sequence = [
        ObstacleChange(add_obstacles=[(3, 6, 4, 6)]),
        ObstacleChange(remove_obstacles=[(0, 0, 2, 0)]),
        ObstacleChange(remove_obstacles=[(0, 0, 0, 4)]),
        ObstacleChange(remove_obstacles=[(0, 8, 0, 9), (0, 9, 2, 9)]),
    ]
    flagged_total = 0
    for change in sequence:
        before = tr.grid.walls
        tr.apply_change(change)
        flags = tr.change_flags(change, states)
        after = tr.grid.walls
        new_walls = {IDX[c] for r in change.add_obstacles for c in rectangle_cells(r) if c in IDX}
        for i, s in enumerate(map(tuple, states.tolist())):
            gone = s[0] in new_walls or s[1] in new_walls
            for a in range(5):
                f = int(flags[i, a])
                assert bool(f & ChangeFlag.DELETED) == gone
                if gone:
                    continue
                moved = _outcomes(before, s, a, 0.2) != _outcomes(after, s, a, 0.2)
                assert bool(f & ChangeFlag.TRANSITION) == moved, (change, s, a)
                flagged_total += moved
    assert flagged_total > 0


def test_two_changes_at_one_step_flag_against_the_model_before_both() -> None:
    from pyoppt.contracts.components import ChangeFlag
    from pyoppt_classic.common import ObstacleChange

    tr = Parts().tr
    east_of = IDX[(5, 3)]
    first = ObstacleChange(add_obstacles=[(3, 6, 4, 6)])  # east of east_of
    second = ObstacleChange(add_obstacles=[(0, 0, 0, 0)])  # far away
    tr.apply_change(first)
    tr.apply_change(second)
    state = np.array([(east_of, 0, 0)])
    for change in (first, second):  # the core asks after applying both
        assert tr.change_flags(change, state)[0, tg.EAST] & ChangeFlag.TRANSITION


def test_adapt_with_per_action_flags_keeps_histories_the_model_still_allows() -> None:
    """ABT on Tag across the first change: every step left in a history is still possible
    under the new walls, the node statistics are the histories' own, and more histories stand
    untouched than TAPIR's per-state flags and fresh draws would leave."""
    from pathlib import Path

    from pyoppt.contracts.components import ChangeFlag
    from pyoppt.problem.build import build_model
    from pyoppt.problem.config import load_problem
    from pyoppt.solvers.abt import ABT
    from pyoppt.solvers.abt.history import values_from_histories
    from pyoppt.solvers.abt.tree import child_nodes
    from pyoppt_classic.common import ObstacleChange

    root = Path(__file__).resolve().parents[3]
    change = ObstacleChange(add_obstacles=[(3, 6, 4, 6)])

    def adapted(per_state: bool):
        model = build_model(load_problem(root / "problems" / "tag.toml"), "planning")
        if per_state:  # TAPIR's flags (every step from beside a changed cell), drawn afresh
            tr = model.transition
            tr.change_flags = lambda ch, st: tg._Walls.change_flags(tr, ch, st)  # type: ignore
            model.step_after_change = lambda s, a, _before, rand: model.transition_step(s, a, rand)
        solver = ABT(ABT.Options(episodes=2000, ucb_c=10.0, min_particles=500), model)
        solver.reset(np.random.default_rng(3))
        solver.plan(90)
        parts = [(c, change) for c in (model.transition, model.heuristic)]
        return model, solver, solver.model_changes(parts, 90)

    model, solver, stats = adapted(per_state=False)
    _, _, tapir = adapted(per_state=True)
    assert stats["histories_revised"] > 0
    assert stats["histories_revised"] < tapir["histories_revised"]
    assert stats["histories_untouched"] > tapir["histories_untouched"]
    walls = model.transition.grid.walls
    for start, steps, _value in solver.histories:
        state = start
        for _node, entry, _r, _child, s2 in steps:
            assert state[0] not in walls and state[1] not in walls
            if s2 is not None:
                possible = _outcomes(walls, state, entry[2], 0.2)
                assert s2 in possible and possible[s2] > 0
                state = s2
    expected = values_from_histories(solver.root, solver.histories, model.discount, False)
    heuristic_flag = int(ChangeFlag.HEURISTIC)
    re_estimated = 0
    stack = [solver.root]
    while stack:
        node = stack.pop()
        for e in node.entries:
            assert e[0] == pytest.approx(expected[id(e)], abs=1e-9)
            stack.extend(c for _k, c in child_nodes(e))
        if node is not solver.root and node.particles:
            # a node whose state's heuristic value moved has the new leaf estimate
            state = node.particles[0]
            if model.heuristic.change_flags(change, np.array([state]))[0] & heuristic_flag:
                assert node.h == model.heuristic.value(state)
                re_estimated += 1
    assert re_estimated > 0


@pytest.mark.parametrize(
    "change",
    [{"add_obstacles": [(3, 6, 4, 6)]}, {"remove_obstacles": [(0, 0, 2, 0)]}],
    ids=["wall added", "wall removed"],
)
def test_the_step_after_a_change_is_the_new_model_and_keeps_what_it_can(change) -> None:
    """The coupled step: fed draws of the old model, its results are distributed as the new
    model's, and they agree with the old draw exactly as often as the two distributions allow
    (the sum of the smaller of the two weights: a maximal coupling)."""
    from pyoppt_classic.common import ObstacleChange

    tr = Parts().tr
    old_walls = tr.grid.walls
    tr.apply_change(ObstacleChange(**change))
    new_walls = tr.grid.walls
    tr.change_flags(ObstacleChange(**change), np.zeros((1, 3), dtype=np.int64))
    rand = random.Random(5)
    checked = 0
    for s in [(r, o, 0) for r in range(29) for o in range(29)]:
        for a in range(4):
            p_old, p_new = _outcomes(old_walls, s, a, 0.2), _outcomes(new_walls, s, a, 0.2)
            if p_old == p_new or s[0] in new_walls or s[1] in new_walls:
                continue
            n, seen, agree = 20000, Counter(), 0
            support = list(p_old)
            for _ in range(n):
                before = rand.choices(support, weights=[p_old[x] for x in support])[0]
                after, _info = tr.step_after_change(s, a, before, rand)
                seen[after] += 1
                agree += after == before
            for s2 in set(p_new) | set(seen):
                assert seen[s2] / n == pytest.approx(p_new.get(s2, 0.0), abs=0.015), (s, a, s2)
            best = sum(min(p_old[x], p_new.get(x, 0.0)) for x in p_old)
            assert agree / n == pytest.approx(best, abs=0.015)
            checked += 1
            if checked == 6:
                return
    assert checked > 0
