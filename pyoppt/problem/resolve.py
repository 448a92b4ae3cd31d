"""Resolving the component tables of a merged problem: plugin names to installed classes,
shared ``[model]`` values into the options that declare them, and each plugin's options
validated by its own ``Options`` model.
"""

from __future__ import annotations

import copy
import json
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel, ValidationError

from pyoppt.contracts.components import BASES, MODEL_KINDS, Component
from pyoppt.contracts.errors import Problem
from pyoppt.problem.keys import KeyPath, get_path
from pyoppt.problem.merging import merge
from pyoppt.problem.messages import Locator, dotted, listing, pydantic_problems
from pyoppt.problem.schema import DEFAULT_SOLVER, REQUIRED_KINDS

if TYPE_CHECKING:
    from pyoppt.contracts.registry import Registry


@dataclass
class ComponentEntry:
    role: str  # "planning", "execution" or "solver"
    kind: str
    table: KeyPath  # where its table is in the problem
    plugin: Any
    options: Any
    cls: type[Component] | None = None

    @property
    def option_names(self) -> list[str]:
        fields = self.cls.Options.model_fields if self.cls else {}
        return [f.alias or name for name, f in fields.items()]


def component_entries(data: dict, where: Locator) -> list[ComponentEntry]:
    """The component tables, execution kinds filled in from planning (in ``data`` too)."""
    out: list[ComponentEntry] = []
    planning: dict = data["planning"] if isinstance(data.get("planning"), dict) else {}
    execution: dict = data["execution"] if isinstance(data.get("execution"), dict) else {}
    for kind in MODEL_KINDS:
        table = planning.get(kind)
        if isinstance(table, dict):
            out.append(
                ComponentEntry(
                    "planning",
                    kind,
                    ("planning", kind),
                    table.get("plugin"),
                    table.get("options", {}),
                )
            )
    for kind in REQUIRED_KINDS:
        plan, table = planning.get(kind), execution.get(kind, {})
        if not isinstance(plan, dict) or not isinstance(table, dict):
            continue
        plugin = table.get("plugin", plan.get("plugin"))
        options = table.get("options", {})
        if plugin == plan.get("plugin"):
            where.copy_tree(("planning", kind), ("execution", kind), plan)
            if isinstance(options, dict) and isinstance(plan.get("options", {}), dict):
                options = merge(copy.deepcopy(plan.get("options", {})), options)
        data.setdefault("execution", {})[kind] = {"plugin": plugin, "options": options}
        out.append(ComponentEntry("execution", kind, ("execution", kind), plugin, options))
    solver = data.get("solver", {})
    if isinstance(solver, dict):
        data["solver"] = {"plugin": solver.get("plugin", DEFAULT_SOLVER), **solver}
        out.append(
            ComponentEntry(
                "solver", "solver", ("solver",), data["solver"]["plugin"], solver.get("options", {})
            )
        )
    return out


def resolve_components(
    data: dict, registry: Registry, where: Locator, problems: list[Problem]
) -> list[ComponentEntry]:
    comps = component_entries(data, where)
    for c in comps:  # the plugins
        if not isinstance(c.plugin, str):
            continue  # the layout check reported it
        if (c.kind, c.plugin) in registry.conflicts:
            msg = registry.conflicts[(c.kind, c.plugin)]
        elif c.plugin in registry.components.get(c.kind, {}):
            c.cls = registry.components[c.kind][c.plugin]
            continue
        else:
            msg = registry.unknown_message(c.kind, c.plugin)
        path = c.table + ("plugin",)
        problems.append(Problem(where(path), dotted(path), msg))

    model: dict = data["model"] if isinstance(data.get("model"), dict) else {}
    # Only with every component known: an unknown one could be the one declaring a key.
    kinds = {c.kind for c in comps if c.role == "planning"}
    if all(c.cls for c in comps) and kinds >= set(REQUIRED_KINDS):
        declared = sorted({n for c in comps for n in c.option_names})
        for key in model:
            if key not in declared:
                problems.append(
                    Problem(
                        where(("model", key)),
                        f"model.{key}",
                        f'no selected component has an option "{key}"'
                        + listing(key, declared, "options of the selected components"),
                    )
                )

    for c in comps:  # shared values, then the options themselves
        if c.cls is None or not isinstance(c.options, dict):
            continue
        for key in c.option_names:
            if key in model and key not in c.options:
                c.options[key] = copy.deepcopy(model[key])
                where.copy_tree(("model", key), c.table + ("options", key), model[key])
        get_path(data, c.table)["options"] = c.options
        validate_options(c, where, problems)
    return comps


def validate_options(c: ComponentEntry, where: Locator, problems: list[Problem]) -> None:
    base = c.table + ("options",)
    names = c.option_names

    def unknown(path: KeyPath) -> str:
        if len(path) > 1:
            return f'unknown key "{path[-1]}"'
        if not names:
            return f'unknown option "{path[0]}"; {c.plugin} takes no options'
        return f'unknown option "{path[0]}"' + listing(path[0], names, f"options of {c.plugin}")

    cls = c.cls
    assert cls is not None  # only known components have options to validate

    def missing(path: KeyPath) -> str:
        fld = cls.Options.model_fields.get(str(path[0])) if len(path) == 1 else None
        return (
            f"missing; required option: {fld.description}"
            if fld and fld.description
            else "missing; required option"
        )

    try:
        c.options = validate_strictly(cls.Options, c.options)
    except ValidationError as exc:
        problems.extend(pydantic_problems(exc, c.options, base, where, unknown, missing))
    except Exception as exc:  # a plugin's validator may raise anything; still no traceback
        problems.append(
            Problem(
                where(base),
                dotted(base),
                f"options of {c.plugin} could not be checked: {type(exc).__name__}: {exc}",
            )
        )


@dataclass
class ModelChange:
    """One ``[[changes]]`` table, resolved: the step, and for each role the components that
    change with the validated change each receives."""

    step: int
    where: str
    payload: dict
    #: (role, kind) -> the component's Change instance
    parts: dict[tuple[str, str], Any]


def resolve_changes(
    data: dict, comps: list[ComponentEntry], where: Locator, problems: list[Problem]
) -> list[ModelChange]:
    """Check each change against the components that are to apply it."""
    tables = data.get("changes")
    if not isinstance(tables, list) or not all(c.cls for c in comps):
        return []
    model_comps = [c for c in comps if c.role in ("planning", "execution")]
    solver = next((c for c in comps if c.role == "solver"), None)
    if (
        tables
        and solver is not None
        and solver.cls is not None
        and not overrides_method(solver.cls, "model_changes")
    ):
        problems.append(
            Problem(
                where(("changes",)),
                "changes",
                f"solver {solver.plugin} does not support model changes "
                "(it implements no model_changes)",
            )
        )
        return []
    out = []
    for i, table in enumerate(tables):
        if not isinstance(table, dict) or not isinstance(table.get("step"), int):
            continue  # the layout check reported it
        path: KeyPath = ("changes", i)
        payload = {k: v for k, v in table.items() if k not in ("step", "kinds")}
        kinds = table.get("kinds")
        step = table["step"]
        if kinds is None:
            chosen = [c for c in model_comps if c.cls is not None and c.cls.Change is not None]
            if not chosen:
                names = ", ".join(sorted({str(c.plugin) for c in model_comps}))
                problems.append(
                    Problem(
                        where(path),
                        dotted(path),
                        f"the model changes at step {step}, but none of its "
                        f"plugins supports changes ({names}: none declares a "
                        "Change model with apply_change)",
                    )
                )
                continue
        else:
            unknown = [k for k in kinds if k not in MODEL_KINDS]
            for k in unknown:
                problems.append(
                    Problem(
                        where(path + ("kinds",)),
                        dotted(path + ("kinds",)),
                        f'unknown component kind "{k}"' + listing(k, MODEL_KINDS, "kinds"),
                    )
                )
            chosen = [c for c in model_comps if c.kind in kinds]
            lacking = [c for c in chosen if c.cls is None or c.cls.Change is None]
            for c in lacking:
                problems.append(
                    Problem(
                        where(path + ("kinds",)),
                        dotted(path + ("kinds",)),
                        f"{c.role} {c.kind} plugin {c.plugin} cannot change "
                        f"at step {step}: it declares no Change model with "
                        "apply_change",
                    )
                )
            if unknown or lacking:
                continue
        known = sorted({k for c in chosen for k in c.cls.Change.model_fields})  # type: ignore[union-attr]
        bad = False
        for key in payload:
            if key not in known:
                bad = True
                problems.append(
                    Problem(
                        where(path + (key,)),
                        dotted(path + (key,)),
                        f'unknown change key "{key}"'
                        + listing(key, known, "keys the changing plugins take"),
                    )
                )
        if bad:
            continue
        parts: dict[tuple[str, str], Any] = {}
        for c in chosen:
            model: type[BaseModel] = c.cls.Change  # type: ignore[union-attr,assignment]
            mine = {k: v for k, v in payload.items() if k in model.model_fields}
            plugin = str(c.plugin)

            def needs(p: KeyPath, plugin: str = plugin) -> str:
                return f"missing; {plugin} needs it for a change"

            try:
                parts[(c.role, c.kind)] = validate_strictly(model, mine)
            except ValidationError as exc:
                problems.extend(
                    pydantic_problems(
                        exc,
                        mine,
                        path,
                        where,
                        lambda p: f'unknown change key "{p[-1]}"',
                        needs,
                    )
                )
                bad = True
        if not bad:
            out.append(ModelChange(step, where(path), payload, parts))
    return sorted(out, key=lambda ch: ch.step)


def overrides_method(cls: type[Component], method: str) -> bool:
    """Whether the component class implements ``method`` itself, not its kind's stub."""
    return getattr(cls, method) is not getattr(BASES[cls.kind], method)


def validate_strictly(model: type[BaseModel], data: Any) -> Any:
    """Validate options as the problem file's JSON form would be, strictly: ``"10.0"`` is no
    float and ``true`` no int, while an int serves for a float and an array for a tuple (pydantic
    in Python mode would coerce the first two and refuse the last)."""
    try:
        text = json.dumps(data)
    except (TypeError, ValueError):  # a TOML date or time has no JSON form
        return model.model_validate(data)
    return model.model_validate_json(text, strict=True)
