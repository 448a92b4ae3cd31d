"""The belief update after an executed step: a particle filter with resampling.

Candidates are the previous root's particles propagated through the action (batched), plus the
states the search already brought to the chosen child. Each is weighted by the observation
likelihood p(o | s', a) and ``min_particles`` are resampled in proportion.

Depletion. Uniform or exact sensors give zero weight to most candidates, and sometimes to all.
While fewer than ``replenish_target * min_particles`` candidates have weight, more batches are propagated from the
previous belief ("replenishing"), at most ``replenish_rounds`` batches in all, so the update
always ends. If still too few agree, the observation plugin may construct consistent states
from the propagated ones (``Observation.consistent_states``), which join the candidates so that
the belief is not a few particles copied many times. If nothing at all agrees and the plugin
offers no construction, the fallback keeps the propagated particles unweighted: the belief then
ignores this one observation rather than collapsing. Each event is reported in the step
statistics (``belief_event``) and logged.

Rejuvenation. Resampling only ever copies particles, so a part of the state that no transition
noise moves (an object at rest) loses its spread step by step until one value is left, which
the next observation may rule out although the true state never moved. With ``rejuvenation``
> 0, that fraction of the new belief is redrawn by ``Observation.consistent_states`` from the
resampled particles (resample-move); the plugin decides what to redraw and how (MOVO draws the
object inside the particles' own extent, widened a little, intersected with the observation's
box). Redrawn states the likelihood rejects are dropped, so rejuvenation never adds states the
observation rules out.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ...model import Model, finite_or_raise

log = logging.getLogger("pyoppt.belief")


@dataclass
class BeliefUpdate:
    particles: list[tuple]
    stats: dict = field(default_factory=dict)


def _weights(model: Model, observation: tuple, next_states: np.ndarray, actions: np.ndarray,
             rng: np.random.Generator) -> np.ndarray:
    obs = np.asarray(observation, dtype=float)
    w = model.likelihood(obs, next_states, actions)
    if w is None:
        # No likelihood offered: accept the particles whose simulated observation agrees exactly.
        sampled = model.sample_observations(next_states, actions, rng)
        w = np.all(np.isclose(sampled, obs), axis=1).astype(float)
    finite_or_raise("observation", model.observation.name, "likelihood", w)
    return np.clip(w, 0.0, None)


def _systematic(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    cum = np.cumsum(weights)
    cum /= cum[-1]
    positions = (rng.random() + np.arange(n)) / n
    return np.minimum(np.searchsorted(cum, positions), len(weights) - 1)


def particle_filter(model: Model, previous: list[tuple], action: int, observation: tuple,
                    tree_particles: list[tuple], n: int, max_rounds: int,
                    rng: np.random.Generator, target: float = 1.0,
                    rejuvenation: float = 0.0) -> BeliefUpdate:
    space = model.state_space
    prev = space.to_batch(previous)
    pool: list[np.ndarray] = []
    weights: list[np.ndarray] = []
    # The search brings one state to a node many times over, and deterministic actions copy
    # particles: with continuous states, copies count once when judging whether the posterior
    # is rich enough. (Discrete states repeat legitimately.)
    distinct = space.dtype.kind == "f"

    def count(pool, weights) -> int:
        if not pool:
            return 0
        agree = np.concatenate([p[w > 0] for p, w in zip(pool, weights)])
        return len(np.unique(agree, axis=0)) if distinct and len(agree) else len(agree)

    if tree_particles:
        tp = space.to_batch(tree_particles)
        pool.append(tp)
        weights.append(_weights(model, observation, tp, np.full(len(tp), action), rng))
    consistent = count(pool, weights)
    rounds = 0
    enough = max(1, int(round(target * n)))
    while rounds < max_rounds and (rounds == 0 or consistent < enough):
        idx = rng.integers(len(prev), size=n)
        acts = np.full(n, action)
        nxt, _info = model.propagate(prev[idx], acts, rng)
        finite_or_raise("transition", model.transition.name, "propagated states", nxt)
        w = _weights(model, observation, nxt, acts, rng)
        pool.append(nxt)
        weights.append(w)
        consistent = count(pool, weights) if distinct else consistent + int(np.count_nonzero(w))
        rounds += 1
    states = np.concatenate(pool)
    w = np.concatenate(weights)
    stats = {"belief_rounds": rounds, "belief_consistent": consistent}
    if consistent < enough:
        # Too few candidates agree (bounded sensor noise): let the observation plugin build
        # consistent states, so the new belief is not a few particles copied many times.
        made = model.observation.consistent_states(np.asarray(observation, float),
                                                   states[rng.integers(len(states), size=n)],
                                                   rng)
        if made is not None and len(made):
            made = np.asarray(made, dtype=states.dtype)
            wm = _weights(model, observation, made, np.full(len(made), action), rng)
            if np.count_nonzero(wm):
                if consistent:
                    # keep the posterior's own particles in proportion to how many there are
                    wm = wm * (w[w > 0].mean() * max(n - consistent, 0) / max(wm.sum(), 1e-300))
                states, w = np.concatenate([states, made]), np.concatenate([w, wm])
                stats["belief_event"] = ("rebuilt_from_observation" if consistent == 0
                                         else "replenished_from_observation")
                log.info("belief update: %d of %d particles agree; %d built from the "
                         "observation", consistent, n, int(np.count_nonzero(wm)))
    if consistent == 0 and "belief_event" not in stats:
        log.warning("particle depletion: no particle agrees with observation %s after %d "
                    "rounds; keeping the propagated particles unweighted", observation, rounds)
        stats["belief_event"] = "depleted_fallback"
        w = np.ones(len(states))
    elif rounds > 1 and "belief_event" not in stats:
        stats["belief_event"] = "replenished"
    chosen = states[_systematic(w, n, rng)]
    k = int(round(rejuvenation * n))
    if k and stats.get("belief_event") != "depleted_fallback":
        chosen, stats["belief_rejuvenated"] = _rejuvenate(model, observation, action, chosen, k,
                                                          rng)
    stats["belief_unique"] = int(len(np.unique(chosen, axis=0)))
    return BeliefUpdate([space.to_single(s) for s in chosen], stats)


def _rejuvenate(model: Model, observation: tuple, action: int, chosen: np.ndarray, k: int,
                rng: np.random.Generator) -> tuple[np.ndarray, int]:
    """Replace ``k`` random particles of ``chosen`` by the observation plugin's consistent
    states built from the whole resampled belief; returns the belief and how many were
    replaced."""
    made = model.observation.consistent_states(np.asarray(observation, float), chosen, rng)
    if made is None or not len(made):
        return chosen, 0
    made = np.asarray(made, dtype=chosen.dtype)
    finite_or_raise("observation", model.observation.name, "consistent states", made)
    ok = made[_weights(model, observation, made, np.full(len(made), action), rng) > 0]
    k = min(k, len(ok))
    if not k:
        return chosen, 0
    out = chosen.copy()
    out[rng.choice(len(out), size=k, replace=False)] = ok[rng.choice(len(ok), size=k,
                                                                     replace=False)]
    return out, k
