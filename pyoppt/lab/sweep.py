"""Sweeps: every combination of grid values and seeds, each a full run with its own records.

    pyoppt sweep FILE --grid KEY=V1,V2 [--grid ...] --seeds N --out DIR [--workers K]
    pyoppt sweep --experiment EXPERIMENT.toml --out DIR            (parts: pyoppt.lab.experiments)

A combination is one ``pyoppt run`` of FILE with its grid values applied as ``--set`` overrides
and its own seed; its records go to ``DIR/runs/<id>/`` (``DIR/runs/<part>/<id>/`` for a part of
an experiment) and its state to ``status.json`` there. A sweep can be stopped at any point, or
lose a worker, and the same command resumes it: finished combinations are skipped, unfinished
ones are run again from the start, so the final ``results.csv`` (one row per episode, with the
grid values) equals that of an uninterrupted sweep. A combination that fails is recorded with
its error and the rest go on. ``sweep.json`` describes the sweep and lists every combination's
folder (docs/sweeps.md).

Where the combinations run is a backend's business (:mod:`pyoppt.lab.backends`: a local
process pool, or Ray); everything else here is shared by the backends.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import math
import os
import re
import time
import tomllib
import traceback
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from pyoppt.contracts.errors import PluginError, Problem, ProblemFileError
from pyoppt.lab.backends import Backend, WorkerLost, make_backend
from pyoppt.running.recording import read_jsonl, write_json_atomic


@dataclass(frozen=True)
class Combination:
    """One run of the sweep: grid values (as written on the command line) and a seed."""

    index: int
    values: tuple[tuple[str, str], ...]
    seed: int
    part: str = ""  # the experiment's part; "" for a sweep of one file

    @property
    def id(self) -> str:
        return f"{self.index:04d}"

    @property
    def folder(self) -> str:
        """Its records' folder, relative to the sweep's folder."""
        return f"runs/{self.part}/{self.id}" if self.part else f"runs/{self.id}"

    def overrides(self) -> list[str]:
        return [f"{k}={v}" for k, v in self.values]


def split_values(text: str) -> list[str]:
    """Split ``V1,V2,...`` on the commas outside brackets and quotes: ``[0.9,0.06],[1,2]``."""
    parts, depth, quote, start = [], 0, None, 0
    for i, ch in enumerate(text):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
    parts.append(text[start:])
    return [p.strip() for p in parts if p.strip()]


def parse_grid(specs: Sequence[str]) -> list[tuple[str, list[str]]]:
    grid = []
    problems = []
    for spec in specs:
        key, eq, values = spec.partition("=")
        vals = split_values(values) if eq else []
        if not eq or not key.strip() or not vals:
            problems.append(
                Problem(f"--grid {spec}", "", "expected KEY=V1,V2,... with at least one value")
            )
            continue
        grid.append((key.strip(), vals))
    if problems:
        raise ProblemFileError(problems)
    return grid


def combinations(
    grid: list[tuple[str, list[str]]], seeds: int, base_seed: int, part: str = ""
) -> list[Combination]:
    keys = [k for k, _ in grid]
    out = []
    for i, (vals, s) in enumerate(
        itertools.product(itertools.product(*[v for _, v in grid]), range(seeds))
    ):
        out.append(Combination(i, tuple(zip(keys, vals)), base_seed + s, part))
    return out


# Running one combination (in a worker process) ---------------------------------------------
def run_combination(file: str, sets: list[str], combo: Combination, folder: str) -> dict:
    """Run one combination into ``folder``; returns its final status (never raises)."""
    from pyoppt.contracts.registry import default_manager
    from pyoppt.problem.config import load_problem
    from pyoppt.running.runner import RunError, run

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    status_file = out / "status.json"
    status = {
        "id": combo.id,
        "values": dict(combo.values),
        "seed": combo.seed,
        "state": "running",
        "pid": os.getpid(),
        "started": time.time(),
    }
    if combo.part:
        status["part"] = combo.part
    write_json_atomic(status_file, status)
    try:
        manager = default_manager()
        loaded = load_problem(file, list(sets) + combo.overrides(), registry=manager.registry)
        summary = run(
            loaded, seed=combo.seed, out=out, hook=manager.hook, versions=manager.registry.versions
        )
        status.update(state="done", summary=summary)
    except (ProblemFileError, RunError, PluginError) as err:
        status.update(state="failed", error=str(err))
    except Exception as err:  # a failure must not stop the sweep; keep its story
        status.update(
            state="failed",
            error=f"{type(err).__name__}: {err}",
            traceback=traceback.format_exc(limit=8),
        )
    status["finished"] = time.time()
    write_json_atomic(status_file, status)
    return status


# The sweep ------------------------------------------------------------------------------------
@dataclass
class SweepSpec:
    """What a sweep of one file is; ``sweep.json`` keeps it, and a resume must match it."""

    file: str
    grid: list
    seeds: int
    base_seed: int
    sets: list


@dataclass
class Part:
    """One problem file with its grid, seeds and overrides. A sweep of one file is a single
    part without a name; an experiment (:mod:`pyoppt.lab.experiments`) has several."""

    name: str
    file: str  # absolute
    grid: list  # [(key, [override values]), ...]
    seeds: int
    base_seed: int
    sets: list = field(default_factory=list)

    def combinations(self) -> list[Combination]:
        return combinations(self.grid, self.seeds, self.base_seed, self.name)


def _status(folder: Path) -> dict | None:
    try:
        return json.loads((folder / "status.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


Relocate = Callable[[Part, Problem], Problem]


def check_parts(parts: Sequence[Part], relocate: Relocate | None = None) -> None:
    """Load every grid point's problem file before anything runs, so that a typo fails in
    seconds; raises one ProblemFileError with every problem (``relocate`` may say where)."""
    from pyoppt.problem.config import load_problem
    from pyoppt.problem.messages import set_label

    problems: list[Problem] = []
    for part in parts:
        for vals in dict.fromkeys(c.values for c in part.combinations()):
            grid = [f"{k}={v}" for k, v in vals]
            # a grid value is passed on as an override; its mistakes are the --grid's
            from_grid = {set_label(g): f"--grid {g}" for g in grid}
            try:
                load_problem(part.file, list(part.sets) + grid)
            except ProblemFileError as err:
                for p in err.problems:
                    if relocate:  # an experiment file says where, by its own lines
                        p = relocate(part, p)
                    elif p.where in from_grid:
                        p = dataclasses.replace(p, where=from_grid[p.where])
                    if p not in problems:
                        problems.append(p)
    if problems:
        raise ProblemFileError(problems)


def sweep(
    file: str | Path,
    grid_specs: Sequence[str],
    seeds: int,
    out: str | Path,
    workers: int | None = None,
    base_seed: int = 1,
    sets: Sequence[str] = (),
    on_progress: Callable[[dict], None] | None = None,
    backend: str | Backend = "local",
    address: str | None = None,
) -> dict:
    """Run (or resume) a sweep of one file; returns counts. Raises SweepInterrupted if a
    worker died, BackendUnavailable if the backend cannot run here."""
    if isinstance(backend, str):
        backend = make_backend(backend, workers, address)
    grid = parse_grid(grid_specs)
    file = str(Path(file).resolve())
    part = Part("", file, grid, seeds, base_seed, list(sets))
    check_parts([part])
    spec = asdict(SweepSpec(file, grid, seeds, base_seed, list(sets)))
    return run_parts([part], out, backend, spec, on_progress=on_progress)


def run_parts(
    parts: Sequence[Part],
    out: str | Path,
    backend: Backend,
    spec: dict,
    about: dict | None = None,
    on_progress: Callable[[dict], None] | None = None,
) -> dict:
    """Run (or resume) the combinations of checked ``parts`` into ``out`` on ``backend``.
    ``spec`` is what a resume must match; ``about`` goes into sweep.json as it is."""
    out = Path(out)
    combos = [c for part in parts for c in part.combinations()]
    out.mkdir(parents=True, exist_ok=True)
    spec_file = out / "sweep.json"
    raw = json.loads(json.dumps(spec))
    here = Path.cwd().resolve()
    spec = portable(raw, here)
    if spec_file.exists():
        old = json.loads(spec_file.read_text())
        old_spec = old.get("spec", old)  # a bare spec: a sweep.json of an earlier version
        started = old.get("started_in") if isinstance(old, dict) else None
        olds = [old_spec, portable(old_spec, here)]  # an earlier version's absolute paths
        news = [spec] + ([portable(raw, Path(started))] if started else [])  # the same files
        if not any(_continues(o, n) for o in olds for n in news):
            raise ProblemFileError(
                [
                    Problem(
                        str(spec_file),
                        "",
                        "this folder holds a different "
                        "sweep (its files, grid, seeds or overrides differ; "
                        "paths are relative to the folder the sweep was "
                        f"started in, {started or 'not recorded'}; here "
                        f"{here}); use another --out or remove it",
                    )
                ]
            )
    changed = changed_problems(parts, out)  # before sweep.json is rewritten: refuse first
    if changed:
        raise ProblemFileError(changed)
    about_sweep = describe(parts, spec, about)
    write_json_atomic(
        spec_file, {**portable(about_sweep, here), "spec": spec, "started_in": str(here)}
    )

    by_name = {part.name: part for part in parts}

    counts = {"total": len(combos), "done": 0, "failed": 0, "running": 0, "skipped": 0}
    jobs = []
    for c in combos:
        st = _status(out / c.folder)
        if st is not None and st.get("state") == "done":
            counts["done"] += 1
            counts["skipped"] += 1
        else:
            part = by_name[c.part]
            jobs.append((part.file, list(part.sets), c, str(out / c.folder)))
    report = on_progress or (lambda counts: None)
    report(dict(counts))

    def on_running(n: int) -> None:
        counts["running"] = n
        report(dict(counts))

    keys = list(dict.fromkeys(k for part in parts for k, _ in part.grid))

    def on_finished(st: dict) -> None:
        counts["done" if st["state"] == "done" else "failed"] += 1
        # the pool starts a queued combination in its place: fewer run only at the end
        counts["running"] = min(
            counts["running"], counts["total"] - counts["done"] - counts["failed"]
        )
        # results.csv grows as the sweep goes, so `pyoppt plot` can draw a sweep in progress;
        # combinations not run yet are rows with status "missing"
        write_results(out, combos, keys, part_column=any(part.name for part in parts))
        report(dict(counts))

    try:
        backend.run(run_combination, jobs, on_running, on_finished)
    except WorkerLost as err:
        counts["running"] = 0
        report(dict(counts))
        raise SweepInterrupted(counts, out, str(err)) from None
    counts["running"] = 0
    report(dict(counts))
    write_results(out, combos, keys, part_column=any(part.name for part in parts))
    return counts


def _first_difference(old: Any, new: Any, key: str = "") -> str | None:
    """The dotted key where two problem tables first differ, with both values, or None."""
    if isinstance(old, dict) and isinstance(new, dict):
        for k in list(old) + [k for k in new if k not in old]:
            if k not in old or k not in new:
                return f"{key}{k}: " + (
                    "not in the finished run" if k not in old else "not in the file now"
                )
            found = _first_difference(old[k], new[k], f"{key}{k}.")
            if found:
                return found
        return None
    nan = isinstance(old, float) and isinstance(new, float) and math.isnan(old) and math.isnan(new)
    if old != new and not nan:
        return (
            f"{key.rstrip('.')}: {json.dumps(old, default=str)} in the finished run, "
            f"{json.dumps(new, default=str)} now"
        )
    return None


def changed_problems(parts: Sequence[Part], out: Path) -> list[Problem]:
    """Finished combinations whose resolved problem (their ``problem.toml``) differs from what
    their part's file gives now: a problem file edited between two calls of one sweep. Resuming
    would mix two problems in one table, so the sweep refuses, naming the first key that
    differs."""
    from pyoppt.problem.config import load_problem

    problems: list[Problem] = []
    now: dict[tuple, dict] = {}
    for part in parts:
        for c in part.combinations():
            folder = out / c.folder
            st = _status(folder)
            if st is None or st.get("state") != "done" or not (folder / "problem.toml").is_file():
                continue
            key = (part.name, c.values)
            if key not in now:
                loaded = load_problem(part.file, list(part.sets) + c.overrides())
                now[key] = tomllib.loads(tomli_w.dumps(loaded.data))
            try:
                old = tomllib.loads((folder / "problem.toml").read_text(encoding="utf-8"))
            except (OSError, tomllib.TOMLDecodeError):
                continue  # unreadable: not ours to judge; the combination stays finished
            diff = _first_difference(old, now[key])
            if diff:
                problems.append(
                    Problem(
                        str(folder / "problem.toml"),
                        "",
                        f"this finished combination was run with another problem than "
                        f"{part.file} gives now ({diff}); resuming would mix the two in one "
                        f"results table. Restore the file (or, if you did not change it, the "
                        f"pyoppt or plugin version that filled in its defaults), or use another "
                        f"--out",
                    )
                )
                if len(problems) == 3:
                    return problems
    return problems


def portable(obj, root: Path | None = None):
    """``obj`` with the paths under ``root`` (the working folder) made relative to it, so that
    a sweep started in one checkout resumes in another checkout of the same tree."""
    if isinstance(obj, str):
        # a path at the start of the string, or as a value: "extends=/path", '["/path"]'
        prefix = re.escape(str((root or Path.cwd()).resolve()) + os.sep)
        return re.sub(r'(^|=|["\'\[,]\s*)' + prefix, r"\1", obj)
    if isinstance(obj, dict):
        return {k: portable(v, root) for k, v in obj.items()}
    if isinstance(obj, list):
        return [portable(v, root) for v in obj]
    return obj


def _continues(old: Any, new: Any) -> bool:
    """Whether spec ``new`` resumes the sweep of spec ``old``: the same spec, or an experiment
    with every part of the old one unchanged and new parts added (a study that grows)."""
    if old == new:
        return True
    if not (
        isinstance(old, dict)
        and isinstance(new, dict)
        and set(old) == set(new) == {"parts"}
        and isinstance(old["parts"], list)
        and isinstance(new["parts"], list)
    ):
        return False
    by_name = {p.get("name"): p for p in new["parts"] if isinstance(p, dict)}
    return all(isinstance(p, dict) and by_name.get(p.get("name")) == p for p in old["parts"])


def describe(parts: Sequence[Part], spec: dict, about: dict | None = None) -> dict:
    """``sweep.json``: the spec a resume must match, the parts, and every combination with its
    folder, resolved problem file and status, as paths relative to the sweep's folder."""
    return {
        "format": 1,
        "spec": spec,
        "experiment": about,
        "results": "results.csv",
        "parts": [
            {
                "name": p.name,
                "file": p.file,
                "grid": {k: v for k, v in p.grid},
                "seeds": p.seeds,
                "first_seed": p.base_seed,
                "set": list(p.sets),
                "folder": f"runs/{p.name}" if p.name else "runs",
            }
            for p in parts
        ],
        "combinations": [
            {
                "part": c.part,
                "id": c.id,
                "seed": c.seed,
                "values": dict(c.values),
                "folder": c.folder,
                "problem": f"{c.folder}/problem.toml",
                "status": f"{c.folder}/status.json",
            }
            for p in parts
            for c in p.combinations()
        ],
    }


class SweepInterrupted(Exception):
    def __init__(self, counts: dict, out: Path, reason: str = "a worker process died") -> None:
        self.counts = counts
        super().__init__(
            f"{reason}; {counts['done']} of {counts['total']} "
            f"combinations finished. Run the same command again to resume: "
            f"finished ones are kept, the others rerun (records in {out})"
        )


def cell_text(value: Any) -> str:
    """How ``results.csv`` writes an episode field: lists and tables as JSON, None empty, other
    values with ``str`` (``tools/restore_sweep.py`` inverts it)."""
    if value is None:
        return ""
    return json.dumps(value) if isinstance(value, (list, dict)) else str(value)


def grid_keys(about: dict) -> list[str]:
    """The grid columns of ``results.csv``, in the order the sweep writes them, from the
    contents of its ``sweep.json``."""
    parts = about["spec"].get("parts") or [about["spec"]]
    return list(dict.fromkeys(k for part in parts for k, _ in part["grid"]))


def rewrite_results(out: Path) -> Path:
    """Rewrite ``out``'s ``results.csv`` from its ``sweep.json`` and combination folders, as the
    sweep itself writes it (for tools that restore or amend a sweep's episode records)."""
    about = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    combos = [
        Combination(int(c["id"]), tuple(c["values"].items()), c["seed"], c.get("part", ""))
        for c in about["combinations"]
    ]
    return write_results(
        out, combos, grid_keys(about), part_column=any(c.get("part") for c in about["combinations"])
    )


def write_results(
    out: Path, combos: Iterable[Combination], keys: list[str], part_column: bool = False
) -> Path:
    """``results.csv``: one row per episode of every finished combination, with its grid
    values (empty for a key its part has no grid over); failed combinations get one row with
    their error. ``part_column``: first column the combination's part (experiments)."""
    rows, fields = [], ["part"] * part_column + ["combination", "seed", "status"] + keys
    for c in combos:
        folder = out / c.folder
        st = _status(folder) or {"state": "missing"}
        base = {"combination": c.id, "seed": c.seed, "status": st.get("state"), **dict(c.values)}
        if part_column:
            base["part"] = c.part
        if st.get("state") == "done":
            for ep in read_jsonl(folder / "episodes.jsonl"):
                row = dict(base)
                for k, v in ep.items():
                    if k not in fields:
                        fields.append(k)
                    row[k] = cell_text(v)
                rows.append(row)
        else:
            base["error"] = st.get("error", "")
            if "error" not in fields:
                fields.append("error")
            rows.append(base)
    path = out / "results.csv"
    tmp = path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    os.replace(tmp, path)
    return path
