"""The study's investigation tools (studies/wall_behaviour/tools/), on MOVO records and models
made here: each says what the report quotes it for."""

from __future__ import annotations

import importlib.util
import re

import pytest
from wall_helpers import ROOT, STUDY

from pyoppt.problem.config import load_problem
from pyoppt.running.recording import read_jsonl
from pyoppt.running.runner import run

MOVO = ROOT / "problems" / "movo_2arm.toml"


def _tool(name: str):
    spec = importlib.util.spec_from_file_location(name, STUDY / "tools" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_reachability_the_window_distance_leads_the_hand_where_the_spec_s_does_not():
    tool = _tool("movo_reachability")
    # the report's first round: from the centre cell the spec's grasp-point distance never
    # reaches the window, the window distance does; next to the robot both do at once
    assert tool.steps_to_window("window", (2, 2), beam=3, steps=25) == 12
    assert tool.steps_to_window("grasp_point", (2, 2), beam=3, steps=25) is None
    assert tool.steps_to_window("window", (0, 0), beam=3, steps=25) == 4
    assert tool.steps_to_window("grasp_point", (0, 0), beam=3, steps=25) == 4
    assert tool.steps_to_window("window", (2, 2), beam=3, steps=11) is None  # too few steps


def test_reachability_prints_every_cell_for_both_distances(capsys):
    _tool("movo_reachability").main(["--beam", "1", "--steps", "1"])
    out = capsys.readouterr().out
    assert "distance = grasp_point: window reached from 0 of 25 cells" in out
    assert "distance = window: window reached from 0 of 25 cells" in out
    assert len(re.findall(r"^  row \d", out, re.M)) == 10


def test_belief_waits_the_shipped_margins_keep_the_truth_inside(capsys):
    tool = _tool("movo_belief_waits")
    tool.main([str(MOVO), "--waits", "6", "--seeds", "2"])
    out = capsys.readouterr().out
    assert out.startswith("2 seeds x 6 waits; object_margin 0.0001 m, joint_margin 0.0002 rad")
    for part in ("joints", "object"):
        line = next(x for x in out.splitlines() if x.strip().startswith(part))
        inside, n = map(int, re.search(r"in (\d+)/(\d+) waits", line).groups())
        ratio = float(re.search(r"last third: ([\d.]+)", line).group(1))
        assert n == 12 and inside == 12, line
        assert 0.5 < ratio < 2.0, line  # near the exact posterior's spread, no collapse


def test_belief_trace_tells_each_recorded_step(tmp_path, capsys):
    loaded = load_problem(
        MOVO,
        [
            "problem.steps=3",
            "solver.options.episodes=30",
            "solver.options.min_particles=100",
            "output.save_particles=true",
            "output.max_saved_particles=20",
        ],
    )
    run(loaded, runs=1, seed=2, out=tmp_path)
    steps = read_jsonl(tmp_path / "steps.jsonl")
    _tool("movo_belief_trace").main([str(tmp_path), "--episode", "0", "--samples", "1"])
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("step action")
    assert len(lines) == 1 + len(steps)
    for line, step in zip(lines[1:], steps):
        fields = line.split()
        assert int(fields[0]) == step["step"] and fields[1] == step["action"]
        p_grasp = float(fields[10])  # after the true and believed offsets and the object's sd
        assert 0.0 <= p_grasp <= 1.0
    with pytest.raises(SystemExit, match="no episode 5"):
        _tool("movo_belief_trace").main([str(tmp_path), "--episode", "5"])


def test_compare_runs_counts_as_the_archive_says(capsys):
    """The fourth run's key cells, seeds 1-2, against counts made here from results.csv."""
    import csv
    import json

    tool = _tool("compare_runs")
    archive = STUDY / "data" / "fourth_sweep"
    assert tool.main([f"fourth={archive}", "--parts", "key_cells", "--seeds", "1", "2"]) == 0
    lines = [x for x in capsys.readouterr().out.splitlines() if x.startswith("| key_cells")]
    assert len(lines) == 6  # three cells, two objects
    with (archive / "results.csv").open() as f:
        rows = [r for r in csv.DictReader(f) if r["part"] == "key_cells" and r["seed"] in "12"]
    for line in lines:
        cells = [c.strip() for c in line.strip("|").split("|")]
        _part, obj, _cell, label, n, grasped, direct, early = cells[:8]
        p = "0.8" if obj == "tube" else "0.5"
        xy = {"(2, 0)": "-0.26", "(2, 2)": "-0.1", "(2, 4)": "0.06"}[cells[2]]
        mine = [
            r
            for r in rows
            if r["model.grasp_probability"] == p
            and json.loads(r["planning.initial_belief.options.object_xy"])[1] == float(xy)
        ]
        assert label == "fourth" and int(n) == len(mine) == 10
        assert grasped == f"{sum(r['success'] == 'True' for r in mine)}/10"
        early_walls = sum(r["wall_down_step"] != "" and int(r["wall_down_step"]) < 3 for r in mine)
        assert early == f"{early_walls}/10"
        closed = [r for r in mine if r["first_close_step"] != ""]
        directs = sum(
            r["wall_down_step"] == "" or int(r["wall_down_step"]) >= int(r["first_close_step"])
            for r in closed
        )
        assert direct == f"{directs}/10"


def test_compare_runs_totals_pool_every_cell_and_say_how_the_rest_ended(capsys):
    """Success over the map: the fourth run's map and key cells, against results.csv."""
    import csv

    tool = _tool("compare_runs")
    archive = STUDY / "data" / "fourth_sweep"
    parts = ("map", "map_seed_2", "key_cells")
    assert tool.main([f"fourth={archive}", "--parts", *parts, "--totals"]) == 0
    lines = [x for x in capsys.readouterr().out.splitlines() if x.startswith("| fourth")]
    assert [line.split("|")[2].strip() for line in lines] == ["tube", "ball"]
    with (archive / "results.csv").open() as f:
        rows = [r for r in csv.DictReader(f) if r["part"] in parts and r["status"] == "done"]
    for line, p in zip(lines, ("0.8", "0.5")):
        mine = [r for r in rows if r["model.grasp_probability"] == p]
        n, k = len(mine), sum(r["success"] == "True" for r in mine)
        oob = sum(r["out_of_bounds"] == "True" for r in mine)
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[2] == str(n) and cells[3] == f"{k}/{n} ({k / n:.2f})"
        lo, hi = (float(v) for v in cells[4].strip("[]").split(","))
        assert lo < k / n < hi
        assert cells[5:7] == [str(oob), str(n - k - oob)]
    assert k < n  # the ball's map has failures to count


def test_compare_runs_says_what_is_wrong_with_its_arguments(tmp_path, capsys):
    tool = _tool("compare_runs")
    assert tool.main(["no-label-here"]) == 2
    assert "is not LABEL=SWEEP_FOLDER" in capsys.readouterr().err
    assert tool.main([f"x={tmp_path}"]) == 2
    assert "holds no sweep" in capsys.readouterr().err
    archive = STUDY / "data" / "fourth_sweep"
    assert tool.main([f"fourth={archive}", "--parts", "key_cels"]) == 2
    err = capsys.readouterr().err
    assert "no sweep given has a part 'key_cels'" in err and "did you mean 'key_cells'?" in err


def test_compare_runs_groups_by_the_start_it_was_given(capsys):
    tool = _tool("compare_runs")
    archive = STUDY / "data" / "fourth_sweep"
    assert tool.main([f"fourth={archive}", "--parts", "key_cells", "--by-start"]) == 0
    lines = [x for x in capsys.readouterr().out.splitlines() if x.startswith("| key_cells")]
    starts = {line.split("|")[3].strip() for line in lines}
    assert starts == {"(0.9, 0.06)", "(0.9, -0.1)", "(0.9, -0.26)"}
    assert all(line.split("|")[5].strip() == "30" for line in lines)  # 30 per start and object


def test_compare_runs_pairs_episodes_by_their_start(capsys):
    """The wait-cost sweep against the fixed-budget one: the same starts, the counts as the two
    results.csv files give them, and McNemar's exact test."""
    import csv

    tool = _tool("compare_runs")
    a, b = STUDY / "data" / "fixed_budget", STUDY / "data" / "wait_cost"
    argv = [f"no cost={a}", f"cost={b}", "--parts", "map", "key_cells", "--paired"]
    assert tool.main(argv) == 0
    lines = capsys.readouterr().out.splitlines()[2:]
    assert [line.split("|")[1].strip() for line in lines] == ["tube", "ball", "all"]

    def rows(folder):
        with (folder / "results.csv").open() as f:
            return {
                (
                    r["part"],
                    r["seed"],
                    r[tool.START],
                    r["model.grasp_probability"],
                    r["run"],
                    r["episode"],
                ): r
                for r in csv.DictReader(f)
                if r["part"] in ("map", "key_cells") and r["status"] == "done"
            }

    ra, rb = rows(a), rows(b)
    for line, p in zip(lines, ("0.8", "0.5")):
        keys = [k for k in ra.keys() & rb.keys() if k[3] == p]
        assert all(ra[k]["start_state"] == rb[k]["start_state"] for k in keys)
        won = [(ra[k]["success"] == "True", rb[k]["success"] == "True") for k in keys]
        cells = [c.strip() for c in line.strip("|").split("|")]
        want = [won.count((True, True)), won.count((True, False))]
        want += [won.count((False, True)), won.count((False, False))]
        assert cells[1:6] == [str(len(keys))] + [str(v) for v in want]
        assert cells[6] == f"{tool.mcnemar_p(want[1], want[2]):.2g}"
    # a sweep against itself: no pair differs
    assert tool.main([f"x={a}", f"y={a}", "--parts", "key_cells", "--paired"]) == 0
    last = capsys.readouterr().out.splitlines()[-1].split("|")
    assert last[4].strip() == last[5].strip() == "0" and last[7].strip() == "1"
    assert tool.main([f"x={a}", "--paired"]) == 2


def test_mcnemar_exact_p_is_the_binomial_tail():
    tool = _tool("compare_runs")
    assert tool.mcnemar_p(0, 5) == pytest.approx(2 / 32)
    assert tool.mcnemar_p(4, 4) == 1.0 and tool.mcnemar_p(0, 0) == 1.0
    assert tool.mcnemar_p(1, 9) == pytest.approx(2 * 11 / 1024)
