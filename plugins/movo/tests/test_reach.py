"""The heuristic's reach option: how many arm actions put the object in the grasp window.

The compiled count (pyoppt_movo.compiled.reach_window) is checked against a plain-Python count
that tries every single action and every two-action joint step through the reference forward
kinematics and the transition's own window test, on states spread around the object. The
heuristic's values are checked against the formula they stand for.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from movo_helpers import context, ee_pose, reach, state

from pyoppt_movo import compiled
from pyoppt_movo.components import MovoMarkovChain
from pyoppt_movo.robot.kinematics import arm
from pyoppt_movo.scene import RIGHT_START
from pyoppt_movo.transition import MovoWall, WallOptions, window_contains

OPTS = WallOptions()
LOW, HIGH = OPTS.table_top + OPTS.window_height[0], OPTS.table_top + OPTS.window_height[1]
TILT = math.sin(math.radians(OPTS.window_tilt_deg))
LO6, HI6 = arm("right").lower6, arm("right").upper6


def in_window(q, ox, oy, margin: float) -> bool:
    """The transition's window test, with the window's depth and width shrunk by ``margin``."""
    o = OPTS.model_copy(
        update=dict(
            window_behind=OPTS.window_behind - margin,
            window_ahead=OPTS.window_ahead - margin,
            window_side=OPTS.window_side - margin,
        )
    )
    ee, ax, cl = ee_pose(q)
    return window_contains(ox, oy, ee, ax, cl, o, LOW, HIGH, TILT)


def clip(q):
    return tuple(min(max(v, lo), hi) for v, lo, hi in zip(q, LO6, HI6))


def reference_reach(q, ox, oy, delta=0.05, margin=0.004) -> int:
    if in_window(q, ox, oy, 0.0):
        return 0
    for i in range(64):
        d = [delta if (i >> j) & 1 else -delta for j in range(6)]
        if in_window(clip([a + b for a, b in zip(q, d)]), ox, oy, margin):
            return 1
    for i in range(729):
        d = [((i // 3**j) % 3 - 1) * 2 * delta for j in range(6)]
        if in_window(clip([a + b for a, b in zip(q, d)]), ox, oy, margin):
            return 2
    return 3


def near_states(n: int, seed: int) -> list[tuple]:
    """Arms around the start and around a hand low over the table, each with the object placed
    up to 8 cm ahead of or behind the grasp point and 7 cm to its side."""
    rs = random.Random(seed)
    q_table = reach((0.85, -0.3, 0.74 + 0.065))
    out = []
    for i in range(n):
        base = (RIGHT_START, q_table)[i % 2]
        q = tuple(v + rs.uniform(-0.3, 0.3) for v in base)
        ee, ax, cl = ee_pose(q)
        na, nc = math.hypot(ax[0], ax[1]), math.hypot(cl[0], cl[1])
        along, side = rs.uniform(-0.06, 0.08), rs.uniform(-0.07, 0.07)
        ox = ee[0] + along * ax[0] / na + side * cl[0] / nc
        oy = ee[1] + along * ax[1] / na + side * cl[1] / nc
        out.append(state(object_xy=(ox, oy), q=q))
    return out


def win_array(margin=0.004, screen=0.03) -> np.ndarray:
    w = np.empty(compiled.N_WIN)
    w[compiled.W_BEHIND], w[compiled.W_AHEAD] = OPTS.window_behind, OPTS.window_ahead
    w[compiled.W_SIDE], w[compiled.W_Z0], w[compiled.W_Z1] = OPTS.window_side, LOW, HIGH
    w[compiled.W_TILT], w[compiled.W_MARGIN] = TILT, margin
    w[compiled.W_DELTA], w[compiled.W_SCREEN] = 0.05, screen
    return w


NO_PATH = MovoMarkovChain._arm_paths(context(), False)[0]  # placeholders: not read


def compiled_reach(s, exact: bool, **kw) -> int:
    q = np.array(s[6:12], float)
    win, lo, hi = win_array(**kw), np.array(LO6), np.array(HI6)
    return int(compiled.reach_window(q, s[0], s[1], win, lo, hi, exact, NO_PATH, 0))


def test_the_exact_count_is_the_reference_count():
    states = near_states(120, seed=3)
    got = [compiled_reach(s, exact=True) for s in states]
    assert got == [reference_reach(s[6:12], s[0], s[1]) for s in states]
    assert set(got) == {0, 1, 2, 3}  # the sample has every answer


def test_the_screened_count_is_the_exact_count():
    states = near_states(1500, seed=4)
    exact = [compiled_reach(s, exact=True) for s in states]
    screened = [compiled_reach(s, exact=False) for s in states]
    assert screened == exact
    assert min(exact.count(k) for k in range(4)) >= 20


def test_a_too_tight_screen_misses_two_action_moves():
    # the screen's slack is what keeps it exact: with almost none, it misses some
    states = near_states(1500, seed=4)
    exact = [compiled_reach(s, exact=True) for s in states]
    tight = [compiled_reach(s, exact=False, screen=1e-4) for s in states]
    assert tight != exact
    assert all(t >= e for t, e in zip(tight, exact))  # screened moves are tried exactly


def test_the_margin_is_kept():
    # a move that lands only in the margin's band does not count; a wider margin counts fewer
    states = near_states(400, seed=5)
    none = [compiled_reach(s, exact=True, margin=0.0) for s in states]
    wide = [compiled_reach(s, exact=True, margin=0.008) for s in states]
    assert all(w >= n for w, n in zip(wide, none))
    assert wide != none


def chain(reach_on: bool) -> MovoMarkovChain:
    o = MovoMarkovChain.Options(distance="window", cone=1.0, reach=reach_on)
    return MovoMarkovChain(o, context())


@pytest.mark.parametrize("seed", [6, 7])
def test_the_value_is_the_reach_formula(seed):
    h, plain = chain(True), chain(False)
    g, c = 0.95, 50.0
    seen = set()
    for s in near_states(300, seed=seed):
        n = h.reach_steps(s)
        seen.add(n)
        look = h._look(s[0], s[1], 0)
        steps = plain.approach_distance(s) / 0.037
        if n < 3:
            want = g**n * look - c * (1 - g**n) / (1 - g)
        else:
            steps = max(3.0, steps)
            want = g**3 * look - c * (1 + g + g * g) - c * (steps - 3)
        assert h.value(s) == pytest.approx(want, rel=1e-12)
    assert seen == {0, 1, 2, 3}


def test_reach_off_is_the_distance_heuristic():
    h, plain = chain(False), chain(False)
    for s in near_states(50, seed=8):
        assert h.approach_steps(s) == pytest.approx(plain.approach_distance(s) / 0.037)


def test_a_state_one_action_from_the_window_is_worth_more_than_one_two_away():
    h = chain(True)
    values = {}
    for s in near_states(400, seed=9):
        values.setdefault(h.reach_steps(s), []).append(h.value(s) - h._look(s[0], s[1], 0))
    # the approach term alone: 0, 1 and 2 steps exactly, and 3 steps or more
    assert max(values[0]) == min(values[0]) == 0.0
    assert max(values[3]) < min(values[2]) < max(values[2]) < min(values[1]) < max(values[1]) < 0


def test_the_reopening_is_charged_apart_from_the_failed_attempt():
    s = near_states(1, seed=10)[0]
    closed = list(s)
    closed[19] = 1.0
    closed = tuple(closed)

    def h(**kw):
        return MovoMarkovChain(MovoMarkovChain.Options(**kw), context())

    # unset, the reopening costs what a failed attempt costs (the one number it was)
    assert h(failed_attempt_cost=350.0).value(s) - h(failed_attempt_cost=350.0).value(
        closed
    ) == pytest.approx(350.0)
    both = h(failed_attempt_cost=350.0, reopen_cost=50.0)
    assert both.value(s) - both.value(closed) == pytest.approx(50.0)
    assert both.value(s) == h(failed_attempt_cost=350.0).value(s)


def test_joints_given_as_ints_or_a_list_count_the_same():
    h = chain(True)
    s = near_states(1, seed=11)[0]
    n = h.reach_steps(s)
    mixed = list(s)
    mixed[6] = round(mixed[6])  # an int among the joints
    assert h.reach_steps(tuple(mixed)) == compiled_reach(tuple(mixed), exact=True)
    assert h.reach_steps(list(s)) == n


# Moves checked along their path (reach_paths) ---------------------------------------------
class _NoError:
    """A random source whose every draw is the middle of [0, 1): the transition's control
    error is then zero."""

    def random(self) -> float:
        return 0.5


def path_chain(tries: int) -> tuple[MovoMarkovChain, MovoWall]:
    ctx = context()
    tr = MovoWall(MovoWall.Options(), ctx)
    ctx.components["transition"] = tr
    o = MovoMarkovChain.Options(distance="window", cone=1.0, reach=True, reach_paths=tries)
    return MovoMarkovChain(o, ctx), tr


def clean_steps(tr: MovoWall, s: tuple, actions) -> tuple | None:
    """The state after ``actions`` from ``s`` as the transition moves the arm without control
    error, or None if a step hit anything, pushed the object or lost it."""
    for a in actions:
        s, info = tr.step(s, a, _NoError())
        if info.table_hit or info.left_arm_hit or info.pushed or info.out_of_bounds:
            return None
    return s


def lands_clean(tr: MovoWall, s: tuple, actions) -> bool:
    end = clean_steps(tr, s, actions)
    return end is not None and in_window(end[6:12], end[0], end[1], 0.004)


# The stall of issue 16 after a failed grasp (map cell (1.06, -0.10), seed 1, step 20): the
# object 7 cm ahead of the grasp point and 4.6 cm to the side, against a finger. The window
# test alone finds two actions that land; each sweeps a finger into the object first.
STALL = state(
    object_xy=(1.07194, -0.03954), q=(-0.39386, -0.72777, -0.89642, 0.39151, 0.75819, -1.53627)
)


def test_moves_that_sweep_into_the_object_do_not_count():
    blind, _ = path_chain(0)
    checked, tr = path_chain(8)
    assert blind.reach_steps(STALL) == 2
    assert checked.reach_steps(STALL) == 3
    # the transition agrees: no pair of actions gets there touching nothing
    assert not any(lands_clean(tr, STALL, (a, b)) for a in range(64) for b in range(64))
    assert checked.value(STALL) < blind.value(STALL)


def test_a_checked_count_is_a_path_the_transition_takes():
    blind, _ = path_chain(0)
    checked, tr = path_chain(10_000)  # every landing move tried: single actions exactly
    states = near_states(300, seed=12)
    seen = set()
    for s in states:
        n = checked.reach_steps(s)
        seen.add(n)
        assert n >= blind.reach_steps(s)
        singles = [a for a in range(64) if lands_clean(tr, s, (a,))]
        assert (n == 1) == (n > 0 and bool(singles)), s
        if n == 2:  # some pair the kernel tried gets there: the path exists
            assert any(lands_clean(tr, s, (a, b)) for a in range(64) for b in range(64)), s
    assert seen == {0, 1, 2, 3}


def test_without_paths_the_count_is_the_window_test_alone():
    blind, _ = path_chain(0)
    for s in near_states(80, seed=13):
        assert blind.reach_steps(s) == compiled_reach(s, exact=False)


def test_reach_paths_needs_the_movo_transition():
    with pytest.raises(ValueError, match="reach_paths needs the movo_wall transition"):
        MovoMarkovChain(MovoMarkovChain.Options(reach=True, reach_paths=4), context())


def test_the_offset_shifts_the_count_beyond_two_actions():
    plain = chain(True)
    o = MovoMarkovChain.Options(distance="window", cone=1.0, reach=True, reach_offset=2.0)
    shifted = MovoMarkovChain(o, context())
    for s in near_states(200, seed=14):
        n = plain.reach_steps(s)
        if n < 3:
            assert shifted.approach_steps(s) == plain.approach_steps(s) == n
        else:
            d = plain.approach_distance(s) / 0.037
            assert plain.approach_steps(s) == pytest.approx(max(3.0, d))
            assert shifted.approach_steps(s) == pytest.approx(max(3.0, d + 2.0))
