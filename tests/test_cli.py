"""The pyoppt command end to end: records, reproducibility, replay, errors and exit status."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from pyoppt.cli import main
from pyoppt.running.recording import read_jsonl

ROOT = Path(__file__).resolve().parents[1]
RS = str(ROOT / "problems" / "rocksample_7_8.toml")
TAG = str(ROOT / "problems" / "tag.toml")
FAST = ["--set", "solver.options.episodes=200", "--quiet"]


def pyoppt(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "pyoppt.cli", *args], capture_output=True, text=True, cwd=ROOT, **kw
    )


def strip_timing(lines: list[dict]) -> list[dict]:
    for line in lines:
        for key in ("planning_cpu_s", "episodes_per_cpu_s"):
            line.get("solver", {}).pop(key, None)
            line.pop(key, None)
    return lines


def test_run_writes_every_record(tmp_path):
    out = tmp_path / "run"
    assert main(["run", RS, "--runs", "2", "--out", str(out), *FAST]) == 0
    steps = read_jsonl(out / "steps.jsonl")
    episodes = read_jsonl(out / "episodes.jsonl")
    assert len(episodes) == 2 and sum(e["steps"] for e in episodes) == len(steps)
    first = steps[0]
    for key in ("run", "episode", "step", "action", "observation", "reward", "discounted_reward"):
        assert key in first
    # the belief's mean always; its particles only with output.save_particles
    assert len(first["belief_mean"]) == len(first["state"]) and "particles" not in first
    stats = first["solver"]
    assert stats["episodes"] == 200 and stats["tree_size"] > 1 and stats["depth"] >= 1
    assert stats["planning_cpu_s"] > 0
    values = [a["value"] for a in stats["action_values"]]
    assert values == sorted(values, reverse=True) and len(values) == 10
    for key in ("discounted_return", "return", "steps", "success"):
        assert key in episodes[0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_episodes"] == 2
    assert summary["mean_discounted_return"] == pytest.approx(
        sum(e["discounted_return"] for e in episodes) / 2
    )
    for key in ("stderr_discounted_return", "success_rate", "mean_steps"):
        assert key in summary
    resolved = tomllib.loads((out / "problem.toml").read_text())
    assert resolved["solver"]["options"]["episodes"] == 200
    assert "pyoppt" in json.loads((out / "versions.json").read_text())


def test_each_step_records_the_mean_of_the_belief_it_was_planned_from(tmp_path):
    out = tmp_path / "run"
    assert (
        main(
            [
                "run",
                RS,
                "--runs",
                "1",
                "--out",
                str(out),
                *FAST,
                "--set",
                "output.save_particles=true",
                "--set",
                "output.max_saved_particles=100000",
            ]
        )
        == 0
    )
    steps = read_jsonl(out / "steps.jsonl")
    # every particle is saved, so the mean of the saved ones is the belief's mean; RockSample's
    # rock flags make it move as the robot senses
    means = [s["belief_mean"] for s in steps]
    for s, mean in zip(steps, means):
        assert mean == pytest.approx(
            [sum(col) / len(s["particles"]) for col in zip(*s["particles"])]
        )
    assert len({tuple(m) for m in means}) > 1
    # step 0's is the initial belief's, drawn as the run draws it: the mean is read before the
    # step's update, not after
    from pyoppt.problem.build import build
    from pyoppt.problem.config import load_problem
    from pyoppt.running.runner import episode_streams

    loaded = load_problem(RS, ["solver.options.episodes=200"])
    solver = build(loaded).solver
    solver.reset(episode_streams(loaded.problem.seed, 0)[1])
    assert means[0] == pytest.approx(list(np.mean(solver.belief(), axis=0)))


def test_same_seed_and_budget_give_the_same_run(tmp_path):
    for name in ("a", "b"):
        assert (
            main(["run", TAG, "--runs", "2", "--seed", "5", "--out", str(tmp_path / name), *FAST])
            == 0
        )
    a = strip_timing(read_jsonl(tmp_path / "a" / "steps.jsonl"))
    b = strip_timing(read_jsonl(tmp_path / "b" / "steps.jsonl"))
    assert a == b


def test_one_episode_replays_by_itself(tmp_path):
    assert (
        main(["run", TAG, "--runs", "3", "--seed", "2", "--out", str(tmp_path / "all"), *FAST]) == 0
    )
    assert (
        main(["run", TAG, "--episode", "2", "--seed", "2", "--out", str(tmp_path / "one"), *FAST])
        == 0
    )
    whole = [
        s for s in strip_timing(read_jsonl(tmp_path / "all" / "steps.jsonl")) if s["episode"] == 2
    ]
    alone = strip_timing(read_jsonl(tmp_path / "one" / "steps.jsonl"))
    assert whole == alone and len(alone) > 0


def test_a_killed_run_leaves_every_completed_line_readable(tmp_path):
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "pyoppt.cli",
            "run",
            TAG,
            "--runs",
            "100",
            "--out",
            str(out),
            "--quiet",
            "--set",
            "solver.options.episodes=300",
        ],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    steps = out / "steps.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if steps.exists() and steps.read_text().count("\n") >= 25:
            break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    text = steps.read_text()
    complete = text.split("\n")[:-1]  # whatever follows the last newline was cut by the kill
    assert len(complete) >= 25
    parsed = [json.loads(line) for line in complete]
    assert [p["step"] for p in parsed if p["episode"] == 0][:3] == [0, 1, 2]
    assert len(read_jsonl(steps)) == len(complete)


def test_bad_file_gives_status_2_and_no_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        Path(RS).read_text().replace('plugin = "rocksample_reward"', 'plugin = "rocksample_rewad"')
    )
    r = pyoppt("run", str(bad))
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert f"{bad}:" in r.stderr and "planning.reward.plugin" in r.stderr
    assert 'did you mean "rocksample_reward"' in r.stderr


def test_unknown_subcommand_and_option_suggest_close_matches():
    r = pyoppt("rnu")
    assert r.returncode == 2 and 'did you mean "run"' in r.stderr
    r = pyoppt("run", RS, "--seeds", "3")
    assert r.returncode == 2 and "--seed" in r.stderr


def test_check_constructs_every_component():
    r = pyoppt("check", RS, "--deep")
    assert r.returncode == 0, r.stderr
    assert "rocksample_mdp" in r.stdout and "all checks passed" in r.stdout


def test_plugins_lists_every_kind_with_its_package():
    r = pyoppt("plugins", "--json")
    listing = json.loads(r.stdout)
    kinds = {c["kind"] for c in listing["components"]}
    assert kinds == {
        "transition",
        "observation",
        "reward",
        "terminal",
        "initial_belief",
        "heuristic",
        "solver",
    }
    abt = next(c for c in listing["components"] if c["name"] == "abt")
    assert abt["package"] == "pyoppt" and abt["version"] != "unknown"
    rs = next(c for c in listing["components"] if c["name"] == "rocksample_transition")
    assert rs["package"] == "pyoppt-classic"  # a bundled plugin is a distribution of its own
    assert rs["version"] == "0.2.0"


def _descriptions() -> list[str]:
    """Every component's first-line description, as ``pyoppt plugins --json`` gives it."""
    listing = json.loads(pyoppt("plugins", "--json").stdout)
    return [c["description"] for c in listing["components"] if c["description"]]


def _cuts_nothing(out: str, descriptions: list[str]) -> None:
    flat = "".join(out.split())  # wrapped anywhere, the words are all there
    for d in descriptions:
        assert "".join(d.split()) in flat, d
    assert "\u2026" not in out  # no ellipsis: nothing was cut


def test_plugins_at_80_columns_cuts_no_description(monkeypatch, capsys):
    import io

    from rich.console import Console

    from pyoppt import cli

    descriptions = _descriptions()
    # on a terminal 80 columns wide
    buf = io.StringIO()
    monkeypatch.setattr(
        cli,
        "_console",
        lambda stderr=False: Console(
            file=buf, width=80, force_terminal=True, color_system=None, highlight=False
        ),
    )
    assert main(["plugins"]) == 0
    out = buf.getvalue()
    assert max(map(len, out.splitlines())) <= 80
    _cuts_nothing(out, descriptions)
    assert "rocksample_transition" in out and "pyoppt-classic 0.2.0" in out
    # and in a pipe with COLUMNS=80
    r = pyoppt("plugins", env=dict(os.environ, COLUMNS="80"))
    assert r.returncode == 0, r.stderr
    assert max(map(len, r.stdout.splitlines())) <= 80
    _cuts_nothing(r.stdout, descriptions)


def test_piped_plugins_is_plain_text_of_a_fixed_width():
    from pyoppt.cli import PLAIN_WIDTH

    env = {k: v for k, v in os.environ.items() if k != "COLUMNS"}
    r = pyoppt("plugins", env=env)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert max(map(len, lines)) <= PLAIN_WIDTH
    assert not any("\u2500" <= ch <= "\u257f" for ch in r.stdout)  # no box drawing
    assert "\x1b" not in r.stdout  # no terminal styling
    _cuts_nothing(r.stdout, _descriptions())
    # grouped by kind, each name with its package and version, its description under it
    i = lines.index("solver")
    assert lines[i + 1].split() == ["abt", "pyoppt", lines[i + 1].split()[-1]]
    assert lines[i + 2].startswith("      Adaptive Belief Tree")


def test_plugins_into_a_pipe_closed_early_ends_quietly():
    proc = subprocess.Popen(
        [sys.executable, "-m", "pyoppt.cli", "plugins"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    proc.stdout.close()  # before it writes (discovery takes most of a second), as `| head` can
    err = proc.stderr.read()
    assert (proc.wait(), err) == (141, "")


def test_schema_describes_the_problem_file():
    r = pyoppt("schema")
    schema = json.loads(r.stdout)
    assert "problem" in json.dumps(schema) and r.returncode == 0
    r = pyoppt("plugins", "--schema", "abt")
    opts = json.loads(r.stdout)["properties"]
    assert "ucb_c" in opts and opts["ucb_c"]["description"]


def test_a_ctrl_c_before_the_command_starts_ends_with_a_line(monkeypatch, capsys):
    # during plugin discovery (most of a second) ...
    import pyoppt.cli

    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(pyoppt.cli, "build_parser", interrupted)
    assert main(["plugins"]) == 130
    assert capsys.readouterr().err == "interrupted\n"  # no command had started: no records
    # ... and while the command line itself is still importing
    import types

    from pyoppt import console

    class Importing(types.ModuleType):
        def __getattr__(self, name):
            raise KeyboardInterrupt

    monkeypatch.setitem(sys.modules, "pyoppt.cli", Importing("pyoppt.cli"))
    assert console.main() == 130
    assert capsys.readouterr().err == "interrupted\n"


def test_check_prints_the_solvers_warnings(tmp_path):
    # MOVO's object position is continuous: at max_observation_distance = 0 the tree would not
    # grow below the first step, and `pyoppt check` says so
    f = tmp_path / "movo0.toml"
    f.write_text(
        f'extends = "{(ROOT / "problems" / "movo_2arm.toml").as_posix()}"\n'
        "[solver.options]\nmax_observation_distance = 0.0\n"
    )
    r = subprocess.run(
        [sys.executable, "-m", "pyoppt.cli", "check", str(f)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert r.returncode == 0
    assert (
        "warning: solver abt: observation dimension(s) object_x, object_y are continuous and "
        "max_observation_distance = 0"
    ) in r.stderr
    r = subprocess.run(
        [sys.executable, "-m", "pyoppt.cli", "check", str(ROOT / "problems" / "movo_2arm.toml")],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0 and "warning" not in r.stderr
