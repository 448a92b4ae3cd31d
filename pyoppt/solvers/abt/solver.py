"""Adaptive Belief Tree (Kurniawati & Yadav 2013), the algorithm of TAPIR and OPPT.

Each planning step samples episodes from the root belief. An episode descends the tree one state
at a time through the model's composed ``step``: UCB chooses among the actions a node has tried,
an untried action is always taken first, and the episode stops where it creates a belief node,
valued there by the leaf estimate (the heuristic component by default). The discounted return is
then backed up along the episode into each action's running mean. After each executed step the
subtree below the chosen action and the received observation becomes the new root, and its
belief comes from a particle filter over the previous root's particles (:mod:`.belief_update`).
"""

from __future__ import annotations

import gc
import math
import random
import time
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, Field

from pyoppt.contracts.components import (
    ChangeFlag,
    Component,
    Options,
    Solver,
    overrides,
)
from pyoppt.contracts.model import Model, no_legal_actions
from pyoppt.solvers.abt.belief_update import BeliefUpdate, particle_filter
from pyoppt.solvers.abt.grouping import make_grouping
from pyoppt.solvers.abt.history import (
    History,
    Removals,
    backup,
    backup_sampled,
    node_value,
    prune,
    refresh_values,
    reroot,
    shift_value,
)
from pyoppt.solvers.abt.tree import ACTION, CHILDREN, N, Node, Q, TreeView, child_nodes, count_nodes


class ABTOptions(Options):
    planning_time: float = Field(
        1.0,
        gt=0,
        le=3600,
        description="CPU seconds of search per step (process time), at most an hour; ignored "
        "when `episodes` is set",
    )
    episodes: int | None = Field(
        None,
        ge=1,
        le=100_000_000,
        description="a fixed number of search episodes per step, for reproducible "
        "runs; overrides planning_time",
    )
    ucb_c: float = Field(
        2.0, ge=0, description="UCB exploration constant c in Q + c sqrt(ln N / n)"
    )
    max_depth: int = Field(
        90,
        ge=1,
        description="deepest an episode goes below the root; also "
        "capped by the steps left in the episode",
    )
    min_particles: int = Field(
        1000,
        ge=1,
        le=10_000_000,
        description="particles in each new root belief (at most ten million: each is a state "
        "in memory, several times over during an update)",
    )
    max_observation_distance: float = Field(
        0.0,
        ge=0,
        description="continuous observations closer than this (Euclidean, over the "
        "grouped dimensions) share a belief node",
    )
    leaf_estimate: Literal["heuristic", "zero", "rollout"] = Field(
        "heuristic",
        description="value of a new leaf: the heuristic component, 0, or a "
        "uniformly random rollout",
    )
    rollout_depth: int = Field(
        20, ge=1, description="steps of a random rollout (leaf_estimate = 'rollout')"
    )
    replenish_rounds: int = Field(
        10,
        ge=1,
        description="most batches of min_particles propagated from the previous belief "
        "while too few particles agree with the observation",
    )
    legal_actions: bool = Field(
        True,
        description="offer a belief node only the transition's legal actions for the "
        "state that created it, when the transition defines them",
    )
    replenish_target: float = Field(
        1.0,
        gt=0,
        le=1,
        description="replenishing stops once this fraction of min_particles "
        "candidates agree with the observation",
    )
    backup: Literal["mean", "max", "max_sampled"] = Field(
        "mean",
        description="mean: an action's value is the mean of the sampled discounted returns "
        "through it; max (TAPIR's): its mean reward plus gamma times the current values of "
        "the beliefs it led to, weighted by visits, a belief's value being its best action's "
        "(ABT's V(b) = max_a Q(b, a)), the leaf estimate standing in for untried actions; "
        "max_sampled: the mean of r + gamma V(b') with V(b') as it was when each episode "
        "passed, less biased upwards than max where actions are many and visits few (MOVO)",
    )
    rejuvenation: float = Field(
        0.0,
        ge=0,
        le=1,
        description="fraction of each new belief redrawn by the observation "
        "plugin's consistent_states (resample-move), so that state "
        "parts no transition noise moves keep their spread",
    )
    reuse_tree: bool = Field(
        True,
        description="keep the executed branch's subtree as the next step's root (ABT); "
        "off: every step searches from a fresh root, so no action's value "
        "carries over from an earlier step's search",
    )
    on_change: Literal["adapt", "rebuild", "ignore"] = Field(
        "adapt",
        description="when the model changes during an episode: adapt revises the "
        "histories the change affects and keeps the rest of the tree; "
        "rebuild keeps the belief's still possible particles and grows a "
        "new tree; ignore plans on with the old model (a baseline)",
    )
    revision: Literal["bootstrap", "episode"] = Field(
        "bootstrap",
        description="on_change = adapt, a history the new model answers differently at a "
        "step: bootstrap ends it there, on the current value of the belief that step reaches "
        "(its leaf estimate if new); episode runs a new search episode on from there, as "
        "ABT's paper has it (dearer: in a tree kept over several steps it walks deep)",
    )
    action_values_reported: int = Field(
        10, ge=1, description="root actions listed in the step statistics"
    )
    workers: int = Field(
        1,
        ge=1,
        le=64,
        description="processes that search each step (at most 64): 1 searches in this "
        "process; more fork as many workers, each with its own tree, belief and random "
        "stream, whose root statistics are merged to choose the action (root-parallel, "
        "pyoppt.solvers.abt.parallel; Linux and macOS). `episodes` is split among them; "
        "`planning_time` is each worker's own CPU",
    )


class ABT(Solver[ABTOptions]):
    """Adaptive Belief Tree: online POMDP planning by sampled episodes in a reused belief tree."""

    name = "abt"
    Options = ABTOptions

    def __new__(cls, *args: Any, **kwargs: Any) -> ABT:
        # workers > 1: the root-parallel solver, which runs an ABT like this one in each worker
        options = args[0] if args else kwargs.get("options")
        if cls is ABT and getattr(options, "workers", 1) > 1:
            from pyoppt.solvers.abt.parallel import ParallelABT

            return super().__new__(ParallelABT)
        return super().__new__(cls)

    def __init__(self, options: ABTOptions, context: Model) -> None:
        super().__init__(options, context)
        self.model = context
        self.n_actions = context.action_space.n
        self.grouping = make_grouping(context.observation_space, options.max_observation_distance)
        self.root: Node = Node([])  # until reset() gives it a belief
        #: Every search episode below the root, as a history (:mod:`.history`).
        self.histories: list[History] = []
        self.rand = random.Random(0)
        self.rng = np.random.default_rng(0)
        self._new_node = self._node_factory()
        self._max_depth_seen = 0
        if options.leaf_estimate == "heuristic" and context.heuristic is None:
            # Checked again by `pyoppt check`; here it only keeps the solver honest.
            raise ValueError("leaf_estimate = 'heuristic' needs a [planning.heuristic] component")

    # Episode lifecycle ---------------------------------------------------------------------
    def reset(self, rng: np.random.Generator, particles: list[tuple] | None = None) -> None:
        """A fresh tree whose root holds ``particles``, or else the initial belief (tools that
        replan from a recorded belief pass its particles)."""
        self.rng = rng
        self.rand = random.Random(int(rng.integers(2**63)))
        if particles is None:
            states = self.model.initial_batch(self.options.min_particles, rng)
            particles = [self.model.state_space.to_single(s) for s in states]
        else:
            particles = [tuple(p) for p in particles]
        self.root = self._new_node(particles[0])
        self.root.particles = particles
        self.histories = []
        self._tree_size = 1  # kept up to date by the search: counting the tree costs a walk

    def _node_factory(self):
        """``new_node(state)``: a belief node whose untried actions suit ``state``."""
        all_actions = list(range(self.n_actions))
        legal = self.model.transition.legal_actions
        if not self.options.legal_actions or not overrides(self.model.transition, "legal_actions"):
            return lambda state: Node(all_actions[:])

        def new_node(state):
            acts = legal(state)
            untried = list(acts) if acts is not None else all_actions[:]
            if not untried:  # an empty legal set: nothing could ever be tried here
                raise no_legal_actions(self.model.transition.name, state)
            node = Node(untried)
            node.legal = acts
            return node

        return new_node

    def warnings(self) -> list[str]:
        space, out = self.model.observation_space, []
        dist = [space.dims[i].name for i in space.distance_group_dims]
        if dist and self.options.max_observation_distance == 0:
            out.append(
                f"observation dimension(s) {', '.join(dist)} are continuous and "
                "max_observation_distance = 0: no two observations share a belief node, so "
                "below the root every node holds one state and the search is little more than "
                "one step deep; set solver.options.max_observation_distance to about the "
                "observation noise (docs/problem_files.md, 'Continuous observations')"
            )
        if dist and not overrides(self.model.observation, "likelihood_batch"):
            out.append(
                f"observation plugin {self.model.observation.name!r} has no likelihood_batch: "
                "the belief update keeps only particles whose simulated observation equals the "
                f"real one, which continuous dimensions ({', '.join(dist)}) almost never do"
            )
        return out

    def belief(self) -> np.ndarray:
        return self.model.state_space.to_batch(self.root.particles)

    def tree(self) -> TreeView:
        return TreeView(self.root, self.model.action_space.names, self.grouping.continuous)

    # Planning ------------------------------------------------------------------------------
    def plan(self, steps_left: int) -> tuple[int, dict[str, Any]]:
        opts = self.options
        depth_limit = min(opts.max_depth, steps_left)
        horizon_cut = depth_limit == steps_left
        cpu0 = time.process_time()
        gc_was = gc.isenabled()
        gc.disable()  # the tree holds no cycles; collection passes only slow the search down
        try:
            if opts.episodes is not None:
                n = self._search(opts.episodes, depth_limit, horizon_cut, None)
            else:
                n = self._search(None, depth_limit, horizon_cut, cpu0 + opts.planning_time)
        finally:
            # Re-enabled as it was, the collector would next scan every object the search
            # made, 0.1-0.16 s after a 1 s RockSample step and outside this timer. Frozen, they
            # are left out of collections; reference counting still frees them (the tree has
            # no cycles), and freezing is constant time.
            gc.freeze()
            if gc_was:
                gc.enable()
        cpu = time.process_time() - cpu0
        root = self.root
        best = root.best_entry()
        action = best[ACTION] if best is not None else self.rand.randrange(self.n_actions)
        ranked = sorted(root.entries, key=lambda e: (-e[Q], -e[N]))
        names = self.model.action_space.names
        stats = {
            "episodes": n,
            "planning_cpu_s": round(cpu, 6),
            "episodes_per_cpu_s": round(n / cpu, 1) if cpu > 0 else None,
            "tree_size": self._tree_size,
            "depth": self._max_depth_seen,
            "root_visits": root.n,
            "root_particles": len(root.particles),
            "action_values": [
                {"action": names[e[ACTION]], "value": round(e[Q], 6), "visits": e[N]}
                for e in ranked[: opts.action_values_reported]
            ],
        }
        return action, stats

    def _descender(self, depth_limit: int, horizon_cut: bool):
        """``descend(node, s, depth, path, given=None) -> (value, depth)``: one search
        episode on from ``node`` in state ``s`` at ``depth``, appending its steps to ``path``
        (a history's steps) until it creates a node, ends or reaches the depth limit;
        ``value`` is the estimate it ends on. ``given = (entry, s', o, r, terminal)`` makes
        the first step that one instead of a new choice and draw; ``stop`` ends the episode
        after it, on the value of the belief node it reached. The search loop in
        :meth:`_search` is this, inlined; the revision of histories calls it."""
        step = self.model.simulate
        rand = self.rand
        uniform = rand.random
        c = self.options.ucb_c
        sqrt, log = math.sqrt, math.log
        leaf = self._leaf_estimator()
        key_of = self.grouping.key
        find = self.grouping.find_child
        add = self.grouping.add_child
        exact = not self.grouping.continuous
        new_node = self._new_node

        def descend(
            node: Node,
            s: tuple,
            depth: int,
            path: list,
            given: tuple | None = None,
            stop: bool = False,
        ) -> tuple[float, int]:
            while True:
                if depth >= depth_limit:
                    return (0.0 if horizon_cut else leaf(s, depth)), depth
                untried = node.untried
                a: int | None = None
                entry: list
                if given is not None:
                    entry, s2, o, r, term = given
                    given = None
                elif untried:
                    i = int(uniform() * len(untried))
                    a = untried[i]
                    untried[i] = untried[-1]
                    untried.pop()
                    entry = [0.0, 0, a, {}, 0.0, 0.0]
                    node.entries.append(entry)
                else:
                    # UCB over the tried actions; one a revision just took its only history
                    # from counts as untried
                    ln_n = log(node.n) if node.n > 0 else 0.0
                    best_v = -math.inf
                    for e in node.entries:
                        if not e[1]:
                            entry = e
                            break
                        v = e[0] + c * sqrt(ln_n / e[1])
                        if v > best_v:
                            best_v = v
                            entry = e
                    a = entry[2]
                if a is not None:
                    s2, o, r, term, _info = step(s, a, rand)
                depth += 1
                if term:
                    path.append((node, entry, r, None, None))
                    return 0.0, depth
                children = entry[3]
                if exact:
                    k = key_of(o)
                    child = children.get(k)
                    if child is None:
                        child = new_node(s2)
                        children[k] = child
                        fresh = True
                    else:
                        fresh = False
                else:
                    child = find(children, o)
                    fresh = child is None
                    if fresh:
                        child = new_node(s2)
                        add(children, o, child)
                child.particles.append(s2)
                path.append((node, entry, r, child, s2))
                if fresh:  # a new leaf: the episode ends on its estimate
                    child.v = child.h = (
                        0.0 if horizon_cut and depth >= depth_limit else leaf(s2, depth)
                    )
                    return child.h, depth
                if stop:  # end on the value the belief reached has now
                    return (
                        0.0 if horizon_cut and depth >= depth_limit else node_value(child)
                    ), depth
                node = child
                s = s2

        return descend

    def _search(
        self, n_episodes: int | None, depth_limit: int, horizon_cut: bool, deadline: float | None
    ) -> int:
        """Run episodes from the root, each kept as a history; returns how many ran.

        The descent is :meth:`_descender`'s, inlined: a call per episode costs 5 % of the
        search on RockSample. ``test_abt_histories`` holds the two to the same trees."""
        root = self.root
        particles = root.particles
        if not particles:
            return 0
        n_particles = len(particles)
        step = self.model.simulate
        rand = self.rand
        uniform = rand.random
        discount = self.model.discount
        c = self.options.ucb_c
        sqrt, log = math.sqrt, math.log
        leaf = self._leaf_estimator()
        key_of = self.grouping.key
        find = self.grouping.find_child
        add = self.grouping.add_child
        exact = not self.grouping.continuous
        new_node = self._new_node
        clock = time.process_time
        max_seen = 0
        created = 0
        max_backup = self.options.backup == "max"
        sampled = self.options.backup == "max_sampled"

        histories = self.histories
        keep = histories.append
        add_history = backup

        count = 0
        while True:
            if n_episodes is not None:
                if count >= n_episodes:
                    break
            elif (count & 7) == 0 and clock() >= deadline:  # type: ignore[operator]
                break
            count += 1

            s = start = particles[int(uniform() * n_particles)]
            node = root
            path: list = []
            depth = 0
            value = 0.0
            while True:
                if depth >= depth_limit:
                    value = 0.0 if horizon_cut else leaf(s, depth)
                    break
                untried = node.untried
                if untried:
                    i = int(uniform() * len(untried))
                    a = untried[i]
                    untried[i] = untried[-1]
                    untried.pop()
                    entry: list = [0.0, 0, a, {}, 0.0, 0.0]
                    node.entries.append(entry)
                else:
                    # UCB over the tried actions
                    ln_n = log(node.n) if node.n > 0 else 0.0
                    best_v = -math.inf
                    for e in node.entries:
                        v = e[0] + c * sqrt(ln_n / e[1])
                        if v > best_v:
                            best_v = v
                            entry = e
                    a = entry[2]
                s2, o, r, term, _info = step(s, a, rand)
                depth += 1
                if term:
                    path.append((node, entry, r, None, None))
                    value = 0.0
                    break
                children = entry[3]
                if exact:
                    k = key_of(o)
                    child = children.get(k)
                    if child is None:  # a new leaf: the episode ends on its estimate
                        child = new_node(s2)
                        children[k] = child
                        child.particles.append(s2)
                        path.append((node, entry, r, child, s2))
                        created += 1
                        value = child.v = child.h = (
                            0.0 if horizon_cut and depth >= depth_limit else leaf(s2, depth)
                        )
                        break
                else:
                    child = find(children, o)
                    if child is None:
                        child = new_node(s2)
                        add(children, o, child)
                        child.particles.append(s2)
                        path.append((node, entry, r, child, s2))
                        created += 1
                        value = child.v = child.h = (
                            0.0 if horizon_cut and depth >= depth_limit else leaf(s2, depth)
                        )
                        break
                child.particles.append(s2)
                path.append((node, entry, r, child, s2))
                node = child
                s = s2
            if depth > max_seen:
                max_seen = depth
            history = [start, path, value]
            keep(history)
            if max_backup:
                add_history(path, value, discount, True)
            elif sampled:
                backup_sampled(history, discount)
            else:  # history.backup's mean case, inlined: this loop runs once per episode
                g = value
                for node, entry, r, _child, _s2 in reversed(path):
                    g = r + discount * g
                    node.n += 1
                    n = entry[1] + 1
                    entry[1] = n
                    entry[0] += (g - entry[0]) / n
        self._max_depth_seen = max_seen
        self._tree_size += created
        return count

    def _leaf_estimator(self):
        mode = self.options.leaf_estimate
        if mode == "zero":
            return lambda s, depth: 0.0
        if mode == "heuristic":
            return self.model.checked_heuristic_value  # (s, depth); raises for NaN and +-inf
        step, rand, n_actions = self.model.simulate, self.rand, self.n_actions
        discount, depth_max = self.model.discount, self.options.rollout_depth

        def rollout(s, depth):
            g, w = 0.0, 1.0
            for _ in range(depth_max):
                s, _o, r, term, _i = step(s, rand.randrange(n_actions), rand)
                g += w * r
                w *= discount
                if term:
                    break
            return g

        return rollout

    # Model changes -------------------------------------------------------------------------
    def model_changes(
        self, changes: list[tuple[Component, BaseModel]], steps_left: int
    ) -> dict[str, Any]:
        """The planning model changes: apply each change to its component, then revise the
        tree as ``on_change`` says (:mod:`.history` for what a history is)."""
        cpu0 = time.process_time()
        mode = self.options.on_change
        stats: dict[str, Any] = {
            "on_change": mode,
            "histories_revised": 0,
            "histories_deleted": 0,
            "particles_deleted": 0,
        }
        if mode == "ignore":
            stats["change_cpu_s"] = round(time.process_time() - cpu0, 6)
            return stats
        for component, change in changes:
            component.apply_change(change)
        root = self.root
        assert root is not None
        space = self.model.state_space

        per_action: dict[tuple, tuple[int, ...]] = {}

        def flags_of(states: list[tuple]) -> dict[tuple, int]:
            """The affected states among ``states`` and their flags, as plain ints (an enum
            operation costs a microsecond, and a revision makes one per history step). Where a
            component flags per action, ``per_action`` gets the state's row too."""
            seen: dict[Any, None] = dict.fromkeys(states)
            seen.pop(None, None)  # a terminal step's missing next state
            unique = list(seen)
            if not unique:
                return {}
            batch = space.to_batch(unique)
            total = np.zeros(len(unique), dtype=np.int64)
            rows: np.ndarray | None = None
            for component, change in changes:
                f = np.asarray(component.change_flags(change, batch), dtype=np.int64)
                if f.ndim == 2:
                    rows = f if rows is None else rows | f
                else:
                    total |= f
            if rows is not None:
                rows = rows | total[:, None]  # a per-state flag holds for every action
                total = np.bitwise_or.reduce(rows, axis=1)
            hit = np.flatnonzero(total)
            if rows is not None:
                per_action.update(
                    zip([unique[i] for i in hit.tolist()], map(tuple, rows[hit].tolist()))
                )
            return {unique[i]: f for i, f in zip(hit.tolist(), total[hit].tolist())}

        deleted_flag = int(ChangeFlag.DELETED)
        if mode == "rebuild":
            flags = flags_of(root.particles)
        else:
            states = list(root.particles)
            for history in self.histories:
                states.append(history[0])
                states.extend([st[4] for st in history[1]])
            flags = flags_of(states)
        if any(f & deleted_flag for f in flags.values()):
            kept_particles = [p for p in root.particles if not flags.get(p, 0) & deleted_flag]
        else:
            kept_particles = root.particles
        if mode != "rebuild":
            gc_was = gc.isenabled()
            gc.disable()  # as in plan(): revisions allocate as a search does
            try:
                revised, deleted, touched = (
                    self._revise(flags, per_action, steps_left) if flags else (0, 0, [])
                )
            finally:
                gc.freeze()
                if gc_was:
                    gc.enable()
            stats["histories_revised"], stats["histories_deleted"] = revised, deleted
            stats["histories_untouched"] = len(self.histories) - revised
            self._refresh_nodes(flags, steps_left, touched)
            if self.options.backup == "max":
                refresh_values(root, self.model.discount)
        stats["particles_deleted"] = len(root.particles) - len(kept_particles)
        if not kept_particles:
            stats["belief_event"] = "every particle deleted by the change; the belief is kept"
            kept_particles = root.particles
        if mode == "rebuild":
            # what the next searches must regrow: the price of rebuilding that the change's
            # own CPU does not show (tools/bench/changes.py reports both)
            stats["histories_dropped"] = len(self.histories)
            self.root = self._new_node(kept_particles[0])
            self.histories = []
            self._tree_size = 1
        self.root.particles = kept_particles
        stats["change_cpu_s"] = round(time.process_time() - cpu0, 6)
        return stats

    def _refresh_nodes(
        self, flags: dict[tuple, int], steps_left: int, touched: list[History]
    ) -> None:
        """What a changed model changes in the nodes themselves. Legality (a move into a new
        obstacle): each node's untried actions become the legal ones of its state not tried
        yet, as TAPIR updates its legal-action pools; tried actions keep their histories. The
        leaf estimate of a node whose state's heuristic value changed is taken anew."""
        legal = (
            self.model.checked_legal_actions
            if self.options.legal_actions and overrides(self.model.transition, "legal_actions")
            else None
        )
        depth_limit = min(self.options.max_depth, steps_left)
        leaf = self._leaf_estimator()
        heuristic_flag = int(ChangeFlag.HEURISTIC)
        get = flags.get
        if legal is None:
            # Only leaf estimates can move. A node's first particle is a state of one of its
            # histories, so a flagged one is on a history that meets a flagged state: those
            # few are walked instead of the tree.
            if not any(f & heuristic_flag for f in flags.values()):
                return
            seen: set[int] = set()
            cut = depth_limit == steps_left
            for history in touched:
                for depth, step in enumerate(history[1], 1):
                    node = step[3]
                    if node is None or id(node) in seen or not node.particles:
                        continue
                    seen.add(id(node))
                    state = node.particles[0]
                    if get(state, 0) & heuristic_flag:
                        node.h = 0.0 if cut and depth >= depth_limit else leaf(state, depth)
            return
        exact = not self.grouping.continuous
        stack: list[tuple[Node, int]] = [(self.root, 0)] if self.root is not None else []
        while stack:
            node, depth = stack.pop()
            if node.particles:
                state = node.particles[0]
                if legal is not None:
                    acts = legal(state)
                    # the legal set the node's untried actions were drawn from, unless it moved
                    if acts is not None and acts != node.legal:
                        tried = {e[ACTION] for e in node.entries}
                        node.untried = [a for a in acts if a not in tried]
                        node.legal = acts
                if get(state, 0) & heuristic_flag and node is not self.root:
                    node.h = 0.0 if depth >= depth_limit == steps_left else leaf(state, depth)
            below = depth + 1
            for e in node.entries:
                if exact:
                    stack.extend([(child, below) for child in e[CHILDREN].values()])
                else:
                    stack.extend([(child, below) for _k, child in child_nodes(e)])

    def _revise(
        self, flags: dict[tuple, int], per_action: dict[tuple, tuple[int, ...]], steps_left: int
    ) -> tuple[int, int, list[History]]:
        """Revise every history the changed states affect, as TAPIR corrects its sequences:
        delete those that start from a deleted state; at each affected step (from a state
        flagged TRANSITION or REWARD, for the recorded action where the component flags per
        action, or into one flagged DELETED or OBSERVATION) ask the new model what the
        recorded action does: the transition's ``step_after_change``, coupled with the
        recorded next state, then the rest of the step (the recorded observation stands where
        the next state does and what it shows did not change). Where it answers as recorded
        (same next state, reward and belief child), the step stands and the scan goes on; at
        the first step where it answers otherwise, that answer replaces the step, and the
        history ends there on the value of the belief it reaches (``revision = "bootstrap"``)
        or a new episode goes on from it (``"episode"``). A history whose end state's heuristic
        value moved takes the new estimate. The sample that decides whether a step stands is
        the one a revised step uses, so every revised next state is a draw of the new model.
        Returns how many were revised and deleted, and the kept histories that meet a flagged
        state."""
        depth_limit = min(self.options.max_depth, steps_left)
        horizon_cut = depth_limit == steps_left
        descend = self._descender(depth_limit, horizon_cut)
        discount, max_backup = self.model.discount, self.options.backup == "max"
        sampled = self.options.backup == "max_sampled"
        simulate, rand = self.model.simulate, self.rand
        after_change, finish = self.model.step_after_change, self.model.finish_step
        episode_on = self.options.revision == "episode"
        observe = self.model.observation_sample
        find = self.grouping.find_child
        leaf = self._leaf_estimator()

        def take_out(history: list) -> None:
            if sampled:
                backup_sampled(history, discount, sign=-1)
            else:
                backup(history[1], history[2], discount, max_backup, sign=-1)

        def put_in(history: list) -> None:
            if sampled:
                backup_sampled(history, discount)
            else:
                backup(history[1], history[2], discount, max_backup, sign=1)

        def estimate(state: tuple, depth: int) -> float:
            return 0.0 if horizon_cut and depth >= depth_limit else leaf(state, depth)

        moved_from = int(ChangeFlag.TRANSITION | ChangeFlag.REWARD)
        moved_into = int(ChangeFlag.DELETED | ChangeFlag.OBSERVATION)
        deleted_flag, heuristic_flag = int(ChangeFlag.DELETED), int(ChangeFlag.HEURISTIC)
        observation_flag = int(ChangeFlag.OBSERVATION)
        get = flags.get
        kept: list[History] = []
        touched: list[History] = []  # the kept histories that meet a flagged state
        revised = deleted = created = 0
        later = Removals()
        affected = flags.keys()
        for history in self.histories:
            start, steps, value = history[:3]
            if start not in flags and affected.isdisjoint([st[4] for st in steps]):
                kept.append(history)  # most histories: one C-level test, not a step loop
                continue
            if get(start, 0) & deleted_flag:
                take_out(history)
                prune(steps, later)
                deleted += 1
                continue
            state, diverged = start, None
            for k, (node, entry, r, child, s2) in enumerate(steps):
                f = get(state, 0) & moved_from
                if f and state in per_action:  # the component said which actions it touches
                    f = per_action[state][entry[ACTION]] & moved_from
                if f or (s2 is not None and get(s2, 0) & moved_into):
                    a = entry[ACTION]
                    if s2 is None:  # it ended the episode: no next state to keep
                        s2n, o, rn, term, _info = simulate(state, a, rand)
                        same = term and rn == r
                    else:
                        s2n, info = after_change(state, a, s2, rand)
                        if s2n == s2 and not get(s2, 0) & observation_flag:
                            # the next state stands and what it shows did not change: the
                            # observation that chose the child is still a draw of the model
                            _s2, o, rn, term, _info = finish(state, a, s2n, info, None)
                            same = not term and rn == r
                            if not same and not term:
                                o = observe(s2n, a, rand)
                        else:
                            _s2, o, rn, term, _info = finish(state, a, s2n, info, rand)
                            same = (
                                not term
                                and s2n == s2
                                and rn == r
                                and find(entry[CHILDREN], o) is child
                            )
                    if not same:
                        diverged = k, node, entry, s2n, o, rn, term
                        break
                state = s2
            if diverged is None:
                if steps and steps[-1][3] is not None and get(state, 0) & heuristic_flag:
                    new_value = estimate(state, len(steps))
                    if new_value != value:  # only the estimate it ended on moved
                        if sampled:
                            take_out(history)
                            history[2] = new_value
                            put_in(history)
                        else:  # max: refresh_values recomputes from the counts after
                            if not max_backup:
                                shift_value(steps, new_value - value, discount)
                            history[2] = new_value
                        revised += 1
                kept.append(history)
                touched.append(history)
                continue
            # Out with the history from step k; in with the new model's answer at k and a new
            # episode on from there; then forget what no history reaches. The steps before k
            # keep their counts and rewards: with the mean backup their values move by the
            # change in the return from k, with max refresh_values recomputes them after.
            k, node, entry, s2n, o, rn, term = diverged
            if sampled:
                take_out(history)
            else:
                old_return = backup(steps[k:], value, discount, max_backup, sign=-1)
            path = steps[:k]
            value, _depth = descend(
                node, state, k, path, (entry, s2n, o, rn, term), stop=not episode_on
            )
            last = path[-1][3] if len(path) > k else None
            # a node the revision created holds its one state (old states leave only later)
            created += last is not None and len(last.particles) == 1
            revision = [start, path, value]
            if sampled:
                put_in(revision)
            else:
                new_return = backup(path[k:], value, discount, max_backup, sign=1)
                if not max_backup and k:
                    shift_value(path[:k], new_return - old_return, discount)
            prune(steps[k:], later)
            kept.append(revision)
            touched.append(revision)
            revised += 1
        # the max backup's sums are made whole again by refresh_values after
        self._tree_size += created - later.apply()
        self.histories = kept
        return revised, deleted, touched

    # Belief update -------------------------------------------------------------------------
    def update(self, action: int, observation: tuple) -> dict[str, Any]:
        root = self.root
        entry = root.entry(action)
        child = None
        if entry is not None:
            child = self.grouping.find_child(entry[CHILDREN], observation)
        result: BeliefUpdate = particle_filter(
            self.model,
            root.particles,
            action,
            observation,
            child.particles if child is not None and self.grouping.posterior_samples else [],
            self.options.min_particles,
            self.options.replenish_rounds,
            self.rng,
            self.options.replenish_target,
            self.options.rejuvenation,
        )
        if child is not None and self.options.reuse_tree:
            child.particles = result.particles
            self.root = child
            self.histories = reroot(self.histories, child)
            self._tree_size = count_nodes(child)
            reused = True
        else:
            self.root = self._new_node(result.particles[0])
            self.root.particles = result.particles
            self.histories = []
            self._tree_size = 1
            reused = False
        return {"reused_subtree": reused, **result.stats}
