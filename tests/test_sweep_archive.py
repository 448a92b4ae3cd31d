"""Archiving a sweep for the repository, and rebuilding one from its table alone."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import pytest
from sweep_helpers import ARCHIVE_PARTS, tool
from test_sweep import rows

from pyoppt.running.recording import read_jsonl

ROOT = Path(__file__).resolve().parents[1]
PARTS = ARCHIVE_PARTS
_tool = tool


def test_an_archive_keeps_each_combinations_small_files_and_git_keeps_them(finished, tmp_path):
    out, _ = finished
    dst = tmp_path / "archive"
    # 5 combinations, 3 distinct problem files (ucb_c 5, ucb_c 10, the depth part)
    assert _tool("archive_sweep").archive(out, dst, steps={"ucb/0001": {1}}) == (5, 3)
    kept = dst / "runs" / "ucb" / "0003"
    assert sorted(p.name for p in kept.iterdir()) == [
        "episodes.jsonl",
        "status.json",
        "summary.json",
        "versions.json",
    ]
    assert not (kept / "steps.jsonl").exists()
    # One episode's step records kept for a playback figure: that episode's, all of them.
    from pyoppt.lab.playback import load_run

    whole = read_jsonl(out / "runs" / "ucb" / "0001" / "steps.jsonl")
    run = load_run(dst / "runs" / "ucb" / "0001")  # its problem file from the archive's problems/
    assert run.episodes == [1] and run.episode(1) == [s for s in whole if s["episode"] == 1]
    assert len({s["episode"] for s in whole}) == 2
    with pytest.raises(SystemExit, match="no step records of episode"):
        _tool("archive_sweep").archive(out, tmp_path / "other", steps={"ucb/0001": {7}})
    # The repository's archives live under docs/results/data/ and studies/*/data/; a
    # .gitignore that drops their runs/ folders (as one did until December 2026) leaves
    # archives that cannot resume.
    if shutil.which("git") and (ROOT / ".git").exists():

        def ignored(path: str) -> bool:
            probe = subprocess.run(["git", "-C", str(ROOT), "check-ignore", "-q", path])
            if probe.returncode not in (0, 1):  # not a usable repository (ownership, ...)
                pytest.skip(f"git check-ignore failed with {probe.returncode}")
            return probe.returncode == 0

        assert not ignored("docs/results/data/some_sweep/runs/part/0000/status.json")
        assert not ignored("studies/some_study/data/some_sweep/runs/part/0000/status.json")
        assert ignored("runs/some_sweep/sweep.json") and ignored("problems/runs/x/steps.jsonl")


def test_cells_of_the_table_are_typed_back_as_the_episode_records_held_them():
    typed = _tool("restore_sweep").typed
    assert [typed(t) for t in ("", "True", "False", "27", "-4750.0")] == [
        None,
        True,
        False,
        27,
        -4750.0,
    ]
    assert isinstance(typed("27"), int) and math.isnan(typed("nan"))
    assert typed("movo-s1") == "movo-s1" and typed("[0.9, -0.1]") == [0.9, -0.1]
    assert typed('{"a": 1}') == {"a": 1} and typed("[not json") == "[not json"
    # Text that only looks like a number stays text: typed back, it would be written otherwise.
    assert [typed(t) for t in ("007", "-0", "1e3", " 5", "1.50")] == [
        "007",
        "-0",
        "1e3",
        " 5",
        "1.50",
    ]
    assert typed("-0.0") == 0.0 and str(typed("-0.0")) == "-0.0"
    assert typed("12", "run") == "12"


def test_a_sweep_rebuilt_from_its_table_gives_the_same_table_and_resumes(finished, tmp_path):
    from pyoppt.lab.experiments import run_experiment

    out, exp = finished
    table = tmp_path / "table_only"
    table.mkdir()
    for name in ("sweep.json", "results.csv"):
        shutil.copy2(out / name, table / name)
    # Lose one finished combination from the table: it must be run again, not invented.
    lines = (table / "results.csv").read_text().splitlines(keepends=True)
    (table / "results.csv").write_text(
        "".join(line for line in lines if not line.startswith("ucb,0002,"))
    )
    tool = _tool("restore_sweep")
    rebuilt = tmp_path / "rebuilt"
    assert tool.restore(table, rebuilt) == (4, 1)
    status = json.loads((rebuilt / "runs" / "ucb" / "0001" / "status.json").read_text())
    assert status["state"] == "done" and status["restored_from"].endswith("results.csv")
    assert status["summary"]["n_episodes"] == 2
    assert not (rebuilt / "runs" / "ucb" / "0001" / "problem.toml").exists()
    assert not (rebuilt / "runs" / "ucb" / "0002").exists()
    # The same command resumes it: the restored four are kept, the lost one is rerun, and the
    # table is the uninterrupted sweep's.
    counts = run_experiment(exp, rebuilt)
    assert counts["skipped"] == 4 and counts["done"] == 5
    assert rows(rebuilt) == rows(out)


def test_the_check_rewrites_the_table_from_the_rebuilt_folders(finished, tmp_path, capsys):
    import sys

    out, _ = finished
    tool = _tool("restore_sweep")
    argv = sys.argv
    sys.argv = ["restore_sweep", str(out), str(tmp_path / "r"), "--check"]
    try:
        with pytest.raises(SystemExit) as done:
            tool.main()
    finally:
        sys.argv = argv
    assert done.value.code == 0
    assert "5 finished combinations restored" in capsys.readouterr().out
    assert rows(tmp_path / "r") == rows(out)
    # What the archive has beside the table comes along; the summary is the run's own.
    for combo in ("ucb/0000", "depth/0000"):
        old, new = out / "runs" / combo, tmp_path / "r" / "runs" / combo
        assert (new / "problem.toml").read_text() == (old / "problem.toml").read_text()
        summary = json.loads((new / "summary.json").read_text())
        assert summary == json.loads((old / "summary.json").read_text())
