"""ABT's search, backup, tree reuse and belief update, on the Tiger model."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from tiger_model import build_tiger

from pyoppt.solvers.abt import ABT
from pyoppt.solvers.abt.tree import N, Q


@pytest.fixture
def tiger():
    return build_tiger()


LISTEN, OPEN_LEFT, OPEN_RIGHT = 0, 1, 2


def solver(model, **opts):
    opts.setdefault("episodes", 2000)
    opts.setdefault("ucb_c", 100.0)
    opts.setdefault("min_particles", 500)
    s = ABT(ABT.Options(**opts), model)
    s.reset(np.random.default_rng(7))
    return s


def test_untried_actions_come_first(tiger):
    s = solver(tiger, episodes=3)
    s.plan(30)
    assert sorted(e[2] for e in s.root.entries) == [0, 1, 2]
    assert all(e[N] == 1 for e in s.root.entries)


def test_backup_gives_exact_one_step_values(tiger):
    # From the uniform prior, opening a door is worth (10 - 100) / 2 = -45 in expectation.
    s = solver(tiger, episodes=20000)
    s.plan(30)
    opened = [e for e in s.root.entries if e[2] != LISTEN]
    for e in opened:
        # Each open episode ends at once, so Q is the sample mean of +10 / -100 draws.
        assert e[Q] == pytest.approx(-45.0, abs=3 * 55 / math.sqrt(e[N]) + 1e-9)
    listen = s.root.entry(LISTEN)
    assert listen[Q] > max(e[Q] for e in opened)


def test_same_seed_same_budget_same_results(tiger):
    def trace():
        s = solver(tiger, episodes=500)
        out = []
        state, rand = (0, 0), random.Random(3)
        for t in range(10):
            a, stats = s.plan(30 - t)
            state2, o, r, term, _ = tiger.simulate(state, a, rand)
            out.append((a, o, stats["action_values"], stats["tree_size"]))
            if term:
                break
            s.update(a, o)
            state = state2
        return out

    assert trace() == trace()


def test_tree_below_action_and_observation_is_reused(tiger):
    s = solver(tiger)
    s.plan(30)
    child = s.root.entry(LISTEN)[3][(0,)]
    visits = child.n
    stats = s.update(LISTEN, (0,))
    assert s.root is child and s.root.n == visits
    assert stats["reused_subtree"] is True


def test_reset_can_start_from_a_given_belief(tiger):
    s = solver(tiger)
    s.reset(np.random.default_rng(1), [(1, 0)] * 50)
    assert s.root.particles == [(1, 0)] * 50 and s.root.n == 0 and not s.root.entries
    assert sorted(s.root.untried) == list(range(s.n_actions))
    s.plan(30)
    assert s.root.n == 2000


def test_without_tree_reuse_each_step_searches_from_a_fresh_root(tiger):
    s = solver(tiger, reuse_tree=False)
    s.plan(30)
    child = s.root.entry(LISTEN)[3][(0,)]
    stats = s.update(LISTEN, (0,))
    assert s.root is not child and s.root.n == 0 and not s.root.entries
    assert stats["reused_subtree"] is False
    # only the tree differs: the belief update is the one a reusing solver makes
    kept = solver(tiger)
    kept.plan(30)
    kept.update(LISTEN, (0,))
    assert np.array_equal(s.belief(), kept.belief())


def test_belief_update_is_bayes(tiger):
    # One "heard left" observation: P(tiger left) = 0.85.
    s = solver(tiger, min_particles=20000)
    s.plan(30)
    s.update(LISTEN, (0,))
    left = np.mean(s.belief()[:, 0] == 0)
    assert left == pytest.approx(0.85, abs=0.02)
    s.update(LISTEN, (0,))  # twice: 0.85^2 / (0.85^2 + 0.15^2) = 0.9698
    assert np.mean(s.belief()[:, 0] == 0) == pytest.approx(0.9698, abs=0.01)


def _left(s) -> float:
    return float(np.mean(s.belief()[:, 0] == 0))


def _heard_left(p: float, accuracy: float = 0.85) -> float:
    """Bayes: P(left) after hearing left, from P(left) = p."""
    return p * accuracy / (p * accuracy + (1 - p) * (1 - accuracy))


@pytest.mark.parametrize("min_particles", [500, 50])
def test_belief_update_is_bayes_at_the_shipped_tiger_settings(tiger, min_particles):
    # plugins/example/problems/tiger.toml: 2,000 episodes, 500 particles. Most of the
    # candidates are then the search's own states at the child, which already passed the
    # observation; weighting them by p(o | s') again gave 0.94 after one listen (0.97 is two
    # listens' worth). Each update is held against the exact posterior of the belief it
    # started from, so only resampling noise remains; over 20 seeds its mean is within 0.01.
    errors = {1: [], 2: [], "back": []}
    for seed in range(20):
        s = ABT(ABT.Options(episodes=2000, ucb_c=100.0, min_particles=min_particles), tiger)
        s.reset(np.random.default_rng(seed))
        for t, (key, heard) in enumerate([(1, 0), (2, 0)] if seed % 2 else [(1, 0), ("back", 1)]):
            before = _left(s)
            s.plan(30 - t)
            stats = s.update(LISTEN, (heard,))
            assert stats["belief_search_states"] > 100  # the search's states count
            exact = _heard_left(before) if heard == 0 else 1 - _heard_left(1 - before)
            errors[key].append(_left(s) - exact)
    for key, errs in errors.items():
        assert abs(np.mean(errs)) < 0.012, (key, np.mean(errs))
    # and in absolute terms, from the uniform prior
    s = ABT(ABT.Options(episodes=2000, ucb_c=100.0, min_particles=20000), tiger)
    s.reset(np.random.default_rng(1))
    s.plan(30)
    s.update(LISTEN, (0,))
    assert _left(s) == pytest.approx(0.85, abs=0.01)
    s.plan(29)
    s.update(LISTEN, (0,))
    assert _left(s) == pytest.approx(0.9698, abs=0.005)


def test_belief_update_is_bayes_for_a_continuous_observation():
    # x ~ N(0, 1) at rest, o = x + N(0, 1). With observations grouped by distance, a child
    # holds states whose observation was only near o: samples of pi(x) P(near | x), not of the
    # posterior, so the update must not take them as such (before, it weighted them by
    # p(o | x): the mean came out 0.065 too far towards o here). Each update is held against
    # the exact posterior of the particles it started from; over 20 seeds the mean error's
    # spread is about 0.01.
    from gaussian_model import build_gaussian

    model = build_gaussian(noise=1.0)
    mean_err, var_ratio = [], []
    for seed in range(20):
        s = ABT(
            ABT.Options(
                episodes=4000, max_observation_distance=0.3, min_particles=200, leaf_estimate="zero"
            ),
            model,
        )
        s.reset(np.random.default_rng(seed))
        x0 = s.belief()[:, 0]
        w = np.exp(-0.5 * (x0 - 1.0) ** 2)
        exact_mean = np.sum(w * x0) / w.sum()
        exact_var = np.sum(w * (x0 - exact_mean) ** 2) / w.sum()
        s.plan(10)
        child = s.grouping.find_child(s.root.entry(0)[3], (1.0,))
        assert child is not None and len(child.particles) > 50
        s.update(0, (1.0,))
        x = s.belief()[:, 0]
        mean_err.append(x.mean() - exact_mean)
        var_ratio.append(x.var() / exact_var)
    assert abs(np.mean(mean_err)) < 0.03
    assert np.mean(var_ratio) == pytest.approx(1.0, abs=0.08)


def test_depletion_falls_back_and_ends(tiger):
    # "heard 2" after listening is impossible: no particle agrees, the update still ends.
    s = solver(tiger, replenish_rounds=3)
    s.plan(30)
    stats = s.update(LISTEN, (2,))
    assert stats["belief_event"] == "depleted_fallback"
    assert stats["belief_rounds"] == 3
    assert len(s.belief()) == 500


def test_tiger_policy_listens_then_opens_the_safe_door():
    model = build_tiger()
    s = ABT(ABT.Options(episodes=3000, ucb_c=100.0, min_particles=500), model)
    outcomes = []
    for ep in range(10):
        s.reset(np.random.default_rng(ep))
        state, rand = (ep % 2, 0), random.Random(ep)
        actions = []
        for t in range(30):
            a, _ = s.plan(30 - t)
            actions.append(a)
            state, o, r, term, _ = model.simulate(state, a, rand)
            if term:
                outcomes.append(state[1] == 1)
                break
            s.update(a, o)
        assert actions[0] == LISTEN  # never opens a door on no evidence
    assert sum(outcomes) >= 8


def test_statistics_rank_root_actions(tiger):
    s = solver(tiger)
    _, stats = s.plan(30)
    values = [a["value"] for a in stats["action_values"]]
    assert values == sorted(values, reverse=True)
    assert stats["episodes"] == 2000
    assert sum(a["visits"] for a in stats["action_values"]) == 2000
    assert stats["tree_size"] > 1 and stats["depth"] >= 2


def test_zero_and_rollout_leaf_estimates_plan(tiger):
    for mode in ("zero", "rollout"):
        s = solver(tiger, leaf_estimate=mode)
        a, _ = s.plan(30)
        assert a == LISTEN


def test_tree_size_statistic_matches_a_count_of_the_tree(tiger):
    from pyoppt.solvers.abt.tree import count_nodes

    s = solver(tiger, episodes=700)
    for obs in ((0,), (1,)):
        _, stats = s.plan(30)
        assert stats["tree_size"] == count_nodes(s.root)
        s.update(LISTEN, obs)


def test_nodes_offer_only_the_legal_actions_when_asked():
    from pathlib import Path

    from pyoppt.problem.build import build_model
    from pyoppt.problem.config import load_problem

    rs = Path(__file__).resolve().parents[1] / "problems" / "rocksample_7_8.toml"
    model = build_model(load_problem(rs), "planning")
    names = model.action_space.names
    for legal, expect_west in ((True, False), (False, True)):
        s = ABT(ABT.Options(episodes=200, ucb_c=5.0, min_particles=100, legal_actions=legal), model)
        s.reset(np.random.default_rng(0))  # the start cell is on the west edge, with no rock
        s.plan(90)
        tried = {names[e[2]] for e in s.root.entries}
        assert ("west" in tried) == expect_west and ("sample" in tried) == expect_west
        assert len(tried) == (11 if legal else 13)


def test_max_backup_values_a_belief_by_its_best_action():
    # With a perfect ear one listen tells the side: V(after listening) = 10 (open the safe door),
    # so under max backup Q(listen) = -1 + 0.95 * 10. The mean backup also averages in the
    # exploratory openings of the tiger's door below, and comes out lower.
    s = solver(build_tiger(accuracy=1.0), episodes=5000, backup="max")
    s.plan(30)
    assert s.root.entry(LISTEN)[Q] == pytest.approx(-1 + 0.95 * 10, abs=0.3)
    for child in s.root.entry(LISTEN)[3].values():
        assert child.v == max(e[Q] for e in child.entries)
    m = solver(build_tiger(accuracy=1.0), episodes=5000)
    m.plan(30)
    assert m.root.entry(LISTEN)[Q] < 8.0


def test_planning_leaves_nothing_for_the_collector_to_scan_after_its_timer(tiger):
    # The search runs with the collector off; re-enabled as it was, the collector's next pass
    # scanned everything the search made, outside planning_cpu_s (0.1-0.16 s per 1 s step).
    import gc

    s = solver(tiger)
    s.plan(30)
    assert gc.isenabled()
    assert gc.get_count()[0] < 100  # no pending young generation from the search
    assert not any(o is s.root for o in gc.get_objects())  # the tree is frozen out


def test_continuous_observations_without_a_distance_are_warned_about():
    from gaussian_model import build_gaussian

    model = build_gaussian()
    (warning,) = ABT(ABT.Options(leaf_estimate="zero"), model).warnings()
    assert "o are continuous and max_observation_distance = 0" in warning
    assert (
        ABT(ABT.Options(max_observation_distance=0.5, leaf_estimate="zero"), model).warnings() == []
    )
    assert ABT(ABT.Options(), build_tiger()).warnings() == []  # discrete: exact grouping


def test_at_distance_zero_a_continuous_observation_tree_is_one_level_deep():
    # Why the warning: at distance 0 every observation makes a new node, so the value of
    # sensing is never learned below the root; the same budget with a sensible distance
    # grows a tree that reuses nodes.
    from gaussian_model import build_gaussian

    model = build_gaussian()
    sizes = {}
    for d in (0.0, 0.5):
        s = ABT(ABT.Options(episodes=2000, max_observation_distance=d, leaf_estimate="zero"), model)
        s.reset(np.random.default_rng(0))
        _, stats = s.plan(10)
        sizes[d] = stats["depth"]
    assert sizes[0.0] == 1 and sizes[0.5] > 2
