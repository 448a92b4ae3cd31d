"""The absorbing Markov chain behind the MOVO heuristic (spec: "Heuristic: the Markov-chain
rollout").

The heuristic values a leaf state by assuming the robot keeps trying to grasp until the object
is grasped (SUCCESS) or leaves the working area (FAIL). Each step of the chain is one grasp
attempt; a failed attempt pushes the object one cell. This module solves that chain exactly,
once per ``(p, wall, p_support, split)``, and turns it into the table

    V = gamma^t * (P_S * R_S - P_F * R_F) - t * c

that the heuristic component adds its approach-distance term to.

Grid convention (also the printing layout, "rows across the table, last column at the edge"):

- The working area is x 0.70..1.10, y -0.30..0.10, cut into ``n x n`` (5 x 5) cells of 8 cm.
- ``row`` counts along x, from the robot outwards: row 0 is x 0.70..0.78 (nearest the robot),
  row 4 is x 1.02..1.10 (farthest). A row therefore runs *across* the table, along y.
- ``col`` counts along y towards the edge: col 0 is y -0.30..-0.22, col 4 (``n - 1``) is
  y 0.02..0.10, the edge column, next to the wall. "Towards the edge" is ``col + 1``.
- Arrays are indexed ``[row, col]``; printed as is, the last printed column is the edge.

Chain, with the push split ``(a, b, c)`` (default ``(1/4, 1/2, 1/4)``, see :data:`PUSH_SPLIT`):

- wall up, any cell: SUCCESS w.p. ``p``; else to ``(r - 1, c + 1)``, ``(r, c + 1)``,
  ``(r + 1, c + 1)`` (diagonally towards the robot, straight, diagonally away) w.p.
  ``(1 - p) a``, ``(1 - p) b``, ``(1 - p) c``;
- wall down, edge column: SUCCESS w.p. ``p_support``; else to ``(r - 1, c)``, ``(r, c)``,
  ``(r + 1, c)`` (along the wall towards the robot, stay, along it away) w.p.
  ``(1 - p_support)`` times ``a``, ``b``, ``c``; other columns as wall up;
- any target off the grid, on any side, is FAIL.

The seed report's text gives the three pushes equal probability (:data:`THIRDS`); its published
tables are reproduced with ``(1/4, 1/2, 1/4)`` (docs/movo.md, "Differences from the seed").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Annotated

import numpy as np
from pydantic import BeforeValidator

#: Cells per side of the grid.
N = 5
#: The working area of the object centre: (x_min, x_max, y_min, y_max), metres. +y is the edge.
AREA: tuple[float, float, float, float] = (0.70, 1.10, -0.30, 0.10)
#: Spec defaults of the first part of the heuristic.
GAMMA = 0.95
R_SUCCESS = 2000.0
R_FAIL = 250.0
STEP_COST = 50.0
P_SUPPORT = 0.95
#: How a failed attempt pushes the object: probabilities of (diagonally towards the robot,
#: straight, diagonally away), i.e. row ``r - 1``, ``r``, ``r + 1``; along the lowered wall
#: (towards the robot, stay, away). (1/4, 1/2, 1/4) reproduces the seed's wall-up tables in all
#: 25 cells to 0.005; the seed's text says 1/3 each (:data:`THIRDS`), 31 to 65 off.
PUSH_SPLIT: tuple[float, float, float] = (0.25, 0.5, 0.25)
#: The seed's text: each push equally likely.
THIRDS: tuple[float, float, float] = (1 / 3, 1 / 3, 1 / 3)

#: How the tables are laid out, for headers and docs (the spec's wording, plus which row is first).
LAYOUT = "rows across the table (row 0 nearest the robot), last column at the edge"


def _frozen(a: np.ndarray) -> np.ndarray:
    # Results are cached and shared by every caller: make accidental writes fail loudly.
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def check_split(split: Sequence[float]) -> tuple[float, float, float]:
    """The push split as a tuple of three floats, or a ValueError that says what is wrong: it
    must be three finite, non-negative numbers that sum to 1 (within 1e-6, so that 0.333333,
    0.333334, 0.333333 will do; the result is rescaled to sum to 1)."""
    what = (
        "push_split must be three non-negative numbers summing to 1 "
        "(towards the robot, straight, away)"
    )
    if isinstance(split, (str, bytes)) or not isinstance(split, Sequence):
        raise ValueError(f"{what}, got {split!r}")
    if any(isinstance(v, (bool, str, bytes)) for v in split):
        raise ValueError(f"{what}, got {list(split)!r}")
    try:
        values = tuple(float(v) for v in split)
    except (TypeError, ValueError):
        raise ValueError(f"{what}, got {list(split)!r}") from None
    if len(values) != 3:
        raise ValueError(f"{what}, got {len(values)} numbers: {list(values)}")
    if not all(math.isfinite(v) and v >= 0.0 for v in values):
        raise ValueError(f"{what}, got {list(values)}")
    total = math.fsum(values)
    if abs(total - 1.0) > 1e-6:
        raise ValueError(f"{what}, got {list(values)} (sum {total:g})")
    if total != 1.0:
        values = tuple(v / total for v in values)
    return values


#: The option type of ``push_split`` (shared by the transition and the heuristic via ``[model]``);
#: checked before the tuple type, so that two numbers or four get the same message.
PushSplit = Annotated[tuple[float, float, float], BeforeValidator(check_split)]


@dataclass(frozen=True)
class ChainResult:
    """The solved chain for one ``(p, wall, p_support, split)``; arrays are ``(n, n)`` by
    ``[row, col]``.

    ``p_success`` and ``p_fail`` are the absorption probabilities into SUCCESS and FAIL from each
    start cell (they sum to 1), ``t`` the expected number of steps (grasp attempts) until
    absorption (at least 1). Arrays are read-only because results are cached.
    """

    p: float
    wall: bool
    p_support: float
    split: tuple[float, float, float]
    p_success: np.ndarray
    p_fail: np.ndarray
    t: np.ndarray


def _check_prob(name: str, value: float) -> float:
    value = float(value)
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must be a probability in [0, 1], got {value}")
    return value


def chain(
    p: float,
    wall: bool,
    p_support: float = P_SUPPORT,
    n: int = N,
    split: Sequence[float] = PUSH_SPLIT,
) -> ChainResult:
    """Solve the grasp-attempt chain exactly for grasp-success probability ``p`` and the wall state.

    With transient-to-transient matrix ``Q`` and transient-to-{SUCCESS, FAIL} matrix ``R``, the
    fundamental matrix ``N = (I - Q)^-1`` gives ``B = N R`` (absorption probabilities) and
    ``t = N 1`` (expected steps). ``N`` is never formed: one ``solve`` of ``(I - Q) X = [R | 1]``
    gives both, which is the same result with better rounding. ``I - Q`` is always invertible:
    every cell either moves one column towards the edge (so it leaves the grid within ``n``
    steps) or sits in the wall column, whose ends leak to FAIL.

    ``split`` is the push split (:data:`PUSH_SPLIT`, checked by :func:`check_split`).

    Cached on its arguments: the chain depends only on ``(p, wall, p_support, split)``, so the
    heuristic solves it once per object rather than per call.
    """
    p = _check_prob("p", p)
    p_support = _check_prob("p_support", p_support)
    if int(n) != n or n < 1:
        raise ValueError(f"n must be a positive integer, got {n}")
    return _chain(p, bool(wall), p_support, int(n), check_split(split))


@lru_cache(maxsize=256)
def _chain(
    p: float, wall: bool, p_support: float, n: int, split: tuple[float, float, float]
) -> ChainResult:
    m = n * n
    Q = np.zeros((m, m))
    R = np.zeros((m, 2))  # columns: SUCCESS, FAIL
    for r in range(n):
        for c in range(n):
            i = r * n + c
            if wall and c == n - 1:
                ps, dc = p_support, 0  # along the wall, or stay
            else:
                ps, dc = p, 1  # one column towards the edge
            R[i, 0] = ps
            for dr, share in zip((-1, 0, 1), split):
                q = (1.0 - ps) * share
                rr, cc = r + dr, c + dc
                if 0 <= rr < n and 0 <= cc < n:
                    Q[i, rr * n + cc] += q
                else:
                    R[i, 1] += q
    X = np.linalg.solve(np.eye(m) - Q, np.column_stack([R, np.ones(m)]))
    shape = (n, n)
    return ChainResult(
        p=p,
        wall=wall,
        p_support=p_support,
        split=split,
        p_success=_frozen(X[:, 0].reshape(shape)),
        p_fail=_frozen(X[:, 1].reshape(shape)),
        t=_frozen(X[:, 2].reshape(shape)),
    )


def value_table(
    p: float,
    wall: bool,
    gamma: float = GAMMA,
    r_success: float = R_SUCCESS,
    r_fail: float = R_FAIL,
    step_cost: float = STEP_COST,
    p_support: float = P_SUPPORT,
    n: int = N,
    failed_attempt_cost: float = 0.0,
    split: Sequence[float] = PUSH_SPLIT,
    steps_from_wall_up: bool = False,
) -> np.ndarray:
    """``gamma^t * (P_S * R_S - P_F * R_F) - t * c`` for each start cell, ``(n, n)`` by
    ``[row, col]``.

    This is the first part of the spec's heuristic (without the approach-distance term), the
    table the project must print for comparison with the published ones. Read-only (cached).

    ``failed_attempt_cost`` k > 0 also charges each failed attempt, ``- k (t - P_S)`` (every
    attempt but a successful last one fails): the spec's chain prices a failure at one step (the
    CLOSE), where the model also spends the step that reopens the hand (k = 50; the reward's -700
    falls only on a step with the hand closed empty that does not reopen it).

    ``steps_from_wall_up`` takes t (in both places it appears) from the wall-up chain while P_S
    and P_F stay the wall state's own: the seed report's wall-down Tables 2 and 4 are reproduced
    this way (every cell to 0.005), although it counts one attempt where the lowered wall's
    column needs 1/p_support on average. For comparison only; the heuristic never uses it.
    """
    split = check_split(split)
    return _value_table(
        float(p),
        bool(wall),
        float(gamma),
        float(r_success),
        float(r_fail),
        float(step_cost),
        float(p_support),
        int(n),
        float(failed_attempt_cost),
        split,
        bool(steps_from_wall_up),
    )


@lru_cache(maxsize=256)
def _value_table(
    p: float,
    wall: bool,
    gamma: float,
    r_success: float,
    r_fail: float,
    step_cost: float,
    p_support: float,
    n: int,
    failed_attempt_cost: float,
    split: tuple[float, float, float],
    steps_from_wall_up: bool,
) -> np.ndarray:
    res = chain(p, wall, p_support, n, split)
    t = chain(p, False, p_support, n, split).t if steps_from_wall_up else res.t
    v = gamma**t * (res.p_success * r_success - res.p_fail * r_fail) - t * step_cost
    if failed_attempt_cost:
        v = v - failed_attempt_cost * (t - res.p_success)
    return _frozen(v)


def cell_of(
    x: float, y: float, area: tuple[float, float, float, float] = AREA, n: int = N
) -> tuple[int, int]:
    """The ``(row, col)`` of an object centre, clamped to the nearest cell when off the grid.

    Clamping is what the spec asks for a position just outside the grid: an object pressed
    against the lowered wall (y up to 0.1025) takes the edge column. Cell boundaries belong to
    the cell on their far side (row ``floor((x - x_min) / cell)``).
    """
    x0, x1, y0, y1 = area
    row = int((x - x0) * (n / (x1 - x0)))  # truncation is floor here: negatives clamp to 0
    col = int((y - y0) * (n / (y1 - y0)))
    last = n - 1
    return (
        0 if row < 0 else last if row > last else row,
        0 if col < 0 else last if col > last else col,
    )


class ValueLookup:
    """Constant-time ``V(x, y, wall)`` for the heuristic's inner loop, for one object.

    Everything is precomputed into nested tuples of Python floats (``values[wall][row][col]``),
    so one call is two multiplications, two clamps and three tuple indexings, with no numpy
    scalar overhead. ``wall`` may be the state's 0.0/1.0 flag: it is read as ``wall > 0.5``.
    Same cells and clamping as :func:`cell_of`.
    """

    __slots__ = ("values", "_x0", "_y0", "_kx", "_ky", "_last")

    def __init__(
        self, up: np.ndarray, down: np.ndarray, area: tuple[float, float, float, float] = AREA
    ) -> None:
        up, down = np.asarray(up, dtype=float), np.asarray(down, dtype=float)
        if up.shape != down.shape or up.ndim != 2 or up.shape[0] != up.shape[1]:
            raise ValueError(
                f"need two square tables of one shape, got {up.shape} and {down.shape}"
            )
        n = up.shape[0]
        self.values: tuple[tuple[tuple[float, ...], ...], ...] = (
            tuple(tuple(float(v) for v in row) for row in up),
            tuple(tuple(float(v) for v in row) for row in down),
        )
        x0, x1, y0, y1 = area
        self._x0, self._y0 = float(x0), float(y0)
        self._kx, self._ky = n / (x1 - x0), n / (y1 - y0)
        self._last = n - 1

    def __call__(self, x: float, y: float, wall: float) -> float:
        r = int((x - self._x0) * self._kx)
        c = int((y - self._y0) * self._ky)
        last = self._last
        r = 0 if r < 0 else last if r > last else r
        c = 0 if c < 0 else last if c > last else c
        return self.values[wall > 0.5][r][c]


def value_lookup(
    p: float,
    gamma: float = GAMMA,
    r_success: float = R_SUCCESS,
    r_fail: float = R_FAIL,
    step_cost: float = STEP_COST,
    p_support: float = P_SUPPORT,
    area: tuple[float, float, float, float] = AREA,
    n: int = N,
    failed_attempt_cost: float = 0.0,
    split: Sequence[float] = PUSH_SPLIT,
) -> ValueLookup:
    """The :class:`ValueLookup` of both wall states for one object, built once and cached."""
    return _value_lookup(
        p,
        gamma,
        r_success,
        r_fail,
        step_cost,
        p_support,
        tuple(area),
        n,
        failed_attempt_cost,
        check_split(split),
    )


@lru_cache(maxsize=64)
def _value_lookup(
    p: float,
    gamma: float,
    r_success: float,
    r_fail: float,
    step_cost: float,
    p_support: float,
    area: tuple[float, float, float, float],
    n: int,
    failed_attempt_cost: float,
    split: tuple[float, float, float],
) -> ValueLookup:
    args = (gamma, r_success, r_fail, step_cost, p_support, n, failed_attempt_cost, split)
    return ValueLookup(value_table(p, False, *args), value_table(p, True, *args), area)
