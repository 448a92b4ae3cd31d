"""Reading problem files: one file with the line of every key, and its ``extends`` chain.

Every failure is a :class:`Fatal` holding the located problems, after which nothing more of the
file can be checked.
"""

from __future__ import annotations

import os
import re
import stat
import tomllib
from dataclasses import dataclass
from pathlib import Path

from pyoppt.contracts.errors import Problem
from pyoppt.problem.keys import KeyPath
from pyoppt.problem.messages import show
from pyoppt.problem.toml_positions import key_lines


class Fatal(Exception):
    """Problems after which nothing more can be checked (unreadable file, broken chain)."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = problems


@dataclass
class Layer:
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

#: A problem file is a few kilobytes; anything this large is not one (``/dev/zero``, a log).
MAX_BYTES = 1 << 20
#: Tables and arrays nested deeper than this are refused before anything walks them.
MAX_DEPTH = 64


def _depth(data: object) -> int:
    """How deeply tables and arrays nest in ``data``, without recursion."""
    deepest, stack = 0, [(data, 0)]
    while stack:
        value, level = stack.pop()
        if isinstance(value, dict):
            children = list(value.values())
        elif isinstance(value, list):
            children = value
        else:
            continue
        deepest = max(deepest, level + 1)
        if deepest > MAX_DEPTH:
            return deepest
        stack.extend((child, level + 1) for child in children)
    return deepest


def read_file(path: Path, where: str) -> Layer:
    """Read and parse one file; ``where`` is who asked for it (for a missing file). Only a
    regular file of at most :data:`MAX_BYTES` is read: a FIFO would hang, a device never end."""
    try:
        info = path.stat()
    except FileNotFoundError:
        raise Fatal([Problem(where, "", f"no such file: {path}")]) from None
    except (OSError, ValueError) as exc:
        raise Fatal([Problem(where, "", f"cannot read {path}: {_reason(exc)}")]) from None
    if not stat.S_ISREG(info.st_mode):
        raise Fatal([Problem(where, "", f"{path} is not a regular file")])
    if info.st_size > MAX_BYTES:
        raise Fatal(
            [
                Problem(
                    where,
                    "",
                    f"{path} is {info.st_size:,} bytes; a problem file is at most {MAX_BYTES:,}",
                )
            ]
        )
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark is no mistake
    except FileNotFoundError:
        raise Fatal([Problem(where, "", f"no such file: {path}")]) from None
    except UnicodeDecodeError as exc:
        raise Fatal([Problem(str(path), "", f"not UTF-8 text: {exc}")]) from None
    except OSError as exc:
        raise Fatal([Problem(where, "", f"cannot read {path}: {_reason(exc)}")]) from None
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise Fatal(
            [
                Problem(
                    str(path),
                    "",
                    f"tables or arrays nested too deeply (at most {MAX_DEPTH} levels)",
                )
            ]
        ) from None
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = _LOCATION.search(msg)
        at = f"{path}:{m.group(1)}" if m else str(path)
        column = f" at column {m.group(2)}" if m else ""
        msg = _LOCATION.sub("", msg)
        raise Fatal([Problem(at, "", f"TOML syntax error{column}: {msg}")]) from None
    if _depth(data) > MAX_DEPTH:
        raise Fatal(
            [Problem(str(path), "", f"tables or arrays nested more than {MAX_DEPTH} levels deep")]
        )
    return Layer(path, data, key_lines(text))


def _reason(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or str(exc)


def chain(main: Layer, extends_where: str | None) -> list[Layer]:
    """The main file and its bases, main first. ``extends_where``: set when --set gave it."""
    layers, seen = [main], [main.path.resolve()]
    layer = main
    while "extends" in layer.data:
        ext = layer.data["extends"]
        where = extends_where if layer is main and extends_where else layer.where(("extends",))
        if not isinstance(ext, str) or not ext or "\0" in ext:
            raise Fatal([Problem(where, "extends", f"expected a file name; given {show(ext)}")])
        target = Path(os.path.normpath(layer.path.parent / ext))
        if target.resolve() in seen:
            cycle = " -> ".join(str(x.path) for x in layers[seen.index(target.resolve()) :])
            raise Fatal([Problem(where, "extends", f"extends cycle: {cycle} -> {target}")])
        layer = read_file(target, where)
        layers.append(layer)
        seen.append(target.resolve())
    return layers
