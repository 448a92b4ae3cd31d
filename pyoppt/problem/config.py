"""Problem files: read TOML, follow ``extends``, apply ``--set``, validate, report every problem.

A problem file names a component plugin for each kind of the planning model (and, where the
real world differs, of the execution model), the solver, and their options. Loading it

1. reads the file and every file of its ``extends`` chain, keeping for each key the file and
   line that last set it (tomllib gives no line numbers, so :class:`_LineScanner` finds them);
2. deep-merges the chain (child over base) and then the ``--set`` overrides;
3. validates the layout with the pydantic models below, then each component's options with the
   plugin's own ``Options`` model after merging in the shared ``[model]`` values;
4. raises one :class:`~pyoppt.contracts.errors.ProblemFileError` holding every problem found, each
   located at ``file:line`` (or ``--set ...``) with its dotted key path.
"""

from __future__ import annotations

import bisect
import copy
import json
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterator, Sequence, get_args

import tomli_w
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from pyoppt.contracts.components import MODEL_KINDS, Component
from pyoppt.contracts.errors import Problem, ProblemFileError, did_you_mean

if TYPE_CHECKING:
    from pyoppt.contracts.registry import Registry

#: The kinds every problem must define; a heuristic is optional and planning-only.
REQUIRED_KINDS: tuple[str, ...] = (
    "transition", "observation", "reward", "terminal", "initial_belief")
ROLES: tuple[str, ...] = ("planning", "execution")
DEFAULT_SOLVER = "abt"

from pyoppt.world.spec import WorldSpec  # noqa: E402 - kept beside the layout it joins

KeyPath = tuple[str | int, ...]

_OPTIONS_NOTE = ("The plugin's options, validated by its own Options model; "
                 "`pyoppt plugins --schema` prints each plugin's options schema.")


# --------------------------------------------------------------------------------------------
# The file layout. Strict: TOML values are typed, so "90" for an int is a mistake, not a 90.


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)


class ProblemSection(_Section):
    """``[problem]``: what the problem is called and how episodes run."""

    name: str = Field(min_length=1, description="the problem's name, used in result files")
    description: str = Field("", description="free text")
    discount: float = Field(gt=0, le=1, description="discount factor, 0 < discount <= 1")
    steps: int = Field(ge=1, description="maximum steps per episode")
    runs: int = Field(1, ge=1, description="episodes per run")
    seed: int = Field(0, ge=0, description="seed of the run; episode i uses (seed, i)")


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
        description="with the same plugin, updates the planning options. " + _OPTIONS_NOTE)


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


class ProblemFile(_Section):
    """A pyoppt problem file."""

    extends: str | None = Field(None, description="a base file, relative to this one")
    problem: ProblemSection = Field(description="the [problem] table: name, discount, steps")
    solver: SolverTable = Field(default_factory=SolverTable)
    model: dict[str, Any] = Field(
        default_factory=dict,
        description="shared options, merged into every component whose Options declare them")
    planning: PlanningTables = Field(description="the components the solver plans with")
    execution: ExecutionTables = Field(default_factory=ExecutionTables,
                                       description="the simulated world, where it differs")
    output: OutputSection = Field(default_factory=OutputSection)
    world: WorldSpec | None = Field(None, description="the pybullet scene: bodies by name")


def problem_schema() -> dict:
    """JSON schema of the problem file format (component options appear as free objects)."""
    schema = ProblemFile.model_json_schema()
    schema["description"] = ("A pyoppt problem file. " + _OPTIONS_NOTE)
    return schema


def component_options_schema(cls: type[Component]) -> dict:
    """JSON schema of one component's options."""
    return cls.Options.model_json_schema()


# --------------------------------------------------------------------------------------------
# Line numbers


class _LineScanner:
    """Maps each key path of a TOML text to the line defining it.

    Only run on text tomllib accepted, so it can be lenient: it understands table headers,
    dotted and quoted keys, inline tables, arrays (each element gets its own line) and skips
    the inside of strings, which may span lines.
    """

    _BARE = re.compile(r"[A-Za-z0-9_-]+")
    _SCALAR = re.compile(r"[^,\]}\n#]*")

    def __init__(self, text: str) -> None:
        self.s, self.i = text, 0
        self.newlines = [m.start() for m in re.finditer("\n", text)]
        self.lines: dict[KeyPath, int] = {}
        self._aot: dict[KeyPath, int] = {}  # array-of-tables path -> last index

    def scan(self) -> dict[KeyPath, int]:
        try:
            self._document()
        except (IndexError, ValueError, tomllib.TOMLDecodeError):
            pass  # keep what was found; lines are a help, not a requirement
        return self.lines

    def _line(self) -> int:
        return bisect.bisect_left(self.newlines, self.i) + 1

    def _record(self, path: KeyPath, line: int) -> None:
        self.lines[path] = line
        for n in range(1, len(path)):  # implicitly created parent tables
            self.lines.setdefault(path[:n], line)

    def _skip(self, newlines: bool = True) -> None:
        s = self.s
        while self.i < len(s):
            c = s[self.i]
            if c in " \t" or (newlines and c in "\r\n"):
                self.i += 1
            elif c == "#" and newlines:
                end = s.find("\n", self.i)
                self.i = len(s) if end < 0 else end
            else:
                return

    def _document(self) -> None:
        table: KeyPath = ()
        while True:
            self._skip()
            if self.i >= len(self.s):
                return
            line = self._line()
            if self.s.startswith("[[", self.i):
                self.i += 2
                key = self._key()
                self.i += 2  # "]]"
                index = self._aot.get(key, -1) + 1
                self._aot[key] = index
                self.lines.setdefault(key, line)
                table = key + (index,)
                self._record(table, line)
            elif self.s[self.i] == "[":
                self.i += 1
                table = self._key()
                self.i += 1  # "]"
                self._record(table, line)
            else:
                path = table + self._key()
                self.i += 1  # "="
                self._record(path, line)
                self._value(path)

    def _key(self) -> KeyPath:
        parts: list[str] = []
        s = self.s
        while True:
            self._skip(newlines=False)
            start = self.i
            if s[self.i] == '"':
                self._basic_string()
                parts.append(tomllib.loads("k = " + s[start:self.i])["k"])
            elif s[self.i] == "'":
                end = s.index("'", self.i + 1)
                parts.append(s[self.i + 1:end])
                self.i = end + 1
            else:
                m = self._BARE.match(s, self.i)
                if not m:
                    raise ValueError("not a key")
                parts.append(m.group())
                self.i = m.end()
            self._skip(newlines=False)
            if s[self.i] != ".":
                return tuple(parts)
            self.i += 1

    def _basic_string(self) -> None:
        s, i = self.s, self.i + 1
        while s[i] != '"':
            i += 2 if s[i] == "\\" else 1
        self.i = i + 1

    def _value(self, path: KeyPath) -> None:
        self._skip(newlines=False)
        s = self.s
        for quote in ('"""', "'''"):
            if s.startswith(quote, self.i):
                i = self.i + 3
                while not s.startswith(quote, i):
                    i += 2 if (quote == '"""' and s[i] == "\\") else 1
                i += 3
                while i < len(s) and s[i] == quote[0]:  # up to two quotes may end the content
                    i += 1
                self.i = i
                return
        c = s[self.i]
        if c == '"':
            self._basic_string()
        elif c == "'":
            self.i = s.index("'", self.i + 1) + 1
        elif c == "[":
            self.i += 1
            index = 0
            while True:
                self._skip()
                if s[self.i] == "]":
                    self.i += 1
                    return
                self._record(path + (index,), self._line())
                self._value(path + (index,))
                index += 1
                self._skip()
                if s[self.i] == ",":
                    self.i += 1
        elif c == "{":
            self.i += 1
            while True:
                self._skip(newlines=False)
                if s[self.i] == "}":
                    self.i += 1
                    return
                line = self._line()
                key = path + self._key()
                self.i += 1  # "="
                self._record(key, line)
                self._value(key)
                self._skip(newlines=False)
                if s[self.i] == ",":
                    self.i += 1
        else:  # number, bool, date: up to the next delimiter
            self.i = self._SCALAR.match(s, self.i).end()


def key_lines(text: str) -> dict[KeyPath, int]:
    """Line numbers (from 1) of every key path defined in a TOML text."""
    return _LineScanner(text).scan()


# --------------------------------------------------------------------------------------------
# Reading files and the extends chain


class _Fatal(Exception):
    """Problems after which nothing more can be checked (unreadable file, broken chain)."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = problems


@dataclass
class _Layer:
    """One source of values: a file of the chain."""

    path: Path  # as displayed in messages
    data: dict
    lines: dict[KeyPath, int]

    def where(self, key: KeyPath) -> str:
        for n in range(len(key), 0, -1):
            if key[:n] in self.lines:
                return f"{self.path}:{self.lines[key[:n]]}"
        return str(self.path)


_LOCATION = re.compile(r"\s*\(at line (\d+), column (\d+)\)\s*$")


def _read(path: Path, where: str) -> _Layer:
    """Read and parse one file; ``where`` is who asked for it (for a missing file)."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise _Fatal([Problem(where, "", f"no such file: {path}")]) from None
    except UnicodeDecodeError as exc:
        raise _Fatal([Problem(str(path), "", f"not UTF-8 text: {exc}")]) from None
    except OSError as exc:
        raise _Fatal([Problem(where, "", f"cannot read {path}: {exc.strerror or exc}")]) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = _LOCATION.search(msg)
        at = f"{path}:{m.group(1)}" if m else str(path)
        column = f" at column {m.group(2)}" if m else ""
        msg = _LOCATION.sub("", msg)
        raise _Fatal([Problem(at, "", f"TOML syntax error{column}: {msg}")]) from None
    return _Layer(path, data, key_lines(text))


def _chain(main: _Layer, extends_where: str | None) -> list[_Layer]:
    """The main file and its bases, main first. ``extends_where``: set when --set gave it."""
    layers, seen = [main], [main.path.resolve()]
    layer = main
    while "extends" in layer.data:
        ext = layer.data["extends"]
        where = extends_where if layer is main and extends_where else layer.where(("extends",))
        if not isinstance(ext, str):
            raise _Fatal([Problem(where, "extends", f"expected a file name; given {_show(ext)}")])
        target = Path(os.path.normpath(layer.path.parent / ext))
        if target.resolve() in seen:
            cycle = " -> ".join(str(x.path) for x in layers[seen.index(target.resolve()):])
            raise _Fatal([Problem(where, "extends", f"extends cycle: {cycle} -> {target}")])
        layer = _read(target, where)
        layers.append(layer)
        seen.append(target.resolve())
    return layers


# --------------------------------------------------------------------------------------------
# Merging


def _is_component(path: KeyPath) -> bool:
    return path == ("solver",) or (len(path) == 2 and path[0] in ROLES)


def _get(data: Any, path: KeyPath) -> Any:
    for part in path:
        if not isinstance(data, dict) or part not in data:
            return None
        data = data[part]
    return data


def _plugin_of(root: dict, path: KeyPath) -> Any:
    """The plugin a component table of ``root`` ends up with, defaults included."""
    table = _get(root, path)
    if isinstance(table, dict) and "plugin" in table:
        return table["plugin"]
    if path == ("solver",):
        return DEFAULT_SOLVER
    if path[0] == "execution":
        return _plugin_of(root, ("planning", path[1]))
    return None


def _merge(base: dict, child: dict, path: KeyPath = (), root: dict | None = None) -> dict:
    """``child`` over ``base``: tables merge, anything else (arrays too) replaces."""
    root = base if root is None else root
    out = dict(base)
    # Options belong to their plugin: a child that swaps the plugin starts from its own
    # options only (none if it gives none), never from the other plugin's.
    if (_is_component(path) and "plugin" in child
            and child["plugin"] != _plugin_of(root, path)):
        out.pop("options", None)
    for key, value in child.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value, path + (key,), root)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _walk(data: Any, prefix: KeyPath = ()) -> Iterator[KeyPath]:
    """Every key path inside ``data`` (table keys and array indices)."""
    if isinstance(data, dict):
        items = data.items()
    else:
        items = enumerate(data) if isinstance(data, list) else ()
    for key, value in items:
        yield prefix + (key,)
        yield from _walk(value, prefix + (key,))


# --------------------------------------------------------------------------------------------
# --set


def _parse_set(arg: str) -> tuple[KeyPath, Any]:
    """``key.path=value`` -> (path, value); raises ValueError with a message for the user."""
    key, eq, raw = arg.partition("=")
    if not eq or not key.strip():
        raise ValueError("expected key.path=value, e.g. --set problem.steps=50")
    try:
        tree = tomllib.loads(f"{key.strip()} = 0")
    except tomllib.TOMLDecodeError:
        raise ValueError(f"{key.strip()!r} is not a key path (dotted TOML keys)") from None
    path: list[str] = []
    while isinstance(tree, dict):
        if len(tree) != 1:
            raise ValueError(f"{key.strip()!r} is not a single key path")
        (name, tree), = tree.items()
        path.append(name)
    try:
        parsed = tomllib.loads(f"v = {raw.strip()}")
        value = parsed["v"] if list(parsed) == ["v"] else raw.strip()
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # a bare word is a string: --set planning.heuristic.plugin=tag
    return tuple(path), value


def _apply_sets(data: dict, sets: list[tuple[str, KeyPath, Any]],
                problems: list[Problem]) -> tuple[dict, dict[KeyPath, str]]:
    """The --set layer merged over ``data``, and the origin of every key it set."""
    layer: dict = {}
    origins: dict[KeyPath, str] = {}
    for arg, path, value in sets:
        where = f"--set {arg}"
        blocked = None
        for n in range(1, len(path)):
            found = _get(layer, path[:n])
            found = _get(data, path[:n]) if found is None else found
            if found is not None and not isinstance(found, dict):
                blocked = (path[:n], found)
                break
        if blocked:
            problems.append(Problem(where, _dotted(path), f"{_dotted(blocked[0])} is "
                                    f"{_show(blocked[1])}, not a table, so it has no keys"))
            continue
        table = layer
        for n, part in enumerate(path[:-1], 1):
            table = table.setdefault(part, {})
            if _get(data, path[:n]) is None:  # a table this --set creates
                origins.setdefault(path[:n], where)
        table[path[-1]] = value
        for key in [path, *_walk(value, path)]:
            origins[key] = where
    return _merge(data, layer), origins


# --------------------------------------------------------------------------------------------
# Turning pydantic errors into Problems


def _dotted(path: KeyPath) -> str:
    """``("a", "b c", 0)`` -> ``a."b c"[0]``."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            name = part if _LineScanner._BARE.fullmatch(part) else json.dumps(part)
            out += f".{name}" if out else name
    return out


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # the same escapes as a TOML basic string
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + " }"
    return value.isoformat() if hasattr(value, "isoformat") else repr(value)


def _show(value: Any) -> str:
    """A value as the user wrote it in TOML, shortened."""
    text = _toml(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _close(word: Any, choices: Sequence[str]) -> str:
    """did_you_mean, or else the one choice ``word`` abbreviates ("half_eff")."""
    hint = did_you_mean(word, choices)
    starts = [c for c in choices if len(str(word)) >= 3 and c.startswith(str(word))]
    return hint or (f'; did you mean "{starts[0]}"?' if len(starts) == 1 else "")


def _listing(word: Any, choices: Sequence[str], label: str) -> str:
    """The did-you-mean hint followed by the list of valid choices."""
    hint = _close(word, choices)
    return f"{hint}{' ' if hint else '; '}{label}: {', '.join(choices) or '(none)'}"


class _Locator:
    """Where each key of the merged problem came from."""

    def __init__(self, origins: dict[KeyPath, str], default: str) -> None:
        self.origins, self.default = origins, default

    def __call__(self, path: KeyPath) -> str:
        for n in range(len(path), 0, -1):
            if path[:n] in self.origins:
                return self.origins[path[:n]]
        return self.default

    def copy_tree(self, src: KeyPath, dst: KeyPath, data: Any) -> None:
        """Keys copied from ``src`` to ``dst`` keep the origin of ``src``, unless set at ``dst``."""
        for key in [(), *_walk(data)]:
            if src + key in self.origins:
                self.origins.setdefault(dst + key, self.origins[src + key])


def _pydantic_problems(
    exc: ValidationError,
    data: Any,
    base: KeyPath,
    where: _Locator,
    unknown: Callable[[KeyPath], str],
    missing: Callable[[KeyPath], str],
) -> list[Problem]:
    """One Problem per offending key of ``data`` (found at ``base`` in the problem)."""
    by_path: dict[KeyPath, list[str]] = {}
    for err in exc.errors():
        loc = tuple(err["loc"])
        if err["type"] == "missing":
            path, msg = loc, missing(loc)
        else:
            # The loc may hold union member names ("int", "str"): keep only real keys.
            path, cur = (), data
            for part in loc:
                if isinstance(cur, dict) and part in cur or (
                        isinstance(cur, list) and isinstance(part, int) and part < len(cur)):
                    cur = cur[part]
                    path += (part,)
                else:
                    break
            if err["type"] == "extra_forbidden":
                msg = unknown(path)
            elif err["type"] in ("model_type", "dict_type", "model_attributes_type"):
                msg = f"expected a table; given {_show(err['input'])}"
            else:
                msg = f"{err['msg'].removeprefix('Value error, ')}; given {_show(err['input'])}"
        by_path.setdefault(path, [])
        if msg not in by_path[path]:
            by_path[path].append(msg)
    return [Problem(where(base + p), _dotted(base + p), " or ".join(msgs))
            for p, msgs in by_path.items()]


def _section_model(path: KeyPath) -> type[BaseModel] | None:
    """The layout model of the table at ``path``, if it is one of ours."""
    cls: Any = ProblemFile
    for part in path:
        fld = cls.model_fields.get(part) if isinstance(cls, type) else None
        if fld is None:
            return None
        candidates = [fld.annotation, *get_args(fld.annotation)]
        cls = next((c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)),
                   None)
    return cls


def _kinds_message(role: str, kind: str) -> str:
    kinds = REQUIRED_KINDS if role == "execution" else MODEL_KINDS
    if role == "execution" and kind == "heuristic":
        return "the execution model has no heuristic (only the planner uses one)"
    return f'unknown component kind "{kind}"' + _listing(kind, kinds, "kinds")


def _unknown_key(data: dict, path: KeyPath) -> str:
    parent = path[:-1]
    if parent in (("planning",), ("execution",)):
        return _kinds_message(parent[0], str(path[-1]))
    model = _section_model(parent)
    keys = list(model.model_fields) if model else []
    what = "table" if isinstance(_get(data, path), dict) else "key"
    hint = _close(path[-1], keys)  # the whole list only when nothing is close
    return f'unknown {what} "{path[-1]}"' + (hint or _listing(path[-1], keys, "known keys"))


_NEEDS = "every problem needs a transition, observation, reward, terminal and initial_belief"


def _missing_key(path: KeyPath) -> str:
    if path == ("planning",) or (len(path) == 2 and path[0] == "planning"):
        return f"missing; {_NEEDS} under [planning]"
    model = _section_model(path[:-1])
    fld = model.model_fields.get(path[-1]) if model else None
    return f"missing; required: {fld.description}" if fld and fld.description else "missing"


# --------------------------------------------------------------------------------------------
# Components


@dataclass
class _Component:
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


def _components(data: dict, where: _Locator) -> list[_Component]:
    """The component tables, execution kinds filled in from planning (in ``data`` too)."""
    out: list[_Component] = []
    planning = data.get("planning") if isinstance(data.get("planning"), dict) else {}
    execution = data.get("execution") if isinstance(data.get("execution"), dict) else {}
    for kind in MODEL_KINDS:
        table = planning.get(kind)
        if isinstance(table, dict):
            out.append(_Component("planning", kind, ("planning", kind),
                                  table.get("plugin"), table.get("options", {})))
    for kind in REQUIRED_KINDS:
        plan, table = planning.get(kind), execution.get(kind, {})
        if not isinstance(plan, dict) or not isinstance(table, dict):
            continue
        plugin = table.get("plugin", plan.get("plugin"))
        options = table.get("options", {})
        if plugin == plan.get("plugin"):
            where.copy_tree(("planning", kind), ("execution", kind), plan)
            if isinstance(options, dict) and isinstance(plan.get("options", {}), dict):
                options = _merge(copy.deepcopy(plan.get("options", {})), options)
        data.setdefault("execution", {})[kind] = {"plugin": plugin, "options": options}
        out.append(_Component("execution", kind, ("execution", kind), plugin, options))
    solver = data.get("solver", {})
    if isinstance(solver, dict):
        data["solver"] = {"plugin": solver.get("plugin", DEFAULT_SOLVER), **solver}
        out.append(_Component("solver", "solver", ("solver",), data["solver"]["plugin"],
                              solver.get("options", {})))
    return out


def _check_components(data: dict, registry: Registry, where: _Locator,
                      problems: list[Problem]) -> list[_Component]:
    comps = _components(data, where)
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
        problems.append(Problem(where(path), _dotted(path), msg))

    model = data.get("model") if isinstance(data.get("model"), dict) else {}
    # Only with every component known: an unknown one could be the one declaring a key.
    kinds = {c.kind for c in comps if c.role == "planning"}
    if all(c.cls for c in comps) and kinds >= set(REQUIRED_KINDS):
        declared = sorted({n for c in comps for n in c.option_names})
        for key in model:
            if key not in declared:
                problems.append(Problem(
                    where(("model", key)), f"model.{key}",
                    f'no selected component has an option "{key}"'
                    + _listing(key, declared, "options of the selected components")))

    for c in comps:  # shared values, then the options themselves
        if c.cls is None or not isinstance(c.options, dict):
            continue
        for key in c.option_names:
            if key in model and key not in c.options:
                c.options[key] = copy.deepcopy(model[key])
                where.copy_tree(("model", key), c.table + ("options", key), model[key])
        _get(data, c.table)["options"] = c.options
        _validate_options(c, where, problems)
    return comps


def _validate_options(c: _Component, where: _Locator, problems: list[Problem]) -> None:
    base = c.table + ("options",)
    names = c.option_names

    def unknown(path: KeyPath) -> str:
        if len(path) > 1:
            return f'unknown key "{path[-1]}"'
        if not names:
            return f'unknown option "{path[0]}"; {c.plugin} takes no options'
        return f'unknown option "{path[0]}"' + _listing(path[0], names, f"options of {c.plugin}")

    def missing(path: KeyPath) -> str:
        fld = c.cls.Options.model_fields.get(str(path[0])) if len(path) == 1 else None
        return f"missing; required option: {fld.description}" if fld and fld.description \
            else "missing; required option"

    try:
        c.options = c.cls.Options.model_validate(c.options)
    except ValidationError as exc:
        problems.extend(_pydantic_problems(exc, c.options, base, where, unknown, missing))
    except Exception as exc:  # a plugin's validator may raise anything; still no traceback
        problems.append(Problem(where(base), _dotted(base),
                                f"options of {c.plugin} could not be checked: "
                                f"{type(exc).__name__}: {exc}"))


# --------------------------------------------------------------------------------------------
# The public API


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

    def to_toml(self) -> str:
        """The resolved problem file: no extends, overrides applied, execution spelled out."""
        head = ["# Resolved problem file written by pyoppt; loading it gives the same problem.",
                "# From: " + " <- ".join(str(p) for p in self.sources)]
        head += [f"# --set {s}" for s in self.overrides]
        return "\n".join(head) + "\n\n" + tomli_w.dumps(self.data)


def load_problem(path: str | Path, overrides: Sequence[str] = (),
                 registry: Registry | None = None) -> LoadedProblem:
    """Load, merge and validate a problem file; raises ProblemFileError with every problem."""
    if registry is None:
        from pyoppt.contracts.registry import default_manager
        registry = default_manager().registry
    path = Path(path)
    problems: list[Problem] = []

    sets: list[tuple[str, KeyPath, Any]] = []
    for arg in overrides:
        try:
            sets.append((arg, *_parse_set(arg)))
        except ValueError as exc:
            problems.append(Problem(f"--set {arg}", "", str(exc)))

    try:
        main = _read(path, str(path))
        extends_where = None
        for arg, key, value in [s for s in sets if s[1] == ("extends",)]:
            main.data["extends"], extends_where = value, f"--set {arg}"
        layers = _chain(main, extends_where)
    except _Fatal as fatal:
        raise ProblemFileError(problems + fatal.problems) from None

    merged: dict = {}
    origins: dict[KeyPath, str] = {}
    for layer in reversed(layers):
        body = {k: v for k, v in layer.data.items() if k != "extends"}
        merged = _merge(merged, body)
        origins.update({k: layer.where(k) for k in _walk(body)})
    merged, set_origins = _apply_sets(merged, [s for s in sets if s[1] != ("extends",)], problems)
    origins.update(set_origins)
    data = copy.deepcopy(merged)
    live = set(_walk(data))  # drop origins of keys a later layer replaced
    where = _Locator({k: v for k, v in origins.items() if k in live}, str(path))

    layout: ProblemFile | None = None
    try:
        layout = ProblemFile.model_validate(data)
    except ValidationError as exc:
        problems.extend(_pydantic_problems(exc, data, (), where,
                                           lambda p: _unknown_key(data, p), _missing_key))
    comps = _check_components(data, registry, where, problems)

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
        if c.role in ROLES:
            classes[c.role][c.kind], options[c.role][c.kind] = c.cls, c.options
    return LoadedProblem(
        path=path, data=data, problem=layout.problem, solver_class=solver.cls,
        solver_options=solver.options, classes=classes, options=options, output=layout.output,
        world=data.get("world"), model=data.get("model", {}),
        sources=[layer.path for layer in layers], overrides=list(overrides))
