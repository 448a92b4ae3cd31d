"""Can the heuristic's distance steer the arm into the grasp window? A beam search with the
true state known and no control noise.

From each of the 25 start cells (object at the cell centre, right arm at its start), keep the
``--beam`` best states by the Markov-chain heuristic's approach distance (``distance =
grasp_point``, the spec's, or ``window``), expand each by the 64 arm actions (moves that collide
or push the object are dropped), and stop when a kept state has the object in the grasp window.
Prints the steps needed per cell and how many cells were reached for each distance.

    python tools/movo_reachability.py --beam 3 --steps 25
"""

from __future__ import annotations

import argparse
import random
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "plugins" / "movo" / "tests"))

from movo_helpers import ee_pose, state  # noqa: E402  (the plugin's test helpers)

from pyoppt.contracts.components import ModelContext  # noqa: E402
from pyoppt_movo.components import MovoMarkovChain  # noqa: E402
from pyoppt_movo.scene import N_ARM_ACTIONS  # noqa: E402
from pyoppt_movo.transition import MovoWall  # noqa: E402


def reach_steps(tr: MovoWall, h: MovoMarkovChain, start: tuple, beam: int, steps: int) -> int | None:
    rand = random.Random(0)
    frontier = [start]
    for depth in range(1, steps + 1):
        scored = []
        for s in frontier:
            for a in range(N_ARM_ACTIONS):
                s2, info = tr.step(s, a, rand)
                if not (info.pushed or info.table_hit or info.left_arm_hit):
                    scored.append((h.approach_distance(s2), s2))
        scored.sort(key=lambda t: t[0])
        frontier = [s for _, s in scored[:beam]]
        if any(tr.in_window(s[0], s[1], *ee_pose(s[6:12])) for s in frontier):
            return depth
    return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--beam", type=int, default=3, help="states kept per depth (default 3)")
    ap.add_argument("--steps", type=int, default=25, help="deepest search (default 25)")
    args = ap.parse_args()
    ctx = ModelContext(problem="movo", role="planning", discount=0.95)
    tr = MovoWall(MovoWall.Options(control_noise=0.0), ctx)
    cells = [(r, c) for r in range(5) for c in range(5)]
    print(f"beam {args.beam}, at most {args.steps} steps; steps to the window per cell "
          f"(row, col), '-' not reached")
    for distance in ("grasp_point", "window"):
        h = MovoMarkovChain(MovoMarkovChain.Options(distance=distance), ctx)
        found = {}
        for r, c in cells:
            xy = (0.74 + 0.08 * r, -0.26 + 0.08 * c)
            found[(r, c)] = reach_steps(tr, h, state(object_xy=xy), args.beam, args.steps)
        reached = sum(v is not None for v in found.values())
        print(f"\ndistance = {distance}: window reached from {reached} of 25 cells")
        for r in range(5):
            print("  row", r, " ".join(f"{found[(r, c)] if found[(r, c)] else '-':>3}"
                                       for c in range(5)))


if __name__ == "__main__":
    main()
