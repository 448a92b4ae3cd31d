"""The MOVO Markov-chain heuristic: absorption against hand-computed cells, tables, the CLI.

The hand-computed cells below use the seed report's text, each of the three pushes equally
likely (``split=mc.THIRDS``), whose fractions are exact. Notation there: q = (1 - p) / 3 is the
probability of each of the three pushes of a failed wall-up attempt, qs = (1 - p_support) / 3 the
same along the lowered wall. The default split (1/4, 1/2, 1/4) has its own hand cells and is held
to the seed's published tables. Cells are (row, col), rows along x from the robot, col 4 the edge
column; "towards the edge" is col + 1.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from pyoppt_movo import commands
from pyoppt_movo import markov_chain as mc

PS = [0.05, 0.2, 0.5, 0.8, 0.95, 1.0]


# wall up ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("p", PS)
def test_wall_up_edge_column(p):
    # Edge column: success w.p. p; every push goes to col 5, off the grid: FAIL. One step.
    res = mc.chain(p, False)
    np.testing.assert_allclose(res.p_success[:, 4], p)
    np.testing.assert_allclose(res.p_fail[:, 4], 1 - p)
    np.testing.assert_allclose(res.t[:, 4], 1.0)


@pytest.mark.parametrize("p", PS)
def test_wall_up_one_column_in(p):
    res = mc.chain(p, False, split=mc.THIRDS)
    q = (1 - p) / 3
    # Middle rows 1..3 of col 3: all three pushes land in col 4 (rows r-1, r, r+1 exist), each
    # worth P_S = p, t = 1:  P_S = p + 3q * p = p + (1-p) p,  t = 1 + 3q * 1 = 2 - p.
    for r in (1, 2, 3):
        assert res.p_success[r, 3] == pytest.approx(p + (1 - p) * p)
        assert res.p_fail[r, 3] == pytest.approx((1 - p) ** 2)
        assert res.t[r, 3] == pytest.approx(2 - p)
    # Corner rows 0 and 4 of col 3: one of the three pushes (row -1 or row 5) leaves the grid, so
    # only 2 of 3 targets stay:  P_S = p + 2q p,  t = 1 + 2q.
    for r in (0, 4):
        assert res.p_success[r, 3] == pytest.approx(p + 2 * q * p)
        assert res.t[r, 3] == pytest.approx(1 + 2 * q)


@pytest.mark.parametrize("p", PS)
def test_wall_up_two_columns_in_middle_and_corner(p):
    res = mc.chain(p, False, split=mc.THIRDS)
    q = (1 - p) / 3
    s3_mid, t3_mid = p + (1 - p) * p, 2 - p  # col 3, rows 1..3 (above)
    s3_cor, t3_cor = p + 2 * q * p, 1 + 2 * q  # col 3, rows 0 and 4
    # (2, 2): pushes to (1, 3), (2, 3), (3, 3), all middle rows of col 3:
    #   P_S = p + (1-p)(p + (1-p)p) = 1 - (1-p)^3,  t = 1 + (1-p)(2-p).
    assert res.p_success[2, 2] == pytest.approx(1 - (1 - p) ** 3)
    assert res.t[2, 2] == pytest.approx(1 + (1 - p) * (2 - p))
    # Corner (0, 2): pushes to (-1, 3) = FAIL, (0, 3) a corner of col 3, (1, 3) a middle one:
    #   P_S = p + q (S(0,3) + S(1,3)),  t = 1 + q (t(0,3) + t(1,3)).
    assert res.p_success[0, 2] == pytest.approx(p + q * (s3_cor + s3_mid))
    assert res.t[0, 2] == pytest.approx(1 + q * (t3_cor + t3_mid))
    # The grid is symmetric under row -> 4 - row.
    np.testing.assert_allclose(res.p_success, res.p_success[::-1])
    np.testing.assert_allclose(res.t, res.t[::-1])


def test_wall_up_far_corner_numbers():
    # p = 0.5 (q = 1/6), corner (0, 2), exactly: S(0,3) = 1/2 + (1/3)(1/2) = 2/3, S(1,3) = 3/4,
    # S(0,2) = 1/2 + (1/6)(2/3 + 3/4) = 1/2 + 17/72 = 53/72; t(0,3) = 4/3, t(1,3) = 3/2,
    # t(0,2) = 1 + (1/6)(4/3 + 3/2) = 1 + 17/36 = 53/36.
    res = mc.chain(0.5, False, split=mc.THIRDS)
    assert res.p_success[0, 3] == pytest.approx(2 / 3)
    assert res.p_success[0, 2] == pytest.approx(53 / 72)
    assert res.t[0, 2] == pytest.approx(53 / 36)


# wall down -------------------------------------------------------------------------------------
def _wall_column(ps):
    """Hand solution of the wall column (col 4, wall down) for success probability ``ps``.

    Along the wall each attempt succeeds w.p. ps, else moves to row r-1, r, r+1 w.p. qs each
    (rows -1 and 5 are FAIL). By symmetry T0 = T4 = a, T1 = T3 = b, T2 = c for the expected
    steps:  a = 1 + qs(a + b),  b = 1 + qs(a + b + c),  c = 1 + qs(2b + c).
    From the first and third: a = (1 + qs b)/(1 - qs), c = (1 + 2 qs b)/(1 - qs); into the second:
    b [(1 - qs)^2 - 3 qs^2] = 1 + qs,  so b = (1 + qs) / ((1 - qs)^2 - 3 qs^2).
    Every visit ends in SUCCESS w.p. ps, so P_S = ps * t cell by cell.
    """
    qs = (1 - ps) / 3
    b = (1 + qs) / ((1 - qs) ** 2 - 3 * qs**2)
    a = (1 + qs * b) / (1 - qs)
    c = (1 + 2 * qs * b) / (1 - qs)
    t = np.array([a, b, c, b, a])
    return ps * t, t


@pytest.mark.parametrize("p", PS)
def test_wall_down_edge_column(p):
    # The wall column does not depend on p, only on p_support = 0.95 (qs = 1/60). Exactly:
    # b = (61/60) / ((59/60)^2 - 3/3600) = 3660/3478, so P_S(1,4) = 0.95 * 3660/3478 = 3477/3478;
    # c = (1 + b/30)(60/59) gives P_S(2,4) = 102600/102601; a = (1 + b/60)(60/59) gives the corner
    # P_S(0,4) = 201723/205202 ~ 0.983: the corner loses mass, as one of its three moves along the
    # wall leaves the grid.
    res = mc.chain(p, True, split=mc.THIRDS)
    np.testing.assert_allclose(
        res.p_success[:, 4],
        [201723 / 205202, 3477 / 3478, 102600 / 102601, 3477 / 3478, 201723 / 205202],
        rtol=1e-12,
    )
    s, t = _wall_column(0.95)
    np.testing.assert_allclose(res.p_success[:, 4], s, rtol=1e-12)
    np.testing.assert_allclose(res.t[:, 4], t, rtol=1e-12)
    np.testing.assert_allclose(
        res.t[:, 4],
        [
            (60 + 1830 / 1739) / 59,
            1830 / 1739,
            (60 + 2 * 1830 / 1739) / 59,
            1830 / 1739,
            (60 + 1830 / 1739) / 59,
        ],
        rtol=1e-12,
    )


@pytest.mark.parametrize("ps", [0.0, 0.3, 0.7, 1.0])
def test_wall_down_edge_column_other_support(ps):
    res = mc.chain(0.8, True, p_support=ps, split=mc.THIRDS)
    s, t = _wall_column(ps)
    np.testing.assert_allclose(res.p_success[:, 4], s, rtol=1e-12)
    np.testing.assert_allclose(res.t[:, 4], t, rtol=1e-12)


@pytest.mark.parametrize("p", PS)
def test_wall_down_one_column_in(p):
    # Col 3 is an ordinary cell: success w.p. p, else pushed into the wall column, each of the
    # three targets w.p. q:  P_S(r,3) = p + q * sum of S(r',4) over the targets on the grid.
    res = mc.chain(p, True, split=mc.THIRDS)
    q = (1 - p) / 3
    s, t = _wall_column(0.95)
    assert res.p_success[2, 3] == pytest.approx(p + q * (s[1] + s[2] + s[3]))
    assert res.t[2, 3] == pytest.approx(1 + q * (t[1] + t[2] + t[3]))
    assert res.p_success[0, 3] == pytest.approx(p + q * (s[0] + s[1]))  # (-1, 4) is FAIL
    assert res.t[0, 3] == pytest.approx(1 + q * (t[0] + t[1]))


# the default split (1/4, 1/2, 1/4) and the seed's tables ---------------------------------------
@pytest.mark.parametrize("split", [mc.PUSH_SPLIT, (0.1, 0.2, 0.7), (0.0, 1.0, 0.0)])
@pytest.mark.parametrize("p", [0.2, 0.5, 0.8])
def test_split_hand_cells(p, split):
    # split (a, b, c) sends a failed attempt to row r-1, r, r+1 of the next column.
    a, b, c = split
    res = mc.chain(p, False, split=split)
    assert res.split == split
    # Middle rows of col 3: every push lands in col 4 (P_S = p, t = 1), whatever the split.
    for r in (1, 2, 3):
        assert res.p_success[r, 3] == pytest.approx(p + (1 - p) * p)
        assert res.t[r, 3] == pytest.approx(2 - p)
    # Row 0 of col 3 loses the share a (row -1 is FAIL), row 4 the share c (row 5).
    assert res.p_success[0, 3] == pytest.approx(p + (1 - p) * (b + c) * p)
    assert res.t[0, 3] == pytest.approx(1 + (1 - p) * (b + c))
    assert res.p_success[4, 3] == pytest.approx(p + (1 - p) * (a + b) * p)
    # Along the lowered wall every visit still ends in SUCCESS w.p. p_support: P_S = 0.95 t.
    down = mc.chain(p, True, split=split)
    np.testing.assert_allclose(down.p_success[:, 4], 0.95 * down.t[:, 4], rtol=1e-12)
    # Row 2 of the wall column, straight-only (b = 1): it stays until it succeeds.
    if split == (0.0, 1.0, 0.0):
        assert down.p_success[2, 4] == pytest.approx(1.0) and down.t[2, 4] == pytest.approx(
            1 / 0.95
        )
    np.testing.assert_allclose(down.p_success + down.p_fail, 1.0, atol=1e-12)


def test_the_default_split_is_the_one_the_seed_tables_need():
    assert mc.PUSH_SPLIT == (0.25, 0.5, 0.25)
    assert mc.chain(0.8, False) is mc.chain(0.8, False, split=[0.25, 0.5, 0.25])
    assert mc.value_table(0.5, True) is mc.value_table(0.5, True, split=(0.25, 0.5, 0.25))


# The seed report's tables, as printed there (5.1.3, "Induced heuristic mapping"): rows across the
# table, last column at the edge, the layout of value_table.
SEED_TABLE_1 = [  # wall up, p = 0.8
    [1705.19, 1703.97, 1697.17, 1658.25, 1422.50],
    [1806.82, 1804.81, 1794.00, 1735.98, 1422.50],
    [1812.10, 1809.82, 1797.86, 1735.98, 1422.50],
    [1806.82, 1804.81, 1794.00, 1735.98, 1422.50],
    [1705.19, 1703.97, 1697.17, 1658.25, 1422.50],
]
SEED_TABLE_2 = [  # wall down, p = 0.8
    [1705.52, 1705.77, 1707.42, 1719.14, 1822.59],
    [1807.36, 1807.71, 1809.56, 1819.22, 1849.65],
    [1812.71, 1813.05, 1814.61, 1820.57, 1849.99],
    [1807.36, 1807.71, 1809.56, 1819.22, 1849.65],
    [1705.52, 1705.77, 1707.42, 1719.14, 1822.59],
]
SEED_TABLE_3 = [  # wall up, p = 0.5
    [1375.56, 1347.52, 1284.85, 1139.81, 781.25],
    [1612.62, 1567.42, 1469.65, 1256.05, 781.25],
    [1642.53, 1591.67, 1483.69, 1256.05, 781.25],
    [1612.62, 1567.42, 1469.65, 1256.05, 781.25],
    [1375.56, 1347.52, 1284.85, 1139.81, 781.25],
]
SEED_TABLE_4 = [  # wall down, p = 0.5
    [1407.11, 1417.63, 1445.25, 1526.19, 1822.59],
    [1664.34, 1678.57, 1709.19, 1773.46, 1849.65],
    [1700.89, 1714.80, 1739.93, 1776.80, 1849.99],
    [1664.34, 1678.57, 1709.19, 1773.46, 1849.65],
    [1407.11, 1417.63, 1445.25, 1526.19, 1822.59],
]


@pytest.mark.parametrize("p,seed", [(0.8, SEED_TABLE_1), (0.5, SEED_TABLE_3)])
def test_the_split_reproduces_the_seeds_wall_up_tables_cell_by_cell(p, seed):
    ours = mc.value_table(p, False, split=(0.25, 0.5, 0.25))
    np.testing.assert_allclose(ours, seed, rtol=0, atol=0.005)  # printed to 0.01
    # The seed's text, 1/3 each, misses them by 31 (p = 0.8) and 65 (p = 0.5).
    thirds = mc.value_table(p, False, split=mc.THIRDS)
    assert np.abs(thirds - np.array(seed)).max() > 30


@pytest.mark.parametrize("p,seed", [(0.8, SEED_TABLE_2), (0.5, SEED_TABLE_4)])
def test_the_seeds_wall_down_tables_need_one_attempt_by_the_wall(p, seed):
    seed = np.array(seed)
    ours = mc.value_table(p, True)
    # No chain with p_support = 0.95 reaches the seed's 1849.99: along the wall P_S = 0.95 t and
    # P_S <= 1, so V = 0.95^t (2250 * 0.95 t - 250) - 50 t, rising in t, is at most its value at
    # t = 1/0.95, P_S = 1: 1842.25.
    bound = 0.95 ** (1 / 0.95) * 2000 - 50 / 0.95
    assert bound == pytest.approx(1842.246, abs=1e-3)
    assert ours.max() < bound < seed.max() == 1849.99
    assert np.abs(ours - seed).max() == pytest.approx(7.75, abs=0.01)  # the edge column's (2, 4)
    # With our P_S at (2, 4), the t that gives 1849.99 is 1.0000: one attempt, where the wall
    # column needs 1/0.95 = 1.0526 on average. The wall-up chain's t is exactly that (its edge
    # column takes one attempt), and with it every cell of Tables 2 and 4 is reproduced.
    res = mc.chain(p, True)
    ts = np.linspace(0.99, 1.06, 70001)
    v = 0.95**ts * (2000 * res.p_success[2, 4] - 250 * res.p_fail[2, 4]) - 50 * ts
    assert ts[np.argmin(np.abs(v - 1849.99))] == pytest.approx(1.0, abs=2e-4)
    assert res.t[2, 4] == pytest.approx(1.0526, abs=1e-4)
    seed_reading = mc.value_table(p, True, steps_from_wall_up=True)
    np.testing.assert_allclose(seed_reading, seed, rtol=0, atol=0.005)
    np.testing.assert_allclose(mc.chain(p, False).t[:, 4], 1.0)


@pytest.mark.parametrize(
    "bad",
    [(0.5, 0.5, 0.5), (0.5, 0.5), (0.25, 0.25, 0.25, 0.25), (-0.25, 0.75, 0.5), "abc", None],
)
def test_a_bad_split_is_rejected_with_what_it_must_be(bad):
    with pytest.raises(ValueError, match="three non-negative numbers summing to 1"):
        mc.chain(0.8, False, split=bad)
    with pytest.raises(ValueError, match="three non-negative numbers summing to 1"):
        mc.check_split(bad)
    with pytest.raises(ValueError, match="summing to 1"):
        mc.check_split((float("nan"), 0.5, 0.5))


def test_a_split_within_1e6_of_one_is_rescaled():
    split = mc.check_split([0.3333333, 0.3333333, 0.3333333])
    assert sum(split) == pytest.approx(1.0, abs=1e-15) and split[0] == split[1] == split[2]
    with pytest.raises(ValueError, match="summing to 1"):
        mc.check_split(["0.25", 0.5, 0.25])  # numbers, not strings (as problem files are read)
    with pytest.raises(ValueError, match="summing to 1"):
        mc.check_split([0.333, 0.333, 0.333])
    with pytest.raises(ValueError, match="summing to 1"):
        mc.check_split([True, False, False])


# every table -----------------------------------------------------------------------------------
@pytest.mark.parametrize("wall", [False, True])
@pytest.mark.parametrize("p", [0.0, *PS])
def test_probabilities_sum_to_one_and_at_least_one_step(p, wall):
    res = mc.chain(p, wall)
    assert res.p_success.shape == res.p_fail.shape == res.t.shape == (5, 5)
    np.testing.assert_allclose(res.p_success + res.p_fail, 1.0, atol=1e-12)
    assert (res.p_success >= -1e-12).all() and (res.p_fail >= -1e-12).all()
    assert (res.t >= 1 - 1e-12).all()


@pytest.mark.parametrize("p", [0.05, 0.2, 0.5, 0.8, 0.95])
def test_wall_up_farther_from_the_edge_is_better(p):
    v = mc.value_table(p, False)
    assert (np.diff(v, axis=1) < 0).all()  # strictly worse with every column towards the edge
    assert (v[1:4] >= v[[0, 4]].max(axis=0) - 1e-9).all()  # corner rows lose mass off the grid


@pytest.mark.parametrize("p", [0.5, 0.8])
def test_wall_down_beats_wall_up_near_the_edge(p):
    up, down = mc.value_table(p, False), mc.value_table(p, True)
    assert (down[:, 4] > up[:, 4]).all()
    assert (down[:, 3] > up[:, 3]).all()


@pytest.mark.parametrize("p", [0.5, 0.8])
@pytest.mark.parametrize("wall", [False, True])
def test_value_table_formula(p, wall):
    res = mc.chain(p, wall)
    v = mc.value_table(p, wall)
    expect = 0.95**res.t * (2000 * res.p_success - 250 * res.p_fail) - 50 * res.t
    np.testing.assert_allclose(v, expect)
    # Hand value at the edge, wall up: t = 1, so 0.95 (2000 p - 250 (1 - p)) - 50.
    if not wall:
        np.testing.assert_allclose(v[:, 4], 0.95 * (2000 * p - 250 * (1 - p)) - 50)
    other = mc.value_table(p, wall, gamma=0.9, r_success=100, r_fail=10, step_cost=1)
    np.testing.assert_allclose(other, 0.9**res.t * (100 * res.p_success - 10 * res.p_fail) - res.t)


def test_edge_wall_up_p08_value():
    # 0.95 * (1600 - 50) - 50 = 1422.5
    assert mc.value_table(0.8, False)[2, 4] == pytest.approx(1422.5)


def test_cached_and_read_only():
    assert mc.chain(0.8, True) is mc.chain(0.8, True)
    assert mc.value_table(0.8, True) is mc.value_table(0.8, True)
    with pytest.raises(ValueError):
        mc.chain(0.8, True).p_success[0, 0] = 1.0
    with pytest.raises(ValueError):
        mc.value_table(0.8, True)[0, 0] = 1.0


@pytest.mark.parametrize("bad", [-0.1, 1.5, float("nan")])
def test_bad_probability_is_rejected(bad):
    with pytest.raises(ValueError, match="probability"):
        mc.chain(bad, False)
    with pytest.raises(ValueError, match="probability"):
        mc.chain(0.5, True, p_support=bad)


# cells and the fast lookup ---------------------------------------------------------------------
def test_cell_of():
    assert mc.cell_of(0.70, -0.30) == (0, 0)
    assert mc.cell_of(0.75, -0.25) == (0, 0)
    assert mc.cell_of(0.90, -0.10) == (2, 2)  # the centre of the area
    assert mc.cell_of(1.09, 0.09) == (4, 4)
    assert mc.cell_of(0.90, 0.05) == (2, 4)  # the edge column is y 0.02..0.10
    assert mc.cell_of(0.90, 0.01) == (2, 3)
    assert mc.cell_of(0.90, 0.1025) == (2, 4)  # against the lowered wall: edge column
    assert mc.cell_of(0.60, 0.30) == (0, 4)  # clamped on both axes
    assert mc.cell_of(1.50, -0.90) == (4, 0)
    assert mc.cell_of(0.75, 0.0, area=(0.70, 0.80, -0.10, 0.10), n=2) == (1, 1)


def test_value_lookup_matches_tables():
    look = mc.value_lookup(0.8)
    assert look is mc.value_lookup(0.8)
    up, down = mc.value_table(0.8, False), mc.value_table(0.8, True)
    rng = np.random.default_rng(0)
    for x, y in rng.uniform([0.6, -0.4], [1.2, 0.2], size=(300, 2)):
        r, c = mc.cell_of(x, y)
        assert look(x, y, 0.0) == up[r, c]
        assert look(x, y, 1.0) == down[r, c]
        assert look(x, y, False) == up[r, c] and look(x, y, True) == down[r, c]
    assert isinstance(look(0.9, 0.0, 1.0), float)
    assert look(0.9, 0.1025, 1.0) == down[2, 4]


# the command line ------------------------------------------------------------------------------
@pytest.fixture
def movo_commands():
    """Make sure ``pyoppt movo`` exists once in the default manager; undo only what we did."""
    from pyoppt.contracts.registry import default_manager

    pm = default_manager().pm
    have = any(
        impl.function is commands.pyoppt_register_commands
        for impl in pm.hook.pyoppt_register_commands.get_hookimpls()
    )
    if not have:
        pm.register(commands)
    yield
    if not have:
        pm.unregister(commands)


@pytest.mark.parametrize("p,wall", [(0.8, "up"), (0.5, "down")])
def test_cli_json_is_the_value_table(movo_commands, capsys, p, wall):
    from pyoppt.cli import main

    assert main(["movo", "heuristic-table", "--p", str(p), "--wall", wall, "--format", "json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert isinstance(rows, list) and len(rows) == 5
    assert all(isinstance(r, list) and len(r) == 5 for r in rows)
    assert all(isinstance(v, float) for r in rows for v in r)
    np.testing.assert_allclose(rows, mc.value_table(p, wall == "down"), rtol=0, atol=0)


def test_cli_what_and_text(movo_commands, capsys):
    from pyoppt.cli import main

    assert (
        main(
            [
                "movo",
                "heuristic-table",
                "--p",
                "0.8",
                "--wall",
                "down",
                "--what",
                "steps",
                "--format",
                "json",
            ]
        )
        == 0
    )
    np.testing.assert_allclose(json.loads(capsys.readouterr().out), mc.chain(0.8, True).t)
    assert main(["movo", "heuristic-table", "--p", "0.8", "--wall", "up"]) == 0
    out = capsys.readouterr().out
    assert "p = 0.8" in out and "wall up" in out
    assert "rows across the table" in out and "last column at the edge" in out
    assert "1422.50" in out
    lines = out.splitlines()
    assert len(lines) == 3 + 2 + 5 and len({len(s) for s in lines[3:]}) == 1  # aligned


@pytest.mark.parametrize("bad", ["0", "1.5", "-1", "nan", "abc"])
def test_cli_rejects_bad_p(movo_commands, capsys, bad):
    from pyoppt.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["movo", "heuristic-table", "--p", bad, "--wall", "up"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "argument --p" in err and "(0, 1]" in err


@pytest.mark.parametrize("p,seed", [(0.8, SEED_TABLE_1), (0.5, SEED_TABLE_3)])
def test_cli_push_split_prints_the_seeds_wall_up_tables(movo_commands, capsys, p, seed):
    from pyoppt.cli import main

    argv = ["movo", "heuristic-table", "--p", str(p), "--wall", "up"]
    assert main(argv + ["--push-split", "0.25,0.5,0.25"]) == 0
    out = capsys.readouterr().out
    assert "push split 0.25/0.5/0.25" in out
    body = [line.split()[4:] for line in out.splitlines()[5:]]  # after "row r  x a..b"
    assert body == [[f"{v:.2f}" for v in row] for row in seed]  # every printed cell
    assert main(argv + ["--format", "json"]) == 0  # the default split is the same
    np.testing.assert_allclose(json.loads(capsys.readouterr().out), seed, atol=0.005)
    assert main(argv + ["--push-split", "1/3,1/3,1/3", "--format", "json"]) == 0
    np.testing.assert_allclose(
        json.loads(capsys.readouterr().out), mc.value_table(p, False, split=mc.THIRDS)
    )


def test_cli_steps_from_wall_up_prints_the_seeds_wall_down_table(movo_commands, capsys):
    from pyoppt.cli import main

    assert main(["movo", "heuristic-table", "--p", "0.8", "--wall", "down"]) == 0
    assert "1849.99" not in capsys.readouterr().out
    assert (
        main(["movo", "heuristic-table", "--p", "0.8", "--wall", "down", "--steps-from", "wall-up"])
        == 0
    )
    out = capsys.readouterr().out
    assert "t from the wall-up chain" in out
    body = [line.split()[4:] for line in out.splitlines()[5:]]
    assert body == [[f"{v:.2f}" for v in row] for row in SEED_TABLE_2]


@pytest.mark.parametrize(
    "bad,says",
    [
        ("0.5,0.5,0.5", "summing to 1"),
        ("0.5,0.5", "got 2 numbers"),
        ("-0.25,0.75,0.5", "non-negative"),
        ("nan,0.5,0.5", "summing to 1"),
        ("a,b,c", "three comma-separated numbers"),
        ("1/0,0,0", "three comma-separated numbers"),
    ],
)
def test_cli_rejects_a_bad_push_split(movo_commands, capsys, bad, says):
    from pyoppt.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["movo", "heuristic-table", "--p", "0.8", "--wall", "up", f"--push-split={bad}"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "argument --push-split" in err and says in err
