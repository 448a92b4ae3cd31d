"""Per-call cost of the MOVO model, single-state and batched, beside a plain baseline.

    python tools/bench/movo_speed.py [--n 2000] [--batch 1000]

Prints µs per call of the transition, one observation sample and one likelihood, at B = 1 (the
single-state methods the tree search calls) and at B = 1000 (the batched methods of the belief
update, per call and per state), and the heuristic's single-state value with and without its
``reach`` option (with its moves checked along their path, ``reach_paths`` 8, and without),
on the same states and on states with the object moved to within 6 cm of the
grasp point (where reach tries the arm actions exactly). The baseline row is the right arm's
forward kinematics alone, the floor under every arm transition. States come from the initial
belief with uniformly random actions, at a fixed seed. For ABT episodes per CPU second and the
solver's share, run
``python tools/bench/abt_throughput.py --problems movo_2arm``.
"""

from __future__ import annotations

import argparse
import random
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def per_call(fn, reps: int) -> float:
    best = float("inf")
    for _ in range(3):
        t0 = time.process_time()
        fn(reps)
        best = min(best, (time.process_time() - t0) / reps)
    return best * 1e6


def main() -> int:
    from pyoppt.problem.build import build_model
    from pyoppt.problem.config import load_problem

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000, help="single-state calls per timing")
    ap.add_argument("--batch", type=int, default=1000)
    args = ap.parse_args()
    model = build_model(load_problem(ROOT / "problems" / "movo_2arm.toml"), "planning")
    rng = np.random.default_rng(0)
    states = model.initial_batch(args.n, rng)
    actions = rng.integers(model.action_space.n, size=args.n)
    singles = [tuple(s) for s in states.tolist()]
    acts = actions.tolist()
    rand = random.Random(0)
    tr, ob = model.transition, model.observation
    nxt, info = model.step_batch(states, actions, rng)
    obs = model.sample_batch(nxt, actions, rng)
    fk = tr.right.fk6

    def loop(f):
        def run(reps):
            for i in range(reps):
                f(i % args.n)

        return run

    b = args.batch

    def heuristic(*sets: str):
        file = ROOT / "problems" / "movo_2arm.toml"
        return build_model(load_problem(file, [f"planning.heuristic.options.{s}" for s in sets]),
                           "planning").heuristic  # fmt: skip

    h_plain = heuristic("reach=false")
    h_reach = heuristic("reach=true", "reach_paths=0")
    h_paths = heuristic("reach=true", "reach_paths=8")
    near = []
    for s in singles:
        ee = tr.right.fk6(s[6:12])[0][-1]
        t = list(s)
        t[0], t[1] = ee[0] + rand.uniform(-0.06, 0.06), ee[1] + rand.uniform(-0.06, 0.06)
        near.append(tuple(t))
    sb, ab, nb = states[:b], actions[:b], nxt[:b]
    rows = [
        ("right-arm FK (baseline)", per_call(loop(lambda i: fk(singles[i][6:12])), args.n), None),
        (
            "transition step",
            per_call(loop(lambda i: tr.step(singles[i], acts[i], rand)), args.n),
            per_call(lambda r: [tr.step_batch(sb, ab, rng) for _ in range(r)], 3) / b,
        ),
        (
            "observation sample",
            per_call(loop(lambda i: ob.sample(singles[i], acts[i], rand)), args.n),
            per_call(lambda r: [ob.sample_batch(nb, ab, rng) for _ in range(r)], 50) / b,
        ),
        (
            "likelihood_batch",
            per_call(
                loop(lambda i: ob.likelihood_batch(obs[i], nxt[i : i + 1], actions[i : i + 1])),
                args.n,
            ),
            per_call(lambda r: [ob.likelihood_batch(obs[0], nb, ab) for _ in range(r)], 50) / b,
        ),
        ("heuristic", per_call(loop(lambda i: h_plain.value(singles[i])), args.n), None),
        ("heuristic, reach", per_call(loop(lambda i: h_reach.value(singles[i])), args.n), None),
        ("heuristic, near", per_call(loop(lambda i: h_plain.value(near[i])), args.n), None),
        ("heuristic, reach, near", per_call(loop(lambda i: h_reach.value(near[i])), args.n), None),
        ("heuristic, paths", per_call(loop(lambda i: h_paths.value(singles[i])), args.n), None),
        ("heuristic, paths, near", per_call(loop(lambda i: h_paths.value(near[i])), args.n), None),
    ]
    base = rows[0][1]
    print(f"{'call':24} {'B=1 µs':>10} {'x FK':>7} {'B=' + str(b) + ' µs/state':>18}")
    for name, one, many in rows:
        many_s = f"{many:18.3f}" if many is not None else f"{'':18}"
        print(f"{name:24} {one:10.2f} {one / base:7.1f} {many_s}")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
