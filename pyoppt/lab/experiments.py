"""Experiment files: several parts, each a problem file with its own grid, seeds and overrides,
run as one resumable sweep (``pyoppt sweep --experiment FILE --out DIR``).

    [experiment]
    name = "wall_behaviour"
    description = "where the wall helps"

    [[part]]
    name = "map"                   # the part's folder: DIR/runs/map/<id>/
    file = "../movo_2arm.toml"     # paths are relative to the experiment file
    seeds = 1                      # seeds per grid point (default 1)
    seed = 1                       # the first seed (default 1)
    set = ["problem.runs=10"]      # --set overrides for every combination of the part
    [part.grid]                    # key = [values], as TOML values
    "planning.initial_belief.options.object_xy" = [[0.74, -0.26], [0.74, -0.18]]

Grid values become the override strings ``--set`` takes. The values of an ``extends`` key (in
the grid or in ``set``) are paths relative to the experiment file too; as with ``--set``, they
replace the part file's own ``extends``. Every mistake is reported at once, located at
``experiment.toml:line`` with the part and the key.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from pyoppt.contracts.errors import Problem, ProblemFileError, did_you_mean
from pyoppt.lab.backends import Backend, make_backend
from pyoppt.lab.sweep import Part, check_parts, run_parts
from pyoppt.problem.files import Fatal, read_file
from pyoppt.problem.merging import parse_set
from pyoppt.problem.messages import toml_text
from pyoppt.problem.toml_positions import key_lines

TOP_KEYS = ("experiment", "part")
EXPERIMENT_KEYS = ("name", "description")
PART_KEYS = ("name", "file", "seeds", "seed", "set", "grid")
_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")


def override_value(value: Any) -> str:
    """A TOML value as ``--set`` takes it: a string stays bare when ``--set`` reads it back
    as the same string, anything else is written as TOML."""
    if isinstance(value, str) and value and "\n" not in value:
        if parse_set(f"v={value}")[1] == value:
            return value
    return toml_text(value)


def _part_lines(text: str) -> list[dict[tuple, int]]:
    """For each ``[[part]]``, the line of each key path inside it (relative to the part)."""
    out: list[dict[tuple, int]] = []
    for path, n in sorted(key_lines(text).items(), key=lambda kv: kv[1]):
        if len(path) < 2 or path[0] != "part" or not isinstance(path[1], int):
            continue
        while len(out) <= path[1]:
            out.append({})
        out[path[1]].setdefault(path[2:], n)
    return out


def _flatten(table: dict, prefix: str = "") -> list[tuple[str, Any]]:
    """``{"a": {"b": [..]}}`` and ``{"a.b": [..]}`` both give ``[("a.b", [..])]``."""
    out: list[tuple[str, Any]] = []
    for key, value in table.items():
        dotted = f"{prefix}.{key}" if prefix else key
        out += _flatten(value, dotted) if isinstance(value, dict) else [(dotted, value)]
    return out


def _read_part(
    path: Path,
    i: int,
    raw: dict,
    lines: dict[tuple, int],
    seen: dict[str, int],
    problems: list[Problem],
) -> tuple[Part, dict] | None:
    """One ``[[part]]`` table: its Part and where each override it makes comes from, or None
    when it cannot be checked further. Adds what is wrong with it to ``problems``."""

    def where(key: tuple = ()) -> str:
        for n in range(len(key), -1, -1):
            if key[:n] in lines:
                return f"{path}:{lines[key[:n]]}"
        return str(path)

    pname = raw.get("name")
    label = f'part "{pname}"' if isinstance(pname, str) else f"part {i + 1}"
    found: list[Problem] = []

    def bad(key: tuple, what: str, message: str, fatal: bool = True) -> None:
        (found if fatal else problems).append(Problem(where(key), f"{label} {what}", message))

    for key in raw:  # reported, but the part can still be checked
        if key not in PART_KEYS:
            bad((key,), key, f'unknown key "{key}"' + did_you_mean(key, PART_KEYS), fatal=False)
    if not isinstance(pname, str) or not _NAME.fullmatch(pname):
        bad(
            ("name",),
            "name",
            "expected a name of letters, digits, _ . - (it names the part's "
            "folder)" + (f"; given {toml_text(pname)}" if pname is not None else ""),
        )
    elif pname in seen:
        bad(("name",), "name", f"another part (number {seen[pname] + 1}) has this name")
    else:
        seen[pname] = i
    file = raw.get("file")
    resolved = None
    if not isinstance(file, str):
        bad(
            ("file",),
            "file",
            "expected the part's problem file, relative to the experiment "
            "file" + (f"; given {toml_text(file)}" if file is not None else ""),
        )
    else:
        resolved = Path(os.path.normpath(path.resolve().parent / file))
        if not resolved.is_file():
            bad(("file",), "file", f"no such file: {resolved}")
    seeds, first = raw.get("seeds", 1), raw.get("seed", 1)
    for key, value, low in (("seeds", seeds, 1), ("seed", first, 0)):
        if not isinstance(value, int) or isinstance(value, bool) or value < low:
            bad((key,), key, f"expected a whole number >= {low}; given {toml_text(value)}")

    def rebase(value: Any) -> Any:
        """An extends path relative to the experiment file, made relative to the part's file,
        as --set extends= takes it."""
        if not isinstance(value, str) or resolved is None:
            return value
        target = os.path.normpath(path.resolve().parent / value)
        try:
            return Path(os.path.relpath(target, resolved.parent)).as_posix()
        except ValueError:  # another drive
            return target

    origin: dict[str, tuple[str, str, str]] = {}
    sets: list[str] = []
    raw_sets = raw.get("set", [])
    if not isinstance(raw_sets, list):
        bad(("set",), "set", 'expected an array of overrides, e.g. ["problem.runs=10"]')
        raw_sets = []
    for j, entry in enumerate(raw_sets):
        if not isinstance(entry, str):
            bad(("set", j), f"set[{j}]", f'expected "key.path=value"; given {toml_text(entry)}')
            continue
        key, eq, _ = entry.partition("=")
        if eq and key.strip() == "extends":
            entry = f"extends={override_value(rebase(parse_set(entry)[1]))}"
        sets.append(entry)
        origin[entry] = (where(("set", j)), f"{label} set[{j}]", key.strip())

    grid: list[tuple[str, list[str]]] = []
    raw_grid = raw.get("grid", {})
    if not isinstance(raw_grid, dict):
        bad(("grid",), "grid", "expected a table: [part.grid] with key = [values]")
        raw_grid = {}
    for key, values in _flatten(raw_grid):
        what = f'grid "{key}"'
        at = ("grid", key) if ("grid", key) in lines else ("grid", *key.split("."))
        if not isinstance(values, list) or not values:
            bad(
                at,
                what,
                f"expected an array of one or more values, e.g. [1, 2]; given {toml_text(values)}",
            )
            continue
        if key in (k for k, _ in grid):
            bad(at, what, "this key is given twice (quoted and as dotted keys)")
            continue
        if key == "extends":
            values = [rebase(v) for v in values]
        strings = [override_value(v) for v in values]
        grid.append((key, strings))
        for v in strings:
            origin[f"{key}={v}"] = (where(at), f"{label} {what}", key)
    problems += found
    if found:
        return None
    return Part(str(pname), str(resolved), grid, seeds, first, sets), origin


@dataclass
class Experiment:
    path: Path
    name: str
    description: str
    parts: list[Part]
    # part name -> override it produced -> (where in the experiment file, what it is, its key)
    origins: dict[str, dict[str, tuple[str, str, str]]]

    def relocate(self, part: Part, p: Problem) -> Problem:
        """A problem found loading a part's problem file, said in the experiment's terms."""
        if p.where.startswith("--set "):
            hit = self.origins.get(part.name, {}).get(p.where[len("--set ") :])
            if hit:
                where, label, key = hit
                at = f", at {p.key}" if p.key and p.key != key else ""
                return Problem(where, label + at, p.message)
        return Problem(p.where, p.key, f'{p.message} (part "{part.name}" of {self.path})')

    def spec(self) -> dict:
        return {"parts": [asdict(p) for p in self.parts]}

    def about(self) -> dict:
        return {
            "file": str(self.path.resolve()),
            "name": self.name,
            "description": self.description,
        }


def load_experiment(path: str | Path, sets: Sequence[str] = (), check: bool = True) -> Experiment:
    """Read and validate an experiment file; ``sets`` are added to every part's overrides.
    With ``check``, every grid point's problem file is loaded too. Raises one
    ProblemFileError with every problem found."""
    path = Path(path)
    try:
        layer = read_file(path, str(path))
    except Fatal as fatal:
        raise ProblemFileError(fatal.problems) from None
    data, top_lines = layer.data, layer.lines
    part_lines = _part_lines(path.read_text(encoding="utf-8"))
    problems: list[Problem] = []

    def at_top(key: tuple) -> str:
        return f"{path}:{top_lines[key]}" if key in top_lines else str(path)

    for key in data:
        if key not in TOP_KEYS:
            problems.append(
                Problem(
                    at_top((key,)),
                    key,
                    f'unknown key "{key}"'
                    + did_you_mean(key, TOP_KEYS)
                    + "; an experiment file has "
                    "[experiment] and [[part]] tables",
                )
            )
    head = data.get("experiment", {})
    if not isinstance(head, dict):
        problems.append(Problem(at_top(("experiment",)), "experiment", "expected a table"))
        head = {}
    for key in head:
        if key not in EXPERIMENT_KEYS:
            problems.append(
                Problem(
                    at_top(("experiment", key)),
                    f"experiment.{key}",
                    f'unknown key "{key}"' + did_you_mean(key, EXPERIMENT_KEYS),
                )
            )
    name = head.get("name", path.stem)
    description = head.get("description", "")
    for key, value in (("name", name), ("description", description)):
        if not isinstance(value, str):
            problems.append(
                Problem(
                    at_top(("experiment", key)),
                    f"experiment.{key}",
                    f"expected a string; given {toml_text(value)}",
                )
            )

    raw_parts = data.get("part")
    if (
        not isinstance(raw_parts, list)
        or not raw_parts
        or not all(isinstance(p, dict) for p in raw_parts)
    ):
        problems.append(
            Problem(
                at_top(("part",)),
                "part",
                "expected one or more [[part]] tables, each with a name, a file and a [part.grid]",
            )
        )
        raw_parts = []
    if len(part_lines) != len(raw_parts):
        part_lines = [{} for _ in raw_parts]  # an unusual layout: report without lines

    parts: list[Part] = []
    origins: dict[str, dict[str, tuple[str, str, str]]] = {}
    seen: dict[str, int] = {}
    for i, raw in enumerate(raw_parts):
        read = _read_part(path, i, raw, part_lines[i], seen, problems)
        if read is not None:
            part, origin = read
            part.sets += list(sets)
            parts.append(part)
            origins[part.name] = origin

    experiment = Experiment(
        path,
        name if isinstance(name, str) else path.stem,
        description if isinstance(description, str) else "",
        parts,
        origins,
    )
    if check and parts:
        try:
            check_parts(parts, experiment.relocate)
        except ProblemFileError as err:
            problems += [p for p in err.problems if p not in problems]
    if problems:
        raise ProblemFileError(problems)
    return experiment


def run_experiment(
    path: str | Path,
    out: str | Path,
    workers: int | None = None,
    backend: str | Backend = "local",
    address: str | None = None,
    sets: Sequence[str] = (),
    on_progress: Callable[[dict], None] | None = None,
) -> dict:
    """Run (or resume) every part of an experiment file as one sweep into ``out``."""
    if isinstance(backend, str):
        backend = make_backend(backend, workers, address)
    experiment = load_experiment(path, sets)
    return run_parts(
        experiment.parts,
        out,
        backend,
        experiment.spec(),
        experiment.about(),
        on_progress=on_progress,
    )
