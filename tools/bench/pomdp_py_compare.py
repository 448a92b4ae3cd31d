#!/usr/bin/env python3
"""pyoppt's ABT against pomdp_py's POMCP on RockSample(7,8) and Tag, on the same machine.

Run from the repository root (needs the bench extra: ``pip install 'pyoppt[bench]'``, which pins
pomdp-py==1.3.5.1)::

    python tools/bench/pomdp_py_compare.py                      # 1.0 CPU s/step, 25 episodes
    python tools/bench/pomdp_py_compare.py --sims 1000          # fixed simulations per step
    python tools/bench/pomdp_py_compare.py --quick              # smoke run: 2 episodes, 0.05 s/step
    python tools/bench/pomdp_py_compare.py --problems tag --runs 50 --seed 3 --out runs/cmp
    python tools/bench/pomdp_py_compare.py --sims 300 --runs 2 --verify-counts   # check counts

The two planners run side by side, one per core: pyoppt in a worker subprocess (this file with
``--pyoppt-worker``, which runs ``pyoppt run problems/<problem>.toml ...`` for each problem in
turn), pomdp_py in this process at the same time, so whatever else loads the machine loads both.
``--sequential`` runs pyoppt first and pomdp_py after it instead. Each result records the share
of its wall time during which the other planner was running (``overlap``). For each planner the
script prints the mean discounted return (γ = 0.95) ± standard error, the mean number of steps,
simulations per step, planning CPU seconds per step, simulations per CPU second, model steps per
simulation and model steps per CPU second, then the pyoppt/pomdp_py ratios of both rates.
``--out DIR`` saves ``DIR/pomdp_py_compare.json`` with every episode's raw results (per-step
simulations and model steps too), and pyoppt's run folders go in ``DIR/pyoppt_<problem>/``.

What a "simulation" is, and what a model step is
------------------------------------------------
A **model step** is one call of the generative model, (s, a) -> (s', o, r), wherever the search
makes it: in the tree or in a rollout. It is the same unit on both sides, as far as the two
problems' models are the same (below). A **simulation** is not:

- A pomdp_py POMCP simulation descends the tree, expands one node, then runs a random rollout
  until the depth reaches ``max_depth``, counted from the root. It never checks for a terminal
  state, so every simulation is ``max_depth`` model steps (30 on RockSample, 15 on Tag), or
  ``max_depth`` + 1 when the tree is already that deep.
- A pyoppt ABT search episode descends the tree and ends where it adds a node, reaches a
  terminal state, or reaches the depth limit. With ``leaf_estimate = "heuristic"`` (the setting
  in the problem files) the new leaf is valued by one heuristic call, which is not a model step
  and is counted apart (``leaf_estimates``). An episode is a few model steps.

So the ratio of simulations per CPU second mixes implementation speed with algorithm design,
and the ratio of model steps per CPU second is the nearer measure of speed on like work; the
work per model step still differs (ABT's UCB descent and backup against pomdp_py's rollout
policy and history tuples, and the two libraries' own models).

How the counts are taken, without slowing the timed search: for pyoppt, each ABT history is
the list of one episode's model steps, so the worker counts the histories a ``plan()`` added
(and which of them ended on a heuristic estimate), after ``plan()`` has returned and its CPU
time has been taken; the counts go in ``steps.jsonl`` as ``model_steps``, ``leaf_estimates``
and ``terminal_ends``. For pomdp_py, every tree step adds one visit to one QNode, so the tree's
visit counts, read before and after ``plan()`` outside the timer, give the tree steps; model
steps are ``max_depth`` per simulation plus the simulations that stepped past ``max_depth``
(see ``pomcp_step_counts``), and rollout steps are the rest. ``--verify-counts`` also counts
every call with wrappers (``model.simulate`` for ABT; the transition model's ``sample`` and the
rollout policy's ``rollout`` for pomdp_py) and reports the steps where the two differ; the
wrappers slow pomdp_py by 7-15 %, which is why the timed figures do not use them.

How pomdp_py is run, and the patches applied at run time
--------------------------------------------------------
pomdp_py is imported, never copied. Its installed files are never edited. Every change is a
runtime monkeypatch in this file, with a comment at the patch that says why it is there:

1. **Budget clock.** POMCP's ``planning_time`` budget uses ``time.time()``, which is wall
   clock. On a loaded machine that budget gives fewer simulations than a CPU-second budget. By
   default the module global ``time`` of ``pomdp_py.algorithms.po_uct`` is replaced by a shim
   whose ``time()`` is ``time.process_time()``. POMCP then stops after T **CPU** seconds, which
   is how pyoppt's ``planning_time`` works. ``--pomcp-wall-clock`` turns this patch off.
   Either way, CPU time is measured with ``time.process_time()`` around every ``plan()`` call
   and that measurement is what the table reports. Wall time is recorded in the JSON.
2. **Tag on Python 3.11.** ``TagPolicyModel.sample``/``rollout`` and
   ``TagTargetMotionPolicy.random`` call ``random.sample(<set>, 1)``, which raises TypeError
   from Python 3.11 on. They are replaced by ``random.choice(list(<set>))``, which is what
   ``random.sample`` did with a set before 3.11.
3. **Tag capture is absorbing.** pomdp_py's Tag has no terminal state. After a capture the model
   keeps charging −1 per move and paying +10 for every further Tag, so the search overvalues the
   states after a capture. Here a captured state transitions to itself with reward 0.

Two things are done outside pomdp_py's models; neither is a patch:

- **Particle deprivation.** ``POMCP.update`` raises ``ValueError("Particle deprivation.")`` in
  two cases: when the tree has no node for the real (action, observation), and when that node
  holds no particles. The second case happens because pomdp_py never adds the state that
  *creates* a depth-1 node to that node's belief. When either happens, the belief is rebuilt
  here by rejection sampling: sample a state from the previous belief, step it through the
  agent's own models, keep it if the observation matches. If no sample is kept, the script
  falls back to the states consistent with the observation: on Tag, the target at the seen cell
  or anywhere except the robot's cell; on RockSample, the checked rock set to the observed type.
  The old tree is then discarded. The script gives POMCP a new expanded root that holds the
  rebuilt belief. Building that root costs belief-update time, not planning time. POMCP would
  otherwise deep-copy the belief into a new root inside its timed search, as it does at the
  first step of every episode. Each episode records these events as ``deprivations``.
- **Reinvigoration.** pomdp_py tops the belief up with exact copies of surviving particles and
  adds no noise. The message it prints for each top-up is captured and counted as
  ``reinvigorations``.

Reproducibility: python's ``random`` and numpy are seeded for every episode from
``(--seed, episode)``, and the episode's true start state is the first thing drawn. pomdp_py
builds action lists by iterating over sets of actions, and those orders depend on string
hashing. When started as a script, this file therefore re-executes itself with
``PYTHONHASHSEED=0``. With ``--sims`` a pomdp_py episode is then repeatable. With a time budget
it is not, because the number of simulations per step varies.

Settings used for POMCP (change with ``--pomcp PROBLEM.KEY=VALUE``)
-----------------------------------------------------------------
- RockSample: exploration_const 5, max_depth 30, num_visits_init 1. These are the values in
  pomdp_py 1.3.5.1's own ``rocksample_problem.main()``. The rollout policy is the agent's
  policy model (``RSPolicyModel``, uniform over the actions it offers). Belief: 1000 particles,
  pyoppt's ``min_particles``. pomdp_py's own ``init_particles_belief`` always makes 200
  particles, whatever it is asked for.
- Tag: exploration_const 20, max_depth 15. These are the values in pomdp_py's
  ``tag.problem.main()``, which uses POUCT with an exact histogram belief there. POMCP is used
  here so that both planners use particle beliefs. The rollout policy is ``TagPolicyModel``,
  uniform. Belief: 5000 particles, pyoppt's ``min_particles``. ``TagProblem``'s default of 6
  particles is not used.
- Both problems: γ = 0.95, at most 90 steps per episode. A RockSample episode also ends when the
  rover exits; a Tag episode ends on capture.

How pomdp_py 1.3.5.1's problems differ from the standard definitions
--------------------------------------------------------------------
The standard definitions are Smith & Simmons 2004 and Pineau et al. 2003, as coded in POMCP,
DESPOT and TAPIR. On both sides of this comparison the problems have the same maps, rewards,
sensor and discount. They are **not** identical problems. The differences on pomdp_py's side:

RockSample(7,8), from ``pomdp_py.problems.rocksample.rocksample_problem``:

- The layout is built here by hand. It is the standard one: rocks at (2,0) (0,1) (3,1) (6,3)
  (2,4) (3,4) (5,5) (1,6), start at (0,3), rock types drawn 50/50 each episode. Left to itself,
  pomdp_py generates random rock positions and a random start row.
- pomdp_py's y axis points down (NORTH = (0,−1)). Entering the standard coordinates as they are
  gives the north–south mirror image. It is an equivalent problem, since distances are
  unchanged.
- There is no −100 penalty for moving off the grid. A move north, south or west off the grid
  leaves the rover where it is with reward 0. ``RSPolicyModel.get_all_actions`` does not offer
  those moves, so neither the tree nor the rollouts ever take them. This is POMCP's "legal"
  action set.
- Sample is always offered. Sampling a cell with no rock gives **0** (standard: −100), so real
  episodes can waste steps on it. Sampling an already-sampled rock gives −10 (POMCP/DESPOT:
  −100).
- Check_i is always offered, including for rocks already sampled, which then read "bad" through
  the noisy sensor.
- As in the standard: sensor accuracy is η = (1 + 2^(−d/20))/2 with Euclidean d; a good rock
  gives +10 and a bad one −10; exiting east gives +10 and ends the episode.
- The search never checks for terminal states. The exit state is absorbing with reward 0, so
  the search only wastes depth there.
- The rollouts are uniform random over the offered actions. They use no "preferred"-action
  knowledge. pyoppt's ABT values leaves with the exact-MDP heuristic instead of a rollout.

Tag, from ``pomdp_py.problems.tag``, the standard 29-cell map ``example_worlds.world0``:

- Rewards are as in the standard: −1 per move, +10 for a Tag on the opponent's cell, −10 for a
  Tag elsewhere. The observation is also standard: the opponent is seen only when it is on the
  robot's cell, and the robot's position is known.
- **The opponent model differs.** With probability 0.2 the opponent stays. Otherwise it moves
  uniformly among the *valid* moves that *strictly increase the Euclidean distance* from the
  robot's pre-move position, and stays if there are none. In the standard model, the opponent
  moves away along x with probability 0.4 and away along y with 0.4; when aligned on an axis,
  that 0.4 is split between the two directions; a blocked move means staying. pomdp_py's
  opponent therefore never loses a move to a wall.
- The opponent does **not** move when the robot tags. In the standard model it also moves on a
  failed tag.
- There is no terminal state after a capture. Patch 3 above makes capture absorbing.
- Moves into walls or off the map are not offered to the robot. In the standard model they are
  legal no-ops that cost −1. So pomdp_py's robot cannot wait in place, except by a failed Tag.
- The robot's start cell is known to the belief from step 0. TAPIR starts with the robot's
  position uniform and learns it from the first observation. The target starts uniform over all
  29 cells, which may include the robot's cell.
- The rollouts are uniform random. ABT values leaves with a distance heuristic.

Other pomdp_py POMCP behaviour worth knowing:

- The executed action is the root child with the highest mean Q, not the most visited one.
- ``max_depth`` counts from the root.
- The first ``plan()`` of an episode deep-copies the whole belief into the new root *inside*
  the timed search. For 5000 Tag particles that is about 0.06 s of the first step's budget.
- Every ``update()`` deep-copies the particle set twice. That time is outside planning. It is
  reported as belief-update CPU, about 0.1 s per step on Tag with 5000 particles.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import importlib.util
import io
import json
import math
import os
import platform
import random
import resource
import subprocess
import sys
import tempfile
import time
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import mean_se  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
GAMMA = 0.95
MAX_STEPS = 90
PROBLEM_FILES = {"rocksample": "problems/rocksample_7_8.toml", "tag": "problems/tag.toml"}
TITLES = {"rocksample": "RockSample(7,8)", "tag": "Tag (29 cells)"}
POMCP_DEFAULTS: dict[str, dict[str, Any]] = {
    # pomdp_py 1.3.5.1 rocksample_problem.main(): max_depth=30, exploration_const=5,
    # num_visits_init=1
    "rocksample": {
        "exploration_const": 5.0,
        "max_depth": 30,
        "num_visits_init": 1,
        "particles": 1000,
    },
    # pomdp_py 1.3.5.1 tag/problem.py main(): max_depth=15, exploration_const=20
    "tag": {"exploration_const": 20.0, "max_depth": 15, "num_visits_init": 0, "particles": 5000},
}
RS_ROCKS = [(2, 0), (0, 1), (3, 1), (6, 3), (2, 4), (3, 4), (5, 5), (1, 6)]  # POMCP/DESPOT Init_7_8
RS_START = (0, 3)


# ----------------------------------------------------------------------------------------------
# seeding and statistics
def episode_seed(seed: int, episode: int) -> int:
    """A 64-bit seed that depends on (seed, episode) only."""
    return int(np.random.SeedSequence([seed, episode]).generate_state(1, np.uint64)[0])


def seed_everything(seed: int, episode: int) -> int:
    s = episode_seed(seed, episode)
    random.seed(s)
    np.random.seed(s % 2**32)
    return s


def summarise(episodes: list[dict]) -> dict:
    """The table's figures. Rates are ratios of sums: total simulations (or model steps) / total
    planning CPU. Model-step figures appear when every episode carries ``model_steps``."""
    n = len(episodes)
    if n == 0:
        return {"n_episodes": 0}
    m, se = mean_se([e["discounted_return"] for e in episodes])
    steps = sum(e["steps"] for e in episodes)
    sims = sum(e["search_episodes"] for e in episodes)
    cpu = sum(e["planning_cpu_s"] for e in episodes)
    out = {
        "n_episodes": n,
        "mean_discounted_return": m,
        "stderr_discounted_return": se,
        "mean_steps": steps / n,
        "sims_per_step": sims / steps if steps else float("nan"),
        "cpu_s_per_step": cpu / steps if steps else float("nan"),
        "sims_per_cpu_s": sims / cpu if cpu > 0 else float("nan"),
    }
    if all(e.get("model_steps") is not None for e in episodes):
        model = sum(e["model_steps"] for e in episodes)
        out["model_steps_per_step"] = model / steps if steps else float("nan")
        out["model_steps_per_sim"] = model / sims if sims else float("nan")
        out["model_steps_per_cpu_s"] = model / cpu if cpu > 0 else float("nan")
        # the parts of a simulation: POMCP's tree steps and rollout steps; ABT's leaf estimates
        # (heuristic calls, not model steps) and the episodes that ended in a terminal state
        for key in ("tree_steps", "rollout_steps", "leaf_estimates", "terminal_ends"):
            if all(e.get(key) is not None for e in episodes):
                out[f"{key}_per_sim"] = sum(e[key] for e in episodes) / sims if sims else 0.0
    if all("planning_wall_s" in e for e in episodes):
        out["wall_s_per_step"] = (
            sum(e["planning_wall_s"] for e in episodes) / steps if steps else float("nan")
        )
    for key in ("deprivations", "reinvigorations", "update_cpu_s"):
        if all(key in e for e in episodes):
            out[key] = sum(e[key] for e in episodes)
    return out


def ratios(a: dict, b: dict) -> dict[str, float]:
    """pyoppt/pomdp_py ratios of the rates two summaries share (absent or NaN rates are left
    out): ``sims_per_cpu_s`` (an ABT episode against a POMCP simulation) and
    ``model_steps_per_cpu_s`` (one generative step against one)."""
    out = {}
    for key in ("sims_per_cpu_s", "model_steps_per_cpu_s"):
        x, y = a.get(key), b.get(key)
        if x is None or y is None or math.isnan(x) or math.isnan(y) or y == 0:
            continue
        out[key] = x / y
    return out


def overlap_fraction(interval: tuple[float, float], others: list[tuple[float, float]]) -> float:
    """The share of ``interval`` (wall start, end) during which one of ``others`` ran: how much
    of a planner's run had the other planner running on the second core."""
    start, end = interval
    if end <= start:
        return 0.0
    cut = sorted((max(a, start), min(b, end)) for a, b in others if min(b, end) > max(a, start))
    covered, reach = 0.0, start
    for a, b in cut:
        if b > reach:
            covered += b - max(a, reach)
            reach = b
    return covered / (end - start)


# ----------------------------------------------------------------------------------------------
# counting model steps without slowing the timed search
#
# A model step is one call of the generative model, (s, a) -> (s', o, r): in the tree and in
# rollouts alike. Neither planner is slowed to count: both counts are read off what the search
# leaves behind, after its timer has stopped. ``--verify-counts`` also counts every call with
# wrappers (which cost pomdp_py 7-15 % of its rate) and checks the two agree.
def abt_step_counts(paths: list[list], depth_limit: int, horizon_cut: bool) -> dict[str, int]:
    """Model steps and leaf estimates of one ABT planning step, from the histories it added.

    Each element of a history's ``path`` is one call of ``model.simulate`` (a step that ended
    in a terminal state has ``None`` as its child), so a history of k steps is k model steps.
    A non-terminal episode ends on the leaf estimate of its last state (with the shipped
    ``leaf_estimate = "heuristic"``, one heuristic call, which is not a model step), except at
    the depth limit when that limit is the horizon (``horizon_cut``), where the value is 0."""
    model = leaf = term = 0
    for path in paths:
        k = len(path)
        model += k
        if k and path[-1][3] is None:
            term += 1
        elif k < depth_limit or not horizon_cut:
            leaf += 1
    return {"model_steps": model, "leaf_estimates": leaf, "terminal_ends": term}


def pomcp_tree_visits(root: Any, max_depth: int, num_visits_init: int) -> tuple[int, int]:
    """(tree steps, tree steps from depth ``max_depth``) recorded under a POMCP root.

    Every tree step of a pomdp_py simulation adds 1 to one QNode's ``num_visits``, which starts
    at ``num_visits_init``. A VNode's ``children`` maps actions to QNodes, a QNode's maps
    observations to VNodes. The root is depth 0."""
    if root is None:
        return 0, 0
    total = deep = 0
    stack = [(root, 0)]
    while stack:
        vnode, depth = stack.pop()
        for q in vnode.children.values():
            n = q.num_visits - num_visits_init
            total += n
            if depth >= max_depth:
                deep += n
            stack.extend((child, depth + 1) for child in q.children.values())
    return total, deep


def pomcp_step_counts(
    sims: int, max_depth: int, before: tuple[int, int], after: tuple[int, int]
) -> dict[str, int]:
    """Model steps of one POMCP planning step from ``pomcp_tree_visits`` before and after it.

    pomdp_py 1.3.5.1's ``_simulate`` takes tree steps until it creates a node at depth d, then
    ``_rollout`` steps from d while the depth is below ``max_depth``: max_depth steps in all,
    whatever the states (it never checks for a terminal state). A simulation that finds the
    tree already ``max_depth`` deep takes one more tree step, to depth max_depth + 1, and stops
    there without a rollout: those are the tree steps from depth ``max_depth``."""
    tree = after[0] - before[0]
    overflow = after[1] - before[1]
    model = sims * max_depth + overflow
    return {"model_steps": model, "tree_steps": tree, "rollout_steps": model - tree}


# ----------------------------------------------------------------------------------------------
# pomdp_py: import and runtime patches
_PATCHED: set[str] = set()


def import_pomdp_py():
    try:
        import pomdp_py  # noqa: F401
    except ImportError as e:  # pragma: no cover - depends on the environment
        sys.exit(
            f"pomdp_py is not installed ({e}); install the bench extra: pip install 'pyoppt[bench]'"
        )
    try:
        from importlib.metadata import version

        found = version("pomdp-py")
    except Exception:
        found = None
    if found != "1.3.5.1":
        print(
            f"warning: pomdp-py {found} found; this script was written for 1.3.5.1, whose "
            "internals (module names, the po_uct clock) it relies on",
            file=sys.stderr,
        )
    return pomdp_py


def patch_budget_clock(cpu: bool) -> None:
    """PATCH 1: make POMCP's planning_time budget count CPU seconds instead of wall seconds.

    po_uct.pyx does ``import time`` and calls ``time.time()`` in ``_search``/``_should_stop``.
    That is wall-clock time, so on a loaded machine a 1 s budget would give POMCP less CPU than
    pyoppt's 1 CPU-second budget gives ABT. The compiled module still looks the global ``time``
    up at run time, so replacing that global with a shim whose ``time()`` is ``process_time()``
    makes the budget a CPU budget. It affects only pomdp_py's POUCT/POMCP search loop. With
    ``cpu=False`` the original module is put back, and the budget is wall clock as shipped.
    """
    import pomdp_py.algorithms.po_uct as po_uct

    if cpu:
        po_uct.time = types.SimpleNamespace(time=time.process_time)
    else:
        po_uct.time = time


def patch_tag() -> None:
    """PATCHES 2 and 3, for pomdp_py's Tag models. Applied once, to the classes."""
    if "tag" in _PATCHED:
        return
    from pomdp_py.problems.tag.models.components.motion_policy import TagTargetMotionPolicy
    from pomdp_py.problems.tag.models.policy_model import TagPolicyModel
    from pomdp_py.problems.tag.models.reward_model import TagRewardModel
    from pomdp_py.problems.tag.models.transition_model import TagTransitionModel

    # PATCH 2 (Python 3.11): random.sample() no longer accepts a set, and these three methods
    # pass it the set returned by get_all_actions / _compute_candidate_actions. The
    # replacements draw uniformly from the same set with random.choice(list(...)), which is
    # what random.sample(set, 1)[0] did before 3.11. Without this, POMCP's rollouts raise
    # TypeError.
    def policy_sample(self, state, **kwargs):
        return random.choice(list(self.get_all_actions(state, **kwargs)))

    def policy_rollout(self, state, history=None):
        return random.choice(list(self.get_all_actions(state=state, history=history)))

    def motion_random(
        self, robot_position, target_position, valid_target_motion_actions, mpe=False
    ):
        # Same logic as TagTargetMotionPolicy.random in pomdp_py 1.3.5.1. Only the draw changed.
        if mpe or random.uniform(0, 1) > self._pr_stay:
            candidates = self._compute_candidate_actions(
                robot_position, target_position, valid_target_motion_actions
            )
            if len(candidates) == 0:
                return target_position
            return TagTransitionModel.if_move_by(
                self._grid_map, target_position, random.choice(list(candidates))
            )
        return target_position

    TagPolicyModel.sample = policy_sample
    TagPolicyModel.rollout = policy_rollout
    TagTargetMotionPolicy.random = motion_random

    # PATCH 3 (capture is terminal): pomdp_py's Tag has no terminal state. After
    # target_found=True it keeps charging -1 per move and paying +10 for each further Tag on
    # the target, so rollouts and the tree value post-capture states as a source of +10s. In
    # the standard Tag, capture ends the episode. Here a found state steps to a copy of itself
    # with reward 0, which makes capture absorbing. Non-found states are unchanged.
    orig_T = TagTransitionModel.sample
    orig_R = TagRewardModel.sample

    def absorbing_T(self, state, action, argmax=False):
        if state.target_found:
            return copy.deepcopy(state)
        return orig_T(self, state, action, argmax)

    def absorbing_R(self, state, action, next_state):
        if state.target_found:
            return 0
        return orig_R(self, state, action, next_state)

    TagTransitionModel.sample = absorbing_T
    TagRewardModel.sample = absorbing_R
    _PATCHED.add("tag")


#: Calls counted by ``--verify-counts``: the transition model's ``sample`` (one per model step:
#: pomdp_py's ``sample_explict_models`` calls it once per generative step) and the rollout
#: policy's ``rollout`` (one per rollout step).
CALLS = {"transition": 0, "rollout": 0}


def install_call_counters(agent) -> None:
    """For ``--verify-counts`` only: count calls with wrappers on the agent's model classes.

    The wrappers cost pomdp_py 7-15 % of its simulation rate, which is why the timed figures
    come from :func:`pomdp_tree_visits` instead. Installed once per class."""
    for cls, name, key in (
        (type(agent.transition_model), "sample", "transition"),
        (type(agent.policy_model), "rollout", "rollout"),
    ):
        tag = f"count:{cls.__qualname__}.{name}"
        if tag in _PATCHED:
            continue
        orig = getattr(cls, name)

        def counted(self, *a, _orig=orig, _key=key, **k):
            CALLS[_key] += 1
            return _orig(self, *a, **k)

        setattr(cls, name, counted)
        _PATCHED.add(tag)


# ----------------------------------------------------------------------------------------------
# pomdp_py: the two problems
class Instance:
    """One episode's agent, environment and problem-specific hooks."""

    def __init__(
        self,
        agent,
        env,
        done: Callable[[Any], bool],
        success: Callable[[Any], bool],
        consistent: Callable[[Any, Any, list], list],
    ):
        self.agent, self.env = agent, env
        self.done, self.success = done, success
        # consistent(action, observation, propagated_old_particles) -> states consistent with
        # the observation; the last resort after a particle deprivation.
        self.consistent = consistent


def make_rocksample(cfg: dict) -> Instance:
    import pomdp_py
    from pomdp_py.problems.rocksample.rocksample_problem import (
        CheckAction,
        RockSampleProblem,
        RockType,
        State,
    )

    k = len(RS_ROCKS)
    rock_locs = {pos: i for i, pos in enumerate(RS_ROCKS)}
    true_state = State(RS_START, tuple(RockType.random() for _ in range(k)), False)
    particles = [
        State(RS_START, tuple(RockType.random() for _ in range(k)), False)
        for _ in range(int(cfg["particles"]))
    ]
    problem = RockSampleProblem(
        7, k, true_state, rock_locs, pomdp_py.Particles(particles), half_efficiency_dist=20
    )

    def consistent(action, obs, propagated):
        if isinstance(action, CheckAction) and obs.quality is not None:
            out = []
            for s in propagated:
                types_ = list(s.rocktypes)
                types_[action.rock_id] = obs.quality
                out.append(State(s.position, tuple(types_), s.terminal))
            return out
        return propagated

    return Instance(
        problem.agent,
        problem.env,
        done=lambda s: s.terminal,
        success=lambda s: s.terminal,
        consistent=consistent,
    )


def make_tag(cfg: dict) -> Instance:
    import pomdp_py

    # Import the agent module, not tag.problem or tag.env. Those import the visualiser, which
    # needs pygame and cv2.
    from pomdp_py.problems.tag.agent.agent import GridMap, TagAgent, initialize_particles_belief
    from pomdp_py.problems.tag.domain.state import TagState
    from pomdp_py.problems.tag.example_worlds import world0

    patch_tag()
    grid_map = GridMap.from_str(world0[0])
    free = sorted(grid_map.free_cells())
    assert len(free) == 29, "world0 should be the standard 29-cell Tag map"
    robot0, target0 = random.choice(free), random.choice(free)
    belief = initialize_particles_belief(grid_map, robot0, num_particles=int(cfg["particles"]))
    agent = TagAgent(belief, grid_map, pr_stay=0.2, small=1, big=10)
    env = pomdp_py.Environment(
        TagState(robot0, target0, False), agent.transition_model, agent.reward_model
    )

    def consistent(action, obs, propagated):
        robot = env.state.robot_position  # deterministic and known to the agent
        if obs.target_position is not None:
            return [TagState(robot, obs.target_position, False)]
        return [TagState(robot, c, False) for c in free if c != robot]

    return Instance(
        agent,
        env,
        done=lambda s: s.target_found,
        success=lambda s: s.target_found,
        consistent=consistent,
    )


MAKERS = {"rocksample": make_rocksample, "tag": make_tag}


def rebuild_belief(inst: Instance, planner, action, obs, n: int) -> None:
    """After a particle deprivation: rejection-sample a new belief from the previous one.

    agent.belief is still the pre-step belief, because POMCP.update raises before
    set_belief.
    """
    import pomdp_py
    from pomdp_py.algorithms.pomcp import RootVNodeParticles

    agent = inst.agent
    old = agent.belief
    kept: list = []
    propagated: list = []
    for _ in range(10 * n):
        s2 = agent.transition_model.sample(old.random(), action)
        if len(propagated) < n:
            propagated.append(s2)
        if agent.observation_model.sample(s2, action) == obs:
            kept.append(s2)
            if len(kept) >= n:
                break
    if not kept:
        kept = inst.consistent(action, obs, propagated)
    while len(kept) < n:  # top up with copies, as pomdp_py's particle_reinvigoration does
        kept.append(copy.deepcopy(random.choice(kept)))
    agent.set_belief(pomdp_py.Particles(kept))
    # Give POMCP a fresh, expanded root that shares the new belief. With agent.tree = None,
    # POMCP.plan() would build that root itself inside the timed search, and deep-copying
    # thousands of particles there eats a small budget. On Tag at 0.05 s with 5000 particles
    # that left one simulation per step, so every step deprived again. The search only adds
    # particles to depth-1 nodes, never to the root, so sharing the belief is safe. This is
    # the same root pomdp_py would build: the same class, the history, and one child per
    # action valid in a sampled state.
    root = RootVNodeParticles(planner.num_visits_init, agent.history, belief=agent.belief)
    planner._expand_vnode(root, agent.history, state=agent.belief.random())
    agent.tree = root


def run_pomdp_py_episode(
    problem: str, episode: int, seed: int, budget: dict, cfg: dict, verify: bool = False
) -> dict:
    import pomdp_py

    s = seed_everything(seed, episode)
    inst = MAKERS[problem](cfg)  # the true start state is the first thing drawn
    agent, env = inst.agent, inst.env
    if verify:
        install_call_counters(agent)
    max_depth, visits_init = int(cfg["max_depth"]), int(cfg["num_visits_init"])
    planner = pomdp_py.POMCP(
        max_depth=int(cfg["max_depth"]),
        discount_factor=GAMMA,
        exploration_const=float(cfg["exploration_const"]),
        num_visits_init=int(cfg["num_visits_init"]),
        rollout_policy=agent.policy_model,  # the default RandomRollout() cannot list actions
        **budget,
    )
    n_particles = int(cfg["particles"])
    G, g, R = 0.0, 1.0, 0.0
    step_sims, step_cpu, step_wall = [], [], []
    step_model, step_tree, step_rollout = [], [], []
    mismatches: list[dict] = []
    deprivations = reinvigorations = 0
    update_cpu = 0.0
    steps = 0
    for _ in range(MAX_STEPS):
        # the tree's visit counts before and after the search, read outside the timer
        before = pomcp_tree_visits(getattr(agent, "tree", None), max_depth, visits_init)
        calls0 = dict(CALLS)
        c0, w0 = time.process_time(), time.perf_counter()
        action = planner.plan(agent)
        c1, w1 = time.process_time(), time.perf_counter()
        step_cpu.append(c1 - c0)
        step_wall.append(w1 - w0)
        n_sims = int(planner.last_num_sims)
        step_sims.append(n_sims)
        after = pomcp_tree_visits(agent.tree, max_depth, visits_init)
        counts = pomcp_step_counts(n_sims, max_depth, before, after)
        step_model.append(counts["model_steps"])
        step_tree.append(counts["tree_steps"])
        step_rollout.append(counts["rollout_steps"])
        if verify:
            called = {k: CALLS[k] - calls0[k] for k in CALLS}
            if (called["transition"], called["rollout"]) != (
                counts["model_steps"],
                counts["rollout_steps"],
            ):
                mismatches.append({"step": steps, "counted": counts, "called": called})
        reward = env.state_transition(action, execute=True)
        obs = env.provide_observation(agent.observation_model, action)
        G += g * reward
        g *= GAMMA
        R += reward
        steps += 1
        if inst.done(env.state):
            break
        u0 = time.process_time()
        agent.update_history(action, obs)
        buf = io.StringIO()
        try:
            with contextlib.redirect_stdout(buf):  # pomdp_py prints on every reinvigoration
                planner.update(agent, action, obs)
        except ValueError as e:
            if "deprivation" not in str(e).lower():
                raise
            deprivations += 1
            rebuild_belief(inst, planner, action, obs, n_particles)
        reinvigorations += buf.getvalue().count("Particle reinvigoration")
        update_cpu += time.process_time() - u0
    return {
        "episode": episode,
        "seed": s,
        "discounted_return": G,
        "return": R,
        "steps": steps,
        "success": bool(inst.success(env.state)),
        "planning_cpu_s": float(sum(step_cpu)),
        "planning_wall_s": float(sum(step_wall)),
        "search_episodes": int(sum(step_sims)),
        "model_steps": int(sum(step_model)),
        "tree_steps": int(sum(step_tree)),
        "rollout_steps": int(sum(step_rollout)),
        "update_cpu_s": update_cpu,
        "deprivations": deprivations,
        "reinvigorations": reinvigorations,
        "step_sims": step_sims,
        "step_model_steps": step_model,
        "step_tree_steps": step_tree,
        "step_cpu_s": [round(x, 6) for x in step_cpu],
        **({"count_mismatches": mismatches} if verify else {}),
    }


def run_pomdp_py(problem: str, args, cfg: dict, log) -> dict:
    budget = {"num_sims": args.sims} if args.sims else {"planning_time": args.time}
    episodes = []
    r0 = resource.getrusage(resource.RUSAGE_SELF)
    wall0 = time.time()
    for ep in range(args.runs):
        e = run_pomdp_py_episode(problem, ep, args.seed, budget, cfg, args.verify_counts)
        episodes.append(e)
        log(
            f"  pomdp_py {problem} episode {ep + 1}/{args.runs}: "
            f"return {e['discounted_return']:.2f}, "
            f"{e['steps']} steps, {e['search_episodes'] / max(e['steps'], 1):.0f} sims/step, "
            f"{e['model_steps'] / max(e['search_episodes'], 1):.2f} model steps/sim"
            + (f", {len(e['count_mismatches'])} count mismatches" if args.verify_counts else "")
        )
    r1 = resource.getrusage(resource.RUSAGE_SELF)
    out = {
        "summary": summarise(episodes),
        "wall_interval": [wall0, time.time()],
        "episodes": episodes,
        "settings": cfg,
        "budget": budget,
        "budget_clock": "wall" if args.pomcp_wall_clock else "cpu",
        "process_cpu_s": (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime),
    }
    if args.verify_counts:
        out["count_mismatches"] = sum(len(e["count_mismatches"]) for e in episodes)
    return out


# ----------------------------------------------------------------------------------------------
# pyoppt: the pyoppt command line, in a worker subprocess that counts model steps
def install_abt_counter(verify: bool) -> None:
    """In the worker: ABT's solver statistics gain ``model_steps``, ``leaf_estimates`` and
    ``terminal_ends`` (:func:`abt_step_counts`), so they land in ``steps.jsonl``.

    Inside ``plan()`` the only addition is noting how many histories there were before it; the
    new histories are counted in ``tree()``, which the runner calls right after ``plan()`` has
    returned and its CPU time has been taken. With ``verify``, ``model.simulate`` is also
    wrapped during the search (slowing it) and its calls are recorded as ``model_steps_called``."""
    from pyoppt.solvers.abt.solver import ABT

    orig_plan, orig_tree = ABT.plan, ABT.tree
    pending: list = []

    def flush() -> None:
        for solver, n0, steps_left, stats in pending:
            opts = solver.options
            depth_limit = min(opts.max_depth, steps_left)
            paths = [h[1] for h in solver.histories[n0:]]
            stats.update(abt_step_counts(paths, depth_limit, depth_limit == steps_left))
            if opts.leaf_estimate == "rollout":  # a rollout's steps are in no history
                stats["model_steps_exclude_rollouts"] = True
        pending.clear()

    def plan(self, steps_left):
        flush()
        n0 = len(self.histories)
        if verify:
            model, calls = self.model, [0]
            step = model.simulate

            def counted(s, a, rand):
                calls[0] += 1
                return step(s, a, rand)

            model.simulate = counted
            try:
                action, stats = orig_plan(self, steps_left)
            finally:
                model.simulate = step
            stats["model_steps_called"] = calls[0]
        else:
            action, stats = orig_plan(self, steps_left)
        pending.append((self, n0, steps_left, stats))
        return action, stats

    def tree(self):
        flush()
        return orig_tree(self)

    ABT.plan, ABT.tree = plan, tree  # type: ignore[method-assign]


def pyoppt_worker(spec_file: str) -> int:
    """``--pyoppt-worker SPEC``: run each job of SPEC (JSON: ``verify`` and ``jobs``, each with
    ``problem`` and ``argv`` for ``pyoppt``) in this process, one after the other, and write
    each job's return code and wall interval to ``SPEC``'s ``status`` file."""
    spec = json.loads(Path(spec_file).read_text(encoding="utf-8"))
    install_abt_counter(bool(spec.get("verify")))
    from pyoppt.cli import main as pyoppt_main

    status = []
    for job in spec["jobs"]:
        w0, c0 = time.time(), time.process_time()
        try:
            rc = int(pyoppt_main(job["argv"]) or 0)
        except SystemExit as e:
            rc = e.code if isinstance(e.code, int) else 1
        except Exception as e:  # noqa: BLE001 - reported to the parent, which says what failed
            print(f"pyoppt on {job['problem']} raised {e!r}", file=sys.stderr)
            rc = 1
        status.append(
            {
                "problem": job["problem"],
                "returncode": rc,
                "wall_interval": [w0, time.time()],
                "cpu_s": time.process_time() - c0,
            }
        )
        Path(spec["status"]).write_text(json.dumps(status, indent=1) + "\n", encoding="utf-8")
    return 0


def pyoppt_argv(problem: str, args, outdir: Path) -> list[str]:
    argv = [
        "run",
        str(REPO / PROBLEM_FILES[problem]),
        "--runs",
        str(args.runs),
        "--seed",
        str(args.seed),
        "--out",
        str(outdir),
        "--overwrite",
        "--quiet",
    ]
    if args.sims:
        argv += ["--set", f"solver.options.episodes={args.sims}"]
    else:
        argv += ["--set", f"solver.options.planning_time={args.time}"]
    return argv


def start_pyoppt(args, root: Path, log) -> dict:
    """Start the worker subprocess on every problem in turn; it runs while pomdp_py does."""
    jobs = [
        {"problem": p, "argv": pyoppt_argv(p, args, root / f"pyoppt_{p}")} for p in args.problems
    ]
    spec = {"jobs": jobs, "verify": args.verify_counts, "status": str(root / "pyoppt_status.json")}
    spec_file = root / "pyoppt_worker.json"
    spec_file.write_text(json.dumps(spec, indent=1) + "\n", encoding="utf-8")
    env = dict(os.environ, PYTHONHASHSEED="0")
    extra_path = []
    # From a checkout that is not pip-installed, pyoppt is found in the working directory but
    # the bundled plugins, in plugins/classic, are not. Put both on the worker's path in that
    # case. An installed pyoppt is used as it is.
    if (
        importlib.util.find_spec("pyoppt_classic") is None
        and (REPO / "plugins" / "classic").is_dir()
    ):
        extra_path = [str(REPO), str(REPO / "plugins" / "classic")]
        env["PYTHONPATH"] = os.pathsep.join(extra_path + [p for p in [env.get("PYTHONPATH")] if p])
    cmd = [sys.executable, str(Path(__file__).resolve()), "--pyoppt-worker", str(spec_file)]
    for job in jobs:
        log("  pyoppt " + " ".join(job["argv"]))
    logf = open(root / "pyoppt_worker.log", "w", encoding="utf-8")  # noqa: SIM115 - closed in finish
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=logf, stderr=subprocess.STDOUT)
    return {"proc": proc, "log": logf, "jobs": jobs, "root": root, "extra_path": extra_path}


def finish_pyoppt(handle: dict) -> dict[str, dict]:
    """Wait for the worker; read each problem's records (steps.jsonl gives the counts)."""
    proc, root = handle["proc"], handle["root"]
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    proc.wait()
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    handle["log"].close()
    log_tail = (root / "pyoppt_worker.log").read_text(encoding="utf-8").strip().splitlines()[-15:]
    try:
        status = {s["problem"]: s for s in json.loads((root / "pyoppt_status.json").read_text())}
    except (OSError, ValueError):
        status = {}
    out: dict[str, dict] = {}
    for job in handle["jobs"]:
        problem = job["problem"]
        st = status.get(problem)
        result: dict[str, Any] = {
            "command": ["pyoppt", *job["argv"]],
            "pythonpath_added": handle["extra_path"],
            "worker_process_cpu_s": (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime),
        }
        if st is None or st["returncode"] != 0:
            result["error"] = "\n".join(log_tail) or f"worker exit code {proc.returncode}"
            out[problem] = result
            continue
        result["wall_interval"] = st["wall_interval"]
        result["process_cpu_s"] = st["cpu_s"]
        out[problem] = read_pyoppt_records(root / f"pyoppt_{problem}", result)
    return out


def read_pyoppt_records(outdir: Path, result: dict) -> dict:
    try:
        result["pyoppt_summary"] = json.loads((outdir / "summary.json").read_text())
        episodes = read_jsonl_complete(outdir / "episodes.jsonl")
        steps = read_jsonl_complete(outdir / "steps.jsonl")
    except (OSError, ValueError) as err:
        result["error"] = f"could not read pyoppt's records in {outdir}: {err}"
        return result
    per_episode = episode_counts(steps)
    for e in episodes:
        e.update(per_episode.get(e["episode"], {}))
    result["episodes"] = episodes
    result["summary"] = summarise(episodes)
    if any("model_steps_called" in st.get("solver", {}) for st in steps):
        result["count_mismatches"] = sum(
            1
            for st in steps
            if st.get("solver", {}).get("model_steps_called") != st["solver"].get("model_steps")
        )
    return result


def read_jsonl_complete(path: Path) -> list[dict]:
    out = []
    with open(path, encoding="utf-8") as f:
        for line in f:
            if line.endswith("\n"):  # skip a last line cut short by a kill
                out.append(json.loads(line))
    return out


COUNT_KEYS = ("model_steps", "leaf_estimates", "terminal_ends")


def episode_counts(steps: list[dict]) -> dict[int, dict]:
    """Per episode, the sums of the ABT counts over its steps' solver statistics, and the
    per-step model steps. A key missing from any step of an episode is left out for it."""
    out: dict[int, dict] = {}
    for st in steps:
        solver = st.get("solver")
        if solver is None:  # a step that ended the run on a change carries no search
            continue
        e = out.setdefault(st["episode"], {k: 0 for k in COUNT_KEYS} | {"step_model_steps": []})
        for k in COUNT_KEYS:
            if e.get(k) is not None and solver.get(k) is not None:
                e[k] += solver[k]
            else:
                e[k] = None
        e["step_model_steps"].append(solver.get("model_steps"))
    return out


# ----------------------------------------------------------------------------------------------
# output
def fmt(x: Any, spec: str) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return format(x, spec)


def table(problem: str, res: dict, args) -> str:
    if args.sims:
        budget = f"{args.sims} simulations/step"
    elif args.pomcp_wall_clock:
        budget = f"{args.time:g} s/step (pyoppt: CPU s; pomdp_py: wall s, unpatched)"
    else:
        budget = f"{args.time:g} CPU s/step"
    lines = [
        f"{TITLES[problem]}: {budget}, {args.runs} episode(s), seed {args.seed}, γ={GAMMA}, "
        f"max {MAX_STEPS} steps, {'one after the other' if args.sequential else 'side by side'}"
    ]
    head = (
        f"  {'planner':<16}{'disc. return':>16}{'steps':>7}{'sims/step':>10}"
        f"{'CPU s/step':>11}{'sims/CPU s':>11}{'model st./sim':>14}{'model st./CPU s':>16}"
        f"{'overlap':>8}"
    )
    lines += [head, "  " + "-" * (len(head) - 2)]
    names = {"pyoppt": "pyoppt ABT", "pomdp_py": "pomdp_py POMCP"}
    for key in ("pyoppt", "pomdp_py"):
        r = res.get(key)
        if r is None:
            continue
        if "summary" not in r:
            lines.append(f"  {names[key]:<16}  failed: {r.get('error', '?').splitlines()[-1]}")
            continue
        s = r["summary"]
        ret = (
            f"{fmt(s['mean_discounted_return'], '.2f')} ± "
            f"{fmt(s['stderr_discounted_return'], '.2f')}"
        )
        lines.append(
            f"  {names[key]:<16}{ret:>16}{fmt(s['mean_steps'], '.1f'):>7}"
            f"{fmt(s['sims_per_step'], '.0f'):>10}{fmt(s['cpu_s_per_step'], '.3f'):>11}"
            f"{fmt(s['sims_per_cpu_s'], '.0f'):>11}{fmt(s.get('model_steps_per_sim'), '.2f'):>14}"
            f"{fmt(s.get('model_steps_per_cpu_s'), '.0f'):>16}"
            f"{fmt(r.get('overlap'), '.0%'):>8}"
        )
    rat = res.get("ratios", {})
    if rat:
        lines.append(
            "  pyoppt/pomdp_py: per simulation (an ABT episode against a POMCP simulation) "
            f"{fmt(rat.get('sims_per_cpu_s'), '.2f')}; per model step "
            f"{fmt(rat.get('model_steps_per_cpu_s'), '.2f')}"
        )
    q = res.get("pyoppt", {}).get("summary")
    if q and q.get("model_steps_per_sim") is not None:
        lines.append(
            f"  pyoppt: per episode {fmt(q['model_steps_per_sim'], '.2f')} model steps, "
            f"{fmt(q.get('leaf_estimates_per_sim'), '.3f')} heuristic leaf estimates (not model "
            f"steps), {fmt(q.get('terminal_ends_per_sim'), '.3f')} ended in a terminal state"
        )
    p = res.get("pomdp_py", {}).get("summary")
    if p:
        if p.get("model_steps_per_sim") is not None:
            lines.append(
                f"  pomdp_py: per simulation {fmt(p.get('tree_steps_per_sim'), '.2f')} tree "
                f"steps + {fmt(p.get('rollout_steps_per_sim'), '.2f')} rollout steps"
            )
        lines.append(
            f"  pomdp_py: wall s/step {fmt(p.get('wall_s_per_step'), '.3f')} "
            f"(budget clock: {res['pomdp_py']['budget_clock']}), belief-update CPU "
            f"{fmt(p['update_cpu_s'], '.1f')} s in all, deprivation fallbacks "
            f"{p['deprivations']}, reinvigorations {p['reinvigorations']}"
        )
    if args.verify_counts:
        lines.append(
            "  --verify-counts (rates slowed by the wrappers): steps whose count differs from "
            f"the calls: pyoppt {res.get('pyoppt', {}).get('count_mismatches', '-')}, "
            f"pomdp_py {res.get('pomdp_py', {}).get('count_mismatches', '-')}"
        )
    return "\n".join(lines)


def environment_info() -> dict:
    info: dict[str, Any] = {
        "python": sys.version,
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "PYTHONHASHSEED": os.environ.get("PYTHONHASHSEED"),
    }
    try:
        info["loadavg"] = os.getloadavg()
    except OSError:
        pass
    try:
        from importlib.metadata import version

        info["pomdp_py"] = version("pomdp-py")
    except Exception:
        pass
    return info


# ----------------------------------------------------------------------------------------------
def parse_pomcp_overrides(items: list[str]) -> dict[str, dict[str, Any]]:
    cfg = {p: dict(v) for p, v in POMCP_DEFAULTS.items()}
    for item in items:
        try:
            key, value = item.split("=", 1)
            prob, name = key.split(".", 1)
        except ValueError:
            sys.exit(f"--pomcp wants PROBLEM.KEY=VALUE, got {item!r}")
        if prob not in cfg or name not in cfg[prob]:
            sys.exit(
                f"--pomcp: unknown setting {key!r}; known: "
                + ", ".join(f"{p}.{k}" for p in cfg for k in cfg[p])
            )
        try:
            cfg[prob][name] = float(value) if name == "exploration_const" else int(value)
        except ValueError:
            sys.exit(f"--pomcp {key}: {value!r} is not a number")
    return cfg


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(
        description=(
            "pyoppt ABT vs pomdp_py POMCP on RockSample(7,8) and Tag, same machine, same budget."
        )
    )
    budget = ap.add_mutually_exclusive_group()
    budget.add_argument(
        "--time",
        type=float,
        default=None,
        help="planning CPU seconds per step (default 1.0; 0.05 with --quick)",
    )
    budget.add_argument(
        "--sims",
        type=int,
        default=None,
        help="a fixed number of simulations (search episodes) per step instead",
    )
    ap.add_argument(
        "--runs", type=int, default=None, help="episodes per planner and problem (default 25)"
    )
    ap.add_argument("--seed", type=int, default=1, help="base seed (default 1)")
    ap.add_argument("--problems", default="rocksample,tag", help="comma list of: rocksample, tag")
    ap.add_argument("--planners", default="pyoppt,pomdp_py", help="comma list of: pyoppt, pomdp_py")
    ap.add_argument(
        "--out", default=None, help="save pomdp_py_compare.json and pyoppt's run folders here"
    )
    ap.add_argument("--quick", action="store_true", help="smoke run: 2 episodes at 0.05 s/step")
    ap.add_argument(
        "--pomcp",
        action="append",
        default=[],
        metavar="PROBLEM.KEY=VALUE",
        help="change a POMCP setting, e.g. rocksample.max_depth=90 "
        "(keys: exploration_const, max_depth, num_visits_init, particles)",
    )
    ap.add_argument(
        "--pomcp-wall-clock",
        action="store_true",
        help="keep pomdp_py's wall-clock planning_time budget (default: patched to CPU time)",
    )
    ap.add_argument(
        "--sequential",
        action="store_true",
        help="run pyoppt first and pomdp_py after it, not side by side on the two cores",
    )
    ap.add_argument(
        "--verify-counts",
        action="store_true",
        help="also count every model call with wrappers and check the counts against them "
        "(the wrappers slow both planners: use with --sims, not for rates)",
    )
    ap.add_argument("--verbose", "-v", action="store_true", help="print progress per episode")
    args = ap.parse_args(argv)
    if args.runs is None:
        args.runs = 2 if args.quick else 25
    if args.time is None and args.sims is None:
        args.time = 0.05 if args.quick else 1.0
    if args.sims is not None and args.sims < 1:
        ap.error("--sims must be at least 1")
    if args.time is not None and args.time <= 0:
        ap.error("--time must be positive")
    args.problems = [p.strip() for p in args.problems.split(",") if p.strip()]
    args.planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    for p in args.problems:
        if p not in PROBLEM_FILES:
            ap.error(f"unknown problem {p!r}; choose from {', '.join(PROBLEM_FILES)}")
    for p in args.planners:
        if p not in ("pyoppt", "pomdp_py"):
            ap.error(f"unknown planner {p!r}; choose from pyoppt, pomdp_py")
    args.pomcp_cfg = parse_pomcp_overrides(args.pomcp)
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    log = (
        (lambda msg: print(msg, file=sys.stderr, flush=True))
        if args.verbose
        else (lambda msg: None)
    )
    if "pomdp_py" in args.planners:
        import_pomdp_py()
        patch_budget_clock(cpu=not args.pomcp_wall_clock)
    out = Path(args.out) if args.out else None
    tmp = None
    if out is None:
        tmp = tempfile.TemporaryDirectory(prefix="pomdp_py_compare_")
        pyoppt_root = Path(tmp.name)
    else:
        out.mkdir(parents=True, exist_ok=True)
        pyoppt_root = out
    record: dict[str, Any] = {
        "config": {
            "time_per_step": None if args.sims else args.time,
            "sims_per_step": args.sims,
            "runs": args.runs,
            "seed": args.seed,
            "gamma": GAMMA,
            "max_steps": MAX_STEPS,
            "problems": args.problems,
            "planners": args.planners,
            "side_by_side": not args.sequential,
            "verify_counts": args.verify_counts,
            "pomcp": {p: args.pomcp_cfg[p] for p in args.problems},
            "pomcp_budget_clock": "wall" if args.pomcp_wall_clock else "cpu",
        },
        "environment": environment_info(),
        "results": {p: {} for p in args.problems},
    }

    def save() -> None:  # rewritten as results come in, so a killed run keeps what finished
        if out is not None:
            (out / "pomdp_py_compare.json").write_text(
                json.dumps(record, indent=1, allow_nan=True) + "\n", encoding="utf-8"
            )

    handle = None
    try:
        if "pyoppt" in args.planners:
            # pyoppt runs every problem in its own process, on the other core, while pomdp_py
            # runs here; with --sequential it finishes before pomdp_py starts
            handle = start_pyoppt(args, pyoppt_root, log)
            if args.sequential:
                handle["proc"].wait()
        if "pomdp_py" in args.planners:
            for problem in args.problems:
                log(f"{problem}: pomdp_py")
                record["results"][problem]["pomdp_py"] = run_pomdp_py(
                    problem, args, args.pomcp_cfg[problem], log
                )
                save()
        if handle is not None:
            log("waiting for pyoppt")
            for problem, res in finish_pyoppt(handle).items():
                record["results"][problem]["pyoppt"] = res
                if "error" in res:
                    print(f"pyoppt failed on {problem}:\n{res['error']}", file=sys.stderr)
        intervals = {
            side: [
                tuple(r[side]["wall_interval"])
                for r in record["results"].values()
                if "wall_interval" in r.get(side, {})
            ]
            for side in ("pyoppt", "pomdp_py")
        }
        for problem in args.problems:
            res = record["results"][problem]
            for side, other in (("pyoppt", "pomdp_py"), ("pomdp_py", "pyoppt")):
                if "wall_interval" in res.get(side, {}) and intervals[other]:
                    res[side]["overlap"] = overlap_fraction(
                        tuple(res[side]["wall_interval"]), intervals[other]
                    )
            a = res.get("pyoppt", {}).get("summary", {})
            b = res.get("pomdp_py", {}).get("summary", {})
            res["ratios"] = ratios(a, b)
            print(table(problem, res, args))
            print()
        save()
    finally:
        if handle is not None and handle["proc"].poll() is None:  # pomdp_py failed: stop pyoppt
            handle["proc"].terminate()
            handle["proc"].wait()
        if tmp is not None:
            tmp.cleanup()
    if out is not None:
        print(f"raw results: {out / 'pomdp_py_compare.json'}")
    failed = any("error" in r.get("pyoppt", {}) for r in record["results"].values())
    return 1 if failed else 0


if __name__ == "__main__":
    # pomdp_py builds its action lists by iterating over sets of actions, whose order depends on
    # string hashing. Fix the hash seed so that a --sims run is repeatable, by re-executing
    # this same command line once with PYTHONHASHSEED=0.
    if os.environ.get("PYTHONHASHSEED") != "0":
        env = dict(os.environ, PYTHONHASHSEED="0")
        os.execve(sys.executable, [sys.executable, *sys.orig_argv[1:]], env)
    if sys.argv[1:2] == ["--pyoppt-worker"]:
        sys.exit(pyoppt_worker(sys.argv[2]))
    sys.exit(main())
