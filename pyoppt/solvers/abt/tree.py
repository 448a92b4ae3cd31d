"""The belief tree of ABT, kept in compact plain-Python structures.

A belief node holds the particles (states) that search episodes brought to it (below the root,
one per episode that reached it), how many episodes went on from it (``n``), the actions not
yet tried (in a random order) and one *entry* per tried action. An entry is a list
``[q, n, action, children, reward_sum, child_value_sum]`` rather than an object: the
descend-and-back-up loop reads and writes these fields millions of times per step, and list
indexing is the cheapest access Python has. ``children`` maps an observation key to the next
belief node. The last two fields serve the max backup (:mod:`.history`).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

Q, N, ACTION, CHILDREN, REWARD, SUM = 0, 1, 2, 3, 4, 5


class Node:
    """One belief node."""

    __slots__ = ("particles", "n", "entries", "untried", "v", "h", "legal")

    def __init__(self, untried: list[int]) -> None:
        self.particles: list[tuple] = []
        self.n = 0
        self.entries: list[list] = []
        self.untried = untried
        # Max backup only: v = max_a Q(b, a), where the leaf estimate h stands in for the
        # actions not tried yet (one random try must not replace a heuristic's estimate).
        # h is also the value a history that ended here carries (history.py).
        self.v = 0.0
        self.h = 0.0
        # The legal actions ``untried`` was drawn from, where the transition has them: a
        # model change re-derives ``untried`` only where they moved.
        self.legal: tuple[int, ...] | list[int] | None = None

    def entry(self, action: int) -> list | None:
        for e in self.entries:
            if e[ACTION] == action:
                return e
        return None

    def best_entry(self) -> list | None:
        """The tried action of highest value; more visits break ties."""
        if not self.entries:
            return None
        return max(self.entries, key=lambda e: (e[Q], e[N]))


def count_nodes(root: Node) -> int:
    total, stack = 0, [root]
    while stack:
        node = stack.pop()
        total += 1
        for e in node.entries:
            stack.extend(child for _, child in child_nodes(e))
    return total


def child_nodes(entry: list) -> Iterator[tuple[object, Node]]:
    """(observation key, node) pairs under one action entry, for either grouping kind."""
    children = entry[CHILDREN]
    if isinstance(children, dict) and children and isinstance(next(iter(children.values())), list):
        for flags, group in children.items():
            for vec, node in group:
                yield (flags, tuple(vec)), node
    else:
        yield from children.items()


@dataclass(frozen=True)
class ActionView:
    action: int
    name: str
    value: float
    visits: int
    children: tuple[tuple[object, NodeView], ...]


class NodeView:
    """Read-only view of a belief node, for lifecycle hooks and tools that draw the search."""

    __slots__ = ("_node", "_names", "_grouped")

    def __init__(self, node: Node, action_names: tuple[str, ...], grouped: bool) -> None:
        self._node, self._names, self._grouped = node, action_names, grouped

    @property
    def visits(self) -> int:
        return self._node.n

    @property
    def n_particles(self) -> int:
        return len(self._node.particles)

    @property
    def particles(self) -> tuple[tuple, ...]:
        return tuple(self._node.particles)

    @property
    def actions(self) -> tuple[ActionView, ...]:
        out = []
        for e in sorted(self._node.entries, key=lambda e: -e[Q]):
            kids = tuple((k, NodeView(c, self._names, self._grouped)) for k, c in child_nodes(e))
            out.append(ActionView(e[ACTION], self._names[e[ACTION]], e[Q], e[N], kids))
        return tuple(out)


class TreeView:
    """What ``pyoppt_after_plan`` receives: the root and whole-tree figures, read-only."""

    def __init__(self, root: Node, action_names: tuple[str, ...], grouped: bool) -> None:
        self._root, self._names, self._grouped = root, action_names, grouped

    @property
    def root(self) -> NodeView:
        return NodeView(self._root, self._names, self._grouped)

    def size(self) -> int:
        return count_nodes(self._root)
