"""tools/bench/pomdp_py_compare.py: the pure counting and summary functions (pomdp_py is not
needed: the POMCP tree is imitated by plain objects with the same two attributes)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location(
    "pomdp_py_compare", ROOT / "tools" / "bench" / "pomdp_py_compare.py"
)
assert _spec is not None and _spec.loader is not None
cmp = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cmp)


def step(child: object | None = "node") -> tuple:
    """One element of an ABT history's path: (node, entry, reward, child, next state)."""
    return (None, None, 0.0, child, None)


def test_abt_counts_every_path_step_and_each_leaf_estimate() -> None:
    paths = [
        [step(), step(), step()],  # ends on a new leaf: 3 model steps, one estimate
        [step(), step(None)],  # ends in a terminal state: no estimate
        [step()] * 5,  # reaches the depth limit, which is not the horizon: an estimate
    ]
    assert cmp.abt_step_counts(paths, depth_limit=5, horizon_cut=False) == {
        "model_steps": 10,
        "leaf_estimates": 2,
        "terminal_ends": 1,
    }
    # when the depth limit is the horizon, an episode reaching it is valued 0, not estimated
    assert cmp.abt_step_counts(paths, depth_limit=5, horizon_cut=True)["leaf_estimates"] == 1
    assert cmp.abt_step_counts([], 5, False) == {
        "model_steps": 0,
        "leaf_estimates": 0,
        "terminal_ends": 0,
    }


class Q:
    def __init__(self, visits: int, children: dict | None = None) -> None:
        self.num_visits, self.children = visits, children or {}


class V:
    def __init__(self, children: dict) -> None:
        self.children = children


def test_pomcp_tree_visits_sums_qnode_visits_above_their_initial_count() -> None:
    # root (depth 0) -a-> Q(3 + init) -o-> V (depth 1) -b-> Q(2 + init) -o-> V (depth 2) -c-> Q
    leaf = V({"c": Q(1 + 1)})
    mid = V({"b": Q(2 + 1, {"o": leaf})})
    root = V({"a": Q(3 + 1, {"o": mid}), "untried": Q(1)})
    assert cmp.pomcp_tree_visits(root, max_depth=5, num_visits_init=1) == (6, 0)
    # with max_depth 2, the step taken from the depth-2 node went past the limit
    assert cmp.pomcp_tree_visits(root, max_depth=2, num_visits_init=1) == (6, 1)
    assert cmp.pomcp_tree_visits(None, 5, 1) == (0, 0)


def test_pomcp_step_counts_every_simulation_runs_to_max_depth() -> None:
    counts = cmp.pomcp_step_counts(sims=10, max_depth=30, before=(100, 0), after=(140, 2))
    # 10 simulations of 30 steps, two of which took one more tree step past max_depth
    assert counts == {"model_steps": 302, "tree_steps": 40, "rollout_steps": 262}


def episode(**kw: float) -> dict:
    base = {"discounted_return": 1.0, "steps": 2, "search_episodes": 100, "planning_cpu_s": 0.5}
    return base | kw


def test_summarise_adds_model_step_rates_only_when_every_episode_has_them() -> None:
    eps = [
        episode(discounted_return=1.0, model_steps=400, tree_steps=100, rollout_steps=300),
        episode(discounted_return=3.0, model_steps=200, tree_steps=50, rollout_steps=150),
    ]
    s = cmp.summarise(eps)
    assert s["mean_discounted_return"] == 2.0
    assert s["sims_per_cpu_s"] == 200.0  # 200 simulations in 1 CPU s
    assert s["model_steps_per_cpu_s"] == 600.0
    assert s["model_steps_per_sim"] == 3.0
    assert s["model_steps_per_step"] == 150.0
    assert s["tree_steps_per_sim"] == 0.75 and s["rollout_steps_per_sim"] == 2.25
    assert "leaf_estimates_per_sim" not in s
    assert "model_steps_per_cpu_s" not in cmp.summarise([episode(model_steps=1), episode()])


def test_ratios_skip_missing_and_nan_rates() -> None:
    a = {"sims_per_cpu_s": 60_000.0, "model_steps_per_cpu_s": 300_000.0}
    b = {"sims_per_cpu_s": 4_000.0, "model_steps_per_cpu_s": 120_000.0}
    assert cmp.ratios(a, b) == {"sims_per_cpu_s": 15.0, "model_steps_per_cpu_s": 2.5}
    assert cmp.ratios(a, {"sims_per_cpu_s": math.nan}) == {}


def test_overlap_fraction_merges_the_other_side_intervals() -> None:
    assert cmp.overlap_fraction((0.0, 10.0), [(2.0, 4.0), (3.0, 6.0), (8.0, 20.0)]) == 0.6
    assert cmp.overlap_fraction((0.0, 10.0), []) == 0.0
    assert cmp.overlap_fraction((5.0, 5.0), [(0.0, 10.0)]) == 0.0


def test_episode_counts_sum_the_solver_statistics_per_episode() -> None:
    steps = [
        {"episode": 0, "solver": {"model_steps": 5, "leaf_estimates": 2, "terminal_ends": 0}},
        {"episode": 0, "solver": {"model_steps": 7, "leaf_estimates": 1, "terminal_ends": 1}},
        {"episode": 1, "solver": {"model_steps": 3}},
        {"episode": 2, "invalidated": True},  # no search at a step a change ended the run on
    ]
    got = cmp.episode_counts(steps)
    assert got[0] == {
        "model_steps": 12,
        "leaf_estimates": 3,
        "terminal_ends": 1,
        "step_model_steps": [5, 7],
    }
    assert got[1]["model_steps"] == 3 and got[1]["leaf_estimates"] is None
    assert 2 not in got


@pytest.mark.parametrize("text", ["rocksample.max_depth=90", "tag.exploration_const=5"])
def test_pomcp_overrides_parse(text: str) -> None:
    prob, rest = text.split(".", 1)
    key, value = rest.split("=")
    assert cmp.parse_pomcp_overrides([text])[prob][key] == float(value)
