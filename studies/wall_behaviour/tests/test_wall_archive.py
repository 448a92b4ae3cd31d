"""The study's committed archives (studies/wall_behaviour/data/): each distinct problem file
once, one for every finished combination and in git; the records kept for playback agree with
the episode records; and the numbers the report quotes are the archive's."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess

import pytest
from wall_helpers import ROOT, STUDY

from pyoppt.lab.plots import SweepResults
from pyoppt.running.recording import read_jsonl
from pyoppt_wall_study import claims as wc
from pyoppt_wall_study.context import FIELDS, wall_context

DATA = STUDY / "data"
ARCHIVES = sorted(p.parent for p in DATA.glob("*/sweep.json"))


def _tracked() -> set[str] | None:
    if not (shutil.which("git") and (ROOT / ".git").exists()):
        return None
    listed = subprocess.run(
        ["git", "-C", str(ROOT), "ls-files", "studies/wall_behaviour/data"],
        capture_output=True,
        text=True,
    )
    return set(listed.stdout.splitlines()) if listed.returncode == 0 else None


def test_the_archives_are_there():
    assert [a.name for a in ARCHIVES] == [
        "ablations_cpu",
        "before_sweep",
        "cpu_budget",
        "far_1s",
        "far_2s",
        "fixed_budget",
        "fourth_sweep",
        "offset",
        "paths",
        "reach",
        "reach_cpu",
        "reuse_sweep",
        "sweep",
        "sweep_push",
        "sweep_push_cpu",
        "third_sweep",
        "wait_cost",
        "wall_cost",
    ]


@pytest.mark.parametrize("archive", ARCHIVES, ids=lambda a: a.name)
def test_each_finished_combination_names_its_problem_file_kept_once(archive):
    # `pyoppt plot` tells a combination's variant (object, heuristic, wall actions, planning
    # time) from its problem file: without them an archive draws no MOVO figure at all.
    about = json.loads((archive / "sweep.json").read_text())
    assert "started_in" not in about
    with open(archive / "results.csv", newline="") as f:
        done = {
            (r.get("part") or "", r["combination"])
            for r in csv.DictReader(f)
            if r["status"] == "done"
        }
    named = {(c.get("part") or "", c["id"]): c["problem"] for c in about["combinations"]}
    assert done and done <= set(named)
    assert all(named[k] and (archive / named[k]).is_file() for k in done)
    kept = sorted(p.relative_to(archive).as_posix() for p in (archive / "problems").iterdir())
    assert kept == sorted(set(named.values()) - {None})  # each file named, none left over
    texts = [(archive / k).read_text() for k in kept]
    assert len(set(texts)) == len(texts)  # each distinct text once
    assert not list(archive.glob("runs/**/problem.toml"))
    tracked = _tracked()
    if tracked is not None:  # on disk is not enough: a fresh clone has what git keeps
        rel = archive.relative_to(ROOT).as_posix()
        assert {f"{rel}/{k}" for k in kept} <= tracked
        assert f"{rel}/results.csv" in tracked and f"{rel}/sweep.json" in tracked


def test_the_kept_step_records_agree_with_their_episode_records():
    # The claim-3 fields of the fourth run's first 1,040 episodes were computed once from
    # their step records; the three episodes kept for playback still have theirs.
    fourth = DATA / "fourth_sweep"
    kept = sorted(fourth.glob("runs/*/*/steps.jsonl"))
    assert [p.parent.relative_to(fourth / "runs").as_posix() for p in kept] == [
        "key_cells/0000",
        "key_cells/0024",
        "middle_more/0006",
    ]
    for path in kept:
        steps = read_jsonl(path)
        (episode,) = {s["episode"] for s in steps}
        steps.sort(key=lambda s: s["step"])
        record = next(
            e for e in read_jsonl(path.parent / "episodes.jsonl") if e["episode"] == episode
        )
        beliefs = [
            s.get("belief_mean") or [sum(c) / len(c) for c in zip(*s["particles"])] for s in steps
        ]
        got = wall_context(
            [s["state"] for s in steps],
            [s["action_index"] for s in steps],
            [s["next_state"] for s in steps],
            beliefs,
        )
        assert got == {k: record[k] for k in FIELDS}, path
    # the push of the report's playback: middle_more/0006, episode 0, step 13 into column 3
    pushed = read_jsonl(fourth / "runs" / "middle_more" / "0006" / "episodes.jsonl")[0]
    assert (pushed["push_step"], pushed["push_column"], pushed["wall_after_push"]) == (13, 3, True)


def _result(claims: dict, claim: int, **match) -> dict:
    c = next(c for c in claims["claims"] if c["claim"] == claim)
    return next(r for r in c["results"] if all(r.get(k) == v for k, v in match.items()))


def _counter(claims: dict):
    """``counts(claim, **match)``: the (count, n) of the claim's result that matches."""

    def counts(claim: int, **match) -> tuple[int, int]:
        r = _result(claims, claim, **match)
        return r["count"], r["n"]

    return counts


#: Claim 5's planners, as the figures name their variants.
PLANNERS = ("markov_chain, wall actions", "markov_chain, no wall actions", "distance, wall actions")


def _edge_key_cell(episodes) -> list[tuple[int, int]]:
    """(successes, episodes) at the edge key cell with the tube, for each of claim 5's planners."""
    cells = {
        (c["variant"], c["row"], c["col"]): c
        for c in wc.cell_numbers(episodes)
        if c["object_p"] == 0.8
    }
    return [(cells[(v, 2, 4)]["successes"], cells[(v, 2, 4)]["n"]) for v in PLANNERS]


def test_the_report_s_numbers_are_the_fourth_run_s():
    episodes, skipped = wc.movo_episodes(SweepResults.load(DATA / "fourth_sweep"))
    assert len(episodes) == 1140 and skipped == 0
    claims = wc.claim_numbers(episodes)
    counts = _counter(claims)

    # the summary table of studies/wall_behaviour/report.md
    assert counts(1, object_p=0.8, measure="direct_grasp") == (82, 120)
    assert counts(1, object_p=0.8, measure="closed_wall_up") == (89, 120)
    assert counts(2, object_p=0.8, measure="early_wall") == (130, 130)
    assert counts(2, object_p=0.5, measure="early_wall") == (70, 70)
    assert counts(3, object_p=0.8, measure="late_wall") == (76, 170)
    assert counts(3, object_p=0.8, measure="late_wall_nearer_edge") == (23, 170)
    assert counts(3, object_p=0.8, measure="wall_after_push_near_edge") == (24, 25)
    for col, ball, tube in (
        (0, (67, 70), (22, 70)),
        (1, (50, 50), (11, 50)),
        (2, (70, 70), (59, 170)),
    ):
        assert counts(4, object_p=0.5, column=col, measure="wall_before_grasp") == ball
        assert counts(4, object_p=0.8, column=col, measure="wall_before_grasp") == tube
    pushes = {(r["object_p"], r["push_column"]): (r["count"], r["n"]) for r in claims["pushes"]}
    assert pushes[(0.8, 3)] == (24, 25) and pushes[(0.8, 2)] == (2, 11)
    assert pushes[(0.8, 1)] == (4, 14)
    # claim 5 at the edge key cell, tube, 90 episodes each
    assert _edge_key_cell(episodes) == [(80, 90), (59, 90), (57, 90)]


def test_the_report_s_reach_numbers_are_the_reach_archive_s():
    """The section "After issue 16's last change" of studies/wall_behaviour/report.md."""
    results = SweepResults.load(DATA / "reach")
    episodes, _skipped = wc.movo_episodes(results)
    claims = wc.claim_numbers(episodes)
    counts = _counter(claims)

    assert counts(1, object_p=0.8, measure="direct_grasp") == (119, 121)
    assert counts(2, object_p=0.8, measure="early_wall") == (145, 145)
    assert counts(2, object_p=0.5, measure="early_wall") == (55, 55)
    assert counts(3, object_p=0.8, measure="late_wall") == (13, 65)
    assert counts(3, object_p=0.8, measure="late_wall_nearer_edge") == (9, 65)
    assert counts(3, object_p=0.8, measure="wall_after_push_near_edge") == (8, 14)
    for col, ball, tube in ((1, (42, 50), (2, 50)), (2, (55, 55), (7, 65))):
        assert counts(4, object_p=0.5, column=col, measure="wall_before_grasp") == ball
        assert counts(4, object_p=0.8, column=col, measure="wall_before_grasp") == tube
    # claim 5 at the edge key cell, tube: the default and the wall ablation 90 each here, the
    # distance heuristic 75 here (and 15 in fixed_budget)
    assert _edge_key_cell(episodes) == [(89, 90), (60, 90), (47, 75)]
    # success over the map: both map seeds and the key cells
    with open(DATA / "reach" / "results.csv", newline="") as f:
        rows = [
            r
            for r in csv.DictReader(f)
            if r["status"] == "done" and r["part"] in ("map", "map_seed_2", "key_cells")
        ]
    for p, want in (("0.8", (245, 265)), ("0.5", (223, 265))):
        mine = [r for r in rows if r["model.grasp_probability"] == p]
        assert (sum(r["success"] == "True" for r in mine), len(mine)) == want


# The section "After issue 16's push fix" of studies/wall_behaviour/report.md
C1 = (120, 121)
C2_TUBE, C2_BALL = (145, 145), (55, 55)
C3_LATE, C3_PUSH = (24, 155), (20, 33)
C4 = ((1, (38, 50), (0, 50)), (2, (55, 55), (3, 155)))
C5 = [(87, 90), (63, 90), (53, 75)]


def _success(archive: str, parts: tuple[str, ...], p: str | None) -> tuple[int, int]:
    """(grasped, episodes) of the archive's finished episodes in these parts, with grasp
    probability ``p`` (None: a part without that grid key, the problem file's tube)."""
    with open(DATA / archive / "results.csv", newline="") as f:
        rows = [
            r
            for r in csv.DictReader(f)
            if r["status"] == "done"
            and r["part"] in parts
            and r.get("model.grasp_probability") == ("" if p is None else p)
        ]
    return sum(r["success"] == "True" for r in rows), len(rows)


def test_the_report_s_push_fix_numbers_are_the_sweep_push_archive_s():
    """The section "After issue 16's push fix" of studies/wall_behaviour/report.md."""
    episodes, _skipped = wc.movo_episodes(SweepResults.load(DATA / "sweep_push"))
    counts = _counter(wc.claim_numbers(episodes))
    assert counts(1, object_p=0.8, measure="direct_grasp") == C1
    assert counts(2, object_p=0.8, measure="early_wall") == C2_TUBE
    assert counts(2, object_p=0.5, measure="early_wall") == C2_BALL
    assert counts(3, object_p=0.8, measure="late_wall") == C3_LATE
    assert counts(3, object_p=0.8, measure="wall_after_push_near_edge") == C3_PUSH
    for col, ball, tube in C4:
        assert counts(4, object_p=0.5, column=col, measure="wall_before_grasp") == ball
        assert counts(4, object_p=0.8, column=col, measure="wall_before_grasp") == tube
    assert _edge_key_cell(episodes) == C5
    # success over the map: both map seeds and the key cells
    map_parts = ("map", "map_seed_2", "key_cells")
    assert _success("sweep_push", map_parts, "0.8") == (254, 265)
    assert _success("sweep_push", map_parts, "0.5") == (234, 265)
    # the held-out starts and the key cells at 0.5 s
    assert _success("sweep_push_cpu", ("held_out",), None) == (32, 32)
    assert _success("sweep_push_cpu", ("key_cells",), "0.8") == (45, 45)
    assert _success("sweep_push_cpu", ("key_cells",), "0.5") == (44, 45)
