"""Claim 3's episode fields, from step records: what came before the wall, and after a push.

    python tools/movo_wall_context.py runs/wall_behaviour_v5           # check, write nothing
    python tools/movo_wall_context.py runs/wall_behaviour_v5 --write   # add them to the records

Since pyoppt records ``belief_mean``, each MOVO episode record carries the fields of
:mod:`pyoppt_movo.wall_context` (where the object and the belief were at the first WALL-DOWN,
the first push towards the edge with the wall up, and whether the wall came down after it).
Episodes recorded before that, like the fourth run of the wall study, get them here from their
``steps.jsonl``: the states, the actions and the belief each action was planned from, which is
the step's ``belief_mean`` or, in older records, the mean of its saved particles (at most
``output.max_saved_particles`` of them, 200 in the study).

``--write`` adds the fields to each combination's ``episodes.jsonl`` and rewrites the sweep's
``results.csv``, so that ``pyoppt plot`` counts them and an archive (``tools/archive_sweep.py``)
keeps them. A field an episode record already has is compared with the recomputed value, and a
difference stops the tool before anything is written.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections import defaultdict
from pathlib import Path

from pyoppt.recording import read_jsonl
from pyoppt.sweep import rewrite_results
from pyoppt_movo.wall_context import FIELDS, wall_context


def _belief_mean(step: dict) -> list[float] | None:
    if step.get("belief_mean") is not None:
        return step["belief_mean"]
    particles = step.get("particles") or []
    if not particles:
        return None
    return [sum(p[i] for p in particles) / len(particles) for i in range(len(particles[0]))]


def folder_fields(folder: Path) -> dict[tuple[str, int], dict]:
    """``(run, episode) -> fields`` for every episode in ``folder/steps.jsonl``."""
    episodes: dict[tuple[str, int], list[dict]] = defaultdict(list)
    for rec in read_jsonl(folder / "steps.jsonl"):
        episodes[(rec.get("run"), rec["episode"])].append(rec)
    out = {}
    for key, steps in episodes.items():
        steps.sort(key=lambda s: s["step"])
        out[key] = wall_context([s["state"] for s in steps], [s["action_index"] for s in steps],
                                [s["next_state"] for s in steps],
                                [_belief_mean(s) for s in steps])
    return out


def amended(folder: Path) -> tuple[list[dict], int]:
    """The episode records of ``folder`` with the fields added, and how many gained any. Raises
    SystemExit when a record has a field that differs from the one recomputed."""
    records = read_jsonl(folder / "episodes.jsonl")
    fields = folder_fields(folder)
    gained = 0
    for rec in records:
        got = fields.get((rec.get("run"), rec["episode"]))
        if got is None:
            raise SystemExit(f"{folder}: episode {rec['episode']} of {rec.get('run')} has no "
                             "step records")
        for k, v in got.items():
            if k in rec and rec[k] != v:
                raise SystemExit(f"{folder}: episode {rec['episode']}: {k} is {rec[k]!r} in "
                                 f"episodes.jsonl but {v!r} from steps.jsonl")
        gained += any(k not in rec for k in got)
        rec.update(got)
    return records, gained


def combination_folders(sweep: Path) -> list[Path]:
    about = json.loads((sweep / "sweep.json").read_text(encoding="utf-8"))
    return [sweep / c["folder"] for c in about["combinations"]
            if (sweep / c["folder"] / "steps.jsonl").is_file()
            and (sweep / c["folder"] / "episodes.jsonl").is_file()]


def write(sweep: Path) -> tuple[int, int]:
    """Add the fields to every combination of ``sweep`` with step records and rewrite its
    ``results.csv``; returns (combinations, episodes amended). Every folder is checked before
    any is written."""
    todo = [(f, *amended(f)) for f in combination_folders(sweep)]
    for folder, records, _ in todo:
        tmp = folder / "episodes.jsonl.tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            for rec in records:
                f.write(json.dumps(rec) + "\n")
        os.replace(tmp, folder / "episodes.jsonl")
    rewrite_results(sweep)
    return len(todo), sum(g for *_, g in todo)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep", type=Path, help="a sweep folder whose combinations kept steps.jsonl")
    ap.add_argument("--write", action="store_true",
                    help="add the fields to episodes.jsonl and rewrite results.csv")
    args = ap.parse_args()
    if not (args.sweep / "sweep.json").is_file():
        sys.exit(f"{args.sweep}: not a sweep folder (no sweep.json)")
    if args.write:
        n, eps = write(args.sweep)
        print(f"{n} combinations with step records; {eps} episode records gained "
              f"{', '.join(FIELDS)}; results.csv rewritten")
    else:
        todo = [amended(f) for f in combination_folders(args.sweep)]
        print(f"{len(todo)} combinations with step records; {sum(g for _, g in todo)} episode "
              "records would gain the fields, and those that have them agree (--write adds them)")


if __name__ == "__main__":
    main()
