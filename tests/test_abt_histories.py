"""ABT's histories: every search episode is kept, its statistics can be taken out and put back,
and the tree's values are those its remaining histories give, recomputed from scratch here."""

from __future__ import annotations

import random
from collections import defaultdict

import numpy as np
import pytest
from tiger_model import build_tiger

from pyoppt.solvers.abt import ABT
from pyoppt.solvers.abt.history import (
    backup,
    backup_sampled,
    node_value,
    prune,
    statistics,
    values_from_histories,
)
from pyoppt.solvers.abt.tree import CHILDREN, REWARD, SUM, N, Q, child_nodes

LISTEN = 0


def searched(
    backup_mode: str,
    episodes: int = 1500,
    seed: int = 3,
    accuracy: float = 0.85,
    plan_steps: int = 30,
) -> ABT:
    s = ABT(
        ABT.Options(episodes=episodes, ucb_c=100.0, min_particles=300, backup=backup_mode),
        build_tiger(accuracy=accuracy),
    )
    s.reset(np.random.default_rng(seed))
    s.plan(plan_steps)
    return s


def expected_values(s: ABT) -> dict[int, float]:
    return values_from_histories(
        s.root,
        s.histories,
        s.model.discount,
        s.options.backup == "max",
        sampled=s.options.backup == "max_sampled",
    )


def entries(s: ABT) -> list[list]:
    out, stack = [], [s.root]
    while stack:
        node = stack.pop()
        for e in node.entries:
            out.append(e)
            stack.extend(c for _k, c in child_nodes(e))
    return out


@pytest.mark.parametrize("mode", ["mean", "max", "max_sampled"])
def test_every_episode_is_a_history_and_the_values_are_what_the_histories_give(mode):
    s = searched(mode)
    assert len(s.histories) == 1500
    assert s.root.n == 1500 == sum(e[N] for e in s.root.entries)
    expected = expected_values(s)
    for e in entries(s):
        assert e[Q] == pytest.approx(expected[id(e)], abs=1e-9)
    # a node's particles are the states its histories brought to it
    brought: dict[int, int] = defaultdict(int)
    for _start, steps, _v, *_ in s.histories:
        for _n, _e, _r, child, s2 in steps:
            if child is not None:
                brought[id(child)] += 1
                assert s2 in child.particles
    for e in entries(s):
        for _k, child in child_nodes(e):
            assert len(child.particles) == brought[id(child)]


def test_max_backup_uses_the_childrens_values_now():
    # Q(listen) is rebuilt from the current values of the beliefs below, so it equals
    # -1 + gamma * (the weighted mean of their best action values) exactly, at any time.
    s = searched("max", accuracy=1.0, episodes=3000)
    e = s.root.entry(LISTEN)
    kids = [c for _k, c in child_nodes(e)]
    want = (e[REWARD] + s.model.discount * sum(len(c.particles) * node_value(c) for c in kids)) / e[
        N
    ]
    assert e[Q] == pytest.approx(want, abs=1e-9)
    assert e[SUM] == pytest.approx(sum(len(c.particles) * c.v for c in kids), abs=1e-9)
    assert e[Q] == pytest.approx(-1 + 0.95 * 10, abs=0.3)


@pytest.mark.parametrize("mode", ["mean", "max"])
def test_a_history_taken_out_and_put_back_leaves_the_tree_as_it_was(mode):
    s = searched(mode)
    before = statistics(s.root)
    for i in random.Random(0).sample(range(len(s.histories)), 50):
        _start, steps, value = s.histories[i]
        backup(steps, value, s.model.discount, mode == "max", sign=-1)
        backup(steps, value, s.model.discount, mode == "max", sign=1)
    after = statistics(s.root)
    assert after.keys() == before.keys()
    for k in before:
        numbers = [x for x in before[k] if not isinstance(x, list)]
        assert [x for x in after[k] if not isinstance(x, list)] == pytest.approx(numbers, abs=1e-6)
        assert [x for x in after[k] if isinstance(x, list)] == [
            x for x in before[k] if isinstance(x, list)
        ]


@pytest.mark.parametrize("mode", ["mean", "max", "max_sampled"])
def test_deleting_histories_leaves_the_values_the_others_give(mode):
    s = searched(mode)
    rng = random.Random(1)
    gone = set(rng.sample(range(len(s.histories)), 600))
    for i in sorted(gone):
        history = s.histories[i]
        _start, steps, value = history[:3]
        if mode == "max_sampled":
            backup_sampled(history, s.model.discount, sign=-1)
        else:
            backup(steps, value, s.model.discount, mode == "max", sign=-1)
        prune(steps)
    s.histories = [h for i, h in enumerate(s.histories) if i not in gone]
    assert s.root.n == 900 == sum(e[N] for e in s.root.entries)
    expected = expected_values(s)
    for e in entries(s):
        assert e[N] > 0  # nothing untouched by any history is left over
        assert e[Q] == pytest.approx(expected[id(e)], abs=1e-9)
    for e in entries(s):
        for _k, child in child_nodes(e):
            assert child.particles


def test_deleting_every_history_leaves_a_fresh_root():
    s = searched("max")
    untried = sorted(s.root.untried + [e[2] for e in s.root.entries])
    for _start, steps, value in s.histories:
        backup(steps, value, s.model.discount, True, sign=-1)
        prune(steps)
    assert s.root.n == 0 and not s.root.entries and sorted(s.root.untried) == untried


def test_the_new_root_keeps_the_histories_below_it():
    s = searched("mean")
    child = s.grouping.find_child(s.root.entry(LISTEN)[CHILDREN], (0,))
    through = [h for h in s.histories if h[1] and h[1][0][3] is child]
    s.update(LISTEN, (0,))
    assert s.root is child and len(s.histories) == len(through)
    assert all(not steps or steps[0][0] is child for _start, steps, _v in s.histories)
    # the values below the new root are still what its histories give
    expected = expected_values(s)
    for e in entries(s):
        assert e[Q] == pytest.approx(expected[id(e)], abs=1e-9)
    s.plan(29)  # and the search goes on from there
    expected = expected_values(s)
    for e in entries(s):
        assert e[Q] == pytest.approx(expected[id(e)], abs=1e-9)


def test_max_sampled_values_beliefs_as_they_were_when_each_episode_passed():
    # MOVO's setting: with many actions each tried once below, "max" values a belief at the
    # best of many single draws; "max_sampled" keeps each episode's return as it was.
    s = searched("max_sampled", accuracy=1.0, episodes=5000)
    e = s.root.entry(LISTEN)
    assert e[Q] == pytest.approx(-1 + 0.95 * 10, abs=0.6)
    stored = [
        g for h in s.histories for (_n, en, _r, _c, _s), g in zip(reversed(h[1]), h[3]) if en is e
    ]
    assert len(stored) == e[N] and e[Q] == pytest.approx(sum(stored) / len(stored), abs=1e-9)
