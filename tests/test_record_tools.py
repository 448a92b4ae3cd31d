"""The toolkit's record readers under tools/ (episode_table.py, abt_replan.py,
abt_root_values.py), on a short Tag run with saved particles recorded here."""

from __future__ import annotations

import json
import re
import shutil
import sys
from pathlib import Path

import pytest
from sweep_helpers import tool

from pyoppt.problem.config import load_problem
from pyoppt.running.recording import read_jsonl
from pyoppt.running.runner import run

ROOT = Path(__file__).resolve().parents[1]


_tool = tool


@pytest.fixture(scope="module")
def tag_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tag")
    loaded = load_problem(
        ROOT / "problems" / "tag.toml",
        [
            "problem.steps=4",
            "solver.options.episodes=60",
            "output.save_particles=true",
            "output.max_saved_particles=30",
        ],
    )
    run(loaded, runs=1, seed=2, out=out)
    return out, read_jsonl(out / "steps.jsonl")


def _main(tool, argv, monkeypatch, capsys) -> str:
    monkeypatch.setattr(sys, "argv", [tool.__name__, *argv])
    tool.main()
    return capsys.readouterr().out


def test_episode_table_tells_each_step_with_its_belief(tag_run):
    out, steps = tag_run
    text = _tool("episode_table").table(out, 0, [0, 1], 2)
    lines = text.splitlines()
    assert lines[0].startswith("| step | action | reward | true 0,1 | belief mean ± sd |")
    assert len(lines) == 2 + len(steps)
    for line, s in zip(lines[2:], steps):
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[0] == str(s["step"]) and cells[1] == s["action"]
        assert cells[3] == ", ".join(f"{s['next_state'][d]:.3f}" for d in (0, 1))
        assert "±" in cells[4]  # the saved particles' mean and sd
        assert cells[5].count("(") == 2  # the planner's top 2 actions, value and visits
    with pytest.raises(SystemExit, match="no steps of episode 3"):
        _tool("episode_table").table(out, 3, [0], 1)


def test_abt_replan_counts_the_choices_of_every_plan(tag_run, monkeypatch, capsys):
    out, steps = tag_run
    names = {s["action"] for s in steps}
    text = _main(
        _tool("abt_replan"),
        [
            str(out),
            "--at",
            "0:0",
            "--at",
            "0:1",
            "--budgets",
            "40,80",
            "--seeds",
            "2",
            "--compare",
            ",".join(sorted(names)[:2]),
        ],
        monkeypatch,
        capsys,
    )
    assert text.startswith("2 recorded beliefs x 2 seeds")
    for budget in (40, 80):
        line = next(x for x in text.splitlines() if x.startswith(f"budget {budget}: chosen"))
        counts = re.findall(r" (\d+)/(\d+)", line)
        assert sum(int(k) for k, _ in counts) == 4 and {n for _, n in counts} == {"4"}
    with pytest.raises(SystemExit, match="no recorded step matches"):
        _main(
            _tool("abt_replan"), [str(out), "--at", "7:0", "--budgets", "40"], monkeypatch, capsys
        )


def test_abt_replan_finds_the_steps_that_end_a_run_of_one_action(tmp_path):
    # episode 0: wait wait wait move wait wait wait; episode 1 carries on with wait: its own run
    acts = [(0, "wait"), (0, "wait"), (0, "wait"), (0, "move"), (0, "wait"), (0, "wait")]
    acts += [(0, "wait"), (1, "wait"), (1, "wait"), (1, "wait")]
    steps, last = [], {}
    for ep, a in acts:
        last[ep] = last.get(ep, -1) + 1
        steps.append({"episode": ep, "step": last[ep], "action": a, "particles": [[0.0]]})
    (tmp_path / "steps.jsonl").write_text("".join(json.dumps(r) + "\n" for r in steps))
    found = _tool("abt_replan").recorded_steps(tmp_path, [], set(), ("wait", 3))
    assert [(r["episode"], r["step"]) for r in found] == [(0, 2), (0, 6), (1, 2)]
    assert _tool("abt_replan").recorded_steps(tmp_path, [], set(), ("wait", 4)) == []
    # without --run-of the action names pick the steps
    assert len(_tool("abt_replan").recorded_steps(tmp_path, [], {"move"})) == 1


def test_abt_replan_pools_several_runs_and_rejects_a_bad_run_of(
    tag_run, tmp_path, monkeypatch, capsys
):
    out, steps = tag_run
    first = steps[0]["action"]
    twin = tmp_path / "twin"
    shutil.copytree(out, twin)
    text = _main(
        _tool("abt_replan"),
        [str(out), str(twin), "--run-of", f"{first}:1", "--budgets", "40", "--seeds", "1"],
        monkeypatch,
        capsys,
    )
    n = 2 * len(_tool("abt_replan").recorded_steps(out, [], set(), (first, 1)))
    assert n >= 2 and text.startswith(f"{n} recorded beliefs x 1 seeds")
    assert f"/{n}" in text.splitlines()[1]
    with pytest.raises(SystemExit):
        _main(_tool("abt_replan"), [str(out), "--run-of", "open"], monkeypatch, capsys)
    assert "expected ACTION:N" in capsys.readouterr().err


def test_abt_root_values_ranks_the_root_for_both_backups(tag_run, monkeypatch, capsys):
    out, _ = tag_run
    text = _main(
        _tool("abt_root_values"), [str(out), "--step", "1", "--episodes", "80"], monkeypatch, capsys
    )
    found = re.findall(
        r"backup = (mean|max): Spearman\(root value, one-step lookahead\) = "
        r"(-?[\d.]+|nan); the lookahead's best action ranks (\d+) of (\d+)",
        text,
    )
    assert [f[0] for f in found] == ["mean", "max"]
    for _, rho, rank, n in found:
        assert 1 <= int(rank) <= int(n) and (rho == "nan" or -1.0 <= float(rho) <= 1.0)
    with pytest.raises(SystemExit, match="no saved particles"):
        _main(_tool("abt_root_values"), [str(out), "--step", "9"], monkeypatch, capsys)
