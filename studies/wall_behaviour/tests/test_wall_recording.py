"""With the study's package installed, every MOVO episode record carries the claim-3 fields,
the same as computed from the run's own step records; other problems' records are left alone.
And the package is a plugin like any other: its entry point names the hooks."""

from __future__ import annotations

import tomllib

from wall_helpers import ROOT, STUDY

from pyoppt.problem.config import load_problem
from pyoppt.running.recording import read_jsonl
from pyoppt.running.runner import run
from pyoppt_wall_study import plugin
from pyoppt_wall_study.context import FIELDS, wall_context


def _manager():
    from pyoppt.contracts.registry import PluginManager

    manager = PluginManager()  # the installed plugins: MOVO's components, Tag's
    if not manager.pm.is_registered(plugin):  # the study itself may be installed too
        manager.register_module(plugin)
    return manager


def test_a_movo_run_records_the_claim_3_fields_of_its_steps(tmp_path):
    manager = _manager()
    loaded = load_problem(
        ROOT / "problems" / "movo_2arm.toml",
        [
            "problem.steps=6",
            "solver.options.episodes=30",
            "solver.options.min_particles=100",
            "planning.initial_belief.options.object_xy=[0.9,0.06]",
        ],
        registry=manager.registry,
    )
    run(loaded, runs=2, seed=3, out=tmp_path, hook=manager.hook)
    episodes = read_jsonl(tmp_path / "episodes.jsonl")
    steps = read_jsonl(tmp_path / "steps.jsonl")
    assert len(episodes) == 2
    for ep in episodes:
        mine = sorted((s for s in steps if s["episode"] == ep["episode"]), key=lambda s: s["step"])
        assert all(s["belief_mean"] is not None for s in mine)
        expected = wall_context(
            [s["state"] for s in mine],
            [s["action_index"] for s in mine],
            [s["next_state"] for s in mine],
            [s["belief_mean"] for s in mine],
        )
        assert {k: ep[k] for k in FIELDS} == expected
        # the MOVO plugin's own fields are there as before
        assert "wall_down_step" in ep and "collisions" in ep
    assert not plugin._STEPS  # nothing is kept once the episodes ended


def test_other_problems_records_are_left_alone(tmp_path):
    manager = _manager()
    loaded = load_problem(
        ROOT / "problems" / "tag.toml",
        ["problem.steps=3", "solver.options.episodes=20"],
        registry=manager.registry,
    )
    run(loaded, runs=1, seed=1, out=tmp_path, hook=manager.hook)
    (ep,) = read_jsonl(tmp_path / "episodes.jsonl")
    assert not set(FIELDS) & set(ep)


def test_the_entry_point_names_the_plugin_module_and_its_hooks():
    project = tomllib.loads((STUDY / "pyproject.toml").read_text())["project"]
    assert project["entry-points"]["pyoppt"] == {"wall_behaviour": "pyoppt_wall_study.plugin"}
    for hook in ("pyoppt_sweep_figures", "pyoppt_step_end", "pyoppt_episode_end"):
        assert hasattr(getattr(plugin, hook), "pyoppt_impl"), hook
