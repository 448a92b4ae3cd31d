"""Can the heuristic's distance steer the arm into the grasp window? A beam search with the
true state known and no control noise.

From each of the 25 start cells (object at the cell centre, right arm at its start), keep the
``--beam`` best states by the Markov-chain heuristic's approach distance (``distance =
grasp_point``, the spec's, or ``window``), expand each by the 64 arm actions (moves that collide
or push the object are dropped), and stop when a kept state has the object in the grasp window.
Prints the steps needed per cell and how many cells were reached for each distance.

    python studies/wall_behaviour/tools/movo_reachability.py --beam 3 --steps 25

(The wall study's first round, studies/wall_behaviour/report.md: with the spec's distance the
window is reached from 14 of the 25 cells, with the window distance from all 25.)
"""

from __future__ import annotations

import argparse
import random

from pyoppt.contracts.components import ModelContext
from pyoppt_movo.components import MovoMarkovChain
from pyoppt_movo.robot.kinematics import EE, arm
from pyoppt_movo.scene import HOME, N_ARM_ACTIONS, RIGHT_START, STATE_SIZE
from pyoppt_movo.transition import MovoWall


def state(object_xy: tuple[float, float]) -> tuple:
    """The start: the object standing at ``object_xy``, the right arm at its start, the wall up,
    the hand open."""
    s = [0.0] * STATE_SIZE
    s[0], s[1], s[2] = object_xy[0], object_xy[1], 0.855
    s[6:12] = RIGHT_START
    s[12:18] = HOME
    return tuple(s)


def ee_pose(q) -> tuple:
    """The right hand's grasp point and its approach and closing axes, as ``in_window`` takes
    them."""
    frames, rot = arm("right").fk6(q)
    return frames[EE], (rot[0][0], rot[1][0], rot[2][0]), (rot[0][1], rot[1][1], rot[2][1])


def reach_steps(
    tr: MovoWall, h: MovoMarkovChain, start: tuple, beam: int, steps: int
) -> int | None:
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


def steps_to_window(distance: str, cell: tuple[int, int], beam: int, steps: int) -> int | None:
    """The beam search's steps from the centre of ``cell`` (row, col) into the grasp window,
    steered by the heuristic's ``distance``; None when ``steps`` are not enough."""
    ctx = ModelContext(problem="movo", role="planning", discount=0.95)
    tr = MovoWall(MovoWall.Options(control_noise=0.0), ctx)
    h = MovoMarkovChain(MovoMarkovChain.Options(distance=distance), ctx)
    r, c = cell
    return reach_steps(tr, h, state((0.74 + 0.08 * r, -0.26 + 0.08 * c)), beam, steps)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--beam", type=int, default=3, help="states kept per depth (default 3)")
    ap.add_argument("--steps", type=int, default=25, help="deepest search (default 25)")
    args = ap.parse_args(argv)
    cells = [(r, c) for r in range(5) for c in range(5)]
    print(
        f"beam {args.beam}, at most {args.steps} steps; steps to the window per cell "
        f"(row, col), '-' not reached"
    )
    for distance in ("grasp_point", "window"):
        found = {cell: steps_to_window(distance, cell, args.beam, args.steps) for cell in cells}
        reached = sum(v is not None for v in found.values())
        print(f"\ndistance = {distance}: window reached from {reached} of 25 cells")
        for r in range(5):
            print(
                "  row",
                r,
                " ".join(f"{found[(r, c)] if found[(r, c)] else '-':>3}" for c in range(5)),
            )


if __name__ == "__main__":
    main()
