"""ABT's ``workers`` option: root-parallel search in forked worker processes
(:mod:`pyoppt.solvers.abt.parallel`). One worker is the in-process solver as it was; more are
reproducible at a fixed episode budget, merge their roots by summed visits and visit-weighted
values, count every worker's CPU, leave no process behind and report a plugin's failure inside
a worker as the one-process path does."""

from __future__ import annotations

import json
import multiprocessing
import os
import random
import signal
import threading
import time
import types
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError
from tiger_model import build_tiger

from pyoppt import hookimpl
from pyoppt.cli import main
from pyoppt.contracts.registry import default_manager
from pyoppt.solvers.abt import ABT
from pyoppt.solvers.abt.parallel import ParallelABT, merge_entries, merge_stats, shares

pytestmark = pytest.mark.skipif(
    "fork" not in multiprocessing.get_all_start_methods(), reason="workers > 1 needs fork"
)

ROOT = Path(__file__).resolve().parents[1]
TAG = str(ROOT / "problems" / "tag.toml")
RS = str(ROOT / "problems" / "rocksample_7_8.toml")


def tiger_solver(workers: int, episodes: int = 200) -> ABT:
    options = ABT.Options(episodes=episodes, ucb_c=100.0, min_particles=300, workers=workers)
    return ABT(options, build_tiger())


def records(out: Path) -> tuple[list[float], list[str]]:
    episodes = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    steps = [json.loads(line) for line in (out / "steps.jsonl").read_text().splitlines()]
    return [e["discounted_return"] for e in episodes], [s["action"] for s in steps]


def no_workers_left() -> bool:
    return not [p for p in multiprocessing.active_children() if "abt-worker" in p.name]


# options -------------------------------------------------------------------------------------
@pytest.mark.parametrize("value,says", [(0, "greater than or equal to 1"), (65, "less than")])
def test_workers_is_bounded(value, says):
    with pytest.raises(ValidationError, match=says):
        ABT.Options(workers=value)


def test_a_bad_worker_count_is_named_in_the_problem_file(capsys):
    status = main(["check", TAG, "--set", "solver.options.workers=0"])
    err = capsys.readouterr().err
    assert status == 2
    assert "solver.options.workers" in err and "greater than or equal to 1" in err


def test_one_worker_is_the_in_process_solver_as_it_was():
    """workers = 1 builds the ABT class itself and plans as it did before the option existed:
    these are the root statistics of six Tiger steps at commit 762dbf9."""
    solver = tiger_solver(1)
    assert type(solver) is ABT and type(tiger_solver(2)) is ParallelABT
    solver.reset(np.random.default_rng(5))
    seen = []
    for t, obs in enumerate([(0,), (1,), (0,), (0,), (1,), (0,)]):
        action, stats = solver.plan(30 - t)
        seen.append(
            (action, [(v["action"], v["visits"], v["value"]) for v in stats["action_values"]])
        )
        solver.update(action, obs)
    assert seen == [
        (
            0,
            [
                ("listen", 124, -26.679716),
                ("open_right", 47, -41.489362),
                ("open_left", 29, -50.689655),
            ],
        ),  # noqa: E501
        (
            2,
            [
                ("open_right", 169, -13.431953),
                ("listen", 96, -20.095247),
                ("open_left", 9, -75.555556),
            ],
        ),  # noqa: E501
        (0, [("listen", 114, -1.0), ("open_right", 82, -4.756098), ("open_left", 4, -100.0)]),
        (2, [("open_right", 131, 7.480916), ("listen", 65, -1.0), ("open_left", 4, -100.0)]),
        (2, [("open_right", 124, 5.564516), ("listen", 72, -1.0), ("open_left", 4, -100.0)]),
        (2, [("open_right", 120, 4.5), ("listen", 76, -1.0), ("open_left", 4, -100.0)]),
    ]


# the merge -----------------------------------------------------------------------------------
def test_shares_split_the_budget_first_workers_first():
    assert shares(300, 2) == [150, 150]
    assert shares(301, 3) == [101, 100, 100]
    assert shares(1, 3) == [1, 0, 0]


def test_merge_sums_visits_and_weights_values_by_them():
    merged = merge_entries([[(1, 3, 2.0), (0, 1, -1.0)], [(1, 1, 6.0)], [(2, 0, 5.0)]])
    assert [(e[2], e[1], e[0]) for e in merged] == [(0, 1, -1.0), (1, 4, 3.0), (2, 0, 5.0)]
    stats = merge_stats(
        [
            {"a": 1, "belief_rounds": 2, "reused_subtree": True, "belief_event": None},
            {"a": 2, "belief_rounds": 5, "reused_subtree": False, "belief_event": "x"},
        ]
    )
    assert stats["a"] == 3 and stats["belief_rounds"] == 5 and stats["reused_subtree"] is False


def test_the_merged_root_is_the_workers_roots_summed():
    """The workers plan as in-process ABTs with the streams the parallel solver derives
    (module doc); its root holds their visits summed and values weighted by visits."""
    solver = tiger_solver(2, episodes=301)
    try:
        solver.reset(np.random.default_rng(7))
        action, stats = solver.plan(30)
    finally:
        solver.close()
    rng = np.random.default_rng(7)
    rng.integers(2**63)  # the parent's own stream
    seeds = np.random.SeedSequence(int(rng.integers(2**63))).spawn(2)
    roots = []
    for seed, share in zip(seeds, [151, 150]):
        one = ABT(ABT.Options(episodes=share, ucb_c=100.0, min_particles=300), build_tiger())
        one.reset(np.random.default_rng(seed))
        assert one.plan(30)[1]["episodes"] == share
        roots.append({e[2]: (e[1], e[0]) for e in one.root.entries})
    names = ("listen", "open_left", "open_right")
    expected = {}
    for a in set(roots[0]) | set(roots[1]):
        parts = [r[a] for r in roots if a in r]
        n = sum(p[0] for p in parts)
        expected[names[a]] = (n, sum(p[0] * p[1] for p in parts) / n)
    got = {v["action"]: (v["visits"], v["value"]) for v in stats["action_values"]}
    assert got.keys() == expected.keys()
    for name, (n, q) in expected.items():
        assert got[name][0] == n and got[name][1] == pytest.approx(q, abs=1e-6)
    best = max(expected, key=lambda k: (expected[k][1], expected[k][0]))
    assert names[action] == best
    assert stats["episodes"] == 301 and stats["workers_episodes"] == [151, 150]
    assert stats["root_visits"] == 301 and stats["root_particles"] == 600


def test_planning_cpu_counts_every_worker():
    solver = tiger_solver(2, episodes=6000)
    try:
        solver.reset(np.random.default_rng(1))
        t0 = time.process_time()
        _action, stats = solver.plan(30)
        own = time.process_time() - t0
        belief = solver.belief()
    finally:
        solver.close()
    assert stats["workers_cpu_s"] > 0
    assert stats["planning_cpu_s"] >= stats["workers_cpu_s"] > own
    assert len(belief) == 600  # both workers' particles


# runs ----------------------------------------------------------------------------------------
def run_tag(out: Path, *extra: str) -> int:
    return main(
        ["run", TAG, "--out", str(out), "--runs", "2", "--quiet"]
        + ["--set", "solver.options.episodes=300", "--set", "problem.steps=12", *extra]
    )


def test_two_workers_are_reproducible_and_leave_no_process(tmp_path):
    for name in ("a", "b"):
        assert run_tag(tmp_path / name, "--set", "solver.options.workers=2") == 0
        assert no_workers_left()
    a, b = records(tmp_path / "a"), records(tmp_path / "b")
    assert a == b and len(a[1]) > 2
    steps = [json.loads(x) for x in (tmp_path / "a" / "steps.jsonl").read_text().splitlines()]
    assert all(s["solver"]["workers_episodes"] == [150, 150] for s in steps)
    episodes = [json.loads(x) for x in (tmp_path / "a" / "episodes.jsonl").read_text().split()]
    for e in episodes:
        cpu = sum(s["solver"]["workers_cpu_s"] for s in steps if s["episode"] == e["episode"])
        assert e["planning_cpu_s"] >= cpu  # the run's record counts the workers' CPU too


def test_model_changes_reach_every_worker(tmp_path):
    out = tmp_path / "c"
    status = main(
        ["run", str(ROOT / "problems" / "tag_changes.toml"), "--out", str(out), "--quiet"]
        + ["--runs", "1", "--set", "solver.options.episodes=300"]
        + ["--set", "solver.options.workers=2"]
    )
    assert status == 0 and no_workers_left()
    steps = [json.loads(x) for x in (out / "steps.jsonl").read_text().splitlines()]
    changed = [s["changes"]["solver"] for s in steps if "changes" in s]
    assert changed and all(c["on_change"] == "adapt" for c in changed)
    assert sum(c["histories_revised"] for c in changed) > 0


def _failing_reward_class():
    from pyoppt_classic.rocksample import RockSampleReward

    class PlanningRewardFails(RockSampleReward):
        name = "planning_reward_fails_test"

        def reward(self, state, action, next_state, info):
            if self.context.role == "planning":
                raise RuntimeError("the reward broke")
            return super().reward(state, action, next_state, info)

    return PlanningRewardFails


@pytest.fixture
def failing_reward():
    cls = _failing_reward_class()
    mod = types.ModuleType("failing_reward_test")
    mod.pyoppt_register_components = hookimpl(lambda: [cls])
    manager = default_manager()
    manager.register_module(mod, package="test-failing-reward")
    yield cls.name
    manager.pm.unregister(mod)
    manager.registry.components[cls.kind].pop(cls.name, None)


def test_a_plugin_failing_in_a_worker_is_reported_as_in_process(tmp_path, capsys, failing_reward):
    lines = {}
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        status = main(
            ["run", RS, "--out", str(out), "--runs", "1", "--quiet"]
            + ["--set", "solver.options.episodes=50", "--set", f"solver.options.workers={workers}"]
            + ["--set", f"planning.reward.plugin={failing_reward}"]
        )
        err = capsys.readouterr().err
        assert status == 1 and "Traceback" not in err
        assert no_workers_left()
        lines[workers] = [x for x in err.splitlines() if x.startswith("error:")]
    assert lines[1] == lines[2] and len(lines[1]) == 1
    where = "failed in run rocksample_7_8-s1, episode 0, step 0"
    assert f"reward plugin '{failing_reward}' {where}" in lines[2][0]
    assert "raised RuntimeError: the reward broke at test_abt_parallel.py:" in lines[2][0]


def test_a_worker_that_dies_is_named_and_the_others_end():
    solver = tiger_solver(2)
    try:
        solver.reset(np.random.default_rng(1))
        pool = solver._pool
        assert pool is not None
        os.kill(pool.procs[1].pid, signal.SIGKILL)
        with pytest.raises(Exception, match="worker process 1 of 2 ended without answering"):
            solver.plan(30)
    finally:
        solver.close()
    assert no_workers_left()


def test_ctrl_c_mid_step_ends_the_workers(tmp_path, capsys):
    """A Ctrl-C while the workers search: the run stops, its records are kept, and the busy
    workers are terminated rather than waited for."""
    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals reach the main thread only")
    timer = threading.Timer(1.5, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        status = main(
            ["run", RS, "--out", str(tmp_path / "i"), "--runs", "1", "--quiet"]
            + ["--set", "solver.options.planning_time=5", "--set", "solver.options.workers=2"]
        )
    finally:
        timer.cancel()
    assert status == 130 and "interrupted" in capsys.readouterr().err
    assert no_workers_left()


def test_worker_streams_differ_and_the_parent_keeps_its_own():
    solver = tiger_solver(2)
    try:
        solver.reset(np.random.default_rng(3))
        assert isinstance(solver.rand, random.Random)
        belief = solver.belief()
        tree = solver.tree()
        solver.plan(30)
        assert solver.tree().size() > tree.size() >= 2
        assert len(solver.tree().root.actions) == 3
    finally:
        solver.close()
        solver.close()  # twice is harmless
    assert len(belief) == 600 and no_workers_left()


def test_a_daemonic_process_is_refused_workers_clearly(monkeypatch):
    """multiprocessing forbids a daemonic process children: said plainly, before any fork."""
    monkeypatch.setitem(multiprocessing.current_process()._config, "daemon", True)
    solver = tiger_solver(2)
    with pytest.raises(Exception, match="daemonic process.*set solver.options.workers = 1"):
        solver.reset(np.random.default_rng(1))
    assert no_workers_left()


def test_without_fork_workers_are_refused_when_built(monkeypatch):
    monkeypatch.setattr(multiprocessing, "get_all_start_methods", lambda: ["spawn"])
    with pytest.raises(ValueError, match="needs processes started by fork"):
        tiger_solver(2)
