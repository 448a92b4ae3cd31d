"""The layout of a problem file, as pydantic models, and its JSON schema.

Strict: TOML values are typed, so "90" for an int is a mistake, not a 90. Each component's own
options are free tables here; the plugin's ``Options`` model validates them (:mod:`.resolve`).
"""

from __future__ import annotations

import re
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator

from pyoppt.contracts.components import Component
from pyoppt.world.spec import WorldSpec

#: The kinds every problem must define; a heuristic is optional and planning-only.
REQUIRED_KINDS: tuple[str, ...] = (
    "transition",
    "observation",
    "reward",
    "terminal",
    "initial_belief",
)
ROLES: tuple[str, ...] = ("planning", "execution")
DEFAULT_SOLVER = "abt"

KeyPath = tuple[str | int, ...]

_OPTIONS_NOTE = (
    "The plugin's options, validated by its own Options model; "
    "`pyoppt plugins --schema` prints each plugin's options schema."
)


# --------------------------------------------------------------------------------------------


_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,99}")


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)


class ProblemSection(_Section):
    """``[problem]``: what the problem is called and how episodes run."""

    name: str = Field(
        description="the problem's name, used in result files and as a folder name: letters, "
        "digits, '_', '.' and '-', at most 100, starting with a letter or digit",
    )
    description: str = Field("", description="free text")
    discount: float = Field(gt=0, le=1, description="discount factor, 0 < discount <= 1")
    steps: int = Field(ge=1, description="maximum steps per episode")
    runs: int = Field(1, ge=1, description="episodes per run")
    seed: int = Field(0, ge=0, description="seed of the run; episode i uses (seed, i)")

    @field_validator("name")
    @classmethod
    def _a_safe_folder_name(cls, name: str) -> str:
        if not _NAME.fullmatch(name):
            raise ValueError(
                "a problem name is 1 to 100 letters, digits, '_', '.' or '-', starting with a "
                "letter or digit (it names the folder of the records)"
            )
        return name


class OutputSection(_Section):
    """``[output]``: what the runner writes besides the episode records."""

    save_particles: bool = Field(False, description="write belief particles in steps.jsonl")
    max_saved_particles: int = Field(200, ge=1, description="at most this many per step")


class ComponentTable(_Section):
    plugin: str = Field(description="the component's plugin name")
    options: dict[str, Any] = Field(default_factory=dict, description=_OPTIONS_NOTE)


class ExecutionComponentTable(_Section):
    plugin: str | None = Field(None, description="defaults to the planning plugin")
    options: dict[str, Any] = Field(
        default_factory=dict,
        description="with the same plugin, updates the planning options. " + _OPTIONS_NOTE,
    )


class SolverTable(_Section):
    plugin: str = Field(DEFAULT_SOLVER, description="the solver's plugin name")
    options: dict[str, Any] = Field(default_factory=dict, description=_OPTIONS_NOTE)


class PlanningTables(_Section):
    """``[planning.<kind>]``: the model the solver plans with."""

    transition: ComponentTable
    observation: ComponentTable
    reward: ComponentTable
    terminal: ComponentTable
    initial_belief: ComponentTable
    heuristic: ComponentTable | None = None


class ExecutionTables(_Section):
    """``[execution.<kind>]``: the simulated world; a missing kind is the same as planning."""

    transition: ExecutionComponentTable | None = None
    observation: ExecutionComponentTable | None = None
    reward: ExecutionComponentTable | None = None
    terminal: ExecutionComponentTable | None = None
    initial_belief: ExecutionComponentTable | None = None


class ChangeTable(BaseModel):
    """``[[changes]]``: the model changes at a step of every episode. Besides ``step`` and
    ``kinds`` its keys are the change itself, which the changing components validate with their
    own ``Change`` models."""

    model_config = ConfigDict(extra="allow", strict=True)

    step: int = Field(
        ge=1, description="the change happens after this many steps, before the next is planned"
    )
    kinds: list[str] | None = Field(
        None,
        description="the component kinds that change; default: every component whose "
        "plugin supports changes",
    )


class ProblemFile(_Section):
    """A pyoppt problem file."""

    extends: str | None = Field(None, description="a base file, relative to this one")
    problem: ProblemSection = Field(description="the [problem] table: name, discount, steps")
    solver: SolverTable = Field(default_factory=lambda: SolverTable())
    model: dict[str, Any] = Field(
        default_factory=dict,
        description="shared options, merged into every component whose Options declare them",
    )
    planning: PlanningTables = Field(description="the components the solver plans with")
    execution: ExecutionTables = Field(
        default_factory=ExecutionTables, description="the simulated world, where it differs"
    )
    output: OutputSection = Field(default_factory=lambda: OutputSection())
    world: WorldSpec | None = Field(None, description="the pybullet scene: bodies by name")
    changes: list[ChangeTable] = Field(
        default_factory=list, description="changes of the model during an episode"
    )


def problem_schema() -> dict:
    """JSON schema of the problem file format (component options appear as free objects)."""
    schema = ProblemFile.model_json_schema()
    schema["description"] = "A pyoppt problem file. " + _OPTIONS_NOTE
    return schema


def component_options_schema(cls: type[Component]) -> dict:
    """JSON schema of one component's options."""
    return cls.Options.model_json_schema()
