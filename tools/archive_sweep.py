"""Copy a sweep folder without its step records: what ``pyoppt plot`` draws from.

A sweep's ``steps.jsonl`` files (saved particles at every step) are large; its figures need only
``sweep.json``, ``results.csv`` and each combination's ``problem.toml``, ``status.json``,
``episodes.jsonl`` and ``summary.json``. The copy is what the repository keeps under
``docs/results/data/`` so that every figure can be redrawn without rerunning:

    python tools/archive_sweep.py runs/wall_behaviour docs/results/data/wall_behaviour/sweep
    pyoppt plot docs/results/data/wall_behaviour/sweep

``--steps key_cells/0024:2`` also keeps the step records of episode 2 of that combination (about
a megabyte for a MOVO episode with saved particles), so that the report's playback figures can be
redrawn from the archive: ``pyoppt playback ARCHIVE/runs/key_cells/0024 --episode 2``.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

KEEP = ("problem.toml", "status.json", "episodes.jsonl", "summary.json", "versions.json")


def archive(src: Path, dst: Path, steps: dict[str, set[int]] | None = None) -> int:
    """Copy the small files of sweep ``src`` into ``dst``; returns the combinations copied.
    ``steps`` maps a combination's folder under ``runs/`` (``key_cells/0024``) to the episodes
    whose step records are kept too."""
    steps = steps or {}
    for combo in steps:
        if not (src / "runs" / combo / "steps.jsonl").is_file():
            raise SystemExit(f"{src / 'runs' / combo}: no steps.jsonl to keep")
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
        keep = steps.get(folder.relative_to(src / "runs").as_posix())
        if keep:
            # read_jsonl skips a last line cut short by a kill; whole lines are copied as written
            lines = (folder / "steps.jsonl").read_text(encoding="utf-8").splitlines(keepends=True)
            kept = [line for line in lines if line.endswith("\n")
                    and json.loads(line).get("episode") in keep]
            found = {json.loads(line)["episode"] for line in kept}
            if found != keep:
                raise SystemExit(f"{folder / 'steps.jsonl'}: no step records of episode(s) "
                                 f"{', '.join(map(str, sorted(keep - found)))}")
            (out / "steps.jsonl").write_text("".join(kept), encoding="utf-8")
        n += 1
    return n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("src", type=Path, help="the sweep folder")
    ap.add_argument("dst", type=Path, help="where the copy goes")
    ap.add_argument("--steps", action="append", default=[], metavar="COMBINATION:EPISODE",
                    help="also keep one episode's step records, e.g. key_cells/0024:2")
    args = ap.parse_args()
    steps: dict[str, set[int]] = {}
    for spec in args.steps:
        combo, sep, episode = spec.rpartition(":")
        if not sep or not episode.isdigit():
            ap.error(f"--steps {spec}: expected COMBINATION:EPISODE, e.g. key_cells/0024:2")
        steps.setdefault(combo.strip("/"), set()).add(int(episode))
    print(f"{archive(args.src, args.dst, steps)} combinations copied to {args.dst}")


if __name__ == "__main__":
    main()
