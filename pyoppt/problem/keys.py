"""Key paths: how a place in a problem is named, written and walked.

A key path is a tuple of table keys and array indices, ``("planning", "reward", "options")``;
it is written as TOML would, ``planning.reward.options``, ``a."b c"[0]``.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Iterator
from typing import Any

KeyPath = tuple[str | int, ...]

#: A key TOML accepts without quotes.
BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def dotted(path: KeyPath) -> str:
    """``("a", "b c", 0)`` -> ``a."b c"[0]``."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            name = part if BARE_KEY.fullmatch(part) else json.dumps(part)
            out += f".{name}" if out else name
    return out


def get_path(data: Any, path: KeyPath) -> Any:
    for part in path:
        if not isinstance(data, dict) or part not in data:
            return None
        data = data[part]
    return data


def walk(data: Any, prefix: KeyPath = ()) -> Iterator[KeyPath]:
    """Every key path inside ``data`` (table keys and array indices)."""
    items: Iterable[tuple[Any, Any]]
    if isinstance(data, dict):
        items = data.items()
    else:
        items = enumerate(data) if isinstance(data, list) else ()
    for key, value in items:
        yield prefix + (key,)
        yield from walk(value, prefix + (key,))
