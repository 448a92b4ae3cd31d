"""RockSample(n, k), as defined in ``classic.md`` (TAPIR's settings: illegal moves cost -100).

State ``(x, y, rocks)``: the robot's column and row (row 0 at the top, north = row - 1) and a
bitmask of the rocks that are still good (bit i set = rock i good). ``x == n`` means the robot
has left through the east edge; that state is terminal and absorbing (every action keeps it,
reward 0).

Actions: 0 north, 1 south, 2 east, 3 west, 4 sample, 5 + i check rock i.
Observation ``(o,)``: 0 none, 1 good, 2 bad; only checks return good or bad.

Every single-state method reads precomputed nested tuples, never numpy: the tree search calls
them once per simulated step and a numpy call costs more than the whole step.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from functools import cache, lru_cache
from typing import Any, Literal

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
from .maps import rocksample_map

MapName = Literal["7_8", "11_11"]
MAP_FIELD = Field("7_8", description="Which bundled map: RockSample(7,8) or RockSample(11,11).")

NORTH, SOUTH, EAST, WEST, SAMPLE = 0, 1, 2, 3, 4
CHECK0 = 5
_DELTAS = ((0, -1), (0, 1), (1, 0), (-1, 0))  # north, south, east, west as (dcol, drow)

# What a move does, by cell: the reward component turns these codes into its own values.
MOVE_OK, MOVE_EXIT, MOVE_ILLEGAL, MOVE_NONE = 0, 1, 2, 3
# rock_at entries besides a rock index.
NO_ROCK, EXITED = -1, -2

OBS_NONE, OBS_GOOD, OBS_BAD = (0,), (1,), (2,)
STATE_NAMES = ("x", "y", "rocks")


@dataclass(frozen=True)
class Tables:
    """Map-derived lookup tables, shared by every component of one map.

    Python tables are indexed ``[action][y][x]`` / ``[y][x]`` with ``x`` in ``0..n`` (column n is
    the exited state); the numpy twins have the same layout for the batched methods.
    """

    n: int
    k: int
    start: tuple[int, int]
    rocks: tuple[tuple[int, int], ...]
    move: tuple  # [a][y][x] -> (nx, ny)
    move_code: tuple  # [a][y][x] -> MOVE_*
    rock_at: tuple  # [y][x] -> rock index, NO_ROCK or EXITED
    move_x: np.ndarray  # (4, n, n + 1)
    move_y: np.ndarray
    move_code_arr: np.ndarray
    rock_arr: np.ndarray  # (n, n + 1)


Cells = frozenset  # of (x, y)


@cache
def tables(
    map_name: str, obstacles: Cells = frozenset(), buried: frozenset = frozenset()
) -> Tables:
    """The lookup tables of a map, with ``obstacles`` (cells a move into leaves the robot where
    it is, as off the grid) and ``buried`` rocks (rocks an obstacle once covered: their cell is
    empty ground for good, as in TAPIR)."""
    m = rocksample_map(map_name)
    n = m.n
    rock_index = {pos: i for i, pos in enumerate(m.rocks) if i not in buried}
    move, code = [], []
    for dx, dy in _DELTAS:
        mrows, crows = [], []
        for y in range(n):
            mrow, crow = [], []
            for x in range(n + 1):
                nx, ny = x + dx, y + dy
                if x == n:  # exited: absorbing
                    mrow.append((x, y)), crow.append(MOVE_NONE)
                elif nx == n:  # off the east edge: the exit
                    mrow.append((nx, y)), crow.append(MOVE_EXIT)
                elif 0 <= nx and 0 <= ny < n and (nx, ny) not in obstacles:
                    mrow.append((nx, ny)), crow.append(MOVE_OK)
                else:  # off north, south or west, or into an obstacle: stay in place
                    mrow.append((x, y)), crow.append(MOVE_ILLEGAL)
            mrows.append(tuple(mrow)), crows.append(tuple(crow))
        move.append(tuple(mrows)), code.append(tuple(crows))
    rock_at = tuple(
        tuple(EXITED if x == n else rock_index.get((x, y), NO_ROCK) for x in range(n + 1))
        for y in range(n)
    )
    move_arr = np.array(move, dtype=np.int64)  # (4, n, n + 1, 2)
    return Tables(
        n=n,
        k=m.k,
        start=m.start,
        rocks=m.rocks,
        move=tuple(move),
        move_code=tuple(code),
        rock_at=rock_at,
        move_x=frozen(move_arr[..., 0]),
        move_y=frozen(move_arr[..., 1]),
        move_code_arr=frozen(np.array(code, dtype=np.int64)),
        rock_arr=frozen(np.array(rock_at, dtype=np.int64)),
    )


def _as_int_arrays(*arrays: np.ndarray) -> list[np.ndarray]:
    return [np.asarray(a, dtype=np.int64) for a in arrays]


# Changes: obstacles that appear and disappear (TAPIR's RockSample changes) ------------------
RockSampleChange = ObstacleChange


class _Obstacles:
    """What the components that read the map share about its changes: the obstacle cells and
    the rocks they buried, the tables derived from them, and TAPIR's flags (states inside a new
    obstacle are deleted; states next to a removed one move differently)."""

    Change = RockSampleChange
    options: Any
    tables: Tables

    def _map_tables(self) -> Tables:
        return tables(
            self.options.map,
            getattr(self, "_obstacles", frozenset()),
            getattr(self, "_buried", frozenset()),
        )

    def apply_change(self, change: RockSampleChange) -> None:
        obstacles = set(getattr(self, "_obstacles", frozenset()))
        buried = set(getattr(self, "_buried", frozenset()))
        rocks = self.tables.rocks
        for rect in change.add_obstacles:
            cells = rectangle_cells(rect)
            obstacles |= cells
            buried |= {i for i, pos in enumerate(rocks) if pos in cells}
        for rect in change.remove_obstacles:
            obstacles -= rectangle_cells(rect)
        self._obstacles, self._buried = frozenset(obstacles), frozenset(buried)
        self._derive(self._map_tables())

    def _derive(self, t: Tables) -> None:
        raise NotImplementedError

    def change_flags(self, change: RockSampleChange, states: np.ndarray) -> np.ndarray:
        from pyoppt.contracts.components import ChangeFlag

        xy = np.asarray(states, dtype=np.int64)[:, :2]
        flags = np.zeros(len(xy), dtype=np.int64)
        n = self.tables.n

        def inside(cells: set[tuple[int, int]]) -> np.ndarray:
            grid = np.zeros((n + 1, n), dtype=bool)  # [x, y], x == n: exited
            for x, y in cells:
                if 0 <= x < n and 0 <= y < n:
                    grid[x, y] = True
            return grid[xy[:, 0], xy[:, 1]]

        for rect in change.add_obstacles:
            flags[inside(rectangle_cells(rect))] |= int(ChangeFlag.DELETED)
        for rect in change.remove_obstacles:
            flags[inside(rectangle_cells(rect, grow=1))] |= int(ChangeFlag.TRANSITION)
        return flags


# Transition ----------------------------------------------------------------------------------
class RockSampleTransition(_Obstacles, Transition):
    """Deterministic moves and sampling; checks leave the state unchanged."""

    reads_state = STATE_NAMES

    name = "rocksample_transition"

    class Options(Options):
        map: MapName = MAP_FIELD

    def __init__(self, options: Options, context: ModelContext) -> None:
        super().__init__(options, context)
        t = self.tables = tables(options.map)
        self.n, self.k = t.n, t.k
        self._derive(t)
        self.state_space = Space.of(
            Dimension("x", 0, t.n, discrete=True),  # x == n: exited
            Dimension("y", 0, t.n - 1, discrete=True),
            Dimension("rocks", 0, (1 << t.k) - 1, discrete=True),
        )
        self.action_space = ActionSpace(
            ("north", "south", "east", "west", "sample") + tuple(f"check_{i}" for i in range(t.k))
        )

    def _derive(self, t: Tables) -> None:
        self.tables = t
        self._move = t.move
        self._rock_at = t.rock_at
        # TAPIR's "legal" action pool: no move off the north, south or west edge and no sample
        # where there is no rock. The robot's cell is fully observed, so every particle of a
        # belief node shares it.
        checks = tuple(range(CHECK0, CHECK0 + t.k))
        every = tuple(range(CHECK0 + t.k))
        self._legal = tuple(
            tuple(
                every
                if x == t.n
                else tuple(a for a in range(4) if t.move_code[a][y][x] in (MOVE_OK, MOVE_EXIT))
                + ((SAMPLE,) if t.rock_at[y][x] >= 0 else ())
                + checks
                for x in range(t.n + 1)
            )
            for y in range(t.n)
        )

    def legal_actions(self, state: tuple) -> tuple[int, ...]:
        return self._legal[state[1]][state[0]]

    def step(self, state: tuple, action: int, rand: random.Random) -> tuple[tuple, None]:
        x, y, r = state
        if action < 4:
            nx, ny = self._move[action][y][x]
            return (nx, ny, r), None
        if action == SAMPLE:
            i = self._rock_at[y][x]
            if i >= 0 and r >> i & 1:
                return (x, y, r ^ (1 << i)), None  # a sampled good rock turns bad
        return state, None

    def step_batch(
        self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        states, actions = _as_int_arrays(states, actions)
        t = self.tables
        x, y, r = states[:, 0], states[:, 1], states[:, 2]
        moving = actions < 4
        a = np.where(moving, actions, 0)
        out = np.empty_like(states)
        out[:, 0] = np.where(moving, t.move_x[a, y, x], x)
        out[:, 1] = np.where(moving, t.move_y[a, y, x], y)
        i = t.rock_arr[y, x]
        bit = np.left_shift(1, np.maximum(i, 0))
        good = (actions == SAMPLE) & (i >= 0) & ((r & bit) != 0)
        out[:, 2] = np.where(good, r ^ bit, r)
        return out, {}


# Observation ---------------------------------------------------------------------------------
@cache
def accuracy_tables(map_name: str, half_efficiency_distance: float) -> tuple[tuple, np.ndarray]:
    """P(check i is correct) from each cell: ``[i][y][x]`` tuples and a ``(k, n, n+1)`` array."""
    t = tables(map_name)
    acc = np.empty((t.k, t.n, t.n + 1))
    for i, (rx, ry) in enumerate(t.rocks):
        for y in range(t.n):
            for x in range(t.n + 1):
                d = math.hypot(x - rx, y - ry)
                acc[i, y, x] = (1.0 + 2.0 ** (-d / half_efficiency_distance)) / 2.0
    return tuple(tuple(tuple(row) for row in a.tolist()) for a in acc), frozen(acc)


class RockSampleObservation(Observation):
    """Check i reports rock i's type, right with probability (1 + 2^(-d/d0)) / 2."""

    reads_state = STATE_NAMES

    name = "rocksample_observation"

    class Options(Options):
        map: MapName = MAP_FIELD
        half_efficiency_distance: float = Field(
            20.0, gt=0, description="d0: the distance at which a check's efficiency halves."
        )

    def __init__(self, options: Options, context: ModelContext) -> None:
        super().__init__(options, context)
        self.tables = tables(options.map)
        self.observation_space = Space.of(Dimension("check", 0, 2, discrete=True))
        self._acc, self._acc_arr = accuracy_tables(options.map, options.half_efficiency_distance)

    def sample(self, next_state: tuple, action: int, rand: random.Random) -> tuple:
        if action < CHECK0:
            return OBS_NONE
        i = action - CHECK0
        x, y, r = next_state
        if rand.random() < self._acc[i][y][x]:
            return OBS_GOOD if r >> i & 1 else OBS_BAD
        return OBS_BAD if r >> i & 1 else OBS_GOOD

    def _check_parts(self, next_states: np.ndarray, actions: np.ndarray):
        next_states, actions = _as_int_arrays(next_states, actions)
        actions = np.broadcast_to(actions, (len(next_states),))
        x, y, r = next_states[:, 0], next_states[:, 1], next_states[:, 2]
        checking = actions >= CHECK0
        i = np.where(checking, actions - CHECK0, 0)
        good = ((r >> i) & 1) == 1
        return checking, good, self._acc_arr[i, y, x]

    def sample_batch(
        self, next_states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        checking, good, acc = self._check_parts(next_states, actions)
        correct = rng.random(len(acc)) < acc
        obs = np.where(checking, np.where(good == correct, 1, 2), 0)
        return obs.astype(np.int64)[:, None]

    def likelihood_batch(
        self, observation: np.ndarray, next_states: np.ndarray, actions: np.ndarray
    ) -> np.ndarray:
        o = int(np.asarray(observation).reshape(-1)[0])
        checking, good, acc = self._check_parts(next_states, actions)
        if o == 1:
            p_check = np.where(good, acc, 1.0 - acc)
        elif o == 2:
            p_check = np.where(good, 1.0 - acc, acc)
        else:
            p_check = np.zeros_like(acc)
        return np.where(checking, p_check, 1.0 if o == 0 else 0.0)


# Reward --------------------------------------------------------------------------------------
class RockSampleReward(_Obstacles, Reward):
    """+sample_reward for a good rock, -sample_reward for a bad one, exit_reward for leaving."""

    reads_state = STATE_NAMES

    name = "rocksample_reward"

    class Options(Options):
        map: MapName = MAP_FIELD
        sample_reward: float = Field(
            10.0, ge=0, description="Reward for sampling a good rock; a bad one costs as much."
        )
        exit_reward: float = Field(10.0, description="Reward for leaving through the east edge.")
        illegal_penalty: float = Field(
            -100.0,
            le=0,
            description="Reward (negative) for moving off the north, south or west "
            "edge, or sampling where there is no rock.",
        )

    def __init__(self, options: Options, context: ModelContext) -> None:
        super().__init__(options, context)
        self._derive(tables(options.map))

    def _derive(self, t: Tables) -> None:
        self.tables = t
        o = self.options
        by_code = {
            MOVE_OK: 0.0,
            MOVE_EXIT: float(o.exit_reward),
            MOVE_ILLEGAL: float(o.illegal_penalty),
            MOVE_NONE: 0.0,
        }
        self._move_r = tuple(
            tuple(tuple(by_code[c] for c in row) for row in rows) for rows in t.move_code
        )
        self._move_r_arr = np.array(self._move_r, dtype=float)
        self._rock_at = t.rock_at
        self._good, self._bad = float(o.sample_reward), -float(o.sample_reward)
        self._illegal = float(o.illegal_penalty)

    def reward(self, state: tuple, action: int, next_state: tuple, info: Any) -> float:
        x, y, r = state
        if action < 4:
            return self._move_r[action][y][x]
        if action == SAMPLE:
            i = self._rock_at[y][x]
            if i >= 0:
                return self._good if r >> i & 1 else self._bad
            return self._illegal if i == NO_ROCK else 0.0  # EXITED: absorbing, no reward
        return 0.0

    def reward_batch(
        self,
        states: np.ndarray,
        actions: np.ndarray,
        next_states: np.ndarray,
        info: dict[str, np.ndarray],
    ) -> np.ndarray:
        states, actions = _as_int_arrays(states, actions)
        x, y, r = states[:, 0], states[:, 1], states[:, 2]
        moving = actions < 4
        move_r = self._move_r_arr[np.where(moving, actions, 0), y, x]
        i = self.tables.rock_arr[y, x]
        good = ((r >> np.maximum(i, 0)) & 1) == 1
        sample_r = np.where(
            i >= 0,
            np.where(good, self._good, self._bad),
            np.where(i == NO_ROCK, self._illegal, 0.0),
        )
        return np.where(moving, move_r, np.where(actions == SAMPLE, sample_r, 0.0))


# Terminal ------------------------------------------------------------------------------------
class RockSampleTerminal(Terminal):
    """The episode ends, successfully, when the robot exits east."""

    success_means = "exited east"

    reads_state = STATE_NAMES

    name = "rocksample_terminal"

    class Options(Options):
        map: MapName = MAP_FIELD

    def __init__(self, options: Options, context: ModelContext) -> None:
        super().__init__(options, context)
        self._n = tables(options.map).n

    def is_terminal(self, next_state: tuple, info: Any) -> bool:
        return next_state[0] == self._n

    def is_terminal_batch(self, next_states: np.ndarray, info: dict[str, np.ndarray]) -> np.ndarray:
        return np.asarray(next_states)[:, 0] == self._n

    def is_success(self, next_state: tuple, info: Any) -> bool:
        return next_state[0] == self._n


# Initial belief ------------------------------------------------------------------------------
class RockSampleInitialBelief(InitialBelief):
    """The map's start cell; each rock good with probability 1/2, independently."""

    reads_state = STATE_NAMES

    name = "rocksample_initial_belief"

    class Options(Options):
        map: MapName = MAP_FIELD

    def __init__(self, options: Options, context: ModelContext) -> None:
        super().__init__(options, context)
        self.tables = tables(options.map)

    def draw_batch(self, n: int, rng: np.random.Generator) -> np.ndarray:
        t = self.tables
        out = np.empty((n, 3), dtype=np.int64)
        out[:, 0], out[:, 1] = t.start
        # k independent fair bits = a uniform integer below 2^k.
        out[:, 2] = rng.integers(0, 1 << t.k, size=n, dtype=np.int64)
        return out


# Heuristic: the fully observed (MDP) value ---------------------------------------------------
@lru_cache(maxsize=8)
def mdp_values(
    map_name: str,
    discount: float,
    sample_reward: float,
    exit_reward: float,
    illegal_penalty: float,
    obstacles: Cells = frozenset(),
    buried: frozenset = frozenset(),
) -> tuple[np.ndarray, list[float]]:
    """Optimal values with rock types known, as a ``(2^k, n, n)`` array ``[mask, y, x]`` and the
    same values flattened into a list (index ``(mask * n + y) * n + x``) for O(1) lookups.

    Value iteration over every (x, y, mask) at once, one popcount layer at a time: a state's
    successors share its mask (moves, checks, bad or missing samples) or have one good rock
    fewer (sampling a good rock), so the layers below are final when a layer is solved and each
    layer converges in about a grid diameter of sweeps. Starting each layer from 0, the iterates
    rise monotonically (every value is positive: exiting is always possible), so the loop stops
    at the exact floating-point fixed point.
    """
    t = tables(map_name, obstacles, buried)
    n, k = t.n, t.k
    nn, n_masks = n * n, 1 << k
    size = n_masks * nn  # index size is the absorbing exit, value 0
    mask = np.repeat(np.arange(n_masks, dtype=np.int64), nn)
    cell = np.tile(np.arange(nn, dtype=np.int64), n_masks)
    cy, cx = cell // n, cell % n
    here = np.arange(size, dtype=np.int64)
    reward_of = np.array([0.0, exit_reward, illegal_penalty, 0.0])

    nexts, rewards = [], []
    for a in range(4):
        code = t.move_code_arr[a, cy, cx]
        to = mask * nn + t.move_y[a, cy, cx] * n + np.minimum(t.move_x[a, cy, cx], n - 1)
        nexts.append(np.where(code == MOVE_EXIT, size, to))
        rewards.append(reward_of[code])
    i = t.rock_arr[cy, cx]
    bit = np.left_shift(1, np.maximum(i, 0))
    good = (i >= 0) & ((mask & bit) != 0)
    nexts.append(np.where(good, (mask ^ bit) * nn + cell, here))
    rewards.append(np.where(i >= 0, np.where(good, sample_reward, -sample_reward), illegal_penalty))
    if k:  # every check is the same self-loop with reward 0
        nexts.append(here)
        rewards.append(np.zeros(size))
    nexts_arr, rewards_arr = np.stack(nexts), np.stack(rewards)

    popcount = np.array([bin(m).count("1") for m in range(n_masks)])[mask]
    values = np.zeros(size + 1)
    for layer in range(k + 1):
        idx = np.flatnonzero(popcount == layer)
        nx, rw = nexts_arr[:, idx], rewards_arr[:, idx]
        current = values[idx]
        for _ in range(100 * (nn + 1)):
            new = (rw + discount * values[nx]).max(axis=0)
            if np.array_equal(new, current):
                break
            values[idx] = current = new
        else:  # pragma: no cover - cannot happen for discount < 1
            raise RuntimeError("RockSample MDP value iteration did not converge")
    return frozen(values[:size].reshape(n_masks, n, n)), values[:size].tolist()


class RockSampleMDP(_Obstacles, Heuristic):
    """The exact value of the fully observed problem (rock types known): an upper bound."""

    reads_state = STATE_NAMES

    name = "rocksample_mdp"

    class Options(Options):
        map: MapName = MAP_FIELD
        sample_reward: float = Field(
            10.0, ge=0, description="As rocksample_reward's; that component's value wins."
        )
        exit_reward: float = Field(
            10.0, description="As rocksample_reward's; that component's value wins."
        )
        illegal_penalty: float = Field(
            -100.0, le=0, description="As rocksample_reward's; that component's value wins."
        )

    def __init__(self, options: Options, context: ModelContext) -> None:
        super().__init__(options, context)
        t = tables(options.map)
        self._n = t.n
        rw = {
            f: float(component_option(context, RockSampleReward, f, getattr(options, f)))
            for f in ("sample_reward", "exit_reward", "illegal_penalty")
        }
        self._rewards = rw
        self.tables = t
        self._derive(t)

    def _derive(self, t: Tables) -> None:
        discount = float(self.context.discount if self.context.discount is not None else 0.95)
        rw = self._rewards
        self.tables = t
        self.table, self._values = mdp_values(
            self.options.map,
            discount,
            rw["sample_reward"],
            rw["exit_reward"],
            rw["illegal_penalty"],
            getattr(self, "_obstacles", frozenset()),
            getattr(self, "_buried", frozenset()),
        )

    def apply_change(self, change: RockSampleChange) -> None:
        if not hasattr(self, "_before"):
            self._before = BeforeChanges()
        self._before.remember(table=self.table)
        super().apply_change(change)

    def change_flags(self, change: RockSampleChange, states: np.ndarray) -> np.ndarray:
        """TAPIR's flags, and HEURISTIC where a state's MDP value moved by more than 1e-5."""
        from pyoppt.contracts.components import ChangeFlag

        flags = super().change_flags(change, states)
        states = np.asarray(states, dtype=np.int64)
        x, y, r = states[:, 0], states[:, 1], states[:, 2]
        inside = x < self._n
        xc = np.where(inside, x, 0)
        before = self._before.get("table")
        moved = inside & (np.abs(self.table[r, y, xc] - before[r, y, xc]) > 1e-5)
        flags[moved] |= int(ChangeFlag.HEURISTIC)
        return flags

    def value(self, state: tuple) -> float:
        x, y, r = state
        n = self._n
        if x == n:
            return 0.0
        return self._values[(r * n + y) * n + x]

    def value_batch(self, states: np.ndarray) -> np.ndarray:
        (states,) = _as_int_arrays(states)
        x, y, r = states[:, 0], states[:, 1], states[:, 2]
        exited = x == self._n
        v = self.table[r, y, np.where(exited, 0, x)]
        return np.where(exited, 0.0, v)


COMPONENTS: list[type] = [
    RockSampleTransition,
    RockSampleObservation,
    RockSampleReward,
    RockSampleTerminal,
    RockSampleInitialBelief,
    RockSampleMDP,
]
