"""How well do ABT's root action values rank the actions? Plan once from a recorded belief and
compare each root action's value with its one-step lookahead r + gamma H(s') averaged over the
belief's particles, for the mean and the max backup.

    pyoppt run problems/movo_2arm.toml --runs 1 --seed 3 --set problem.steps=10 --out runs/rv
    python tools/abt_root_values.py runs/rv --step 7 --episodes 3000

Prints, per backup, Spearman's rank correlation between the root values and the lookahead, and
where the lookahead's best action ranks among the root values. Needs ``output.save_particles``.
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


def _ranks(x: np.ndarray) -> np.ndarray:
    r = np.empty(len(x))
    r[np.argsort(x)] = np.arange(len(x))
    return r


def spearman(a, b) -> float:
    ra, rb = _ranks(np.asarray(a, float)), _ranks(np.asarray(b, float))
    return float(np.corrcoef(ra, rb)[0, 1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, help="a run folder with saved particles")
    ap.add_argument("--step", type=int, default=0)
    ap.add_argument("--episode", type=int, default=0)
    ap.add_argument("--episodes", type=int, default=3000, help="search episodes (default 3000)")
    args = ap.parse_args()
    rec = next(
        (
            r
            for r in read_jsonl(args.run / "steps.jsonl")
            if r["episode"] == args.episode and r["step"] == args.step
        ),
        None,
    )
    if rec is None or not rec.get("particles"):
        sys.exit(f"{args.run}: no saved particles for episode {args.episode}, step {args.step}")
    particles = [tuple(p) for p in rec["particles"]]
    for backup in ("mean", "max"):
        loaded = load_problem(
            args.run / "problem.toml",
            [f"solver.options.episodes={args.episodes}", f"solver.options.backup={backup}"],
        )
        built = build(loaded)
        solver, model = built.solver, built.planning
        solver.reset(np.random.default_rng(0), particles)
        solver.plan(loaded.problem.steps - args.step)
        rand = random.Random(1)
        q, look = [], []
        for e in solver.root.entries:
            vals = []
            for s in particles:
                s2, _o, r, term, _i = model.simulate(s, e[2], rand)
                vals.append(r + (0.0 if term else model.discount * model.heuristic_value(s2)))
            q.append(e[0])
            look.append(float(np.mean(vals)))
        best = int(np.argmax(look))
        rank = int(np.sum(np.asarray(q) > q[best])) + 1
        print(
            f"backup = {backup}: Spearman(root value, one-step lookahead) = "
            f"{spearman(q, look):.2f}; the lookahead's best action ranks {rank} of {len(q)}"
        )


if __name__ == "__main__":
    main()
