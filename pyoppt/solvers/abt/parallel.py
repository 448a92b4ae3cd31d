"""Root-parallel ABT: several processes search for one decision (``solver.options.workers``).

Each worker is a process forked at the solver's first ``reset`` that owns a whole ABT of its
own (:class:`~pyoppt.solvers.abt.solver.ABT` with ``workers = 1``): its tree, its histories, its
particle belief and its random streams. Every call of the solver goes to every worker:

- ``reset(rng)``: each worker starts from its own stream, ``SeedSequence(x).spawn(workers)``
  with ``x`` drawn from ``rng``, and draws its own ``min_particles`` from the initial belief;
- ``plan``: every worker searches from its own root, at the same time. With ``episodes = E``
  worker ``w`` runs ``E // W`` episodes, plus one for ``w < E % W``; with ``planning_time = T``
  each runs ``T`` of its own CPU, so a step takes about ``T`` of wall time and ``W T`` of CPU.
  The root statistics are merged per action (visits summed, values averaged weighted by
  visits) and the action is chosen from them as one ABT chooses from its root: the highest
  value, more visits breaking ties, the lowest action index breaking the rest;
- ``update(action, observation)``: every worker filters its own particles and keeps its own
  subtree of that action and observation, as ``reuse_tree`` says (a worker that never tried
  the action starts a fresh root from its filtered belief);
- ``model_changes``: applied to the parent's planning components, as the one-process ABT does,
  and by every worker to its own copies (forked, they do not share the parent's), each then
  revising its own histories as ``on_change`` says.

Root parallelisation keeps what ABT is about: each tree is reused across steps and revised
after a change, in its own process, and nothing but root statistics and requests crosses
between processes. With a fixed episode budget and worker count a run is reproducible, run to
run: the split, the streams and the merge are all fixed by the seed.

What the parent reports: ``belief()`` is the union of the workers' particles, in worker order
(``W * min_particles`` of them); ``tree()`` is a view of the merged root alone, its actions with
the merged values and visits and no subtrees (those stay in the workers), whose ``size()`` is
the sum of the workers' tree sizes. Plan statistics sum ``episodes``, ``tree_size``,
``root_visits`` and ``root_particles`` over the workers, take the deepest ``depth``, and count
in ``planning_cpu_s`` the CPU of every worker plus the parent's own; ``workers_cpu_s`` is the
workers' part, ``planning_wall_s`` the wall time of the step, ``workers_episodes`` each one's
episodes. Update and change statistics sum the counts over the workers (``belief_rounds``: the
most any worker needed; ``reused_subtree``: whether every worker did; ``belief_event``: the
first worker's that has one).

Processes: workers are forked (the start method ``fork``; Linux and macOS). Where there is no
fork (Windows) the solver refuses ``workers > 1`` when it is built. They ignore Ctrl-C, which
the parent handles; ``close()`` (the runner calls it at the end of a run, after a failure and
after Ctrl-C) ends them, and so does the parent's exit or death: a worker exits when its pipe
to the parent closes. An exception in a worker becomes, in the worker, the same
:class:`PluginError` the one-process path gives (:func:`pyoppt.contracts.model.blame`), and the
parent raises it; a worker that dies is reported as the solver's failure with its exit code.
Inside ``pyoppt sweep`` each combination's process (spawned, not daemonic) forks its own
workers; a daemonic process, which multiprocessing forbids to have children, gets a clear
error instead.
"""

from __future__ import annotations

import multiprocessing
import os
import random
import signal
import sys
import time
import weakref
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
from pydantic import BaseModel

from pyoppt.contracts.components import Component
from pyoppt.contracts.errors import PluginError
from pyoppt.contracts.model import Model, blame
from pyoppt.solvers.abt.solver import ABT, ABTOptions
from pyoppt.solvers.abt.tree import ACTION, N, Node, Q, TreeView

#: Statistics merged by the largest value rather than the sum over workers.
_LARGEST = frozenset({"belief_rounds", "depth"})


def shares(episodes: int, workers: int) -> list[int]:
    """Search episodes of each worker when a step has ``episodes`` in all."""
    base, extra = divmod(episodes, workers)
    return [base + (1 if w < extra else 0) for w in range(workers)]


def merge_entries(roots: list[list[tuple[int, int, float]]]) -> list[list]:
    """One root's action entries from the workers' ``(action, visits, value)`` lists: visits
    summed, values averaged weighted by visits (an action no worker visited: the plain mean of
    its values), in action order."""
    acc: dict[int, list] = {}
    for entries in roots:
        for a, n, q in entries:
            t = acc.setdefault(a, [0, 0.0, 0.0, 0])
            t[0] += n
            t[1] += n * q
            t[2] += q
            t[3] += 1
    merged: list[list] = []
    for a in sorted(acc):
        n, weighted, plain, k = acc[a]
        merged.append([weighted / n if n else plain / k, n, a, {}, 0.0, 0.0])
    return merged


def merge_stats(stats: list[dict[str, Any]]) -> dict[str, Any]:
    """Statistics of the workers as one: numbers summed (those of :data:`_LARGEST`: the
    largest), a flag true when every worker's is, anything else the first worker's that has
    it."""
    out: dict[str, Any] = {}
    for s in stats:
        for key, value in s.items():
            if key not in out:
                out[key] = value
            elif isinstance(value, bool):
                out[key] = out[key] and value
            elif isinstance(value, (int, float)) and isinstance(out[key], (int, float)):
                out[key] = max(out[key], value) if key in _LARGEST else out[key] + value
    return out


class _MergedTree(TreeView):
    """The merged root (actions, merged values and visits; no subtrees) and the size of the
    workers' trees together."""

    def __init__(self, root: Node, names: tuple[str, ...], grouped: bool, size: int) -> None:
        super().__init__(root, names, grouped)
        self._size = size

    def size(self) -> int:
        return self._size


# In the worker -------------------------------------------------------------------------------
def _reset(abt: ABT, seed: np.random.SeedSequence, particles: list[tuple] | None) -> None:
    abt.reset(np.random.default_rng(seed), particles)


def _plan(abt: ABT, steps_left: int) -> tuple[list[tuple[int, int, float]], dict[str, Any]]:
    _action, stats = abt.plan(steps_left)
    stats.pop("action_values", None)
    return [(e[ACTION], e[N], e[Q]) for e in abt.root.entries], stats


def _update(abt: ABT, action: int, observation: tuple) -> dict[str, Any]:
    return abt.update(action, observation)


def _changes(abt: ABT, kinds: list[tuple[str, BaseModel]], steps_left: int) -> dict[str, Any]:
    # the worker's own copies of the changing components
    return abt.model_changes([(getattr(abt.model, k), c) for k, c in kinds], steps_left)


def _belief(abt: ABT) -> np.ndarray:
    return abt.belief()


_HANDLERS: dict[str, Callable[..., Any]] = {
    "reset": _reset,
    "plan": _plan,
    "update": _update,
    "changes": _changes,
    "belief": _belief,
}


def _serve(conn: Connection, abt: ABT, inherited: list[Connection]) -> None:
    """A worker's loop: answer each request with ``("ok", result, cpu)`` or ``("error",
    (kind, name, message, where), cpu)`` until told to close or the parent goes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    # The process's own streams, not what the parent had in their place (the run's progress
    # display redirects them through its console, whose lock a thread may have held at fork)
    sys.stdout = sys.__stdout__ or sys.stdout
    sys.stderr = sys.__stderr__ or sys.stderr
    for other in inherited:  # the parent's ends of the earlier workers' pipes
        other.close()
    while True:
        try:
            request = conn.recv()
        except (EOFError, OSError):
            return  # the parent closed the pipe, or died
        op = request[0]
        if op == "close":
            return
        cpu0 = time.process_time()
        try:
            reply: tuple = ("ok", _HANDLERS[op](abt, *request[1:]))
        except Exception as exc:
            err = blame(exc)
            reply = ("error", (err.kind, err.name, err.message, err.where))
        try:
            conn.send((*reply, time.process_time() - cpu0))
        except (BrokenPipeError, OSError):
            return


# In the parent -------------------------------------------------------------------------------
class _Pool:
    """The worker processes and the parent's ends of their pipes."""

    def __init__(self, solvers: list[ABT]) -> None:
        ctx = multiprocessing.get_context("fork")
        self.owner = os.getpid()
        self.conns: list[Connection] = []
        self.procs: list[Any] = []
        self.busy = [False] * len(solvers)
        try:
            for w, abt in enumerate(solvers):
                mine, theirs = ctx.Pipe()
                proc = ctx.Process(
                    target=_serve,
                    args=(theirs, abt, list(self.conns)),
                    name=f"pyoppt-abt-worker-{w}",
                    daemon=True,  # ended by multiprocessing at exit should close() not run
                )
                proc.start()
                theirs.close()  # so that the parent sees the worker's death as EOF
                self.conns.append(mine)
                self.procs.append(proc)
        except BaseException:
            _shutdown(self.owner, self.procs, self.conns, self.busy)
            raise

    def call(self, op: str, args: list[tuple]) -> tuple[list[Any], list[float]]:
        """Send ``op`` with ``args[w]`` to each worker ``w``, then wait for every answer; the
        first failure, by worker, is raised once all have answered."""
        for w, conn in enumerate(self.conns):
            try:
                conn.send((op, *args[w]))
            except (BrokenPipeError, OSError):
                raise self._lost(w) from None
            self.busy[w] = True
        replies = []
        for w, conn in enumerate(self.conns):
            try:
                reply = conn.recv()
            except (EOFError, OSError):
                raise self._lost(w) from None
            self.busy[w] = False
            replies.append(reply)
        for status, payload, _cpu in replies:
            if status == "error":
                raise PluginError(*payload)
        return [r[1] for r in replies], [r[2] for r in replies]

    def _lost(self, w: int) -> PluginError:
        proc = self.procs[w]
        proc.join(1.0)
        code = proc.exitcode
        how = (
            "is still running"
            if code is None
            else f"was killed by signal {-code}"
            if code < 0
            else f"exited with status {code}"
        )
        return PluginError(
            "solver",
            ABT.name,
            f"worker process {w} of {len(self.procs)} ended without answering: it {how} "
            "(a plugin that crashed the interpreter or called exit?)",
        )


def _shutdown(owner: int, procs: list, conns: list[Connection], busy: list[bool]) -> None:
    """End the workers: an idle one is asked to close, one that is mid-request (after Ctrl-C
    or a failure) or does not stop within 2 s is terminated, then killed."""
    if os.getpid() != owner:
        return  # a fork of the parent: the workers are not its children
    for w, conn in enumerate(conns):
        if not busy[w]:
            try:
                conn.send(("close",))
            except (OSError, ValueError):
                pass
    deadline = time.monotonic() + 2.0
    for w, proc in enumerate(procs):
        if not busy[w]:
            proc.join(max(0.0, deadline - time.monotonic()))
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(2.0)
        if proc.is_alive():
            proc.kill()
            proc.join(2.0)
    for conn in conns:
        conn.close()
    procs.clear()
    conns.clear()


class ParallelABT(ABT):
    """ABT with ``workers > 1``: root-parallel search in forked worker processes (module doc).
    Built by ``ABT(options, model)`` itself when ``options.workers > 1``."""

    def __init__(self, options: ABTOptions, context: Model) -> None:
        super().__init__(options, context)
        if "fork" not in multiprocessing.get_all_start_methods():
            raise ValueError(
                f"workers = {options.workers} needs processes started by fork, which this "
                "platform does not have (Linux and macOS do); set solver.options.workers = 1"
            )
        self.n_workers = options.workers
        split = shares(options.episodes, self.n_workers) if options.episodes is not None else None
        self._solvers = [
            ABT(
                options.model_copy(
                    update={"workers": 1, "episodes": split[w] if split is not None else None}
                ),
                context,
            )
            for w in range(self.n_workers)
        ]
        self._pool: _Pool | None = None
        self._finalizer: Any = None
        self._belief: np.ndarray | None = None
        self._tree_size_all = 0

    # Workers --------------------------------------------------------------------------------
    def _workers(self) -> _Pool:
        if self._pool is None:
            if multiprocessing.current_process().daemon:
                raise PluginError(
                    "solver",
                    self.name,
                    f"workers = {self.n_workers}: this is a daemonic process, which may not "
                    "start processes of its own; set solver.options.workers = 1 here",
                )
            pool = _Pool(self._solvers)
            self._pool = pool
            # the workers end with the solver, or at exit, should close() not be called
            self._finalizer = weakref.finalize(
                self, _shutdown, pool.owner, pool.procs, pool.conns, pool.busy
            )
        return self._pool

    def close(self) -> None:
        if self._finalizer is not None:
            self._finalizer()  # once: a finalizer runs at most one time
        self._pool = None
        self._finalizer = None

    def _call(self, op: str, *args: Any) -> tuple[list[Any], list[float]]:
        self._belief = None
        return self._workers().call(op, [args] * self.n_workers)

    # Solver ---------------------------------------------------------------------------------
    def reset(self, rng: np.random.Generator, particles: list[tuple] | None = None) -> None:
        self.rng = rng
        self.rand = random.Random(int(rng.integers(2**63)))
        seeds = np.random.SeedSequence(int(rng.integers(2**63))).spawn(self.n_workers)
        pool = self._workers()
        self._belief = None
        pool.call("reset", [(seed, particles) for seed in seeds])
        self.root = Node([])
        self._tree_size_all = self.n_workers

    def plan(self, steps_left: int) -> tuple[int, dict[str, Any]]:
        cpu0, wall0 = time.process_time(), time.perf_counter()
        answers, cpus = self._call("plan", steps_left)
        root = Node([])
        root.entries = merge_entries([entries for entries, _stats in answers])
        parts = [stats for _entries, stats in answers]
        root.n = sum(s["root_visits"] for s in parts)
        self.root = root
        best = root.best_entry()
        action = best[ACTION] if best is not None else self.rand.randrange(self.n_actions)
        ranked = sorted(root.entries, key=lambda e: (-e[Q], -e[N]))
        names = self.model.action_space.names
        n = sum(s["episodes"] for s in parts)
        workers_cpu = sum(cpus)
        cpu = workers_cpu + time.process_time() - cpu0
        self._tree_size_all = sum(s["tree_size"] for s in parts)
        stats = {
            "episodes": n,
            "planning_cpu_s": round(cpu, 6),
            "episodes_per_cpu_s": round(n / cpu, 1) if cpu > 0 else None,
            "tree_size": self._tree_size_all,
            "depth": max(s["depth"] for s in parts),
            "root_visits": root.n,
            "root_particles": sum(s["root_particles"] for s in parts),
            "action_values": [
                {"action": names[e[ACTION]], "value": round(e[Q], 6), "visits": e[N]}
                for e in ranked[: self.options.action_values_reported]
            ],
            "workers": self.n_workers,
            "workers_cpu_s": round(workers_cpu, 6),
            "workers_episodes": [s["episodes"] for s in parts],
            "planning_wall_s": round(time.perf_counter() - wall0, 6),
        }
        return action, stats

    def update(self, action: int, observation: tuple) -> dict[str, Any]:
        answers, _cpus = self._call("update", action, tuple(observation))
        stats = merge_stats(answers)
        stats["reused_subtree_workers"] = sum(bool(a.get("reused_subtree")) for a in answers)
        return stats

    def model_changes(
        self, changes: list[tuple[Component, BaseModel]], steps_left: int
    ) -> dict[str, Any]:
        cpu0 = time.process_time()
        kinds = []
        for component, change in changes:
            if getattr(self.model, component.kind, None) is not component:
                raise ValueError(
                    f"{component.kind} plugin {component.name!r} is not a component of the "
                    "planning model: the workers cannot tell which of their copies changes"
                )
            kinds.append((component.kind, change))
        if self.options.on_change != "ignore":
            for component, change in changes:
                component.apply_change(change)  # the parent's copy, as one ABT does
        answers, _cpus = self._call("changes", kinds, steps_left)
        stats = merge_stats(answers)
        stats["change_cpu_s"] = round(
            stats.get("change_cpu_s", 0.0) + time.process_time() - cpu0, 6
        )
        return stats

    def belief(self) -> np.ndarray:
        if self._pool is None:
            return super().belief()
        if self._belief is None:
            parts, _cpus = self._workers().call("belief", [()] * self.n_workers)
            self._belief = np.concatenate(parts)
        return self._belief

    def tree(self) -> TreeView:
        return _MergedTree(
            self.root,
            self.model.action_space.names,
            self.grouping.continuous,
            self._tree_size_all,
        )

    def warnings(self) -> list[str]:
        out = super().warnings()
        cores = os.cpu_count() or 1
        if self.n_workers > cores:
            out.append(
                f"workers = {self.n_workers} on a machine with {cores} CPU(s): the workers "
                "share cores, so a step at planning_time = T takes more than T of wall time, "
                "and a fixed episode budget runs no faster than with fewer workers"
            )
        return out
