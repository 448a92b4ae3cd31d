"""The words of problem-file messages: key paths as written, values as TOML, close matches,
where a key came from, and pydantic's errors turned into located problems.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from typing import Any, get_args

from pydantic import BaseModel, ValidationError

from pyoppt.contracts.components import MODEL_KINDS
from pyoppt.contracts.errors import Problem, did_you_mean
from pyoppt.problem.keys import KeyPath, dotted, walk
from pyoppt.problem.schema import REQUIRED_KINDS, ProblemFile


def toml_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # the same escapes as a TOML basic string
    if isinstance(value, list):
        return "[" + ", ".join(toml_text(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {toml_text(v)}" for k, v in value.items()) + " }"
    return value.isoformat() if hasattr(value, "isoformat") else repr(value)


def show(value: Any) -> str:
    """A value as the user wrote it in TOML, shortened."""
    text = toml_text(value)
    return text if len(text) <= 60 else text[:57] + "..."


def close(word: Any, choices: Sequence[str]) -> str:
    """did_you_mean, or else the one choice ``word`` abbreviates ("half_eff")."""
    hint = did_you_mean(word, choices)
    starts = [c for c in choices if len(str(word)) >= 3 and c.startswith(str(word))]
    return hint or (f'; did you mean "{starts[0]}"?' if len(starts) == 1 else "")


def listing(word: Any, choices: Sequence[str], label: str) -> str:
    """The did-you-mean hint followed by the list of valid choices."""
    hint = close(word, choices)
    return f"{hint}{' ' if hint else '; '}{label}: {', '.join(choices) or '(none)'}"


class Locator:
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
        for key in [(), *walk(data)]:
            if src + key in self.origins:
                self.origins.setdefault(dst + key, self.origins[src + key])


def pydantic_problems(
    exc: ValidationError,
    data: Any,
    base: KeyPath,
    where: Locator,
    unknown: Callable[[KeyPath], str],
    missing: Callable[[KeyPath], str],
) -> list[Problem]:
    """One Problem per offending key of ``data`` (found at ``base`` in the problem)."""
    by_path: dict[KeyPath, list[str]] = {}
    for err in exc.errors():
        loc: KeyPath = tuple(err["loc"])
        path: KeyPath
        if err["type"] == "missing":
            path, msg = loc, missing(loc)
        else:
            # The loc may hold union member names ("int", "str"): keep only real keys.
            path = ()
            cur: Any = data
            for part in loc:
                if (
                    isinstance(cur, dict)
                    and part in cur
                    or (isinstance(cur, list) and isinstance(part, int) and part < len(cur))
                ):
                    cur = cur[part]  # type: ignore[index]  # an int where cur is a list
                    path += (part,)
                else:
                    break
            if err["type"] == "extra_forbidden":
                msg = unknown(path)
            elif err["type"] in ("model_type", "dict_type", "model_attributes_type"):
                msg = f"expected a table; given {show(err['input'])}"
            else:
                msg = f"{err['msg'].removeprefix('Value error, ')}; given {show(err['input'])}"
        by_path.setdefault(path, [])
        if msg not in by_path[path]:
            by_path[path].append(msg)
    return [
        Problem(where(base + p), dotted(base + p), " or ".join(msgs)) for p, msgs in by_path.items()
    ]


def section_model(path: KeyPath) -> type[BaseModel] | None:
    """The layout model of the table at ``path``, if it is one of ours."""
    cls: Any = ProblemFile
    for part in path:
        fld = (
            cls.model_fields.get(str(part))
            if isinstance(cls, type) and issubclass(cls, BaseModel)
            else None
        )
        if fld is None:
            return None
        candidates = [fld.annotation, *get_args(fld.annotation)]
        cls = next(
            (c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)), None
        )
    return cls


def kinds_message(role: str, kind: str) -> str:
    kinds = REQUIRED_KINDS if role == "execution" else MODEL_KINDS
    if role == "execution" and kind == "heuristic":
        return "the execution model has no heuristic (only the planner uses one)"
    return f'unknown component kind "{kind}"' + listing(kind, kinds, "kinds")


def unknown_key(data: dict, path: KeyPath) -> str:
    parent = path[:-1]
    if parent in (("planning",), ("execution",)):
        return kinds_message(parent[0], str(path[-1]))
    model = section_model(parent)
    keys = list(model.model_fields) if model else []
    found: Any = data
    for part in path:
        found = found.get(part) if isinstance(found, dict) else None
    what = "table" if isinstance(found, dict) else "key"
    hint = close(path[-1], keys)  # the whole list only when nothing is close
    return f'unknown {what} "{path[-1]}"' + (hint or listing(path[-1], keys, "known keys"))


_NEEDS = "every problem needs a transition, observation, reward, terminal and initial_belief"


def missing_key(path: KeyPath) -> str:
    if path == ("planning",) or (len(path) == 2 and path[0] == "planning"):
        return f"missing; {_NEEDS} under [planning]"
    model = section_model(path[:-1])
    fld = model.model_fields.get(str(path[-1])) if model else None
    return f"missing; required: {fld.description}" if fld and fld.description else "missing"


def set_label(arg: str) -> str:
    """Where a ``--set`` came from, as messages name it, shortened."""
    return "--set " + (arg if len(arg) <= 80 else arg[:77] + "...")
