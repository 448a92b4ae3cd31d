"""Copy a sweep folder without its step records: what ``pyoppt plot`` draws from.

A sweep's ``steps.jsonl`` files (saved particles at every step) are large; its figures need only
``sweep.json``, ``results.csv`` and each combination's ``problem.toml``, ``status.json``,
``episodes.jsonl`` and ``summary.json``. The copy is what the repository keeps under
``docs/results/data/`` so that every figure can be redrawn without rerunning:

    python tools/archive_sweep.py runs/wall_behaviour docs/results/data/wall_behaviour/sweep
    pyoppt plot docs/results/data/wall_behaviour/sweep
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

KEEP = ("problem.toml", "status.json", "episodes.jsonl", "summary.json", "versions.json")


def archive(src: Path, dst: Path) -> int:
    """Copy the small files of sweep ``src`` into ``dst``; returns the combinations copied."""
    if not (src / "sweep.json").is_file():
        raise SystemExit(f"{src}: not a sweep folder (no sweep.json)")
    dst.mkdir(parents=True, exist_ok=True)
    for name in ("sweep.json", "results.csv"):
        if (src / name).is_file():
            shutil.copy2(src / name, dst / name)
    n = 0
    for status in sorted((src / "runs").rglob("status.json")):
        folder = status.parent
        out = dst / folder.relative_to(src)
        out.mkdir(parents=True, exist_ok=True)
        for name in KEEP:
            if (folder / name).is_file():
                shutil.copy2(folder / name, out / name)
        n += 1
    return n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("src", type=Path, help="the sweep folder")
    ap.add_argument("dst", type=Path, help="where the copy goes")
    args = ap.parse_args()
    print(f"{archive(args.src, args.dst)} combinations copied to {args.dst}")


if __name__ == "__main__":
    main()
