"""An archive keeps each distinct problem file once and no path of the machine it was made on;
`pyoppt plot` and the restore tool read it, the restored folder resumes, and an archive of the
earlier layout (a problem.toml in every folder) archives again into this one."""

from __future__ import annotations

import json
import shutil
import tomllib
from pathlib import Path

import pytest
from sweep_helpers import ARCHIVE_PARTS, tool
from test_sweep import rows

from pyoppt.lab.plots import SweepResults
from pyoppt.running.recording import read_jsonl

ROOT = Path(__file__).resolve().parents[1]
PARTS = ARCHIVE_PARTS
_tool = tool


def _files(root: Path) -> dict[str, bytes]:
    return {
        p.relative_to(root).as_posix(): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_each_distinct_problem_file_is_kept_once_and_named_by_sweep_json(finished, tmp_path):
    out, exp = finished
    dst = tmp_path / "archive"
    tool = _tool("archive_sweep")
    here, there = str(Path.cwd().resolve()), str(exp.parent.parent)  # the problem files' folder
    assert tool.archive(out, dst, roots=[there]) == (5, 3)
    about = json.loads((dst / "sweep.json").read_text())
    assert "started_in" not in about
    # the table and the records as the sweep wrote them, byte for byte (the table's \r\n too)
    assert (dst / "results.csv").read_bytes() == (out / "results.csv").read_bytes()
    assert (dst / "runs/ucb/0002/episodes.jsonl").read_bytes() == (
        out / "runs/ucb/0002/episodes.jsonl"
    ).read_bytes()
    problems = sorted(p.name for p in (dst / "problems").iterdir())
    assert len(problems) == 3 and all(len(p) == len("0123456789ab.toml") for p in problems)
    named = {(c["part"], c["id"]): c["problem"] for c in about["combinations"]}
    assert named[("ucb", "0000")] == named[("ucb", "0001")] != named[("ucb", "0002")]
    assert not list(dst.glob("runs/*/*/problem.toml"))
    # each combination's problem as it ran, apart from the cut folder in the header comment
    res = SweepResults.load(dst)
    for combo in about["combinations"]:
        ran = (out / combo["folder"] / "problem.toml").read_text()
        kept = (dst / combo["problem"]).read_text()
        assert kept == ran.replace(there + "/", "").replace(here + "/", "")
        assert res.problem(combo["id"], combo["part"]) == tomllib.loads(ran)
    # no path of this machine in any file of the archive
    for name, data in _files(dst).items():
        assert there not in data.decode() and here not in data.decode(), name
    assert about["parts"][0]["file"] == "problems/fast_tag.toml"
    # an archive archived again is the same archive
    again = tmp_path / "again"
    assert tool.archive(dst, again) == (5, 3)
    assert _files(again) == _files(dst)
    with pytest.raises(SystemExit, match="new or empty folder"):
        tool.archive(out, dst)


def test_an_archive_of_the_earlier_layout_archives_into_this_one(finished, tmp_path):
    out, _ = finished
    old = tmp_path / "old"  # sweep.json, results.csv and a problem.toml per folder, no more
    old.mkdir()
    for name in ("sweep.json", "results.csv"):
        shutil.copy2(out / name, old / name)
    for p in out.glob("runs/*/*/problem.toml"):
        (old / p.relative_to(out)).parent.mkdir(parents=True)
        shutil.copy2(p, old / p.relative_to(out))
    new = tmp_path / "new"
    assert _tool("archive_sweep").archive(old, new) == (5, 3)
    assert sorted(
        p.relative_to(new).as_posix()
        for p in new.rglob("*")
        if p.is_file() and p.parent.name != "problems"
    ) == ["results.csv", "sweep.json"]
    res, ran = SweepResults.load(new), SweepResults.load(out)
    assert all(res.problem(c, p) == ran.problem(c, p) for p, c in ran.combinations())


def test_a_restored_archive_resumes_and_keeps_the_runs_own_records(finished, tmp_path):
    from pyoppt.lab.experiments import run_experiment

    out, exp = finished
    dst = tmp_path / "archive"
    _tool("archive_sweep").archive(out, dst, steps={"ucb/0001": {1}})
    rebuilt = tmp_path / "rebuilt"
    assert _tool("restore_sweep").restore(dst, rebuilt) == (5, 0)
    for combo in json.loads((rebuilt / "sweep.json").read_text())["combinations"]:
        assert combo["problem"] == f"{combo['folder']}/problem.toml"
        folder, ran = rebuilt / combo["folder"], out / combo["folder"]
        assert tomllib.loads((folder / "problem.toml").read_text()) == tomllib.loads(
            (ran / "problem.toml").read_text()
        )
        for name in ("status.json", "episodes.jsonl", "summary.json", "versions.json"):
            assert (folder / name).read_text() == (ran / name).read_text(), name
    kept = read_jsonl(rebuilt / "runs" / "ucb" / "0001" / "steps.jsonl")
    assert {s["episode"] for s in kept} == {1}
    counts = run_experiment(exp, rebuilt)
    assert counts["skipped"] == 5 and counts["done"] == 5
    assert rows(rebuilt) == rows(out)


def test_no_tracked_file_holds_a_path_of_the_machine_it_was_made_on():
    # Archives, problem files, docs and commands name paths relative to the checkout: a path
    # under the machine's own folders means nothing in a fresh clone.
    import subprocess

    root = ROOT
    if not (shutil.which("git") and (root / ".git").exists()):
        pytest.skip("not a git checkout")
    folders = "|".join(("work", "tmp", "root", "home"))  # not matching this line
    found = subprocess.run(
        ["git", "-C", str(root), "grep", "-n", "-I", "-E", f"(^|[^A-Za-z0-9_.~-])/({folders})/"],
        capture_output=True,
        text=True,
    )
    if found.returncode not in (0, 1):
        pytest.skip(f"git grep failed: {found.stderr.strip()}")
    assert found.stdout == "", found.stdout[:2000]
