"""Histories: every search episode kept as a sequence, so that its statistics can be taken out of
the tree and put back (ABT's "adaptive": when the model changes, only the histories it touches
are revised).

A history is ``[start, steps, value]``:

- ``start``: the state the episode started from at the root;
- ``steps``: one tuple per action taken, ``(node, entry, reward, child, next_state)``, where
  ``node`` is the belief node the action was taken from, ``entry`` its action entry, ``child``
  the node the observation led to (``None`` after a terminal transition) and ``next_state`` the
  state that entered it, one of ``child``'s particles: below the root, a node's particles are
  the states of the histories that reached it, so their count is how many did;
- ``value``: the estimate the episode ended on: the new leaf's estimate, the leaf estimate at the
  depth limit, or 0 after a terminal transition or at the horizon.

The statistics of the tree are a function of the set of histories in it, whatever their order:

- ``backup = "mean"``: an action's value is the mean of the discounted returns of the histories
  through it, each return taken from that action on;
- ``backup = "max"``: an action's value is its mean immediate reward plus the discount times the
  mean value of the beliefs it led to, weighted by how many histories went to each, where a
  belief's value is that of its best action (its leaf estimate standing in while actions are
  untried), as TAPIR computes it. Values are those of the children *now*, not as they were
  when each history was sampled.

:func:`backup` adds a history (``sign = 1``) or takes it out (``sign = -1``); :func:`prune`
then drops the actions and nodes no history reaches any more, so that a deleted history leaves
the tree as if it had never been sampled.
"""

from __future__ import annotations

from typing import Any

from pyoppt.solvers.abt.tree import CHILDREN, REWARD, SUM, N, Node, Q, child_nodes

History = list  # [start, steps, value]; a list so that a revision can rewrite it in place
Step = tuple  # (node, entry, reward, child, next_state)


def node_value(node: Node) -> float:
    """V(b) = max_a Q(b, a) over the tried actions; the leaf estimate stands in for the untried
    ones, and alone for a node with no tried action. An action no history takes any more
    counts as untried (:func:`prune` makes it so)."""
    best = -float("inf")
    untried = bool(node.untried)
    for e in node.entries:
        if e[N] > 0:
            if e[Q] > best:
                best = e[Q]
        else:
            untried = True
    if untried or best == -float("inf"):
        return node.h if node.h > best else best
    return best


def backup(
    steps: list[Step], value: float, discount: float, max_backup: bool, sign: int = 1
) -> float:
    """Add the history ``(steps, value)`` to the statistics it passes through, or take it out
    (``sign = -1``), bottom up. Returns the discounted return from its first step (the mean
    backup's; 0.0 for max, whose values come from the children)."""
    if max_backup:
        _backup_max(steps, discount, sign)
        return 0.0
    g = value
    for node, entry, r, _child, _s2 in reversed(steps):
        g = r + discount * g
        node.n += sign
        n_old = entry[N]
        n = n_old + sign
        entry[N] = n
        entry[Q] = (entry[Q] * n_old + sign * g) / n if n else 0.0
    return g


def shift_value(steps: list[Step], delta: float, discount: float) -> None:
    """The mean backup of a history whose end value moved by ``delta`` (its leaf estimate
    changed): each mean it passes through moves by its share, in one pass instead of taking
    the history out and putting it back."""
    g = delta
    for _node, entry, _r, _child, _s2 in reversed(steps):
        g *= discount
        entry[Q] += g / entry[N]


def _backup_max(steps: list[Step], discount: float, sign: int) -> None:
    below_before = None  # V of the node below as it was before this history changed it
    for node, entry, r, child, _s2 in reversed(steps):
        n = entry[N] + sign
        entry[N] = n
        entry[REWARD] += sign * r
        if child is not None:
            # A node's particles are its histories' states: one was appended before this
            # history is added, and is removed (prune) after it is taken out.
            before = child.v if below_before is None else below_before
            count = len(child.particles)
            after = count if sign > 0 else count - 1
            entry[SUM] += after * child.v - (after - sign) * before
        entry[Q] = (entry[REWARD] + discount * entry[SUM]) / n if n else 0.0
        node.n += sign
        below_before = node.v
        node.v = node_value(node)


def refresh_values(root: Node, discount: float) -> None:
    """Recompute every max-backup value below ``root`` from its counts, bottom up: after a
    change altered what is untried or a leaf estimate, which the incremental backups do not
    see."""
    order, stack = [], [root]
    while stack:
        node = stack.pop()
        order.append(node)
        for e in node.entries:
            stack.extend(c for _k, c in child_nodes(e))
    for node in reversed(order):  # children before parents
        for e in node.entries:
            e[SUM] = sum(len(c.particles) * c.v for _k, c in child_nodes(e))
            e[Q] = (e[REWARD] + discount * e[SUM]) / e[N] if e[N] else 0.0
        node.v = node_value(node)


def backup_sampled(history: History, discount: float, sign: int = 1) -> None:
    """``backup = "max_sampled"``: an action's value is the mean of ``r + discount * V(b')``
    with ``V(b')`` the next belief's value *as it was when the history was backed up* (its
    best action's, the leaf estimate standing in while actions are untried). Adding a history
    stores those returns in it as a fourth element, bottom up; taking it out subtracts exactly
    them. Unlike "max", a belief reached once whose 60 actions were each tried once is not
    valued at the best of 60 single draws: the values are means over the histories' own times,
    less biased upwards where actions are many and samples few."""
    _start, steps, value = history[:3]
    if sign > 0:
        returns: list[float] = []
        g = value
        for node, entry, r, _child, _s2 in reversed(steps):
            g = r + discount * g
            returns.append(g)
            node.n += 1
            n = entry[N] + 1
            entry[N] = n
            entry[Q] += (g - entry[Q]) / n
            g = node.v = node_value(node)
        del history[3:]
        history.append(returns)
        return
    for (node, entry, _r, _child, _s2), g in zip(reversed(steps), history[3]):
        node.n -= 1
        n_old = entry[N]
        n = n_old - 1
        entry[N] = n
        entry[Q] = (entry[Q] * n_old - g) / n if n else 0.0
        node.v = node_value(node)


def prune(steps: list[Step], later: Removals | None = None) -> None:
    """After a history was taken out: forget its actions that no history takes any more (they
    are untried again) and its nodes that no history reaches, and the states it brought.

    With ``later``, the states and nodes are only noted there, for :meth:`Removals.apply`: a
    revision of many histories then removes each node's states in one pass instead of one
    search of its list per state (a node near the root holds thousands)."""
    for node, entry, _r, child, s2 in steps:
        if child is not None and s2 is not None:
            if later is not None:
                later.note(entry, child, s2)
            else:
                try:
                    child.particles.remove(s2)
                except ValueError:
                    pass
        if entry[N] == 0 and entry in node.entries:
            node.entries.remove(entry)
            node.untried.append(entry[2])
        if later is None and child is not None and not child.particles:
            _drop_child(entry[CHILDREN], child)


class Removals:
    """States to take out of nodes' particles, and then the nodes left with none."""

    def __init__(self) -> None:
        self._by_node: dict[int, tuple[Node, list, dict[tuple, int]]] = {}

    def note(self, entry: list, child: Node, state: tuple) -> None:
        _node, _entry, counts = self._by_node.setdefault(id(child), (child, entry, {}))
        counts[state] = counts.get(state, 0) + 1

    def apply(self) -> int:
        """Take the noted states out; returns how many nodes were left with none and
        dropped."""
        dropped = 0
        for child, entry, counts in self._by_node.values():
            kept = []
            for s in child.particles:
                left = counts.get(s, 0)
                if left:
                    counts[s] = left - 1
                else:
                    kept.append(s)
            child.particles = kept
            if not kept:
                _drop_child(entry[CHILDREN], child)
                dropped += 1
        self._by_node.clear()
        return dropped


def _drop_child(children: dict, child: Node) -> None:
    for key, value in list(children.items()):
        if value is child:
            del children[key]
            return
        if isinstance(value, list):  # grouping by distance: [(representative, node), ...]
            for i, (_rep, node) in enumerate(value):
                if node is child:
                    del value[i]
                    if not value:
                        del children[key]
                    return


def reroot(histories: list[History], child: Node) -> list[History]:
    """The histories of the subtree below ``child`` once it is the root: each that went through
    it, from there on."""
    out = []
    for history in histories:
        steps = history[1]
        if steps and steps[0][3] is child:
            rerooted = [steps[0][4], steps[1:], history[2]]
            if len(history) > 3:  # max_sampled's returns, bottom up: the root's was last
                rerooted.append(history[3][:-1])
            out.append(rerooted)
    return out


def statistics(root: Node) -> dict[int, Any]:
    """Every node's and entry's statistics below ``root``, keyed by identity: for tests that a
    revision leaves the tree as a fresh search of the same histories would."""
    out: dict[int, Any] = {}
    stack = [root]
    while stack:
        node = stack.pop()
        out[id(node)] = (node.n, len(node.particles), round(node.v, 9), sorted(node.untried))
        for e in node.entries:
            out[id(e)] = (e[2], e[N], round(e[Q], 9), round(e[REWARD], 9), round(e[SUM], 9))
            for value in e[CHILDREN].values():
                stack.extend(n for _rep, n in value) if isinstance(value, list) else stack.append(
                    value
                )
    return out


def values_from_histories(
    root: Node,
    histories: list[History],
    discount: float,
    max_backup: bool,
    sampled: bool = False,
) -> dict[int, float]:
    """Every action entry's value below ``root`` computed afresh from ``histories`` alone, by
    the definitions above rather than by the incremental backups: the reference the tests hold
    the tree to after searches and revisions. Keyed by ``id(entry)``."""
    from collections import defaultdict

    if sampled:  # the mean of the returns each history stored
        stored: dict[int, list[float]] = defaultdict(list)
        for history in histories:
            for (_node, entry, _r, _child, _s2), g in zip(reversed(history[1]), history[3]):
                stored[id(entry)].append(g)
        return {k: sum(v) / len(v) for k, v in stored.items()}
    if not max_backup:
        returns: dict[int, list[float]] = defaultdict(list)
        for _start, steps, value, *_ in histories:
            g = value
            for _node, entry, r, _child, _s2 in reversed(steps):
                g = r + discount * g
                returns[id(entry)].append(g)
        return {k: sum(v) / len(v) for k, v in returns.items()}
    rewards: dict[int, list[float]] = defaultdict(list)
    to_child: dict[int, dict[int, int]] = defaultdict(lambda: defaultdict(int))
    for _start, steps, _value, *_ in histories:
        for _node, entry, r, child, _s2 in steps:
            rewards[id(entry)].append(r)
            if child is not None:
                to_child[id(entry)][id(child)] += 1
    out: dict[int, float] = {}

    def value_of(node: Node) -> float:
        best = node.h if node.untried or not node.entries else -float("inf")
        for e in node.entries:
            kids = {id(c): c for _k, c in child_nodes(e)}
            n = len(rewards[id(e)])
            q = (
                sum(rewards[id(e)])
                + discount * sum(k * value_of(kids[c]) for c, k in to_child[id(e)].items())
            ) / n
            out[id(e)] = q
            best = max(best, q)
        return best

    value_of(root)
    return out
