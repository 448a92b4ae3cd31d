"""Tag, as defined in ``classic.md`` and implemented by TAPIR (``TagModel.cpp``).

State ``(robot, opponent, tagged)``: the two free-cell indices (0..28, reading order of the
map, row 0 at the top) and ``tagged`` = 1 once the opponent has been tagged (terminal,
absorbing: every action keeps it, reward 0).

Actions: 0 north, 1 south, 2 east, 3 west, 4 tag. Observation ``(robot, seen)``: the robot's own
cell and whether it shares its cell with the opponent after the step.

Tag semantics (TAPIR's): the tag action succeeds when robot and opponent share a cell in the
current state ``s``; the episode then ends and the opponent does not move. Otherwise (a failed
tag or any move) the opponent moves, reacting to the robot's position before the robot's move,
and a robot moving into a wall stays where it is. Reward is read from ``s`` and the action, as
TAPIR's ``getReward(state, action)``.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass
from functools import cache, lru_cache
from typing import Any

import numpy as np
from pydantic import Field

from pyoppt.contracts.components import (
    Heuristic,
    InitialBelief,
    ModelContext,
    Observation,
    Options,
    Reward,
    Terminal,
    Transition,
)
from pyoppt.contracts.spaces import ActionSpace, Dimension, Space

from .common import BeforeChanges, ObstacleChange, component_option, frozen, rectangle_cells
from .maps import tag_map

NORTH, SOUTH, EAST, WEST, TAG = 0, 1, 2, 3, 4
STATE_NAMES = ("robot", "opponent", "tagged")
_DELTAS = ((0, -1), (0, 1), (1, 0), (-1, 0), (0, 0))  # (dcol, drow); tag does not move


@dataclass(frozen=True)
class Grid:
    """Moves, opponent candidates and distances over the cells of the Tag map, with ``walls``
    (the map's own, or as changes made them). Cells are indexed as :class:`GridMap` does: the
    map's free cells first (the start distribution's), then its walls."""

    n_cells: int  # every cell of the grid
    n_free: int  # the free cells of the map as written, indices 0..n_free-1
    cells: tuple[tuple[int, int], ...]  # every cell, (col, row)
    walls: frozenset
    move: tuple[tuple[int, ...], ...]  # [a][cell] -> cell, walls and edges leave it in place
    candidates: tuple[tuple[tuple[int, ...], ...], ...]  # [robot][opponent] -> 4 next cells
    distance: tuple[tuple[int, ...], ...]  # [a][b] shortest path on free cells
    move_arr: np.ndarray  # (5, n_cells)
    candidates_arr: np.ndarray  # (n_cells, n_cells, 4)


def opponent_moves(robot: tuple[int, int], opponent: tuple[int, int]) -> tuple[int, ...]:
    """The opponent's four equally likely candidate moves (action codes), as TAPIR builds them:
    twice the vertical move away from the robot (north and south once each when they share a
    row), then twice the horizontal move away (east and west once each when they share a
    column). Positions are ``(col, row)``; north is row - 1."""
    (rc, rr), (oc, orow) = robot, opponent
    if rr > orow:
        vertical = (NORTH, NORTH)
    elif rr < orow:
        vertical = (SOUTH, SOUTH)
    else:
        vertical = (NORTH, SOUTH)
    if rc > oc:
        horizontal = (WEST, WEST)
    elif rc < oc:
        horizontal = (EAST, EAST)
    else:
        horizontal = (EAST, WEST)
    return vertical + horizontal


@cache
def grid(walls: frozenset | None = None) -> Grid:
    """The grid of the Tag map with ``walls`` as ``(col, row)`` cells (default: the map's).
    A move into a wall or off the grid leaves the mover where it is; distances between cells
    no path joins are -1."""
    m = tag_map()
    walls = frozenset(m.walls) if walls is None else walls
    cells = m.all_cells
    index = m.index
    n = len(cells)

    def target(i: int, dc: int, dr: int) -> int:
        c, r = cells[i]
        j = index.get((c + dc, r + dr))
        return i if j is None or cells[j] in walls else j

    move = tuple(tuple(target(i, dc, dr) for i in range(n)) for dc, dr in _DELTAS)
    candidates = tuple(
        tuple(tuple(move[a][o] for a in opponent_moves(cells[r], cells[o])) for o in range(n))
        for r in range(n)
    )
    distance = []
    for src in range(n):  # BFS from every cell
        dist = [-1] * n
        dist[src] = 0
        queue = deque([src])
        while queue:
            c = queue.popleft()
            for a in range(4):
                nb = move[a][c]
                if dist[nb] < 0:
                    dist[nb] = dist[c] + 1
                    queue.append(nb)
        distance.append(tuple(dist))
    return Grid(
        n_cells=n,
        n_free=len(m.cells),
        cells=cells,
        walls=walls,
        move=move,
        candidates=candidates,
        distance=tuple(distance),
        move_arr=frozen(np.array(move, dtype=np.int64)),
        candidates_arr=frozen(np.array(candidates, dtype=np.int64)),
    )


STAY_FIELD = Field(
    0.2, ge=0.0, le=1.0, description="Probability that the opponent stays put in a step."
)


# Changes: walls that appear and disappear (TAPIR's Tag changes) ------------------------------
class _Walls:
    """What the components that read the walls share about their changes, with TAPIR's flags:
    states with the robot or the opponent inside a new wall are deleted; states with either
    next to a changed cell move differently."""

    Change = ObstacleChange
    grid: Grid

    def apply_change(self, change: ObstacleChange) -> None:
        self._keep_before()
        walls = set(self.grid.walls)
        for rect in change.add_obstacles:
            walls |= rectangle_cells(rect)
        for rect in change.remove_obstacles:
            walls -= rectangle_cells(rect)
        inside = set(tag_map().all_cells)
        self._derive(grid(frozenset(w for w in walls if w in inside)))

    def _derive(self, g: Grid) -> None:
        raise NotImplementedError

    def _keep_before(self) -> None:
        if not hasattr(self, "_before"):
            self._before = BeforeChanges()
        self._before.remember(grid=self.grid)

    def change_flags(self, change: ObstacleChange, states: np.ndarray) -> np.ndarray:
        from pyoppt.contracts.components import ChangeFlag

        cells = self.grid.cells
        states = np.asarray(states, dtype=np.int64)
        flags = np.zeros(len(states), dtype=np.int64)

        def either_in(area: set[tuple[int, int]]) -> np.ndarray:
            mask = np.array([c in area for c in cells], dtype=bool)
            return mask[states[:, 0]] | mask[states[:, 1]]

        for rect in change.add_obstacles:
            flags[either_in(rectangle_cells(rect))] |= int(ChangeFlag.DELETED)
        for rect in change.add_obstacles + change.remove_obstacles:
            flags[either_in(rectangle_cells(rect, grow=1))] |= int(ChangeFlag.TRANSITION)
        return flags


@lru_cache(maxsize=16)
def outcome_table(walls: frozenset) -> dict[tuple, tuple]:
    """Every outcome of every (state, action) on the grid with ``walls``, as shared tuples: the
    single-state step is then one dict lookup and one random number. ``outcomes[s][a] =
    (stayed, c0, c1, c2, c3, c3)``; the last entry repeats c3 in case rounding gives index 4.
    Cached: the planning and execution models, and every episode, share one per wall layout
    (building one takes some 50 ms)."""
    g = grid(walls)
    n = g.n_cells
    states = {(r, o, t): (r, o, t) for r in range(n) for o in range(n) for t in (0, 1)}
    table: dict[tuple, tuple] = {}
    for s in states.values():
        r, o, t = s
        per_action = []
        for a in range(5):
            if t or (a == TAG and r == o):
                done = states[(r, o, 1)]
                per_action.append((done,) * 6)
                continue
            nr = g.move[a][r]
            moved = tuple(states[(nr, c, 0)] for c in g.candidates[r][o])
            per_action.append((states[(nr, o, 0)],) + moved + moved[-1:])
        table[s] = tuple(per_action)
    return table


# Transition ----------------------------------------------------------------------------------
class TagTransition(_Walls, Transition):
    """Robot moves deterministically; the opponent stays or runs away at random."""

    reads_state = STATE_NAMES

    name = "tag_transition"

    class Options(Options):
        stay_probability: float = STAY_FIELD

    def __init__(self, options: Options, context: ModelContext) -> None:
        super().__init__(options, context)
        g = grid()
        n = g.n_cells
        self.state_space = Space.of(
            Dimension("robot", 0, n - 1, discrete=True),
            Dimension("opponent", 0, n - 1, discrete=True),
            Dimension("tagged", 0, 1, discrete=True),
        )
        self.action_space = ActionSpace(("north", "south", "east", "west", "tag"))
        self._stay = stay = float(options.stay_probability)
        # u ~ U[0, 1): u < stay keeps the opponent; else candidate int((u - stay) * scale).
        self._scale = 4.0 / (1.0 - stay) if stay < 1.0 else 0.0
        self._derive(g)

    def _derive(self, g: Grid) -> None:
        self.grid = g
        self._outcomes = outcome_table(g.walls)

    def step(self, state: tuple, action: int, rand: random.Random) -> tuple[tuple, None]:
        outcomes = self._outcomes[state][action]
        u = rand.random()
        stay = self._stay
        if u < stay:
            return outcomes[0], None
        return outcomes[1 + int((u - stay) * self._scale)], None

    def _weight(self, outcomes: tuple, s2: tuple) -> float:
        """The probability of ``s2`` among one (state, action)'s outcomes: the opponent stays
        with stay_probability, or takes each of its four candidate cells with equal weight."""
        w = self._stay if outcomes[0] == s2 else 0.0
        return w + (1.0 - self._stay) / 4 * outcomes[1:5].count(s2)

    def step_after_change(
        self, state: tuple, action: int, before: tuple, rand: random.Random
    ) -> tuple[tuple, None]:
        """The maximal coupling of the step before and after this step's changes: a candidate
        cell the change did not touch keeps its weight, so a run into it stands; only a flight
        through a changed cell is drawn again."""
        new = self._outcomes[state][action]
        old = self._old_outcomes[state][action]  # set by change_flags, which comes first
        if new == old:
            return before, None
        p = self._weight(old, before)
        if p <= 0.0:  # not an outcome of the old model: nothing to agree with
            return self.step(state, action, rand)
        keep = self._weight(new, before)
        if keep >= p or rand.random() * p < keep:
            return before, None
        # the rest of the time, from where the new model puts more weight than the old
        excess = [(s2, self._weight(new, s2) - self._weight(old, s2)) for s2 in set(new[:5])]
        excess = [(s2, x) for s2, x in excess if x > 0.0]
        if not excess:  # equal but for rounding
            return before, None
        u = rand.random() * sum(x for _s2, x in excess)
        for s2, x in excess:
            u -= x
            if u < 0.0:
                return s2, None
        return excess[-1][0], None

    def change_flags(self, change: ObstacleChange, states: np.ndarray) -> np.ndarray:
        """Per action: DELETED as TAPIR's, and TRANSITION only for the steps whose outcomes
        moved, the robot's move into or out of a changed cell, or the opponent's flight
        through one. TAPIR flags every step from a state with either next to a changed cell;
        most of those steps are the same as before, and a history revised there needlessly
        is a new random draw, so it usually ends up regrown."""
        from pyoppt.contracts.components import ChangeFlag

        transition = int(ChangeFlag.TRANSITION)
        base = super().change_flags(change, states) & ~transition
        s = np.asarray(states, dtype=np.int64)
        r, o, t = s[:, 0], s[:, 1], s[:, 2]
        old, new = self._before.get("grid"), self.grid
        self._old_outcomes = outcome_table(old.walls)  # for step_after_change
        # the opponent's flight is one of its candidate cells with equal weights: a set
        flees = np.any(
            np.sort(old.candidates_arr, axis=2) != np.sort(new.candidates_arr, axis=2), axis=2
        )
        moved = (old.move_arr != new.move_arr)[:, r].T | flees[r, o][:, None]  # (B, actions)
        moved &= (t == 0)[:, None]  # a tagged state stays tagged
        moved[:, TAG] &= r != o  # a tag on the opponent's cell ends the chase
        return base[:, None] | np.where(moved, transition, 0)

    def step_batch(
        self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        states = np.asarray(states, dtype=np.int64)
        actions = np.asarray(actions, dtype=np.int64)
        g = self.grid
        r, o, t = states[:, 0], states[:, 1], states[:, 2]
        done = t == 1
        tagged_now = ~done & (actions == TAG) & (r == o)
        moving = ~done & ~tagged_now
        u = rng.random(len(states))
        j = np.clip(((u - self._stay) * self._scale).astype(np.int64), 0, 3)
        out = np.empty_like(states)
        out[:, 0] = np.where(moving, g.move_arr[actions, r], r)
        out[:, 1] = np.where(moving & (u >= self._stay), g.candidates_arr[r, o, j], o)
        out[:, 2] = np.where(tagged_now, 1, t)
        return out, {}


# Observation ---------------------------------------------------------------------------------
class TagObservation(Observation):
    """The robot's cell, and whether the opponent is in it: deterministic."""

    reads_state = STATE_NAMES

    name = "tag_observation"

    def __init__(self, options: Options, context: ModelContext) -> None:
        super().__init__(options, context)
        n = grid().n_cells
        self.observation_space = Space.of(
            Dimension("robot", 0, n - 1, discrete=True),
            Dimension("seen", 0, 1, discrete=True),
        )
        self._seen = tuple((c, 1) for c in range(n))
        self._unseen = tuple((c, 0) for c in range(n))

    def sample(self, next_state: tuple, action: int, rand: random.Random) -> tuple:
        r = next_state[0]
        return self._seen[r] if r == next_state[1] else self._unseen[r]

    def _observe(self, next_states: np.ndarray) -> np.ndarray:
        next_states = np.asarray(next_states, dtype=np.int64)
        seen = (next_states[:, 0] == next_states[:, 1]).astype(np.int64)
        return np.stack([next_states[:, 0], seen], axis=1)

    def sample_batch(
        self, next_states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        return self._observe(next_states)

    def likelihood_batch(
        self, observation: np.ndarray, next_states: np.ndarray, actions: np.ndarray
    ) -> np.ndarray:
        o = np.asarray(observation, dtype=np.int64).reshape(-1)
        return np.all(self._observe(next_states) == o[:2], axis=1).astype(float)


# Reward --------------------------------------------------------------------------------------
class TagReward(Reward):
    """tag_reward for a tag on the opponent's cell, tag_penalty for a miss, move_cost a move."""

    reads_state = STATE_NAMES

    name = "tag_reward"

    class Options(Options):
        tag_reward: float = Field(10.0, description="Reward for tagging the opponent.")
        tag_penalty: float = Field(-10.0, le=0, description="Reward (negative) for a missed tag.")
        move_cost: float = Field(-1.0, le=0, description="Reward (negative) for every move.")

    def __init__(self, options: Options, context: ModelContext) -> None:
        super().__init__(options, context)
        self._tag_reward = float(options.tag_reward)
        self._tag_penalty = float(options.tag_penalty)
        self._move_cost = float(options.move_cost)

    def reward(self, state: tuple, action: int, next_state: tuple, info: Any) -> float:
        r, o, t = state
        if t:
            return 0.0
        if action == TAG:
            return self._tag_reward if r == o else self._tag_penalty
        return self._move_cost

    def reward_batch(
        self,
        states: np.ndarray,
        actions: np.ndarray,
        next_states: np.ndarray,
        info: dict[str, np.ndarray],
    ) -> np.ndarray:
        states = np.asarray(states, dtype=np.int64)
        actions = np.asarray(actions, dtype=np.int64)
        tag = np.where(states[:, 0] == states[:, 1], self._tag_reward, self._tag_penalty)
        r = np.where(actions == TAG, tag, self._move_cost)
        return np.where(states[:, 2] == 1, 0.0, r)


# Terminal ------------------------------------------------------------------------------------
class TagTerminal(Terminal):
    """The episode ends, successfully, with a tag."""

    success_means = "tagged"

    reads_state = STATE_NAMES

    name = "tag_terminal"

    def is_terminal(self, next_state: tuple, info: Any) -> bool:
        return next_state[2] == 1

    def is_terminal_batch(self, next_states: np.ndarray, info: dict[str, np.ndarray]) -> np.ndarray:
        return np.asarray(next_states)[:, 2] == 1

    def is_success(self, next_state: tuple, info: Any) -> bool:
        return next_state[2] == 1


# Initial belief ------------------------------------------------------------------------------
class TagInitialBelief(InitialBelief):
    """Robot and opponent in independent, uniformly random free cells."""

    reads_state = STATE_NAMES

    name = "tag_initial_belief"

    def draw_batch(self, n: int, rng: np.random.Generator) -> np.ndarray:
        cells = grid().n_free
        out = np.zeros((n, 3), dtype=np.int64)
        out[:, 0] = rng.integers(0, cells, size=n)
        out[:, 1] = rng.integers(0, cells, size=n)
        return out


# Heuristic -----------------------------------------------------------------------------------
def tapir_value(
    distance: int,
    discount: float,
    stay_probability: float,
    tag_reward: float = 10.0,
    move_cost: float = -1.0,
) -> float:
    """TAPIR's Tag heuristic: pay ``move_cost`` for n = d / stay_probability steps, then tag.

    With the standard rewards this is ``-(1 - γ^n) / (1 - γ) + γ^n * 10``.
    """
    if distance == 0:
        steps = 0.0
    elif distance < 0:  # no path: never tagged
        steps = math.inf
    elif stay_probability > 0:
        steps = distance / stay_probability
    else:
        steps = math.inf
    final = discount**steps
    moving = steps if discount == 1.0 else (1.0 - final) / (1.0 - discount)
    return move_cost * moving + final * tag_reward


@lru_cache(maxsize=16)
def distance_values(
    walls: frozenset, discount: float, stay: float, tag_reward: float, move_cost: float
) -> tuple[np.ndarray, dict[tuple, float]]:
    """TAPIR's heuristic value of every (robot, opponent) pair on the grid with ``walls``, as
    a table and as a dict for one lookup per call (tagged states are worth 0). Cached: every
    episode of a changing run goes through the same layouts."""
    g = grid(walls)
    n = g.n_cells
    table = frozen(
        np.array(
            [
                [
                    tapir_value(g.distance[r][o], discount, stay, tag_reward, move_cost)
                    for o in range(n)
                ]
                for r in range(n)
            ]
        )
    )
    values = {(r, o, 0): float(table[r, o]) for r in range(n) for o in range(n)}
    values.update({(r, o, 1): 0.0 for r in range(n) for o in range(n)})
    return table, values


class TagDistance(_Walls, Heuristic):
    """TAPIR's default Tag heuristic from the robot-opponent shortest-path distance."""

    reads_state = STATE_NAMES

    name = "tag_distance"

    class Options(Options):
        stay_probability: float = Field(
            0.2, ge=0.0, le=1.0, description="As tag_transition's; that component's value wins."
        )
        tag_reward: float = Field(10.0, description="As tag_reward's; that component's value wins.")
        move_cost: float = Field(
            -1.0, le=0, description="As tag_reward's; that component's value wins."
        )

    def __init__(self, options: Options, context: ModelContext) -> None:
        super().__init__(options, context)
        self._stay = float(
            component_option(context, TagTransition, "stay_probability", options.stay_probability)
        )
        self._tag_reward = float(
            component_option(context, TagReward, "tag_reward", options.tag_reward)
        )
        self._move_cost = float(
            component_option(context, TagReward, "move_cost", options.move_cost)
        )
        self._derive(grid())

    def _derive(self, g: Grid) -> None:
        self.grid = g
        discount = float(self.context.discount if self.context.discount is not None else 0.95)
        self._table, self._values = distance_values(
            g.walls, discount, self._stay, self._tag_reward, self._move_cost
        )

    def _keep_before(self) -> None:
        if not hasattr(self, "_before"):
            self._before = BeforeChanges()
        self._before.remember(grid=self.grid, table=self._table)

    def change_flags(self, change: ObstacleChange, states: np.ndarray) -> np.ndarray:
        """The deleted states, and HEURISTIC where a state's value moved by more than 1e-5
        (what the transition does is the transition's to say)."""
        from pyoppt.contracts.components import ChangeFlag

        flags = super().change_flags(change, states) & ~int(ChangeFlag.TRANSITION)
        s = np.asarray(states, dtype=np.int64)
        before = self._before.get("table")
        moved = (s[:, 2] == 0) & (
            np.abs(self._table[s[:, 0], s[:, 1]] - before[s[:, 0], s[:, 1]]) > 1e-5
        )
        flags[moved] |= int(ChangeFlag.HEURISTIC)
        return flags

    def value(self, state: tuple) -> float:
        return self._values[state]

    def value_batch(self, states: np.ndarray) -> np.ndarray:
        states = np.asarray(states, dtype=np.int64)
        v = self._table[states[:, 0], states[:, 1]]
        return np.where(states[:, 2] == 1, 0.0, v)


COMPONENTS: list[type] = [
    TagTransition,
    TagObservation,
    TagReward,
    TagTerminal,
    TagInitialBelief,
    TagDistance,
]
