"""Write each combination's ``problem.toml`` into a sweep archive that lost them, resolved by the
code and problem files of the commit the archive was made at.

The repository's sweep archives made before December 2026 kept only ``sweep.json`` and
``results.csv``: its ``.gitignore`` dropped their ``runs/`` folders. ``pyoppt plot`` tells a
combination's object, heuristic, wall actions, wall-move cost and planning time from its resolved
problem, so those archives drew no MOVO figures in a fresh clone. Run this with a worktree of the
archive's commit first on the path, so that the problem is resolved as it was when the sweep ran:

    git worktree add /tmp/at_run 7eddc9b
    PYTHONPATH=/tmp/at_run:/tmp/at_run/plugins python tools/archive_problem_files.py \\
        docs/results/data/wall_behaviour/sweep /tmp/at_run

Paths in ``sweep.json`` that named the checkout the sweep ran in (``/work/main``, ...) are read
inside the worktree instead.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import tomli_w

from pyoppt.problem.config import load_problem

#: Checkouts the repository's sweeps ran in; their paths in old ``sweep.json`` files are absolute.
RUN_CHECKOUTS = ("/work/main", "/work/wt_sweep", "/work/wt")


def relocated(text: str, root: str) -> str:
    for prefix in RUN_CHECKOUTS:
        text = text.replace(prefix + "/", root + "/")
    return text


def write_problem_files(archive: Path, root: str) -> tuple[int, int]:
    """Resolve and write every combination's ``problem.toml``; returns (written, distinct)."""
    about = json.loads((archive / "sweep.json").read_text(encoding="utf-8"))
    parts = {p["name"]: p for p in about["parts"]}
    resolved: dict[tuple, str] = {}
    for combo in about["combinations"]:
        part = parts[combo.get("part", "")]
        sets = [relocated(s, root) for s in part.get("set", [])]
        sets += [relocated(f"{k}={v}", root) for k, v in combo["values"].items()]
        file = relocated(part["file"], root)
        if not file.startswith("/"):
            file = f"{root}/{file}"
        key = (file, tuple(sets))
        if key not in resolved:
            resolved[key] = tomli_w.dumps(load_problem(file, sets).data)
        folder = archive / combo["folder"]
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "problem.toml").write_text(resolved[key], encoding="utf-8")
    return len(about["combinations"]), len(resolved)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("archive", type=Path, help="the archive folder (with sweep.json)")
    ap.add_argument("checkout", help="a worktree of the commit the archive was made at")
    args = ap.parse_args()
    written, distinct = write_problem_files(args.archive, str(Path(args.checkout).resolve()))
    print(f"{written} problem files ({distinct} distinct) written under {args.archive}")


if __name__ == "__main__":
    main()
