"""Loading a problem file: read it and its ``extends`` chain, apply ``--set``, validate, and
report every problem at once.

A problem file names a component plugin for each kind of the planning model (and, where the
real world differs, of the execution model), the solver, and their options. Loading it

1. reads the file and every file of its ``extends`` chain, keeping for each key the file and
   line that last set it (:mod:`.files`, :mod:`.toml_positions`);
2. deep-merges the chain (child over base) and then the ``--set`` overrides (:mod:`.merging`);
3. validates the layout (:mod:`.schema`), then each component's options with the plugin's own
   ``Options`` model after merging in the shared ``[model]`` values (:mod:`.resolve`);
4. raises one :class:`~pyoppt.contracts.errors.ProblemFileError` holding every problem found,
   each located at ``file:line`` (or ``--set ...``) with its dotted key path (:mod:`.messages`).
"""

from __future__ import annotations

import copy
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import tomli_w
from pydantic import BaseModel, ValidationError

from pyoppt.contracts.components import Component
from pyoppt.contracts.errors import Problem, ProblemFileError
from pyoppt.problem.files import Fatal, chain, read_file
from pyoppt.problem.keys import KeyPath, walk
from pyoppt.problem.merging import apply_sets, merge, parse_set
from pyoppt.problem.messages import Locator, missing_key, pydantic_problems, set_label, unknown_key
from pyoppt.problem.resolve import ModelChange, resolve_changes, resolve_components
from pyoppt.problem.schema import (
    ROLES,
    OutputSection,
    ProblemFile,
    ProblemSection,
    component_options_schema,
    problem_schema,
)
from pyoppt.problem.toml_positions import key_lines

if TYPE_CHECKING:
    from pyoppt.contracts.registry import Registry

__all__ = [
    "LoadedProblem",
    "component_options_schema",
    "key_lines",
    "load_problem",
    "problem_schema",
]


@dataclass
class LoadedProblem:
    """A validated problem: its resolved data and the component classes and options."""

    path: Path
    data: dict
    problem: ProblemSection
    solver_class: type[Component]
    solver_options: BaseModel
    classes: dict[str, dict[str, type[Component]]]
    options: dict[str, dict[str, BaseModel]]
    output: OutputSection
    world: dict | None
    model: dict
    sources: list[Path]
    overrides: list[str] = field(default_factory=list)
    #: The model's changes during an episode, by step (``[[changes]]``).
    changes: list[ModelChange] = field(default_factory=list)

    def to_toml(self) -> str:
        """The resolved problem file: no extends, overrides applied, execution spelled out."""
        head = [
            "# Resolved problem file written by pyoppt; loading it gives the same problem.",
            "# From: " + " <- ".join(str(p) for p in self.sources),
        ]
        head += [f"# --set {s}" for s in self.overrides]
        return "\n".join(head) + "\n\n" + tomli_w.dumps(self.data)


def load_problem(
    path: str | Path, overrides: Sequence[str] = (), registry: Registry | None = None
) -> LoadedProblem:
    """Load, merge and validate a problem file; raises ProblemFileError with every problem."""
    if registry is None:
        from pyoppt.contracts.registry import default_manager

        registry = default_manager().registry
    path = Path(path)
    problems: list[Problem] = []

    sets: list[tuple[str, KeyPath, Any]] = []
    for arg in overrides:
        try:
            sets.append((arg, *parse_set(arg)))
        except ValueError as exc:
            problems.append(Problem(set_label(arg), "", str(exc)))

    try:
        main = read_file(path, str(path))
        extends_where = None
        for arg, _key, value in [s for s in sets if s[1] == ("extends",)]:
            main.data["extends"], extends_where = value, set_label(arg)
        layers = chain(main, extends_where)
    except Fatal as fatal:
        raise ProblemFileError(problems + fatal.problems) from None

    merged: dict = {}
    origins: dict[KeyPath, str] = {}
    for layer in reversed(layers):
        body = {k: v for k, v in layer.data.items() if k != "extends"}
        merged = merge(merged, body)
        origins.update({k: layer.where(k) for k in walk(body)})
    merged, set_origins = apply_sets(merged, [s for s in sets if s[1] != ("extends",)], problems)
    origins.update(set_origins)
    data = copy.deepcopy(merged)
    live = set(walk(data))  # drop origins of keys a later layer replaced
    where = Locator({k: v for k, v in origins.items() if k in live}, str(path))

    layout: ProblemFile | None = None
    try:
        layout = ProblemFile.model_validate(data)
    except ValidationError as exc:
        problems.extend(
            pydantic_problems(exc, data, (), where, lambda p: unknown_key(data, p), missing_key)
        )
    comps = resolve_components(data, registry, where, problems)
    changes = resolve_changes(data, comps, where, problems)

    # Execution tables inherit planning values: report an inherited mistake once.
    unique: dict[tuple[str, str, str], Problem] = {}
    for p in problems:
        unique.setdefault((p.where, p.message, re.sub(r"^execution\.", "planning.", p.key)), p)
    problems = list(unique.values())
    if problems or layout is None:
        raise ProblemFileError(problems)

    data["problem"] = layout.problem.model_dump()
    data["output"] = layout.output.model_dump()
    classes: dict[str, dict[str, type[Component]]] = {r: {} for r in ROLES}
    options: dict[str, dict[str, BaseModel]] = {r: {} for r in ROLES}
    solver = next(c for c in comps if c.role == "solver")
    for c in comps:
        # every component is known here: an unknown one was a problem, reported above
        assert c.cls is not None
        if c.role in ROLES:
            classes[c.role][c.kind], options[c.role][c.kind] = c.cls, c.options
    assert solver.cls is not None
    return LoadedProblem(
        path=path,
        data=data,
        problem=layout.problem,
        solver_class=solver.cls,
        solver_options=solver.options,
        classes=classes,
        options=options,
        output=layout.output,
        world=data.get("world"),
        model=data.get("model", {}),
        sources=[layer.path for layer in layers],
        overrides=list(overrides),
        changes=changes,
    )
