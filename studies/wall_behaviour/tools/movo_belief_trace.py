"""Step by step through one recorded MOVO episode: where the object is in the grasp window's
frame, what the belief thinks, and what a CLOSE would have been worth.

    python studies/wall_behaviour/tools/movo_belief_trace.py \
        runs/wall_behaviour/runs/key_cells/0024 --episode 0

Per step: the action; the true object's offset from the window centre along the approach axis
and sideways (m); the belief's mean and standard deviation of that offset and of the object's
(x, y); the chance that a CLOSE now grasps, over the belief's particles (the model's own
transition, ``--samples`` draws each); the heuristic's value of the belief (mean over its
particles); and the root's values of the waits (OPEN, WALL-DOWN, WALL-UP) and of CLOSE, where
the planner tried them. This is how the wall study found the hand parked beside the tube and a
belief that stopped sharpening (studies/wall_behaviour/report.md, "Second round"). Needs
``output.save_particles``.
"""

from __future__ import annotations

import argparse
import random
import sys
from pathlib import Path

import numpy as np

from pyoppt.problem.build import build
from pyoppt.problem.config import load_problem
from pyoppt.running.recording import read_jsonl
from pyoppt_movo.scene import CLOSE

SHOWN = ("open", "wall_down", "wall_up", "close")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, help="a MOVO run folder with saved particles")
    ap.add_argument("--episode", type=int, default=0)
    ap.add_argument("--samples", type=int, default=5, help="CLOSE draws per particle (default 5)")
    args = ap.parse_args(argv)
    built = build(load_problem(args.run / "problem.toml", []))
    model, h = built.planning, built.planning.heuristic
    if not hasattr(h, "window_offset"):
        sys.exit(f"{args.run}: the planning heuristic is not movo_markov_chain")
    rand = random.Random(0)
    print(
        "step action        true along/side   belief along/side (sd)        object sd   "
        "P(grasp) h(b)  root values"
    )
    found = False
    for rec in read_jsonl(args.run / "steps.jsonl"):
        if rec["episode"] != args.episode:
            continue
        found = True
        parts = [tuple(p) for p in rec.get("particles") or []]
        if not parts:
            sys.exit(f"{args.run}: step {rec['step']} has no saved particles")
        off = np.array([h.window_offset(p) for p in parts])
        t_along, t_side = h.window_offset(tuple(rec["state"]))
        grasps = sum(
            model.simulate(p, CLOSE, rand)[4].grasp_success
            for p in parts
            for _ in range(args.samples)
        )
        hb = float(np.mean([h.value(p) for p in parts]))
        values = {a["action"]: a["value"] for a in rec["solver"].get("action_values", [])}
        shown = "  ".join(f"{k} {values[k]:.0f}" for k in SHOWN if k in values)
        obj_sd = np.std(np.array(parts)[:, :2], axis=0)
        print(
            f"{rec['step']:>4} {rec['action']:<12} {t_along:+.3f} {t_side:+.3f}    "
            f"{off[:, 0].mean():+.3f} {off[:, 1].mean():+.3f} ({off[:, 0].std():.3f} "
            f"{off[:, 1].std():.3f})   {obj_sd[0]:.3f} {obj_sd[1]:.3f}   "
            f"{grasps / (len(parts) * args.samples):.2f}   {hb:5.0f}  {shown}"
        )
    if not found:
        sys.exit(f"{args.run}: no episode {args.episode} in steps.jsonl")


if __name__ == "__main__":
    main()
