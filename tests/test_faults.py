"""Faults during a run and faults of the run folder: each class gives one clear line naming what
failed, its exit status, and keeps every record written before it (docs/reliability.md).

The faulty components strike at a chosen (episode, step) of the run, known from the lifecycle
hooks of the same test plugin, so that a first episode is always recorded whole before them.
"""

from __future__ import annotations

import errno
import gc
import json
import os
import re
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from pyoppt import hookimpl
from pyoppt.cli import main
from pyoppt.contracts.registry import PluginManager, default_manager
from pyoppt.running import recording
from pyoppt.running.recording import dumps, read_jsonl
from pyoppt_classic.rocksample import RockSampleMDP, RockSampleReward, RockSampleTransition

ROOT = Path(__file__).resolve().parents[1]
RS = str(ROOT / "problems" / "rocksample_7_8.toml")
TAG = str(ROOT / "problems" / "tag.toml")
FAST = ["--runs", "2", "--quiet", "--set", "solver.options.episodes=100"]

#: Where the run is: (episode, step) of the step being planned and executed.
NOW = {"at": (0, 0)}
#: Where the faulty components strike, and with what.
STRIKE: dict = {"at": (1, 2), "value": float("inf")}


def striking(role: str, context) -> bool:
    return context.role == role and NOW["at"] == STRIKE["at"]


class BadExecutionReward(RockSampleReward):
    name = "bad_execution_reward_test"

    def reward(self, state, action, next_state, info):
        if striking("execution", self.context):
            return STRIKE["value"]
        return super().reward(state, action, next_state, info)


class BadPlanningReward(RockSampleReward):
    name = "bad_planning_reward_test"

    def reward(self, state, action, next_state, info):
        if striking("planning", self.context):
            return STRIKE["value"]
        return super().reward(state, action, next_state, info)


class BadHeuristic(RockSampleMDP):
    name = "bad_heuristic_test"

    def value(self, state):
        if striking("planning", self.context):
            return STRIKE["value"]
        return super().value(state)


class NaNTransition(RockSampleTransition):
    """The true world's transition makes a NaN state at the strike."""

    name = "nan_transition_test"

    def step(self, state, action, rand):
        nxt, info = super().step(state, action, rand)
        if striking("execution", self.context):
            nxt = (float("nan"),) + tuple(nxt[1:])
        return nxt, info


class PlanningNaNTransition(RockSampleTransition):
    """The planner's transition makes a NaN state at the strike."""

    name = "planning_nan_transition_test"

    def step(self, state, action, rand):
        nxt, info = super().step(state, action, rand)
        if striking("planning", self.context):
            nxt = (float("nan"),) + tuple(nxt[1:])
        return nxt, info


class EmptyLegal(RockSampleTransition):
    name = "empty_legal_test"

    def legal_actions(self, state):
        if striking("planning", self.context):
            return ()
        return super().legal_actions(state)


def _episode_start(run, episode):
    NOW["at"] = (episode, 0)


def _step_end(run, episode, record):
    NOW["at"] = (episode, record["step"] + 1)


@pytest.fixture
def faulty():
    mod = types.ModuleType("faulty_plugins_test")
    components = [BadExecutionReward, BadPlanningReward, BadHeuristic, NaNTransition]
    components += [PlanningNaNTransition, EmptyLegal]
    mod.pyoppt_register_components = hookimpl(lambda: components)
    mod.pyoppt_episode_start = hookimpl(_episode_start)
    mod.pyoppt_step_end = hookimpl(_step_end)
    manager = default_manager()
    manager.register_module(mod, package="test-faulty-plugins")
    NOW["at"] = (0, 0)
    yield STRIKE
    manager.pm.unregister(mod)
    for cls in components:
        manager.registry.components[cls.kind].pop(cls.name, None)
    STRIKE.update(at=(1, 2), value=float("inf"))


def run(out: Path, *extra: str) -> int:
    return main(["run", RS, "--out", str(out), *FAST, *extra])


def kept_until(
    out: Path, err: str, episode: int, step: int, who: str, recorded: int | None = None
) -> None:
    """The failure is reported in one message at (episode, step); every episode before it is
    recorded whole, the failing episode's first ``recorded`` steps (default ``step``) too, and
    the summary covers the finished episodes and names the failure."""
    assert "Traceback" not in err and "Exception ignored" not in err
    assert f"failed in run rocksample_7_8-s1, episode {episode}, step {step}: " in err, err
    assert f"records so far are in {out}" in err
    steps = read_jsonl(out / "steps.jsonl")
    episodes = read_jsonl(out / "episodes.jsonl")
    assert [e["episode"] for e in episodes] == list(range(episode))
    for e in episodes:
        assert [s["step"] for s in steps if s["episode"] == e["episode"]] == list(range(e["steps"]))
    recorded = step if recorded is None else recorded
    assert [s["step"] for s in steps if s["episode"] == episode] == list(range(recorded))
    assert {s["episode"] for s in steps} <= set(range(episode + 1))
    summary = strict(out / "summary.json")[0]
    assert summary["n_episodes"] == episode and who in summary["failed"]


def strict(path: Path) -> list:
    """Every JSON document of a records file, read by a parser that refuses NaN and Infinity."""

    def refuse(name):
        raise ValueError(f"{path.name}: non-standard JSON constant {name}")

    text = path.read_text()
    if path.suffix == ".jsonl":
        return [json.loads(line, parse_constant=refuse) for line in text.splitlines()]
    return [json.loads(text, parse_constant=refuse)]


# 1. non-finite values, named for the component that produced them -------------------------
@pytest.mark.parametrize("value,word", [(float("inf"), "inf"), (-np.inf, "-inf"), (np.nan, "NaN")])
@pytest.mark.parametrize(
    "where,plugin,kind",
    [
        ("execution.reward.plugin", "bad_execution_reward_test", "reward"),
        ("planning.reward.plugin", "bad_planning_reward_test", "reward"),
        ("planning.heuristic.plugin", "bad_heuristic_test", "heuristic"),
    ],
)
def test_a_non_finite_value_is_named_for_its_component(
    tmp_path, capsys, faulty, where, plugin, kind, value, word
):
    faulty["value"] = value
    out = tmp_path / "r"
    status = run(out, "--set", f"{where}={plugin}")
    err = capsys.readouterr().err
    assert status == 1
    assert f"error: {kind} plugin '{plugin}' failed" in err
    assert f"returned {word} for " in err and "must be finite numbers" in err
    kept_until(out, err, 1, 2, plugin)


def test_a_heuristic_that_is_not_a_number_is_named(tmp_path, capsys, faulty):
    faulty["value"] = None
    out = tmp_path / "r"
    status = run(out, "--set", "planning.heuristic.plugin=bad_heuristic_test")
    err = capsys.readouterr().err
    assert status == 1
    assert "heuristic plugin 'bad_heuristic_test' failed" in err and "not a number" in err
    kept_until(out, err, 1, 2, "bad_heuristic_test")


def test_tags_heuristic_at_minus_infinity_is_a_heuristic_error(tmp_path, capsys):
    # discount 1 and an opponent that never stays: TAPIR's heuristic is -inf
    out = tmp_path / "tag"
    args = ["--set", "problem.discount=1.0"]
    args += ["--set", "planning.transition.options.stay_probability=0"]
    status = main(["run", TAG, "--out", str(out), *FAST, *args])
    err = capsys.readouterr().err
    assert status == 1
    assert "error: heuristic plugin 'tag_distance' failed in run tag-s1, episode 0, step 0" in err
    assert "returned -inf for state" in err and "Traceback" not in err
    summary = strict(out / "summary.json")[0]
    assert summary["n_episodes"] == 0 and "tag_distance" in summary["failed"]


# 2. a NaN state is the transition's, checked before the observation is drawn --------------
def test_a_nan_next_state_is_blamed_on_the_transition(tmp_path, capsys, faulty):
    out = tmp_path / "r"
    status = run(out, "--set", "execution.transition.plugin=nan_transition_test")
    err = capsys.readouterr().err
    assert status == 1
    assert "error: transition plugin 'nan_transition_test' failed" in err
    assert "next state contains a non-finite value: (nan," in err
    assert "after action" in err and "observation plugin" not in err
    kept_until(out, err, 1, 2, "nan_transition_test")


def test_a_nan_state_in_the_search_is_blamed_on_the_transition(tmp_path, capsys, faulty):
    # the search checks no state (that would slow every step): the observation plugin crashes
    # on the NaN, and the traceback shows which transition made it
    out = tmp_path / "r"
    status = run(out, "--set", "planning.transition.plugin=planning_nan_transition_test")
    err = capsys.readouterr().err
    assert status == 1
    assert "error: transition plugin 'planning_nan_transition_test' failed" in err
    assert re.search(r"returned a non-finite state \(nan, \d+, \d+\) for action '\w+'", err)
    assert "then observation plugin 'rocksample_observation' raised TypeError" in err
    kept_until(out, err, 1, 2, "planning_nan_transition_test")


# 3. an empty set of legal actions ----------------------------------------------------------
def test_an_empty_legal_action_set_names_the_transition_and_the_state(tmp_path, capsys, faulty):
    out = tmp_path / "r"
    status = run(out, "--set", "planning.transition.plugin=empty_legal_test")
    err = capsys.readouterr().err
    assert status == 1
    assert "error: transition plugin 'empty_legal_test' failed" in err
    assert re.search(r"legal_actions returned no action for state \(\d+, ", err)
    assert "return None to allow every action" in err
    kept_until(out, err, 1, 2, "empty_legal_test")


# 4. a plugin that exits while it is imported ----------------------------------------------
def test_a_plugin_that_calls_sys_exit_on_import_is_a_load_failure(tmp_path):
    (tmp_path / "exit_plugin_test.py").write_text("import sys\n\nsys.exit(3)\n")
    info = tmp_path / "exitplugtest-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: exitplugtest\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[pyoppt]\nexiting = exit_plugin_test\n")
    env = dict(os.environ, PYTHONPATH=str(tmp_path), COLUMNS="200")

    def pyoppt(*args):
        return subprocess.run(
            [sys.executable, "-m", "pyoppt.cli", *args],
            capture_output=True,
            text=True,
            cwd=ROOT,
            env=env,
            timeout=120,
        )

    helped = pyoppt("--help")
    assert helped.returncode == 0 and "usage: pyoppt" in helped.stdout
    listed = pyoppt("plugins")
    assert listed.returncode == 0, listed.stderr
    assert "exiting = exit_plugin_test (exitplugtest)" in listed.stdout
    assert "SystemExit: the module called sys.exit(3)" in listed.stdout
    assert "rocksample_transition" in listed.stdout  # the other plugins still load


def test_register_components_that_exits_is_a_load_failure():
    def leave():
        sys.exit(4)

    mod = types.ModuleType("exiting_registration_test")
    mod.pyoppt_register_components = hookimpl(leave)
    pm = PluginManager(load_entry_points=False)
    pm.register_module(mod, package="test-exiting")
    [failure] = pm.registry.failures
    assert failure.package == "test-exiting"
    assert (
        failure.error
        == "pyoppt_register_components raised SystemExit: the module called sys.exit(4)"
    )


# 5. hooks that raise ------------------------------------------------------------------------
HOOK_FAIL = {"hook": None}


def _raise_in(hook: str, episode: int | None = None, step: int | None = None) -> None:
    if HOOK_FAIL["hook"] == hook and (episode in (None, 1)) and (step in (None, 2)):
        raise RuntimeError(f"boom in {hook}")


@pytest.fixture
def bad_hooks():
    mod = types.ModuleType("bad_hooks_test")
    mod.pyoppt_run_start = hookimpl(lambda run: _raise_in("pyoppt_run_start"))
    mod.pyoppt_episode_start = hookimpl(
        lambda run, episode: _raise_in("pyoppt_episode_start", episode)
    )
    mod.pyoppt_after_plan = hookimpl(
        lambda run, episode, step, tree, stats: _raise_in("pyoppt_after_plan", episode, step)
    )
    mod.pyoppt_step_end = hookimpl(
        lambda run, episode, record: _raise_in("pyoppt_step_end", episode, record["step"])
    )
    mod.pyoppt_episode_end = hookimpl(
        lambda run, episode, record: _raise_in("pyoppt_episode_end", episode)
    )
    mod.pyoppt_run_end = hookimpl(lambda run, summary: _raise_in("pyoppt_run_end"))
    manager = default_manager()
    manager.register_module(mod, package="test-bad-hooks")
    yield HOOK_FAIL
    manager.pm.unregister(mod)
    HOOK_FAIL["hook"] = None


@pytest.mark.parametrize(
    "hook,episode,step",
    [
        ("pyoppt_run_start", None, None),
        ("pyoppt_episode_start", 1, 0),
        ("pyoppt_after_plan", 1, 2),
        ("pyoppt_step_end", 1, 2),
        ("pyoppt_episode_end", 1, "last"),
        ("pyoppt_run_end", None, None),
    ],
)
def test_a_hook_that_raises_is_named_with_its_plugin(
    tmp_path, capsys, bad_hooks, hook, episode, step
):
    bad_hooks["hook"] = hook
    out = tmp_path / "r"
    status = run(out)
    err = capsys.readouterr().err
    assert status == 1
    who = f"hook {hook} of plugin 'bad_hooks_test' (package test-bad-hooks)"
    assert f"error: {who} failed in run rocksample_7_8-s1" in err
    assert f"raised RuntimeError: boom in {hook} at test_faults.py:" in err
    assert "Traceback" not in err and "(unknown component)" not in err
    summary = strict(out / "summary.json")[0]
    assert hook in summary["failed"]
    episodes = read_jsonl(out / "episodes.jsonl")
    steps = read_jsonl(out / "steps.jsonl")
    if hook == "pyoppt_run_start":
        assert "failed in run rocksample_7_8-s1: raised" in err
        assert episodes == [] and steps == []
    elif hook == "pyoppt_run_end":  # the whole run is recorded, and its summary names the hook
        assert "failed in run rocksample_7_8-s1: raised" in err
        assert [e["episode"] for e in episodes] == [0, 1] and summary["n_episodes"] == 2
        assert sum(e["steps"] for e in episodes) == len(steps)
    elif step == "last":  # episode 1 ran to its end; its steps are kept, its record is not
        last = [s["step"] for s in steps if s["episode"] == 1][-1]
        assert f"episode 1, step {last}:" in err
        assert [e["episode"] for e in episodes] == [0] and summary["n_episodes"] == 1
    else:  # step_end runs after its step is recorded, the others before it is
        recorded = step + 1 if hook == "pyoppt_step_end" else step
        kept_until(out, err, episode, step, hook, recorded)


class RaisingHooks:
    @hookimpl
    def pyoppt_step_end(self, run, episode, record):
        if episode == 1:
            raise ValueError("an instance's hook")


def test_a_hook_of_a_plugin_object_is_named_by_its_class(tmp_path, capsys):
    plugin = RaisingHooks()
    pm = default_manager().pm
    pm.register(plugin)
    try:
        status = run(tmp_path / "r")
    finally:
        pm.unregister(plugin)
    err = capsys.readouterr().err
    assert status == 1
    assert re.search(r"hook pyoppt_step_end of plugin '[\w.]*RaisingHooks' failed", err), err
    assert "episode 1, step 0: raised ValueError: an instance's hook" in err


def test_a_metric_that_cannot_be_recorded_names_the_hook(tmp_path, capsys):
    mod = types.ModuleType("object_metric_test")
    mod.pyoppt_episode_end = hookimpl(lambda run, episode, record: {"thing": object()})
    manager = default_manager()
    manager.register_module(mod, package="test-object-metric")
    try:
        status = run(tmp_path / "r")
    finally:
        manager.pm.unregister(mod)
    err = capsys.readouterr().err
    assert status == 1
    assert "hook pyoppt_episode_end of plugin " in err and "object_metric_test" in err
    assert "returned a metric that cannot be recorded: cannot record a object value" in err
    assert "failed in run rocksample_7_8-s1, episode 0" in err and "Traceback" not in err


# 6. the records are standard JSON -----------------------------------------------------------
def test_non_finite_numbers_are_recorded_as_null(tmp_path, capsys):
    mod = types.ModuleType("nan_metric_test")
    mod.pyoppt_episode_end = hookimpl(
        lambda run, episode, record: {"nan_metric": float("nan"), "inf_metric": np.float32("inf")}
    )
    manager = default_manager()
    manager.register_module(mod, package="test-nan-metric")
    out = tmp_path / "r"
    try:
        assert main(["run", RS, "--out", str(out), "--runs", "1", *FAST[2:]]) == 0
    finally:
        manager.pm.unregister(mod)
    [episode] = strict(out / "episodes.jsonl")
    assert episode["nan_metric"] is None and episode["inf_metric"] is None
    [summary] = strict(out / "summary.json")  # one episode: no standard error
    assert summary["n_episodes"] == 1 and summary["stderr_discounted_return"] is None
    assert strict(out / "steps.jsonl") and strict(out / "versions.json")
    assert "nan" in capsys.readouterr().out  # the table on the screen still says it


def test_dumps_writes_every_non_finite_number_as_null():
    record = {"a": float("nan"), "b": [1.0, -np.inf], "c": np.array([np.nan, 2.0]), "d": (np.inf,)}
    assert dumps(record) == '{"a":null,"b":[1.0,null],"c":[null,2.0],"d":[null]}'
    assert dumps({"x": 1.5, "y": np.float64(2.0)}) == '{"x":1.5,"y":2.0}'


# 7. files -----------------------------------------------------------------------------------
def test_earlier_records_are_refused_unless_overwrite(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", RS, "--out", str(out), "--runs", "4", *FAST[2:]]) == 0
    before = {name: (out / name).read_bytes() for name in recording.RECORD_FILES}
    capsys.readouterr()
    assert main(["run", RS, "--out", str(out), "--runs", "1", *FAST[2:]]) == 2
    err = capsys.readouterr().err
    n_steps = len(read_jsonl(out / "steps.jsonl"))
    assert err == (
        f"error: {out} holds the records of an earlier run (steps.jsonl: {n_steps} steps, "
        "episodes.jsonl: 4 episodes, summary.json); give another --out, or --overwrite to "
        "replace them\n"
    )
    assert {name: (out / name).read_bytes() for name in recording.RECORD_FILES} == before
    assert main(["run", RS, "--out", str(out), "--runs", "1", "--overwrite", *FAST[2:]]) == 0
    assert len(read_jsonl(out / "episodes.jsonl")) == 1


def test_a_folder_without_records_is_used_as_it_is(tmp_path):
    out = tmp_path / "r"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["run", RS, "--out", str(out), "--runs", "1", *FAST[2:]]) == 0
    assert (out / "notes.txt").read_text() == "mine" and (out / "summary.json").exists()


@pytest.mark.parametrize("case", ["file", "under a file", "read-only"])
def test_an_out_that_cannot_hold_records_is_refused_before_the_run(
    tmp_path, capsys, monkeypatch, case
):
    a_file = tmp_path / "a_file"
    a_file.write_text("keep me")
    if case == "file":
        out, says = a_file, "it is a file, not a folder"
    elif case == "under a file":
        out, says = a_file / "run", f"{a_file} is a file, so no folder can be made under it"
    else:
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o555)
        if os.geteuid() == 0:  # root may write there all the same: the system says no instead
            real = os.access
            monkeypatch.setattr(
                os,
                "access",
                lambda p, mode, **kw: (
                    False if str(p).startswith(str(locked)) else real(p, mode, **kw)
                ),
            )
        out, says = locked / "run", f"{locked} is read-only"
    status = main(["run", RS, "--out", str(out), *FAST])
    err = capsys.readouterr().err
    assert status == 2
    assert err == f"error: cannot write the records to {out}: {says}\n"
    assert a_file.read_text() == "keep me"


def test_a_folder_the_recorder_cannot_open_is_refused_before_the_run(tmp_path, capsys, monkeypatch):
    def refuse(path):
        raise PermissionError(errno.EACCES, "Permission denied", str(path))

    monkeypatch.setattr(recording, "_open_append", refuse)
    out = tmp_path / "r"
    status = main(["run", RS, "--out", str(out), *FAST])
    err = capsys.readouterr().err
    assert status == 2
    assert err == f"error: cannot write the records to {out}: steps.jsonl: Permission denied\n"


class FullDisk:
    """A records file on a disk with ``room`` bytes left: the write that does not fit writes
    what fits and raises ENOSPC, and so does the close that would flush it again."""

    def __init__(self, path: Path, room: int) -> None:
        self._f = open(path, "a", encoding="utf-8")
        self.room, self.full = room, False

    def write(self, text: str) -> int:
        if len(text) > self.room:
            self._f.write(text[: self.room])
            self.room, self.full = 0, True
            raise OSError(errno.ENOSPC, "No space left on device")
        self.room -= len(text)
        return self._f.write(text)

    def flush(self) -> None:
        self._f.flush()

    def close(self) -> None:
        self._f.close()
        if self.full:
            raise OSError(errno.ENOSPC, "No space left on device")


def test_a_disk_that_fills_up_mid_run_keeps_every_line_before(tmp_path, capsys, monkeypatch):
    reference = tmp_path / "reference"
    assert run(reference) == 0
    lines = (reference / "steps.jsonl").read_text().splitlines(keepends=True)
    first = [json.loads(line)["episode"] for line in lines].count(0)
    room = sum(len(line) for line in lines[: first + 2]) + 40  # full in episode 1, step 2
    real = recording._open_append
    monkeypatch.setattr(
        recording,
        "_open_append",
        lambda path: FullDisk(path, room) if path.name == "steps.jsonl" else real(path),
    )
    out = tmp_path / "r"
    capsys.readouterr()
    status = run(out)
    gc.collect()  # a file left open would complain now
    err = capsys.readouterr().err
    assert status == 1
    assert err == (
        f"error: writing {out / 'steps.jsonl'} failed (in run rocksample_7_8-s1, episode 1, "
        "step 2): No space left on device; every line written before it is kept\n"
        f"records so far are in {out}\n"
    )
    steps = read_jsonl(out / "steps.jsonl")  # the line cut short is skipped
    expected = [json.loads(line) for line in lines[: first + 2]]
    assert [(s["episode"], s["step"], s["action"]) for s in steps] == [
        (s["episode"], s["step"], s["action"]) for s in expected
    ]
    assert [e["episode"] for e in read_jsonl(out / "episodes.jsonl")] == [0]
    summary = strict(out / "summary.json")[0]
    assert summary["n_episodes"] == 1 and "No space left on device" in summary["failed"]


def test_a_summary_that_cannot_be_written_keeps_the_one_before(tmp_path, capsys, monkeypatch):
    real = recording.write_json_atomic
    calls = {"summary": 0}

    def fill(path, data):
        if path.name == "summary.json":
            calls["summary"] += 1
            if calls["summary"] > 1:
                raise OSError(errno.ENOSPC, "No space left on device")
        real(path, data)

    monkeypatch.setattr(recording, "write_json_atomic", fill)
    out = tmp_path / "r"
    status = run(out)
    err = capsys.readouterr().err
    assert status == 1
    assert err.startswith(
        f"error: writing {out / 'summary.json'} failed (in run rocksample_7_8-s1, episode 1): "
        "No space left on device; the summary written before it is kept\n"
    )
    assert "Traceback" not in err
    summary = strict(out / "summary.json")[0]
    assert summary["n_episodes"] == 1 and "failed" not in summary
    assert [e["episode"] for e in read_jsonl(out / "episodes.jsonl")] == [0, 1]
    assert not (out / "summary.json.tmp").exists()


def test_the_summary_says_what_success_means_and_the_problems_own_counts():
    from pyoppt.running.recording import summarise

    eps = [
        {
            "discounted_return": 1.0,
            "return": 1.0,
            "steps": 3,
            "success": True,
            "planning_cpu_s": 0.1,
            "search_episodes": 30,
            "collisions": 2,
            "grasped": True,
            "wall_down_step": None,
            "start_state": [0, 1],
        },
        {
            "discounted_return": 0.0,
            "return": 0.0,
            "steps": 5,
            "success": False,
            "planning_cpu_s": 0.1,
            "search_episodes": 50,
            "collisions": 0,
            "grasped": False,
            "wall_down_step": 4,
            "start_state": [1, 1],
        },
    ]
    s = summarise(eps)
    assert s["metrics"] == {"collisions": 1.0, "grasped": 0.5, "wall_down_step": 4.0}
    # and as counts where they are: grasped in 1 of 2, 2 collisions in all; a step has none
    assert s["counts"] == {
        "collisions": {"episodes": 2, "total": 2},
        "grasped": {"episodes": 2, "yes": 1},
    }
    from rich.console import Console

    from pyoppt.cli import print_summary

    console = Console(width=100, record=True)
    print_summary(console, "movo", {**s, "success_means": "grasped"})
    table = console.export_text()
    assert "grasped (success rate)" in table and "50.0% (1 of 2)" in table
    assert "grasped (episodes)" in table and "1 of 2" in table
    assert "collisions (in all)" in table and "2 (1 per episode)" in table
    assert "wall down step (mean per episode)" in table


def test_a_run_summary_names_success_in_the_problems_words(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "rs"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "pyoppt.cli",
            "run",
            str(root / "problems" / "rocksample_7_8.toml"),
            "--runs",
            "2",
            "--out",
            str(out),
            "--set",
            "solver.options.episodes=200",
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert "exited east (success rate)" in r.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success_means"] == "exited east" and summary["metrics"] == {}
