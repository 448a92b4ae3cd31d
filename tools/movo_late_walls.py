"""Why did the wall come late? The first WALL-DOWN after an arm move, read from step records.

    python tools/movo_late_walls.py runs/wall_behaviour_v5/runs/key_cells/00{12..17}

Claim 3 of the wall study (docs/results/wall_behaviour.md): started near the middle, the robot
sometimes approaches first and lowers the wall "after the object has been pushed, or is believed
to be, near the edge". For each episode of the given run folders whose first WALL-DOWN came
after step 0, prints the step, the first CLOSE, how far the object had moved from its start, and
the start cell of the object and of the belief's mean at that step. The tally at the end counts
the late walls by what preceded them: a push towards the edge (the object one or more columns
nearer the edge than it started), a belief nearer the edge than the object, or neither. Needs
the step records with saved particles (``save_particles``), which the archived sweeps leave out.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

from pyoppt.recording import read_jsonl
from pyoppt_movo import markov_chain as mc
from pyoppt_movo.scene import OX, OY


def late_walls(folder: Path) -> list[dict]:
    """One record per episode in ``folder`` whose first WALL-DOWN came after step 0."""
    episodes: dict[int, list[dict]] = {}
    for rec in read_jsonl(folder / "steps.jsonl"):
        episodes.setdefault(rec["episode"], []).append(rec)
    out = []
    for ep, steps in sorted(episodes.items()):
        actions = [s["action"] for s in steps]
        if "wall_down" not in actions or actions.index("wall_down") == 0:
            continue
        i = actions.index("wall_down")
        at, start = steps[i]["state"], steps[0]["state"]
        particles = steps[i].get("particles") or []
        belief = (sum(p[OX] for p in particles) / len(particles),
                  sum(p[OY] for p in particles) / len(particles)) if particles else None
        cell, start_cell = mc.cell_of(at[OX], at[OY]), mc.cell_of(start[OX], start[OY])
        belief_cell = mc.cell_of(*belief) if belief else None
        if cell[1] > start_cell[1]:
            why = "pushed towards the edge"
        elif belief_cell and belief_cell[1] > cell[1]:
            why = "believed nearer the edge"
        else:
            why = "neither: object and belief where they started"
        out.append({"folder": str(folder), "episode": ep, "wall_step": i,
                    "first_close": actions.index("close") if "close" in actions else None,
                    "moved_m": ((at[OX] - start[OX]) ** 2 + (at[OY] - start[OY]) ** 2) ** 0.5,
                    "start_cell": start_cell, "object_cell": cell, "belief_cell": belief_cell,
                    "why": why})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", type=Path, help="run folders with steps.jsonl")
    ap.add_argument("--json", action="store_true", help="print the records as JSON lines")
    args = ap.parse_args()
    records = [r for f in args.folders for r in late_walls(f)]
    tally = Counter(r["why"] for r in records)
    for r in records:
        if args.json:
            print(json.dumps(r))
            continue
        close = "never" if r["first_close"] is None else f"step {r['first_close']}"
        print(f"{r['folder']} episode {r['episode']}: WALL-DOWN at step {r['wall_step']}, first "
              f"CLOSE {close}; object moved {r['moved_m'] * 100:.1f} cm, cell "
              f"{r['start_cell']} -> {r['object_cell']}, belief mean in {r['belief_cell']}: "
              f"{r['why']}")
    print(f"{len(records)} late walls: " + ", ".join(f"{n} {why}" for why, n in tally.items()))


if __name__ == "__main__":
    main()
