"""Rebuild a sweep folder from an archive of it (``tools/archive_sweep.py``), so that the same
``pyoppt sweep`` command resumes it and keeps what it had finished.

An archive keeps each distinct resolved problem file once (``problems/<hash>.toml``, named by
each combination's ``problem`` in ``sweep.json``), and some archives keep nothing else of a
combination but the table's rows (the repository's archives made before December 2026 lost
their ``runs/`` folders). For each combination whose rows in ``results.csv`` are all ``done``
this writes its folder back: its ``problem.toml`` from the archive, and the archive's own
``status.json``, ``episodes.jsonl``, ``summary.json``, ``versions.json`` (and kept
``steps.jsonl``) where it has them, else ``episodes.jsonl`` rebuilt from the table (one line
per row, its cells typed again), ``summary.json`` and a ``status.json`` that says ``done`` and
``restored_from``. ``sweep.json`` names each ``problem.toml`` in its folder again, as the sweep
writes it. Failed and missing combinations are left out, so the sweep runs them again. A
``problem.toml`` is never made up: one resolved now would pass the sweep's "the problem file
changed" check by construction, and ``pyoppt plot`` cannot tell a MOVO variant without one.

    python tools/restore_sweep.py studies/wall_behaviour/data/third_sweep runs/third --check
    pyoppt sweep --experiment studies/wall_behaviour/experiments/wall_behaviour.toml \
        --out runs/third

The rebuilt folders give back the table's ``done`` rows cell for cell; ``--check`` rewrites
``results.csv`` from them and compares. (Column order can differ when a failed combination came
first, and an episode that lacked a field gets it as null.)
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import sys
from collections import defaultdict
from pathlib import Path

from pyoppt.lab.sweep import cell_text, grid_keys, rewrite_results
from pyoppt.running.recording import summarise, write_json_atomic, write_jsonl_atomic

BASE = ("part", "combination", "seed", "status")


#: Episode fields that are text whatever they look like (``plots.TEXT_COLUMNS`` too).
TEXT_FIELDS = {"run"}


def typed(text: str, field: str = ""):
    """A ``results.csv`` cell as the value the episode record held. The sweep writes lists and
    tables as JSON and scalars with ``str``; a cell is typed only when writing the typed value
    back gives the same text, so a string that merely looks like a number ("007") stays text."""
    if field in TEXT_FIELDS:
        return text
    if text == "":
        return None
    candidates: list = []
    if text in ("True", "False"):
        candidates.append(text == "True")
    if text[0] in "[{":
        try:
            candidates.append(json.loads(text))
        except json.JSONDecodeError:
            pass
    for kind in (int, float):
        try:
            candidates.append(kind(text))
        except ValueError:
            pass
    for value in candidates:
        if cell_text(value) == text:
            return value
    return text


def restore(src: Path, dst: Path) -> tuple[int, int]:
    """Write ``dst`` from ``src``'s ``sweep.json`` and ``results.csv``; returns (combinations
    restored, combinations left to run)."""
    about = json.loads((src / "sweep.json").read_text(encoding="utf-8"))
    with open(src / about.get("results", "results.csv"), newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        header = list(reader.fieldnames or [])
        rows = list(reader)
    keys = grid_keys(about)
    episode_fields = [h for h in header if h not in BASE and h not in keys and h != "error"]
    by_combo: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for row in rows:
        by_combo[(row.get("part", ""), row["combination"])].append(row)

    dst.mkdir(parents=True, exist_ok=True)
    restored = left = 0
    for combo in about["combinations"]:
        got = by_combo.get((combo.get("part", ""), combo["id"]), [])
        archived = src / combo["folder"]
        problem = problem_file(src, combo)
        combo["problem"] = f"{combo['folder']}/problem.toml"  # as the sweep names it
        if not got or any(r["status"] != "done" for r in got):
            left += 1
            continue
        folder = dst / combo["folder"]
        folder.mkdir(parents=True, exist_ok=True)
        if problem is not None:
            shutil.copy2(problem, folder / "problem.toml")
        if (archived / "episodes.jsonl").is_file() and (
            (_status(archived) or {}).get("state") == "done"
        ):
            for name in (
                "status.json",
                "episodes.jsonl",
                "summary.json",
                "versions.json",
                "steps.jsonl",
            ):  # the run's own records, as the archive keeps them
                if (archived / name).is_file():
                    shutil.copy2(archived / name, folder / name)
            restored += 1
            continue
        episodes = [{k: typed(r[k], k) for k in episode_fields if k in r} for r in got]
        write_jsonl_atomic(folder / "episodes.jsonl", episodes)
        summary = summarise(episodes)
        summary.update(run_id=episodes[0].get("run"), seed=combo["seed"])  # as runner.run adds
        write_json_atomic(folder / "summary.json", summary)
        if (archived / "versions.json").is_file():
            shutil.copy2(archived / "versions.json", folder / "versions.json")
        status = {
            "id": combo["id"],
            "values": combo["values"],
            "seed": combo["seed"],
            "state": "done",
            "summary": summary,
            "restored_from": str(src / "results.csv"),
        }
        if combo.get("part"):
            status["part"] = combo["part"]
        write_json_atomic(folder / "status.json", status)
        restored += 1
    write_json_atomic(dst / "sweep.json", about)
    return restored, left


def problem_file(src: Path, combo: dict) -> Path | None:
    """The archived problem file of one combination: the file sweep.json names for it
    (``problems/<hash>.toml``), else ``problem.toml`` in its folder; None when there is none."""
    for rel in (combo.get("problem"), f"{combo['folder']}/problem.toml"):
        if isinstance(rel, str) and (src / rel).is_file():
            return src / rel
    return None


def _status(folder: Path) -> dict | None:
    try:
        return json.loads((folder / "status.json").read_text(encoding="utf-8"))
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def same_done_rows(a: Path, b: Path) -> bool:
    """Whether two ``results.csv`` files have the same ``done`` rows, cell for cell."""

    def done(path: Path) -> list[dict]:
        with open(path, newline="", encoding="utf-8") as f:
            return [
                {k: v for k, v in r.items() if k != "error"}
                for r in csv.DictReader(f)
                if r["status"] == "done"
            ]

    return done(a) == done(b)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "src", type=Path, help="a sweep folder or archive with sweep.json and results.csv"
    )
    ap.add_argument("dst", type=Path, help="the sweep folder to rebuild")
    ap.add_argument(
        "--check",
        action="store_true",
        help="rewrite dst's results.csv from the rebuilt folders and compare",
    )
    args = ap.parse_args()
    if not (args.src / "sweep.json").is_file() or not (args.src / "results.csv").is_file():
        sys.exit(f"{args.src}: needs sweep.json and results.csv")
    if args.src.resolve() == args.dst.resolve():
        sys.exit(f"{args.dst}: restore into another folder than the archive")
    if (args.dst / "runs").exists():
        sys.exit(f"{args.dst}: already has combination folders; restore into an empty folder")
    restored, left = restore(args.src, args.dst)
    print(f"{restored} finished combinations restored to {args.dst}; {left} left to run")
    if args.check:
        rewrite_results(args.dst)
        ok = same_done_rows(args.src / "results.csv", args.dst / "results.csv")
        print("results.csv rebuilt: " + ("the same done rows" if ok else "DIFFERENT rows"))
        sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
