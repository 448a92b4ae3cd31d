"""Construct the components a loaded problem names: planning model, execution model, solver."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from pyoppt.contracts.components import MODEL_KINDS, Component, ModelContext, Solver
from pyoppt.contracts.errors import PluginError
from pyoppt.contracts.model import Model


@dataclass
class Built:
    planning: Model
    execution: Model
    solver: Solver


def _construct(cls: type[Component], options: Any, context: Any) -> Any:
    try:
        return cls(options, context)
    except PluginError:
        raise
    except Exception as exc:
        raise PluginError(
            cls.kind, cls.name, f"could not be constructed: {type(exc).__name__}: {exc}"
        ) from exc


def build_model(loaded: Any, role: str, world: Any = None) -> Model:
    """The model of ``role`` ("planning" or "execution") of a :class:`LoadedProblem`."""
    p = loaded.problem
    ctx = ModelContext(
        problem=p.name, role=role, discount=p.discount, world=world, shared=dict(loaded.model)
    )
    parts: dict[str, Any] = {}
    for kind in MODEL_KINDS:
        cls = loaded.classes[role].get(kind)
        if cls is None:
            continue
        comp = _construct(cls, loaded.options[role][kind], ctx)
        parts[kind] = comp
        ctx.components[kind] = comp
        if kind == "transition":
            for attr in ("state_space", "action_space"):
                if getattr(comp, attr, None) is None:
                    raise PluginError(kind, cls.name, f"sets no {attr} in __init__")
            ctx.state_space, ctx.action_space = comp.state_space, comp.action_space
        elif kind == "observation":
            if getattr(comp, "observation_space", None) is None:
                raise PluginError(kind, cls.name, "sets no observation_space in __init__")
            ctx.observation_space = comp.observation_space
    _check_spaces(loaded, role, parts)
    return Model(context=ctx, heuristic=parts.pop("heuristic", None), **parts)


def _check_spaces(loaded: Any, role: str, parts: dict[str, Any]) -> None:
    """Components that say which state dimensions they read must get them from the transition:
    otherwise they would run on states they cannot read, and answer garbage."""
    from pyoppt.contracts.errors import Problem, ProblemFileError

    transition = parts["transition"]
    names = tuple(transition.state_space.names)
    problems = []
    for kind, comp in parts.items():
        wants = type(comp).reads_state
        if wants is not None and tuple(wants) != names:
            problems.append(
                Problem(
                    str(loaded.path),
                    f"{role}.{kind}.plugin",
                    f"{kind} plugin {comp.name} reads states ({', '.join(wants)}), but the "
                    f"transition {transition.name} makes states ({', '.join(names)}): they are "
                    "plugins of "
                    "different problems",
                )
            )
    if problems:
        raise ProblemFileError(problems)


def make_world(loaded: Any):
    """The process's pybullet world for the problem's ``[world]`` table, or ``None``."""
    if not loaded.world:
        return None
    import importlib.util

    try:
        found = importlib.util.find_spec("pybullet") is not None
    except (ImportError, ValueError):  # blocked or half removed
        found = False
    if not found:  # pybullet is the optional world extra: say so before loading anything
        raise ModuleNotFoundError(
            f'the [world] table of {loaded.path} needs pybullet: pip install "pyoppt[world]"',
            name="pybullet",
        )
    from pyoppt.contracts.errors import Problem, ProblemFileError
    from pyoppt.world import World, WorldSpec, resolve_urdf

    spec = WorldSpec.model_validate(loaded.world)
    missing = []
    for name, body in spec.bodies.items():
        if body.urdf is not None:
            try:
                resolve_urdf(body.urdf, loaded.path.parent)
            except FileNotFoundError as exc:
                missing.append(Problem(str(loaded.path), f"world.bodies.{name}.urdf", str(exc)))
    if missing:
        raise ProblemFileError(missing)
    return World.shared(spec, base_dir=loaded.path.parent)


def build(loaded: Any, world: Any = None) -> Built:
    if world is None:
        world = make_world(loaded)
    planning = build_model(loaded, "planning", world)
    execution = build_model(loaded, "execution", world)
    solver = _construct(loaded.solver_class, loaded.solver_options, planning)
    return Built(planning, execution, solver)
