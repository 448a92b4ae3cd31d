"""The belief update after an executed step: a particle filter with resampling.

The new belief must be the Bayes posterior b'(s') ∝ p(o | s', a) Σ_s T(s' | s, a) b(s). Two
kinds of candidates estimate it:

- the previous root's particles propagated through the action (batched), each weighted by the
  observation likelihood p(o | s', a): importance sampling with the transition as proposal;
- the states the search already brought to the chosen child, when the caller passes them. Each
  was propagated from a uniformly drawn root particle, and kept because its simulated
  observation fell in the child. Under an exact grouping that test *is* the observation, so
  these states are already samples of the posterior and carry equal weight. Weighting them by
  p(o | s') again, as pyoppt did before, counted the observation twice (Tiger: 0.97 after one
  listen instead of 0.85). Under a grouping by distance, or one that ignores some dimensions,
  the child holds states whose observation was merely close to ``o``, samples of
  π(s') P(õ in the child | s'), which no weight available here corrects; the solver then
  passes none (:meth:`.grouping.Grouping.posterior_samples`).

The two estimates are normalised separately and mixed in proportion to their effective sample
sizes (Kish's), which keeps the mixture independent of the scale a plugin gives its likelihood.

Depletion. Uniform or exact sensors give zero weight to most candidates, and sometimes to all.
While fewer than ``replenish_target * min_particles`` candidates have weight, more batches are
propagated from the previous belief ("replenishing"), at most ``replenish_rounds`` batches in
all, so the update always ends. If still too few agree, the observation plugin may construct
consistent states from the propagated ones (``Observation.consistent_states_batch``), which join
the candidates so that the belief is not a few particles copied many times. If nothing at all
agrees and the plugin offers no construction, the fallback keeps the propagated particles
unweighted: the belief then ignores this one observation rather than collapsing. Each event is
reported in the step statistics (``belief_event``) and logged.

Rejuvenation. Resampling only ever copies particles, so a part of the state that no transition
noise moves (an object at rest) loses its spread step by step until one value is left, which
the next observation may rule out although the true state never moved. With ``rejuvenation``
> 0, that fraction of the new belief is redrawn by ``Observation.consistent_states_batch`` from the
resampled particles (resample-move); the plugin decides what to redraw and how (MOVO draws the
object inside the particles' own extent, widened a little, intersected with the observation's
box). Redrawn states the likelihood rejects are dropped, so rejuvenation never adds states the
observation rules out.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from pyoppt.contracts.model import Model, finite_or_raise

log = logging.getLogger("pyoppt.belief")


@dataclass
class BeliefUpdate:
    particles: list[tuple]
    stats: dict = field(default_factory=dict)


def _weights(
    model: Model,
    observation: tuple,
    next_states: np.ndarray,
    actions: np.ndarray,
    rng: np.random.Generator,
) -> np.ndarray:
    obs = np.asarray(observation, dtype=float)
    w = model.likelihood_batch(obs, next_states, actions)
    if w is None:
        # No likelihood offered: accept the particles whose simulated observation agrees exactly.
        sampled = model.sample_batch(next_states, actions, rng)
        w = np.all(np.isclose(sampled, obs), axis=1).astype(float)
    finite_or_raise("observation", model.observation.name, "likelihood_batch", w)
    return np.clip(w, 0.0, None)


def _systematic(weights: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    cum = np.cumsum(weights)
    cum /= cum[-1]
    positions = (rng.random() + np.arange(n)) / n
    return np.minimum(np.searchsorted(cum, positions), len(weights) - 1)


def _ess(w: np.ndarray) -> float:
    """Kish's effective sample size of importance weights ``w``."""
    total = float(w.sum())
    return total * total / float(np.dot(w, w)) if total > 0 else 0.0


def particle_filter(
    model: Model,
    previous: list[tuple],
    action: int,
    observation: tuple,
    posterior_samples: list[tuple],
    n: int,
    max_rounds: int,
    rng: np.random.Generator,
    target: float = 1.0,
    rejuvenation: float = 0.0,
) -> BeliefUpdate:
    """Resample ``n`` particles of the posterior after ``action`` and ``observation``.

    ``posterior_samples`` are states already distributed as the posterior (the search's states
    at an exactly grouped child), or empty; the rest come from propagating ``previous``.
    """
    space = model.state_space
    prev = space.to_batch(previous)
    # The search brings one state to a node many times over, and deterministic actions copy
    # particles: with continuous states, copies count once when judging whether the posterior
    # is rich enough. (Discrete states repeat legitimately.)
    distinct = space.dtype.kind == "f"

    def count(pool: list[np.ndarray], weights: list[np.ndarray]) -> int:
        if not pool:
            return 0
        agree = np.concatenate([p[w > 0] for p, w in zip(pool, weights)])
        return len(np.unique(agree, axis=0)) if distinct and len(agree) else len(agree)

    # The search's states: equal weight, less any the likelihood rules out (a plugin whose
    # sampler and likelihood disagree; none should be).
    if posterior_samples:
        tp = space.to_batch(posterior_samples)
        agrees = _weights(model, observation, tp, np.full(len(tp), action), rng) > 0
        tree = [tp[agrees]]
    else:
        tree = []
    tree_w = [np.ones(len(t)) for t in tree]
    consistent = count(tree, tree_w)
    pool: list[np.ndarray] = []
    weights: list[np.ndarray] = []
    rounds = 0
    enough = max(1, int(round(target * n)))
    while rounds < max_rounds and (rounds == 0 or consistent < enough):
        idx = rng.integers(len(prev), size=n)
        acts = np.full(n, action)
        nxt, _info = model.step_batch(prev[idx], acts, rng)
        finite_or_raise("transition", model.transition.name, "propagated states", nxt)
        w = _weights(model, observation, nxt, acts, rng)
        pool.append(nxt)
        weights.append(w)
        consistent = (
            count(tree + pool, tree_w + weights)
            if distinct
            else consistent + int(np.count_nonzero(w))
        )
        rounds += 1
    # Each estimate normalised, then mixed by effective sample size.
    w_prop = np.concatenate(weights)
    n_tree = len(tree[0]) if tree else 0
    ess = _ess(w_prop)
    parts_s, parts_w = [], []
    if n_tree:
        parts_s.append(tree[0])
        parts_w.append(np.full(n_tree, 1.0 / (n_tree + ess)))
    parts_s.append(np.concatenate(pool))
    parts_w.append(
        w_prop * (ess / (n_tree + ess) / w_prop.sum()) if ess > 0 else np.zeros(len(w_prop))
    )
    states = np.concatenate(parts_s)
    w = np.concatenate(parts_w)
    stats: dict[str, int | str] = {
        "belief_rounds": rounds,
        "belief_consistent": consistent,
        "belief_search_states": n_tree,
    }
    if consistent < enough:
        # Too few candidates agree (bounded sensor noise): let the observation plugin build
        # consistent states, so the new belief is not a few particles copied many times.
        made = model.observation.consistent_states_batch(
            np.asarray(observation, float), states[rng.integers(len(states), size=n)], rng
        )
        if made is not None and len(made):
            made = np.asarray(made, dtype=states.dtype)
            wm = _weights(model, observation, made, np.full(len(made), action), rng)
            if np.count_nonzero(wm):
                # the posterior's own particles keep the share of n that they fill
                share = min(consistent, n) / n
                wm = wm * ((1.0 - share) / wm.sum())
                w = w * share
                states, w = np.concatenate([states, made]), np.concatenate([w, wm])
                stats["belief_event"] = (
                    "rebuilt_from_observation"
                    if consistent == 0
                    else "replenished_from_observation"
                )
                log.info(
                    "belief update: %d of %d particles agree; %d built from the observation",
                    consistent,
                    n,
                    int(np.count_nonzero(wm)),
                )
    if consistent == 0 and "belief_event" not in stats:
        log.warning(
            "particle depletion: no particle agrees with observation %s after %d "
            "rounds; keeping the propagated particles unweighted",
            observation,
            rounds,
        )
        stats["belief_event"] = "depleted_fallback"
        w = np.ones(len(states))
    elif rounds > 1 and "belief_event" not in stats:
        stats["belief_event"] = "replenished"
    chosen = states[_systematic(w, n, rng)]
    k = int(round(rejuvenation * n))
    if k and stats.get("belief_event") != "depleted_fallback":
        chosen, stats["belief_rejuvenated"] = _rejuvenate(
            model, observation, action, chosen, k, rng
        )
    stats["belief_unique"] = int(len(np.unique(chosen, axis=0)))
    return BeliefUpdate([space.to_single(s) for s in chosen], stats)


def _rejuvenate(
    model: Model,
    observation: tuple,
    action: int,
    chosen: np.ndarray,
    k: int,
    rng: np.random.Generator,
) -> tuple[np.ndarray, int]:
    """Replace ``k`` random particles of ``chosen`` by the observation plugin's consistent
    states built from the whole resampled belief; returns the belief and how many were
    replaced."""
    made = model.observation.consistent_states_batch(np.asarray(observation, float), chosen, rng)
    if made is None or not len(made):
        return chosen, 0
    made = np.asarray(made, dtype=chosen.dtype)
    finite_or_raise("observation", model.observation.name, "consistent states", made)
    ok = made[_weights(model, observation, made, np.full(len(made), action), rng) > 0]
    k = min(k, len(ok))
    if not k:
        return chosen, 0
    out = chosen.copy()
    out[rng.choice(len(out), size=k, replace=False)] = ok[
        rng.choice(len(ok), size=k, replace=False)
    ]
    return out, k
