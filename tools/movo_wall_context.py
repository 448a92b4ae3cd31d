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
difference stops the tool before anything is written; ``--write --replace`` keeps the
recomputed values instead, for records written under an earlier definition of a field.
Without ``--write`` the tool only checks; on an archive, which keeps step records for a few
episodes only, it checks those and leaves the rest as they are.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

from pyoppt.running.recording import read_jsonl, write_jsonl_atomic
from pyoppt.lab.sweep import rewrite_results
from pyoppt_movo.wall_context import FIELDS, wall_context


def _belief_mean(step: dict) -> list[float] | None:
    if step.get("belief_mean") is not None:
        return step["belief_mean"]
    particles = step.get("particles") or []
    if not particles:
        return None
    return [sum(p[i] for p in particles) / len(particles) for i in range(len(particles[0]))]


def folder_fields(folder: Path) -> dict[tuple[str, int], dict]:
    """``(run, episode) -> fields`` for every episode in ``folder/steps.jsonl`` (none when the
    folder has no step records, as in an archive)."""
    episodes: dict[tuple[str, int], list[dict]] = defaultdict(list)
    steps_file = folder / "steps.jsonl"
    for rec in read_jsonl(steps_file) if steps_file.is_file() else []:
        episodes[(rec.get("run"), rec["episode"])].append(rec)
    out = {}
    for key, steps in episodes.items():
        steps.sort(key=lambda s: s["step"])
        out[key] = wall_context([s["state"] for s in steps], [s["action_index"] for s in steps],
                                [s["next_state"] for s in steps],
                                [_belief_mean(s) for s in steps])
    return out


def amended(folder: Path, replace: bool = False) -> tuple[list[dict], int, int]:
    """The episode records of ``folder`` with the fields added, how many gained any, and how
    many were checked against their step records. A record without step records is left as
    it is if it has the fields already. Raises SystemExit when a record has a field that
    differs from the one recomputed (unless ``replace``: then the recomputed one is kept and
    the record counts as gained), or lacks the fields and has no step records."""
    records = read_jsonl(folder / "episodes.jsonl")
    fields = folder_fields(folder)
    gained = checked = 0
    for rec in records:
        got = fields.get((rec.get("run"), rec["episode"]))
        if got is None:
            if all(k in rec for k in FIELDS):
                continue
            raise SystemExit(f"{folder}: episode {rec['episode']} of {rec.get('run')} has "
                             "neither the fields nor step records to compute them from")
        checked += 1
        for k, v in got.items():
            if k in rec and rec[k] != v and not replace:
                raise SystemExit(f"{folder}: episode {rec['episode']}: {k} is {rec[k]!r} in "
                                 f"episodes.jsonl but {v!r} from steps.jsonl (--replace "
                                 "keeps the recomputed fields, after a change of definition)")
        gained += any(k not in rec or rec[k] != v for k, v in got.items())
        rec.update(got)
    return records, gained, checked


def combination_folders(sweep: Path) -> list[Path]:
    """The folders of the sweep's combinations that recorded episodes."""
    about = json.loads((sweep / "sweep.json").read_text(encoding="utf-8"))
    return [sweep / c["folder"] for c in about["combinations"]
            if (sweep / c["folder"] / "episodes.jsonl").is_file()]


def write(sweep: Path, replace: bool = False) -> tuple[int, int]:
    """Add the fields to every combination of ``sweep`` and rewrite its ``results.csv``;
    returns (combinations, episodes amended). Every folder is checked before any is
    written."""
    todo = [(f, *amended(f, replace)) for f in combination_folders(sweep)]
    for folder, records, _, _ in todo:
        write_jsonl_atomic(folder / "episodes.jsonl", records)
    rewrite_results(sweep)
    return len(todo), sum(g for _, _, g, _ in todo)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sweep", type=Path, help="a sweep folder whose combinations kept steps.jsonl")
    ap.add_argument("--write", action="store_true",
                    help="add the fields to episodes.jsonl and rewrite results.csv")
    ap.add_argument("--replace", action="store_true",
                    help="with --write: overwrite fields that differ from the recomputed ones")
    args = ap.parse_args()
    if args.replace and not args.write:
        ap.error("--replace goes with --write")
    if not (args.sweep / "sweep.json").is_file():
        sys.exit(f"{args.sweep}: not a sweep folder (no sweep.json)")
    if args.write:
        n, eps = write(args.sweep, args.replace)
        print(f"{n} combinations; {eps} episode records gained or changed "
              f"{', '.join(FIELDS)}; results.csv rewritten")
    else:
        todo = [amended(f) for f in combination_folders(args.sweep)]
        episodes = sum(len(r) for r, _, _ in todo)
        print(f"{len(todo)} combinations, {episodes} episodes: "
              f"{sum(c for _, _, c in todo)} checked against their step records"
              f"{' (the others have none)' if sum(c for _, _, c in todo) < episodes else ''}, "
              f"{sum(g for _, g, _ in todo)} would gain the fields (--write adds them); every "
              "field recorded agrees with its steps")


if __name__ == "__main__":
    main()
