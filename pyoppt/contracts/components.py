"""The contracts of every pyoppt component: the six model parts and the solver.

This module is the reference for plugin authors. A component is a class with

- ``kind``: one of :data:`KINDS`;
- ``name``: the name a problem file uses (``plugin = "rocksample_transition"``);
- ``Options``: a pydantic model of its options, ``extra="forbid"``, every field described;
  subclass ``Component[MyOptions]`` (``Transition[MyOptions]``, ...) as well, so that type
  checkers know ``self.options.my_field``;
- ``__init__(self, options, context)``: ``options`` is a validated ``Options`` instance;
  ``context`` is a :class:`ModelContext` for the model components and, for a solver, the
  :class:`pyoppt.contracts.model.Model` of the planning components.

Two call shapes, one naming
---------------------------
Anything over many particles (belief updates, initial beliefs, the checker) uses the *batched*
methods: states are ``numpy`` arrays ``(B, d)``, actions ``(B,)`` int arrays, batch axis first,
with a ``numpy.random.Generator``. The tree search works on one state at a time, where a numpy
call costs about 70 times a plain-Python step, so a component may also offer a *single-state*
method taking tuples and a ``random.Random``. The names say which is which: ``step``,
``sample``, ``reward``, ``is_terminal`` and ``value`` take one state; the same names ending in
``_batch`` take a batch, and so does every method that has only a batched form
(``likelihood_batch``, ``consistent_states_batch``, ``draw_batch``). Whichever shape a component
lacks, the core adapts (:mod:`pyoppt.contracts.model`), and
:func:`pyoppt.running.checker.check_model` verifies that both agree in distribution.

Every call that draws random numbers takes its generator explicitly; components keep no hidden
random state, so a seed and an episode index reproduce a run.

Transition results
------------------
A transition returns the next states together with what it learned on the way (``info``:
collisions, contacts, a grasp), and reward and terminal read ``info`` rather than recompute it.
Batched info is a :data:`BatchInfo`, a dict of arrays of length B; single-state info is an
:data:`Info`: a named tuple (or dict) with the same fields, or ``None``. With matching fields
the core converts one into the other when it adapts a shape.
"""

from __future__ import annotations

import enum
import random
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Generic, TypeAlias, TypeVar

import numpy as np
from pydantic import BaseModel, ConfigDict

from pyoppt.contracts.spaces import ActionSpace, Space

if TYPE_CHECKING:
    from pyoppt.contracts.model import Model

KINDS: tuple[str, ...] = (
    "transition",
    "observation",
    "reward",
    "terminal",
    "initial_belief",
    "heuristic",
    "solver",
)
#: The model kinds, in the order the core constructs them.
MODEL_KINDS: tuple[str, ...] = KINDS[:-1]


class Options(BaseModel):
    """Base of every component's options: unknown keys are errors, values are validated, and no
    number is NaN or infinite. Problem files are validated strictly, as their JSON form would
    be: ``"10.0"`` is no float and ``true`` no int, while an int serves for a float and an
    array for a tuple."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class NoOptions(Options):
    """For components that take no options."""


OptionsT = TypeVar("OptionsT", bound=Options)

#: What a batched transition learned: one array of length B per field.
BatchInfo: TypeAlias = dict[str, np.ndarray]
#: What a single-state transition learned: a named tuple or dict of the same fields, or None.
Info: TypeAlias = "tuple[Any, ...] | Mapping[str, Any] | None"


@dataclass
class ModelContext:
    """What a component may know about the problem it is part of.

    The core fills it in construction order (:data:`MODEL_KINDS`): the transition sets the state
    and action spaces, the observation sets the observation space, and later components read them.
    ``shared`` holds the values of the problem file's ``[model]`` table, which the core has
    already merged into the options of every component that declares them.
    """

    problem: str
    role: str  # "planning" or "execution"
    discount: float
    state_space: Space | None = None
    action_space: ActionSpace | None = None
    observation_space: Space | None = None
    world: Any = None
    shared: Mapping[str, Any] = field(default_factory=dict)
    components: dict[str, Component] = field(default_factory=dict)


class ChangeFlag(enum.IntFlag):
    """How a change of the model affects a state, in TAPIR's terms. A solver that keeps
    histories revises each from its first affected entry."""

    NONE = 0
    #: the state is no longer possible (inside a new obstacle, say)
    DELETED = 1
    #: rewards of steps from the state changed
    REWARD = 2
    #: what the transition does from the state changed
    TRANSITION = 4
    #: what is observed on reaching the state changed
    OBSERVATION = 8
    #: the heuristic value of the state changed
    HEURISTIC = 16


class Component(Generic[OptionsT]):
    """Base of all components. Subclasses set ``kind``, ``name`` and usually ``Options``."""

    kind: ClassVar[str] = ""
    name: ClassVar[str] = ""
    Options: ClassVar[type[Options]] = NoOptions
    #: Filled in by the plugin manager: the distribution that registered the component.
    package: ClassVar[str] = ""

    #: The state dimensions this component reads, by name, or None. The core refuses a
    #: problem whose transition's state space differs (a RockSample heuristic in Tag).
    reads_state: ClassVar[tuple[str, ...] | None] = None
    #: The pydantic model of the changes this component understands (a problem file's
    #: ``[[changes]]`` tables, less ``step`` and ``kinds``), or None: it does not change.
    Change: ClassVar[type[BaseModel] | None] = None

    def __init__(self, options: OptionsT, context: ModelContext) -> None:
        self.options: OptionsT = options
        self.context = context

    def apply_change(self, change: BaseModel) -> None:
        """Change this component as ``change`` (an instance of its ``Change``) says. Required
        with ``Change``; the core calls it on the planning and the execution component alike,
        at the step the problem file gives."""
        raise NotImplementedError

    def change_flags(self, change: BaseModel, states: np.ndarray) -> np.ndarray:
        """After :meth:`apply_change`: how ``change`` affects each of ``states (B, d)``, as
        ``(B,)`` int :class:`ChangeFlag` values, or ``(B, n_actions)`` ones that say it per
        action. Per action is worth it where most steps from a flagged state are unchanged (a
        wall beside the robot changes one of its moves): a history whose steps keep their
        model is kept as it is, and the solver revises only the steps whose (state, action)
        is flagged. DELETED, OBSERVATION and HEURISTIC are read per state (any action). The
        default says nothing is affected."""
        return np.zeros(len(states), dtype=np.int64)

    def episode_metrics(self, trajectory: list[dict]) -> dict[str, Any]:
        """Problem-specific metrics added to the episode record (execution components only).

        ``trajectory`` is the list of step records of the episode, each a dict with ``state``,
        ``action``, ``next_state``, ``observation``, ``reward``, ``info`` and ``belief_mean``
        (the mean of the belief particles the action was planned from, a tuple; None when the
        solver does not implement ``belief``).
        """
        return {}


class Transition(Component[OptionsT]):
    """s' ~ T(s, a). Sets ``self.state_space`` and ``self.action_space`` in ``__init__``."""

    kind = "transition"
    state_space: Space
    action_space: ActionSpace

    def step_batch(
        self, states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, BatchInfo]:
        """Batched: ``states (B, d)``, ``actions (B,)`` -> ``(next_states (B, d), info)``."""
        raise NotImplementedError

    def step(self, state: tuple, action: int, rand: random.Random) -> tuple[tuple, Info]:
        """Single state: ``(next_state, info)``. Optional; the core adapts ``step_batch``."""
        raise NotImplementedError

    def step_after_change(
        self, state: tuple, action: int, before: tuple, rand: random.Random
    ) -> tuple[tuple, Info]:
        """After :meth:`apply_change`, while a solver revises its histories: the changed
        model's ``(next_state, info)`` from ``(state, action)``, drawn so that it agrees with
        ``before``, a draw of the model as it was before the change, as often as the two
        distributions allow. The maximal coupling does it: keep ``before`` with probability
        ``min(1, p_new(before) / p_old(before))``, and otherwise draw from where ``p_new``
        exceeds ``p_old``. The result is a draw of the changed model all the same, and a step
        whose outcome the change did not touch stands instead of being drawn again (on Tag,
        where the opponent runs at random, most would come out differently). Optional: the
        default draws afresh, as :meth:`step` does."""
        return self.step(state, action, rand)

    def legal_actions(self, state: tuple) -> tuple[int, ...] | None:
        """The actions worth trying in ``state``, or ``None`` for all of them. Optional.

        A solver may restrict a belief node to the legal actions of the state that created it
        (TAPIR's "legal" action pools), so offer this only where the legal set depends on fully
        observed parts of the state, such as the robot's own cell.

        An empty set is an error, not "no restriction": no action could be tried from such a
        state, so the run stops with a PluginError naming this transition and the state (exit
        status 1). Return ``None`` to allow every action.
        """
        return None


class Observation(Component[OptionsT]):
    """o ~ Z(s', a) and its likelihood. Sets ``self.observation_space`` in ``__init__``."""

    kind = "observation"
    observation_space: Space

    def sample_batch(
        self, next_states: np.ndarray, actions: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:
        """Batched: ``(B, o)`` observations for ``next_states (B, d)``."""
        raise NotImplementedError

    def likelihood_batch(
        self, observation: np.ndarray, next_states: np.ndarray, actions: np.ndarray
    ) -> np.ndarray:
        """p(o | s', a) for one observation ``(o,)`` against ``next_states (B, d)``: ``(B,)``.

        A density or a probability; only ratios matter to the particle filter. Zero means
        impossible. Used by belief updates, never inside the tree search. Optional: without
        it the belief update keeps the particles whose own simulated observation equals the
        real one, which is exact for discrete observations and hopeless for continuous ones
        (``pyoppt check`` says so, through the solver's warnings).
        """
        raise NotImplementedError

    def sample(self, next_state: tuple, action: int, rand: random.Random) -> tuple:
        """Single state. Optional; the core adapts ``sample_batch``."""
        raise NotImplementedError

    def consistent_states_batch(
        self, observation: np.ndarray, states: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray | None:
        """States like ``states`` changed just enough to be consistent with ``observation``.

        Optional. The belief update calls it when no propagated particle agrees with an
        observation (particle depletion, common with bounded sensor noise): for example, redraw
        the observed dimensions inside the noise box around the observation and keep the rest.
        Return ``None`` when there is no such construction.
        """
        return None


class Reward(Component[OptionsT]):
    """R(s, a, s') given the transition's ``info``."""

    kind = "reward"

    def reward_batch(
        self,
        states: np.ndarray,
        actions: np.ndarray,
        next_states: np.ndarray,
        info: BatchInfo,
    ) -> np.ndarray:
        """Batched: ``(B,)`` float rewards."""
        raise NotImplementedError

    def reward(self, state: tuple, action: int, next_state: tuple, info: Info) -> float:
        """Single state. Optional; the core adapts ``reward_batch``."""
        raise NotImplementedError


class Terminal(Component[OptionsT]):
    """Whether s' ends the episode, and whether an ending counts as a success."""

    kind = "terminal"

    def is_terminal_batch(self, next_states: np.ndarray, info: BatchInfo) -> np.ndarray:
        """Batched: ``(B,)`` bool."""
        raise NotImplementedError

    def is_terminal(self, next_state: tuple, info: Info) -> bool:
        """Single state. Optional; the core adapts ``is_terminal_batch``."""
        raise NotImplementedError

    #: What a success is for this problem, as the run summary names it ("grasped").
    success_means: ClassVar[str] = "success"

    def is_success(self, next_state: tuple, info: Info) -> bool:
        """Whether reaching ``next_state`` is a success (the episode's ``success`` field)."""
        return False


class InitialBelief(Component[OptionsT]):
    """The distribution of the start state: the planner's prior and, for execution, the truth."""

    kind = "initial_belief"

    def draw_batch(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``(n, d)`` start states."""
        raise NotImplementedError


class Heuristic(Component[OptionsT]):
    """An estimate of the value of a state where the search tree ends."""

    kind = "heuristic"

    def value_batch(self, states: np.ndarray) -> np.ndarray:
        """Batched: ``(B,)`` values."""
        raise NotImplementedError

    def value(self, state: tuple) -> float:
        """Single state. Optional; the core adapts ``value_batch``."""
        raise NotImplementedError


class Solver(Component[OptionsT]):
    """An online planner. The runner drives it once per episode:

    ``reset(rng)``, then each step ``plan()`` -> action, ``update(action, observation)``.
    Its ``context`` is the :class:`pyoppt.contracts.model.Model` of the planning components,
    not a :class:`ModelContext`.
    """

    kind = "solver"

    def __init__(self, options: OptionsT, context: Model) -> None:
        self.options = options
        self.context = context  # type: ignore[assignment]
        self.model = context

    def reset(self, rng: np.random.Generator) -> None:
        """Start an episode from the planning initial belief."""
        raise NotImplementedError

    def plan(self, steps_left: int) -> tuple[int, dict[str, Any]]:
        """Choose an action for the current belief; returns ``(action, statistics)``.

        Statistics hold at least ``episodes``, ``planning_cpu_s``, ``tree_size``, ``depth``
        and ``action_values`` (the root's tried actions ranked by value, with visit counts).
        A solver that searches in other processes counts their CPU in ``planning_cpu_s`` and
        also reports it as ``workers_cpu_s``, which the runner adds to its own timer (that
        sees only its own process).
        """
        raise NotImplementedError

    def update(self, action: int, observation: tuple) -> dict[str, Any]:
        """Move the belief to the child of (action, observation); returns belief statistics."""
        raise NotImplementedError

    def belief(self) -> np.ndarray:
        """The current belief particles, ``(N, d)``."""
        raise NotImplementedError

    def tree(self) -> Any:
        """A read-only view of the search tree, for the ``pyoppt_after_plan`` hook."""
        return None

    def model_changes(
        self, changes: list[tuple[Component, BaseModel]], steps_left: int
    ) -> dict[str, Any]:
        """The planning model changes before the next ``plan``: ``changes`` pairs each changing
        component with its change. Apply them (or not) and revise what the solver knows;
        return statistics for the step's record. Optional: a problem file with
        ``[[changes]]`` needs a solver that implements it."""
        raise NotImplementedError

    def warnings(self) -> list[str]:
        """Settings that will run but probably not as meant for this model (``pyoppt check``
        prints them). Optional."""
        return []

    def close(self) -> None:
        """Release what the solver holds beyond memory, such as worker processes. The runner
        calls it once the solver is done, also after a failure or Ctrl-C. Optional."""


#: The base class of each kind.
BASES: dict[str, type[Component]] = {
    "transition": Transition,
    "observation": Observation,
    "reward": Reward,
    "terminal": Terminal,
    "initial_belief": InitialBelief,
    "heuristic": Heuristic,
    "solver": Solver,
}


def overrides(component: Component, method: str) -> bool:
    """Whether ``component`` implements ``method`` itself rather than inheriting the stub."""
    base = BASES[component.kind]
    return getattr(type(component), method) is not getattr(base, method)
