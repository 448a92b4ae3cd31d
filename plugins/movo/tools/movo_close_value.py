"""Is closing the hand worth what the heuristic says a state in the grasp window is worth?

The Markov-chain heuristic values a state with the object in the window as the chain of grasp
attempts from its cell. The tree values a CLOSE there as its reward plus the discounted
heuristic of what follows: a grasp, or a failed attempt that leaves the hand closed and the
object pushed a cell, whose approach term charges the way back. When the first is well above
the second, a wait (OPEN with the hand open: one step, the state unchanged) can be worth more
than the CLOSE, and a planner waits beside an object in the window. The chain's
``failed_attempt_cost`` k is what makes the two agree.

For the hand-open, object-in-window true states of recorded runs (up to --per-run of each),
and for each k of --costs (with the leaf's reopening charged --reopen), prints the mean and
standard deviation of H(s) - Q_close(s), and the least Q_close(s) - Q_wait(s). Q_close is the
mean of r + gamma H(s') over --draws draws of the transition (0 after a terminal step), Q_wait
the same for one wait. Each run's own problem file is used, with any --set.

    python plugins/movo/tools/movo_close_value.py runs/reach/runs/key_cells/* \
        --costs 50,150,250,350,450 --set planning.heuristic.options.reach=true
"""

from __future__ import annotations

import argparse
import random
import statistics
from pathlib import Path

from pyoppt.problem.build import build_model
from pyoppt.problem.config import load_problem
from pyoppt.running.recording import read_jsonl
from pyoppt_movo import compiled
from pyoppt_movo.scene import CLOSE, GRIPPER, OPEN, OX, OY


def lookahead(model, state: tuple, action: int, draws: int) -> float:
    """The mean of r + gamma H(s') over ``draws`` steps of ``action`` from ``state`` (draw i
    seeded i)."""
    tr, rw, te, h = model.transition, model.reward, model.terminal, model.heuristic
    total = 0.0
    for i in range(draws):
        nxt, info = tr.step(state, action, random.Random(i))
        v = rw.reward(state, action, nxt, info)
        if not te.is_terminal(nxt, info):
            v += model.discount * h.value(nxt)
        total += v
    return total / draws


def gaps(model, states: list[tuple], draws: int) -> tuple[list[float], list[float]]:
    """H(s) - Q_close(s) and Q_close(s) - Q_wait(s) for each state."""
    over, lead = [], []
    for s in states:
        q_close = lookahead(model, s, CLOSE, draws)
        over.append(model.heuristic.value(s) - q_close)
        lead.append(q_close - lookahead(model, s, OPEN, 1))
    return over, lead


def window_states(run: Path, per_run: int) -> list[tuple]:
    """Up to ``per_run`` true states of ``run``'s steps with the hand open and the object in the
    grasp window, in the order recorded."""
    model = build_model(load_problem(run / "problem.toml"), "planning")
    out = []
    for rec in read_jsonl(run / "steps.jsonl"):
        s = tuple(rec["state"])
        ee, ax, cl, _ = compiled.pose(s[6:12])
        if not s[GRIPPER] and model.transition.in_window(s[OX], s[OY], ee, ax, cl):
            out.append(s)
            if len(out) == per_run:
                break
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", type=Path, nargs="+", help="run folders with steps.jsonl")
    ap.add_argument("--costs", default="50,150,250,350", help="failed_attempt_cost values")
    ap.add_argument("--reopen", type=float, default=50.0, help="the heuristic's reopen_cost")
    ap.add_argument("--per-run", type=int, default=3)
    ap.add_argument("--draws", type=int, default=200)
    ap.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE")
    args = ap.parse_args()
    states = {run: window_states(run, args.per_run) for run in args.runs}
    print(f"{sum(map(len, states.values()))} states with the object in the window")
    for k in (float(c) for c in args.costs.split(",")):
        over, lead = [], []
        sets = [
            f"planning.heuristic.options.failed_attempt_cost={k}",
            f"planning.heuristic.options.reopen_cost={args.reopen}",
            *args.set,
        ]
        for run, run_states in states.items():
            if run_states:
                model = build_model(load_problem(run / "problem.toml", sets), "planning")
                o, w = gaps(model, run_states, args.draws)
                over += o
                lead += w
        if not over:
            raise SystemExit("no recorded state has the hand open and the object in the window")
        sd = statistics.pstdev(over)
        print(
            f"k {k:g}: H - Q_close mean {statistics.fmean(over):+.0f}, sd {sd:.0f}; "
            f"least Q_close - Q_wait {min(lead):+.0f}"
        )


if __name__ == "__main__":
    main()
