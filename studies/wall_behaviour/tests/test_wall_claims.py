"""The wall study's figures of a sweep: objects and variants from the resolved problems, start
cells, the behaviour map's fractions, the ablation table and claims.json, on fake sweep rows with
known wall and grasp steps at known cells."""

from __future__ import annotations

import csv
import json
from collections import Counter
from pathlib import Path

import pytest
import tomli_w
from wall_helpers import study_hook

from pyoppt.lab.plots import SweepResults, plot_sweep, wilson_interval
from pyoppt_wall_study import claims as mp
from pyoppt_wall_study import figures, plugin

PNG = b"\x89PNG\r\n\x1a\n"


def centre(row: int, col: int, dx: float = 0.0, dy: float = 0.0) -> list[float]:
    """A point of cell (row, col): x 0.70 + 0.08 row .., y -0.30 + 0.08 col .. (col 4 the edge)."""
    return [0.74 + 0.08 * row + dx, -0.26 + 0.08 * col + dy]


def problem(
    p: float | None = 0.8,
    heuristic: str = "movo_markov_chain",
    wall_actions: bool | None = None,
    leaf: str | None = None,
    execution_p: float | None = None,
) -> dict:
    """A resolved MOVO problem as pyoppt writes it: [model] values copied into the options that
    declare them, unset options absent."""
    model, tr = {}, {}
    if p is not None:
        model["grasp_probability"] = tr["grasp_probability"] = p
    if wall_actions is not None:
        model["wall_actions"] = tr["wall_actions"] = wall_actions
    heur = {"grasp_probability": p} if p is not None and heuristic == "movo_markov_chain" else {}
    ex = dict(tr)
    if execution_p is not None:
        ex["grasp_probability"] = execution_p
    solver = {"planning_time": 0.5, **({"leaf_estimate": leaf} if leaf else {})}
    return {
        "problem": {"name": "movo_2arm"},
        "solver": {"plugin": "abt", "options": solver},
        "model": model,
        "planning": {
            "transition": {"plugin": "movo_wall", "options": tr},
            "heuristic": {"plugin": heuristic, "options": heur},
        },
        "execution": {"transition": {"plugin": "movo_wall", "options": ex}},
    }


# combination -> (problem, [(cell point, wall_down_step, first_close_step, success, return,
# steps)])
TUBE = problem(0.8)
BALL = problem(0.5)
NOWALL = problem(0.8, wall_actions=False)
DISTANCE = problem(0.8, heuristic="movo_distance")
N_ = None
COMBOS = {
    "0000": (
        TUBE,
        [
            # cell (2, 0), far: wall only in the last; direct 3 of 4
            (centre(2, 0), N_, 0, True, 1800.0, 1),
            (centre(2, 0, 0.03, -0.03), N_, 2, True, 1700.0, 3),
            (centre(2, 0), 2, 1, True, 1500.0, 2),  # CLOSE, then the wall: direct
            (centre(2, 0), 0, 3, False, -300.0, 40),  # wall first
            # cell (1, 1), far: no attempt at all (not direct), then a direct one
            (centre(1, 1), N_, N_, False, -500.0, 40),
            (centre(1, 1), N_, 4, True, 1600.0, 5),
            # cell (2, 4), edge: walls at 0, 1, 2 (early), 3 (not early), none
            (centre(2, 4), 0, 2, True, 1600.0, 3),
            (centre(2, 4, 0.0, 0.055), 1, 3, True, 1500.0, 4),  # y 0.115, off the grid: edge column
            (centre(2, 4), 2, N_, False, -800.0, 40),
            (centre(2, 4), 3, 6, True, 1300.0, 7),
            (centre(2, 4), N_, 0, True, 1900.0, 1),
            # cell (3, 2), centre column: wall at 0; after a CLOSE at 3; at 2 without CLOSE; none
            (centre(3, 2), 0, 1, True, 1700.0, 2),
            (centre(3, 2), 3, 1, True, 1400.0, 4),
            (centre(3, 2), 2, N_, False, -700.0, 40),
            (centre(3, 2), N_, 0, False, -400.0, 1),
        ],
    ),
    "0001": (
        BALL,
        [
            (centre(2, 1), 0, 2, True, 1500.0, 3),
            (centre(2, 1), 1, N_, False, -600.0, 40),
            (centre(2, 1), N_, 0, True, 1800.0, 1),
            (centre(2, 4), 0, 1, True, 1700.0, 2),
            (centre(2, 4), 0, 2, False, -300.0, 40),
        ],
    ),
    "0002": (
        NOWALL,
        [
            (centre(2, 4), N_, 0, True, 1900.0, 1),
            (centre(2, 4), N_, 0, False, -250.0, 1),
            (centre(2, 4), N_, 1, False, -300.0, 2),
            (centre(2, 4), N_, 0, False, -250.0, 1),
            (centre(2, 3), N_, 0, False, -250.0, 1),
            (centre(2, 3), N_, 2, False, -350.0, 3),
        ],
    ),
    "0003": (
        DISTANCE,
        [
            (centre(2, 4), N_, 3, True, 1500.0, 4),
            (centre(2, 4), N_, 5, False, -450.0, 6),
            (centre(2, 4), N_, 1, False, -300.0, 2),
        ],
    ),
}
EXTENDS = {
    "0000": "movo_2arm.toml",
    "0001": "movo_2arm_ball.toml",
    "0002": "movo_2arm_nowall.toml",
    "0003": "movo_2arm_distance.toml",
}


def make_movo_sweep(root: Path) -> Path:
    """The fake sweep: grid ``extends`` over the four problem files, one seed."""
    root.mkdir(parents=True)
    (root / "sweep.json").write_text(
        json.dumps(
            {
                "file": "/x/movo_2arm.toml",
                "grid": [["extends", list(EXTENDS.values())]],
                "seeds": 1,
                "base_seed": 1,
                "sets": [],
            }
        )
    )
    fields = [
        "combination",
        "seed",
        "status",
        "extends",
        "run",
        "episode",
        "discounted_return",
        "return",
        "steps",
        "success",
        "terminated",
        "wall_down_step",
        "first_close_step",
        "grasped",
        "out_of_bounds",
        "collisions",
        "object_start_xy",
    ]
    rows = []
    for cid, (prob, eps) in COMBOS.items():
        folder = root / "runs" / cid
        folder.mkdir(parents=True)
        (folder / "problem.toml").write_text(tomli_w.dumps(prob))
        for i, (xy, wall, close, succ, ret, steps) in enumerate(eps):
            rows.append(
                {
                    "combination": cid,
                    "seed": 1,
                    "status": "done",
                    "extends": EXTENDS[cid],
                    "run": "movo_2arm-s1",
                    "episode": i,
                    "discounted_return": ret,
                    "return": ret,
                    "steps": steps,
                    "success": succ,
                    "terminated": True,
                    "wall_down_step": "" if wall is None else wall,
                    "first_close_step": "" if close is None else close,
                    "grasped": succ,
                    "out_of_bounds": False,
                    "collisions": 0,
                    "object_start_xy": json.dumps(xy),
                }
            )
    with open(root / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    return root


@pytest.fixture
def sweep_dir(tmp_path):
    return make_movo_sweep(tmp_path / "sweep")


def test_objects_and_variants_from_the_resolved_problem():
    assert mp.problem_facts(TUBE)[0] == 0.8
    assert mp.problem_facts(TUBE)[1].is_default
    assert mp.problem_facts(BALL)[0] == 0.5
    p, v = mp.problem_facts(NOWALL)
    assert (p, v.wall_actions, v.is_default, v.label) == (
        0.8,
        False,
        False,
        "markov_chain, no wall actions",
    )
    assert mp.problem_facts(DISTANCE)[1].label == "distance, wall actions"
    # Unset options take the transition's defaults (p = 0.8, wall actions on).
    assert mp.problem_facts(problem(None))[0] == 0.8
    assert mp.problem_facts(problem(None))[1].wall_actions
    # The object is the real one: the execution transition's p.
    assert mp.problem_facts(problem(0.8, execution_p=0.5))[0] == 0.5
    assert mp.problem_facts(problem(0.8, leaf="zero"))[1].heuristic == "zero leaf estimate"
    other = {"planning": {"transition": {"plugin": "tag_transition"}}}
    assert mp.problem_facts(other) is None and mp.problem_facts(None) is None


def test_episodes_and_cells(sweep_dir):
    episodes, skipped = mp.movo_episodes(SweepResults.load(sweep_dir))
    assert skipped == 0 and len(episodes) == 29
    first = episodes[0]
    assert (first.p, first.cell, first.wall_down_step, first.first_close_step) == (
        0.8,
        (2, 0),
        None,
        0,
    )
    assert episodes[1].cell == (2, 0)  # x 0.93, y -0.29 is still row 2, column 0
    assert episodes[7].cell == (2, 4)  # y 0.115 is beyond the grid: clamped to the edge column


def _cells(sweep_dir):
    return mp.cell_numbers(mp.movo_episodes(SweepResults.load(sweep_dir))[0])


def _cell(cells, p, variant, row, col):
    (c,) = [
        c
        for c in cells
        if (c["object_p"], c["variant"], c["row"], c["col"]) == (p, variant, row, col)
    ]
    return c


DEF = "markov_chain, wall actions"


def test_behaviour_map_fractions_per_cell(sweep_dir):
    cells = _cells(sweep_dir)
    for p, row, col, k, n in (
        (0.8, 2, 0, 1, 4),
        (0.8, 1, 1, 0, 2),
        (0.8, 2, 4, 4, 5),
        (0.8, 3, 2, 2, 4),
        (0.5, 2, 1, 2, 3),
        (0.5, 2, 4, 2, 2),
    ):
        c = _cell(cells, p, DEF, row, col)
        assert (c["n"], c["wall_before_grasp"], c["wall_rate"]) == (n, k, k / n)
        assert (c["wall_ci_low"], c["wall_ci_high"]) == pytest.approx(wilson_interval(k, n))
    c = _cell(cells, 0.8, DEF, 2, 4)
    assert (c["successes"], c["any_wall"], c["mean_return"]) == (4, 4, 1100.0)
    assert len([c for c in cells if c["default"]]) == 6
    # Sorted: p = 0.8 first, the default variant first, then cells in order.
    assert [(c["object_p"], c["row"], c["col"]) for c in cells[:4]] == [
        (0.8, 1, 1),
        (0.8, 2, 0),
        (0.8, 2, 4),
        (0.8, 3, 2),
    ]


def test_ablation_table(sweep_dir):
    cells = _cells(sweep_dir)
    assert mp.ablation_keys(cells) == [(0.8, 2, 4)]
    for variant, k, n in (
        (DEF, 4, 5),
        ("markov_chain, no wall actions", 1, 4),
        ("distance, wall actions", 1, 3),
    ):
        c = _cell(cells, 0.8, variant, 2, 4)
        assert (c["n"], c["successes"], c["success_rate"]) == (n, k, k / n)
        assert (c["success_ci_low"], c["success_ci_high"]) == pytest.approx(wilson_interval(k, n))
    nowall = _cell(cells, 0.8, "markov_chain, no wall actions", 2, 4)
    assert nowall["mean_return"] == pytest.approx((1900 - 250 - 300 - 250) / 4)
    assert _cell(cells, 0.8, "markov_chain, no wall actions", 2, 3)["n"] == 2


def _result(claims, number, **match):
    (claim,) = [c for c in claims["claims"] if c["claim"] == number]
    got = [r for r in claim["results"] if all(r.get(k) == v for k, v in match.items())]
    assert len(got) == 1, (number, match, claim["results"])
    return got[0]


def _check(r, count, n):
    assert (r["n"], r["count"]) == (n, count)
    if n:
        assert r["rate"] == count / n
        assert (r["ci_low"], r["ci_high"]) == pytest.approx(wilson_interval(count, n))
    else:
        assert r["rate"] is None and r["ci_low"] is None


def test_claims(sweep_dir, tmp_path):
    report = plot_sweep(sweep_dir, tmp_path / "fig", hook=_movo_hook())
    assert report.errors == []
    claims = json.loads((tmp_path / "fig" / "claims.json").read_text())
    assert [c["claim"] for c in claims["claims"]] == [1, 2, 3, 4, 5]
    # 1: far columns 0, 1. p = 0.8: 3 direct of 4 in (2, 0), 1 of 2 in (1, 1); p = 0.5: (2, 1)
    # holds a wall-first, a wall without a CLOSE, and one direct grasp.
    _check(_result(claims, 1, object_p=0.8, measure="direct_grasp"), 4, 6)
    _check(_result(claims, 1, object_p=0.5, measure="direct_grasp"), 1, 3)
    # 2: edge column, first WALL-DOWN at step 0, 1 or 2.
    _check(_result(claims, 2, object_p=0.8, measure="early_wall"), 3, 5)
    _check(_result(claims, 2, object_p=0.5, measure="early_wall"), 2, 2)
    # 3: centre column, (3, 2): walls at 0, 3 (after a CLOSE at 1), 2 (no CLOSE), none.
    _check(_result(claims, 3, object_p=0.8, measure="late_wall"), 2, 4)
    _check(_result(claims, 3, object_p=0.8, measure="wall_after_grasp_attempt"), 1, 4)
    _check(_result(claims, 3, object_p=0.5, measure="late_wall"), 0, 0)
    # these records predate the wall-context fields: their two late walls are left out, not
    # counted as "no"; the two episodes without a late wall are a "no" all the same
    _check(_result(claims, 3, object_p=0.8, measure="late_wall_nearer_edge"), 0, 2)
    _check(_result(claims, 3, object_p=0.8, measure="wall_after_push_near_edge"), 0, 0)
    # 4: per column, default variant.
    for p, col, before, anyw, n in (
        (0.8, 0, 1, 2, 4),
        (0.8, 1, 0, 0, 2),
        (0.8, 2, 2, 3, 4),
        (0.8, 3, 0, 0, 0),
        (0.8, 4, 4, 4, 5),
        (0.5, 0, 0, 0, 0),
        (0.5, 1, 2, 2, 3),
        (0.5, 4, 2, 2, 2),
    ):
        _check(_result(claims, 4, object_p=p, column=col, measure="wall_before_grasp"), before, n)
        _check(_result(claims, 4, object_p=p, column=col, measure="any_wall"), anyw, n)
    # 5: columns 3 and 4, every variant.
    _check(_result(claims, 5, object_p=0.8, variant=DEF), 4, 5)
    _check(_result(claims, 5, object_p=0.8, variant="markov_chain, no wall actions"), 1, 6)
    _check(_result(claims, 5, object_p=0.8, variant="distance, wall actions"), 1, 3)
    _check(_result(claims, 5, object_p=0.5, variant=DEF), 1, 2)
    assert _result(claims, 5, object_p=0.8, variant=DEF)["default"] is True
    assert "first WALL-DOWN" in claims["claims"][2]["measures"]["late_wall"]


def _movo_hook():
    return study_hook()


def test_figures_and_tables_are_written(sweep_dir, tmp_path):
    out = tmp_path / "fig"
    report = plot_sweep(sweep_dir, out, hook=_movo_hook())
    names = {p.name for p in report.files}
    assert {
        "movo_behaviour_map.png",
        "movo_success_map.png",
        "movo_steps_to_grasp.png",
        "movo_ablation.png",
        "wall_behaviour.csv",
        "wall_behaviour.md",
        "claims.json",
        "by_extends.png",
        "summary.csv",
    } <= names
    for name in names:
        if name.endswith(".png"):
            assert (out / name).read_bytes()[:8] == PNG
    with open(out / "wall_behaviour.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    edge = next(
        r
        for r in rows
        if r["object_p"] == "0.8" and r["default"] == "True" and (r["row"], r["col"]) == ("2", "4")
    )
    assert (edge["n"], edge["wall_before_grasp"], float(edge["wall_rate"])) == ("5", "4", 0.8)
    md = (out / "wall_behaviour.md").read_text()
    lo, hi = wilson_interval(4, 5)
    assert f"0.80 [{lo:.2f}, {hi:.2f}] 4/5" in md
    assert "| 0.8 | (2, 4) | markov_chain, no wall actions | 4 |" in md


def test_other_sweeps_get_no_movo_figures(tmp_path):
    root = make_movo_sweep(tmp_path / "s")
    for cid in COMBOS:
        (root / "runs" / cid / "problem.toml").write_text(
            tomli_w.dumps({"planning": {"transition": {"plugin": "tag_transition"}}})
        )
    res = SweepResults.load(root)
    assert plugin.pyoppt_sweep_figures(results=res, out_dir=tmp_path) is None
    assert not (tmp_path / "claims.json").exists()


def test_wall_at_the_first_close_is_read_from_the_records():
    # A WALL-DOWN taken back before the grasp counts for wall_before_grasp but not for
    # closed_wall_down, which reads the wall as it was when the hand first closed.
    ep = mp.Episode(
        p=0.8,
        variant=None,
        cell=(2, 2),
        wall_down_step=1,
        first_close_step=5,
        steps=6,
        success=True,
        discounted_return=1000.0,
        wall_at_first_close=False,
    )
    assert mp.MEASURES["wall_before_grasp"](ep)
    assert not mp.MEASURES["closed_wall_down"](ep) and mp.MEASURES["closed_wall_up"](ep)
    never = mp.Episode(
        p=0.8,
        variant=None,
        cell=(2, 2),
        wall_down_step=None,
        first_close_step=None,
        steps=40,
        success=False,
        discounted_return=-900.0,
    )
    assert not mp.MEASURES["closed_wall_down"](never) and not mp.MEASURES["closed_wall_up"](never)
    waited = mp.Episode(
        p=0.8,
        variant=None,
        cell=(2, 0),
        wall_down_step=3,
        first_close_step=9,
        steps=10,
        success=True,
        discounted_return=900.0,
        wall_at_first_close=True,
        wall_actions=5,
    )
    assert mp.MEASURES["wall_toggled"](waited) and not mp.MEASURES["wall_toggled"](ep)


def test_claim_3_reads_where_the_object_and_the_belief_were_and_the_answer_to_a_push(tmp_path):
    variant = mp.Variant(mp.DEFAULT_HEURISTIC, True)

    def ep(wall, close, obj=None, belief=None, push=None, answered=None):
        return mp.Episode(
            p=0.8,
            variant=variant,
            cell=(2, 2),
            wall_down_step=wall,
            first_close_step=close,
            steps=20,
            success=True,
            discounted_return=0.0,
            object_column_at_wall=obj,
            belief_column_at_wall=belief,
            push_column=push,
            wall_after_push=answered,
        )

    episodes = [
        ep(5, 3, obj=3, belief=3, push=3, answered=True),  # pushed by a CLOSE, then the wall
        ep(4, 9, obj=2, belief=3),  # believed nearer the edge
        ep(6, 9, obj=2, belief=2),  # a late wall with neither
        ep(0, 4, obj=2, belief=3),  # at step 0: not late
        ep(None, 2, push=3, answered=False),  # pushed, grasped with the wall up
        ep(None, 2, push=4, answered=None),  # the push ended the episode
        ep(None, 2, push=2, answered=False),  # pushed, but not near the edge
        ep(7, 9),  # a late wall in an older record: left out
        ep(None, 3),  # no wall in an older record: known to be no
    ]
    nearer = [mp.MEASURES["late_wall_nearer_edge"](e) for e in episodes]
    assert nearer == [True, True, False, False, False, False, False, None, False]
    answered = [mp.MEASURES["wall_after_push_near_edge"](e) for e in episodes]
    assert answered == [True, None, None, None, False, None, None, None, None]
    claims = mp.claim_numbers(episodes)
    _check(_result(claims, 3, object_p=0.8, measure="late_wall"), 4, 9)
    _check(_result(claims, 3, object_p=0.8, measure="late_wall_nearer_edge"), 2, 8)
    _check(_result(claims, 3, object_p=0.8, measure="wall_after_push_near_edge"), 1, 2)
    # the answer to a push by the column reached; the push that ended its episode is left out
    assert [(r["push_column"], r["count"], r["n"]) for r in claims["pushes"]] == [
        (2, 0, 1),
        (3, 1, 2),
    ]
    out = tmp_path / "fig"
    out.mkdir()
    assert figures.push_figure(claims["pushes"], out / "push.png").read_bytes()[:8] == PNG
    mp.write_tables(mp.cell_numbers(episodes), claims, out, 0)
    assert "| 0.8 | 3 | 1/2 |" in (out / "wall_behaviour.md").read_text()
    assert figures.push_figure([], out / "none.png") is None


def test_a_part_that_only_changes_the_wall_move_cost_is_a_variant_of_its_own(tmp_path):
    """The planner's wall-move cost is part of the variant; the cost most default-heuristic
    episodes planned with stays the default, so the claims do not pool the ablation in."""
    costly = problem(0.8)
    costly["planning"]["reward"] = {"plugin": "movo_reward", "options": {"wall_move": -10.0}}
    assert mp.problem_facts(costly)[1].wall_move == -10.0
    saved = dict(COMBOS)
    try:
        COMBOS.clear()
        COMBOS["0000"] = (costly, [(centre(2, 0), N_, 0, True, 1800.0, 1)] * 3)
        COMBOS["0001"] = (TUBE, [(centre(2, 0), 0, 2, True, 1500.0, 3)] * 2)
        episodes, _ = mp.movo_episodes(SweepResults.load(make_movo_sweep(tmp_path / "s")))
    finally:
        COMBOS.clear()
        COMBOS.update(saved)
    default = [e for e in episodes if e.variant.is_default]
    assert len(default) == 3 and all(e.variant.wall_move == -10.0 for e in default)
    (other,) = {e.variant for e in episodes if not e.variant.is_default}
    assert other.label == "markov_chain, wall actions, wall_move 0"


def test_a_part_that_only_searches_longer_is_a_variant_of_its_own(tmp_path):
    """The planning time is part of the variant too (the wall_cost study's search_2s part):
    its label says what differs from the main configuration, and only that."""

    def planned(wall_move: float, seconds: float) -> dict:
        prob = problem(0.8)
        prob["planning"]["reward"] = {"plugin": "movo_reward", "options": {"wall_move": wall_move}}
        prob.setdefault("solver", {}).setdefault("options", {})["planning_time"] = seconds
        return prob

    assert mp.problem_facts(planned(-10.0, 2.0))[1].planning_time == 2.0
    saved = dict(COMBOS)
    try:
        COMBOS.clear()
        COMBOS["0000"] = (planned(-50.0, 0.5), [(centre(2, 0), N_, 0, True, 1800.0, 1)] * 3)
        COMBOS["0001"] = (planned(-10.0, 2.0), [(centre(2, 0), 0, 2, True, 1500.0, 3)] * 2)
        COMBOS["0002"] = (planned(-50.0, 2.0), [(centre(2, 0), 0, 2, True, 1500.0, 3)])
        episodes, _ = mp.movo_episodes(SweepResults.load(make_movo_sweep(tmp_path / "s")))
    finally:
        COMBOS.clear()
        COMBOS.update(saved)
    labels = Counter(e.variant.label for e in episodes)
    assert labels == {
        "markov_chain, wall actions": 3,
        "markov_chain, wall actions, wall_move -10, 2 s per step": 2,
        "markov_chain, wall actions, 2 s per step": 1,
    }
    assert all(
        e.variant.is_default == (e.variant.label == "markov_chain, wall actions") for e in episodes
    )


def test_a_part_at_another_episode_budget_is_a_variant_of_its_own(tmp_path):
    """The fixed-budget sweep's far_3100 part searches 3,100 episodes a step against the other
    parts' 6,300: its episodes are not pooled with theirs, and its label says so."""

    def planned(**solver) -> dict:
        prob = problem(0.8)
        prob.setdefault("solver", {})["options"] = solver
        return prob

    # an episode budget overrides the CPU one, as in ABT
    assert mp.problem_facts(planned(planning_time=1.0, episodes=6300))[1].planning_time is None
    saved = dict(COMBOS)
    try:
        COMBOS.clear()
        COMBOS["0000"] = (planned(episodes=6300), [(centre(2, 0), N_, 0, True, 1800.0, 1)] * 3)
        COMBOS["0001"] = (planned(episodes=3100), [(centre(2, 0), 0, 2, True, 1500.0, 3)] * 2)
        COMBOS["0002"] = (planned(planning_time=0.5), [(centre(2, 0), 0, 2, True, 1500.0, 3)])
        episodes, _ = mp.movo_episodes(SweepResults.load(make_movo_sweep(tmp_path / "s")))
    finally:
        COMBOS.clear()
        COMBOS.update(saved)
    assert Counter(e.variant.label for e in episodes) == {
        "markov_chain, wall actions": 3,
        "markov_chain, wall actions, 3,100 search episodes per step": 2,
        "markov_chain, wall actions, 0.5 s per step": 1,
    }
