"""A POMDP model assembled from components, with both call shapes available.

The solver and the runner never care which shape a component implements: :class:`Model` offers
the batched calls and one composed single-state ``simulate`` for the tree search, adapting
whatever a component lacks. Adapters are built once, when the model is assembled, so the hot path
is a plain chain of bound-method calls.
"""

from __future__ import annotations

import numbers
import random
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pyoppt.contracts.components import (
    Component,
    Heuristic,
    InitialBelief,
    ModelContext,
    Observation,
    Reward,
    Terminal,
    Transition,
    overrides,
)
from pyoppt.contracts.errors import PluginError, non_finite

StepFn = Callable[[tuple, int, random.Random], tuple[tuple, tuple, float, bool, Any]]


def _seed_generator(rand: random.Random) -> np.random.Generator:
    # Single-state adapters of batched components need a numpy generator; derive it from the
    # caller's stream so the call stays reproducible.
    return np.random.default_rng(rand.getrandbits(64))


def _single_info(info: dict[str, np.ndarray]) -> dict[str, Any]:
    return {k: (v[0].item() if hasattr(v[0], "item") else v[0]) for k, v in info.items()}


def batch_info(infos: list[Any]) -> dict[str, np.ndarray]:
    if infos and hasattr(infos[0], "_fields"):  # a NamedTuple: one array per field
        return {k: np.array([getattr(i, k) for i in infos]) for k in infos[0]._fields}
    if not infos or not isinstance(infos[0], dict):
        return {"_single": np.array(infos, dtype=object)} if infos and infos[0] is not None else {}
    return {k: np.array([i[k] for i in infos]) for k in infos[0]}


def _unbatch_infos(info: dict[str, np.ndarray], n: int) -> list[Any]:
    if "_single" in info:
        return list(info["_single"])
    if not info:
        return [None] * n
    return [{k: v[i] for k, v in info.items()} for i in range(n)]


@dataclass
class Model:
    """The six model components of one role (planning or execution), ready to call."""

    context: ModelContext
    transition: Transition
    observation: Observation
    reward: Reward
    terminal: Terminal
    initial_belief: InitialBelief
    heuristic: Heuristic | None

    def __post_init__(self) -> None:
        self.state_space = self.transition.state_space
        self.action_space = self.transition.action_space
        self.observation_space = self.observation.observation_space
        self.discount = self.context.discount
        self._build_single()

    @property
    def components(self) -> list[Component]:
        parts = [self.transition, self.observation, self.reward, self.terminal, self.initial_belief]
        return parts + ([self.heuristic] if self.heuristic is not None else [])

    # Single-state adapters ----------------------------------------------------------------
    def _build_single(self) -> None:
        space, obs_space = self.state_space, self.observation_space
        tr, ob, rw, te = self.transition, self.observation, self.reward, self.terminal

        if overrides(tr, "step"):
            t_step = tr.step
        else:

            def t_step(s, a, rand):
                nxt, info = tr.step_batch(space.to_batch([s]), np.array([a]), _seed_generator(rand))
                return space.to_single(nxt[0]), _single_info(info)

        if overrides(ob, "sample"):
            o_sample = ob.sample
        else:

            def o_sample(s2, a, rand):
                o = ob.sample_batch(space.to_batch([s2]), np.array([a]), _seed_generator(rand))
                return obs_space.to_single(o[0])

        if overrides(rw, "reward"):
            r_value = rw.reward
        else:

            def r_value(s, a, s2, info):
                info_b = batch_info([info])
                return float(
                    rw.reward_batch(
                        space.to_batch([s]), np.array([a]), space.to_batch([s2]), info_b
                    )[0]
                )

        if overrides(te, "is_terminal"):
            t_term = te.is_terminal
        else:

            def t_term(s2, info):
                return bool(te.is_terminal_batch(space.to_batch([s2]), batch_info([info]))[0])

        def step(s: tuple, a: int, rand: random.Random):
            s2, info = t_step(s, a, rand)
            r = r_value(s, a, s2, info)
            try:
                # The one check the hot path pays for: r - r is 0.0 (false) for a finite
                # number, NaN (true) for NaN and for +-inf.
                if r - r:
                    raise self.reward_fault(s, a, s2, r)
            except TypeError:  # not a number at all
                raise self.reward_fault(s, a, s2, r) from None
            return s2, o_sample(s2, a, rand), r, t_term(s2, info), info

        if overrides(tr, "step_after_change"):
            after_change = tr.step_after_change
        else:

            def after_change(s, a, _before, rand):
                return t_step(s, a, rand)

        def finish(s: tuple, a: int, s2: tuple, info: Any, rand: random.Random | None):
            """The rest of a step whose next state is given: the reward (checked as in
            ``simulate``), the observation (None without ``rand``: the caller keeps the one it
            had) and whether it ends the episode."""
            r = r_value(s, a, s2, info)
            try:
                if r - r:
                    raise self.reward_fault(s, a, s2, r)
            except TypeError:
                raise self.reward_fault(s, a, s2, r) from None
            o = o_sample(s2, a, rand) if rand is not None else None
            return s2, o, r, t_term(s2, info), info

        self.simulate: StepFn = step
        _STATE_FRAMES[step.__code__] = "s2"
        #: (s, a, s2 drawn before a change, rand) -> (s2, info): the transition's
        #: step_after_change, or a fresh step.
        self.step_after_change = after_change
        #: (s, a, s2, info, rand or None) -> (s2, o, r, terminal, info).
        self.finish_step = finish
        _STATE_FRAMES[finish.__code__] = "s2"
        self.transition_step = t_step
        self.observation_sample = o_sample
        self.reward_value = r_value
        self.is_terminal = t_term

        h = self.heuristic
        if h is None:
            self.heuristic_value: Callable[[tuple], float] = lambda s: 0.0
        elif overrides(h, "value"):
            self.heuristic_value = h.value
        else:
            self.heuristic_value = lambda s: float(h.value_batch(space.to_batch([s]))[0])
        value = self.heuristic_value

        def checked_heuristic_value(s: tuple, _depth: int = 0) -> float:
            v: Any = value(s)
            try:
                if v - v:  # NaN or +-inf, as for rewards
                    raise self.heuristic_fault(s, v)
            except TypeError:  # not a number at all
                raise self.heuristic_fault(s, v) from None
            return v

        #: The heuristic's value of a state, a PluginError when it is not a finite number. A
        #: solver's leaf estimate calls this one, and may pass the depth (ignored), so that it
        #: can be the estimate itself: one call fewer per search episode.
        self.checked_heuristic_value: Callable[..., float] = checked_heuristic_value
        _STATE_FRAMES[checked_heuristic_value.__code__] = "s"

    # Faults, named for the component that produced them --------------------------------------
    def _state_fault(self, state: tuple, what: str) -> PluginError | None:
        """A transition fault when ``state`` (which the transition made) is not finite."""
        if is_finite(state):
            return None
        return PluginError(
            "transition",
            self.transition.name,
            f"returned a non-finite state {tuple(state)}; found when the {what}",
        )

    def reward_fault(self, s: tuple, a: int, s2: tuple, r: Any) -> PluginError:
        """The error for reward ``r`` of ``(s, a, s2)``, which is not a finite number: the
        transition's when ``s2`` is not finite, the reward's otherwise."""
        fault = self._state_fault(s2, f"reward of action {self._action_name(a)} was {r!r}")
        if fault is not None:
            return fault
        what = non_finite(r) if isinstance(r, numbers.Real) else f"a {type(r).__name__} ({r!r})"
        return PluginError(
            "reward",
            self.reward.name,
            f"returned {what} for action {self._action_name(a)} from state {tuple(s)} "
            f"to {tuple(s2)}; rewards must be finite numbers",
        )

    def heuristic_fault(self, s: tuple, v: Any) -> PluginError:
        """The error for heuristic value ``v`` of ``s``, which is not a finite number."""
        fault = self._state_fault(s, f"heuristic valued it {v!r}")
        if fault is not None:
            return fault
        name = self.heuristic.name if self.heuristic is not None else "(none)"
        what = non_finite(v) if isinstance(v, numbers.Real) else "a value that is not a number"
        return PluginError(
            "heuristic",
            name,
            f"returned {what} for state {tuple(s)}; heuristic values must be finite numbers",
        )

    def checked_legal_actions(self, state: tuple) -> Any:
        """The transition's legal actions of ``state`` (``None``: all of them); an empty set
        is a PluginError naming the transition and the state."""
        acts = self.transition.legal_actions(state)
        if acts is not None and len(acts) == 0:
            raise no_legal_actions(self.transition.name, state)
        return acts

    def _action_name(self, a: Any) -> str:
        names = self.action_space.names
        return f"{names[a]!r} ({a})" if isinstance(a, int) and 0 <= a < len(names) else repr(a)

    # Batched calls, adapting single-state components ---------------------------------------
    def step_batch(self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator):
        if overrides(self.transition, "step_batch"):
            return self.transition.step_batch(states, actions, rng)
        rand = random.Random(int(rng.integers(2**63)))
        out = [
            self.transition.step(self.state_space.to_single(s), int(a), rand)
            for s, a in zip(states, actions)
        ]
        return self.state_space.to_batch([o[0] for o in out]), batch_info([o[1] for o in out])

    def sample_batch(
        self, next_states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        if overrides(self.observation, "sample_batch"):
            return self.observation.sample_batch(next_states, actions, rng)
        rand = random.Random(int(rng.integers(2**63)))
        return self.observation_space.to_batch(
            [
                self.observation.sample(self.state_space.to_single(s), int(a), rand)
                for s, a in zip(next_states, actions)
            ]
        )

    def likelihood_batch(
        self, observation: np.ndarray, next_states: np.ndarray, actions: np.ndarray
    ) -> np.ndarray | None:
        """p(o | s', a) per particle, or ``None`` when the observation plugin has no likelihood."""
        if not overrides(self.observation, "likelihood_batch"):
            return None
        return np.asarray(
            self.observation.likelihood_batch(observation, next_states, actions), float
        )

    def reward_batch(self, states, actions, next_states, info) -> np.ndarray:
        if overrides(self.reward, "reward_batch"):
            return np.asarray(self.reward.reward_batch(states, actions, next_states, info), float)
        infos = _unbatch_infos(info, len(states))
        sp = self.state_space
        return np.array(
            [
                self.reward.reward(sp.to_single(s), int(a), sp.to_single(s2), i)
                for s, a, s2, i in zip(states, actions, next_states, infos)
            ],
            float,
        )

    def is_terminal_batch(self, next_states, info) -> np.ndarray:
        if overrides(self.terminal, "is_terminal_batch"):
            return np.asarray(self.terminal.is_terminal_batch(next_states, info), bool)
        infos = _unbatch_infos(info, len(next_states))
        sp = self.state_space
        return np.array(
            [self.terminal.is_terminal(sp.to_single(s2), i) for s2, i in zip(next_states, infos)],
            bool,
        )

    def initial_batch(self, n: int, rng: np.random.Generator) -> np.ndarray:
        states = np.asarray(self.initial_belief.draw_batch(n, rng))
        if states.shape != (n, self.state_space.size):
            raise PluginError(
                "initial_belief",
                self.initial_belief.name,
                f"draw_batch({n}) returned shape {states.shape}, "
                f"expected ({n}, {self.state_space.size})",
            )
        return states


def finite_or_raise(kind: str, name: str, what: str, values: np.ndarray) -> None:
    """Raise a PluginError naming the plugin when a batch holds NaN or infinite values."""
    arr = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(arr)):
        bad = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise PluginError(kind, name, f"{what} contains {bad} non-finite value(s)")


#: The code of the composed step and the checked heuristic, each with the name of its local
#: that holds a state a transition made: what :func:`state_fault` looks for in a traceback.
_STATE_FRAMES: dict[Any, str] = {}


def blame(exc: BaseException) -> PluginError:
    """Any exception as a PluginError naming the innermost component in its traceback (a
    PluginError as it is). The runner reports a failed run with it; a solver that plans in
    worker processes makes the same error there, where the traceback is."""
    if isinstance(exc, PluginError):
        return exc
    culprit = None
    for frame, _ in traceback.walk_tb(exc.__traceback__):
        owner = frame.f_locals.get("self")
        if isinstance(owner, Component):
            culprit = owner
    last = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
    at = f" at {Path(last.filename).name}:{last.lineno}" if last else ""
    msg = f"raised {type(exc).__name__}: {exc}{at}"
    if culprit is None:
        error = PluginError("model", "(unknown component)", msg)
    else:
        error = PluginError(culprit.kind, culprit.name, msg)
    # a crash on a NaN state the transition made in the search is the transition's fault
    return state_fault(exc, f"{error.who()} {msg}") or error


def state_fault(exc: BaseException, then: str) -> PluginError | None:
    """The transition's PluginError when ``exc`` was raised in the composed step, or in the
    checked heuristic, by a component given a non-finite state that the transition made: the
    search checks rewards and heuristic values, not states (that would slow every step), so a
    NaN state shows as some other component's crash; this finds it afterwards, for free.
    ``then`` says what that other component did."""
    for frame, _ in traceback.walk_tb(exc.__traceback__):
        local = _STATE_FRAMES.get(frame.f_code)
        if local is None:
            continue
        values = frame.f_locals
        model, state = values.get("self"), values.get(local)
        if not isinstance(model, Model) or state is None or is_finite(state):
            continue
        if local == "s2" and not is_finite(values.get("s", ())):
            return None  # not made here: the state the transition was given was not finite
        came = ""
        if local == "s2" and "s" in values:
            came = f" for action {model._action_name(values.get('a'))} from state {values['s']}"
        return PluginError(
            "transition",
            model.transition.name,
            f"returned a non-finite state {tuple(state)}{came}; then {then}",
        )
    return None


def is_finite(values: Any) -> bool:
    """Whether every number in ``values`` (a state, an observation) is finite; entries that
    are not numbers are left to the spaces to judge."""
    try:
        return bool(np.all(np.isfinite(np.asarray(values, dtype=float))))
    except (TypeError, ValueError):
        return True


def no_legal_actions(transition: str, state: tuple) -> PluginError:
    """``legal_actions`` gave an empty set: no action could be tried from ``state``."""
    return PluginError(
        "transition",
        transition,
        f"legal_actions returned no action for state {tuple(state)}; return None to allow "
        "every action, or at least one action",
    )
