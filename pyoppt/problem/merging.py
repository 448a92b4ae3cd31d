"""Merging the layers of a problem: the ``extends`` chain, child over base, then ``--set``.

Tables merge key by key; anything else, arrays too, replaces. A component table that changes its
plugin starts from that plugin's own options only.
"""

from __future__ import annotations

import copy
import tomllib
from typing import Any

from pyoppt.contracts.errors import Problem
from pyoppt.problem.keys import KeyPath, dotted, get_path, walk
from pyoppt.problem.messages import set_label, show
from pyoppt.problem.schema import DEFAULT_SOLVER, ROLES


def is_component(path: KeyPath) -> bool:
    return path == ("solver",) or (len(path) == 2 and path[0] in ROLES)


def _plugin_of(root: dict, path: KeyPath) -> Any:
    """The plugin a component table of ``root`` ends up with, defaults included."""
    table = get_path(root, path)
    if isinstance(table, dict) and "plugin" in table:
        return table["plugin"]
    if path == ("solver",):
        return DEFAULT_SOLVER
    if path[0] == "execution":
        return _plugin_of(root, ("planning", path[1]))
    return None


def merge(base: dict, child: dict, path: KeyPath = (), root: dict | None = None) -> dict:
    """``child`` over ``base``: tables merge, anything else (arrays too) replaces."""
    root = base if root is None else root
    out = dict(base)
    # Options belong to their plugin: a child that swaps the plugin starts from its own
    # options only (none if it gives none), never from the other plugin's.
    if is_component(path) and "plugin" in child and child["plugin"] != _plugin_of(root, path):
        out.pop("options", None)
    for key, value in child.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value, path + (key,), root)
        else:
            out[key] = copy.deepcopy(value)
    return out


def parse_set(arg: str) -> tuple[KeyPath, Any]:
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
        ((name, tree),) = tree.items()
        path.append(name)
    try:
        parsed = tomllib.loads(f"v = {raw.strip()}")
        value = parsed["v"] if list(parsed) == ["v"] else raw.strip()
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # a bare word is a string: --set planning.heuristic.plugin=tag
    return tuple(path), value


def apply_sets(
    data: dict, sets: list[tuple[str, KeyPath, Any]], problems: list[Problem]
) -> tuple[dict, dict[KeyPath, str]]:
    """The --set layer merged over ``data``, and the origin of every key it set."""
    layer: dict = {}
    origins: dict[KeyPath, str] = {}
    for arg, path, value in sets:
        where = set_label(arg)
        blocked = None
        for n in range(1, len(path)):
            found = get_path(layer, path[:n])
            found = get_path(data, path[:n]) if found is None else found
            if found is not None and not isinstance(found, dict):
                blocked = (path[:n], found)
                break
        if blocked:
            problems.append(
                Problem(
                    where,
                    dotted(path),
                    f"{dotted(blocked[0])} is {show(blocked[1])}, not a table, so it has no keys",
                )
            )
            continue
        table = layer
        for n, part in enumerate(path[:-1], 1):
            table = table.setdefault(part, {})
            if get_path(data, path[:n]) is None:  # a table this --set creates
                origins.setdefault(path[:n], where)
        table[path[-1]] = value
        for key in [path, *walk(value, path)]:
            origins[key] = where
    return merge(data, layer), origins
