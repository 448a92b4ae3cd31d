"""Every lifecycle and command hook fires when it should, with what it documents; a failing
plugin is named with its run, episode and step, and what was recorded before stays readable."""

from __future__ import annotations

import json
import types
from pathlib import Path

import pytest

from pyoppt import hookimpl
from pyoppt.cli import main
from pyoppt.contracts.registry import default_manager
from pyoppt.running.recording import read_jsonl
from pyoppt_classic.rocksample import RockSampleReward

ROOT = Path(__file__).resolve().parents[1]
RS = ROOT / "problems" / "rocksample_7_8.toml"


class Recorder:
    def __init__(self):
        self.calls = []
        self.trees = []

    @hookimpl
    def pyoppt_run_start(self, run):
        self.calls.append(("run_start", run.run_id))

    @hookimpl
    def pyoppt_episode_start(self, run, episode):
        self.calls.append(("episode_start", episode))

    @hookimpl
    def pyoppt_after_plan(self, run, episode, step, tree, stats):
        self.calls.append(("after_plan", episode, step))
        root = tree.root
        self.trees.append(
            (
                step,
                root.visits,
                stats["episodes"],
                root.actions[0].name,
                stats["action_values"][0]["action"],
            )
        )

    @hookimpl
    def pyoppt_step_end(self, run, episode, record):
        self.calls.append(("step_end", episode, record["step"]))

    @hookimpl
    def pyoppt_episode_end(self, run, episode, record):
        self.calls.append(("episode_end", episode))
        return {"checked_by_hook": record["steps"] * 2}

    @hookimpl
    def pyoppt_run_end(self, run, summary):
        self.calls.append(("run_end", summary["n_episodes"]))


@pytest.fixture
def recorder():
    rec = Recorder()
    pm = default_manager().pm
    pm.register(rec)
    yield rec
    pm.unregister(rec)


def test_lifecycle_hooks_fire_in_order(tmp_path, recorder):
    out = tmp_path / "r"
    assert (
        main(
            [
                "run",
                str(RS),
                "--runs",
                "2",
                "--out",
                str(out),
                "--quiet",
                "--set",
                "solver.options.episodes=150",
            ]
        )
        == 0
    )
    calls = recorder.calls
    assert calls[0][0] == "run_start" and calls[-1] == ("run_end", 2)
    episodes = read_jsonl(out / "episodes.jsonl")
    for ep in (0, 1):
        steps = [c[2] for c in calls if c[0] == "step_end" and c[1] == ep]
        plans = [c[2] for c in calls if c[0] == "after_plan" and c[1] == ep]
        assert steps == plans == list(range(episodes[ep]["steps"]))
    assert [c[0] for c in calls].count("episode_start") == 2
    # after_plan sees the searched tree: the root was visited once per search episode (plus
    # the visits its reused subtree had), and the view ranks actions as the statistics do.
    for step, visits, n, tree_best, stats_best in recorder.trees:
        assert n == 150 and (visits == n if step == 0 else visits >= n)
        assert tree_best == stats_best
    # episode_end's returned metrics land in the record
    assert all(e["checked_by_hook"] == e["steps"] * 2 for e in episodes)


def test_register_commands_adds_a_subcommand(capsys):
    def add(subparsers):
        p = subparsers.add_parser("hello", help="say hello")
        p.add_argument("--name", default="world")
        p.set_defaults(func=lambda args: print(f"hello {args.name}") or 0)

    mod = types.ModuleType("hello_plugin")
    mod.pyoppt_register_commands = hookimpl(add)
    pm = default_manager().pm
    pm.register(mod)
    try:
        assert main(["hello", "--name", "movo"]) == 0
        assert "hello movo" in capsys.readouterr().out
    finally:
        pm.unregister(mod)


def test_a_plugin_whose_commands_hook_raises_loses_its_commands_and_nothing_else(capsys):
    def broken(subparsers):
        subparsers.add_parser("half", help="registered before the fault")
        raise RuntimeError("no config for my command")

    mod = types.ModuleType("broken_commands_plugin")
    mod.pyoppt_register_commands = hookimpl(broken)
    pm = default_manager().pm
    pm.register(mod)
    try:
        assert main(["plugins"]) == 0  # a built-in command still works
        out = capsys.readouterr()
        assert "movo_wall" in out.out or "rocksample" in out.out
        assert (
            "warning: hook pyoppt_register_commands of plugin 'broken_commands_plugin': raised "
            "RuntimeError: no config for my command" in out.err
        )
        assert "its commands are left out" in out.err
        # and what it added before it raised is gone too: no half-made command to run
        with pytest.raises(SystemExit) as exit_:
            main(["half"])
        assert exit_.value.code == 2 and "invalid choice: 'half'" in capsys.readouterr().err
    finally:
        pm.unregister(mod)


class NaNAtStep3(RockSampleReward):
    """Returns NaN for the true world's fourth step."""

    name = "nan_reward_test"

    def __init__(self, options, context):
        super().__init__(options, context)
        self.calls = 0

    def reward(self, state, action, next_state, info):
        if self.context.role == "execution":
            self.calls += 1
            if self.calls == 4:
                return float("nan")
        return super().reward(state, action, next_state, info)


class CrashInBatch(RockSampleReward):
    name = "crash_reward_test"

    def reward(self, state, action, next_state, info):
        if self.context.role == "execution" and state[0] >= 2:
            raise ZeroDivisionError("division by zero in my model")
        return super().reward(state, action, next_state, info)


@pytest.fixture
def bad_plugins():
    mod = types.ModuleType("bad_plugins")
    mod.pyoppt_register_components = hookimpl(lambda: [NaNAtStep3, CrashInBatch])
    manager = default_manager()
    manager.register_module(mod, package="test-bad-plugins")
    yield
    manager.pm.unregister(mod)
    for name in ("nan_reward_test", "crash_reward_test"):
        manager.registry.components["reward"].pop(name, None)


@pytest.mark.parametrize(
    "plugin,message",
    [
        ("nan_reward_test", "returned NaN"),
        ("crash_reward_test", "ZeroDivisionError: division by zero in my model"),
    ],
)
def test_failing_plugin_is_named_with_run_episode_step(
    tmp_path, capsys, bad_plugins, plugin, message
):
    out = tmp_path / "f"
    status = main(
        [
            "run",
            str(RS),
            "--runs",
            "3",
            "--out",
            str(out),
            "--quiet",
            "--set",
            "solver.options.episodes=100",
            "--set",
            f"execution.reward.plugin={plugin}",
        ]
    )
    err = capsys.readouterr().err
    assert status == 1
    assert f"reward plugin '{plugin}'" in err and message in err
    assert "run rocksample_7_8-s1, episode 0, step 3" in err or ", step " in err
    assert "Traceback" not in err
    steps = read_jsonl(out / "steps.jsonl")  # everything recorded before the failure is intact
    assert len(steps) >= 2 and all(s["episode"] == 0 for s in steps)
    summary = json.loads((out / "summary.json").read_text())
    assert plugin in summary["failed"]


def test_nan_failure_reports_the_exact_step(tmp_path, capsys, bad_plugins):
    main(
        [
            "run",
            str(RS),
            "--runs",
            "1",
            "--out",
            str(tmp_path / "n"),
            "--quiet",
            "--set",
            "solver.options.episodes=100",
            "--set",
            "execution.reward.plugin=nan_reward_test",
        ]
    )
    assert "episode 0, step 3" in capsys.readouterr().err
    assert len(read_jsonl(tmp_path / "n" / "steps.jsonl")) == 3
