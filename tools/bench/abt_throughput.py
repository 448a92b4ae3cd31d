"""ABT episodes per CPU second, and the share of planning time that is the solver's own.

    python tools/bench/abt_throughput.py [--problems rocksample_7_8,tag] [--episodes 5000]
                                         [--steps 5]

For each problem it plans the first ``--steps`` steps of one seeded episode with a fixed number
of search episodes, and runs the same planning twice:

1. as is, timed: ABT's episodes per CPU second;
2. with the composed step and the heuristic wrapped to record their inputs; those recorded calls
   are then replayed, timed, in a bare loop. That is the baseline: the model's cost alone.

The solver's overhead is (1) minus (2). The table prints both side by side with their ratio.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def plan_steps(loaded, steps: int, wrap: bool):
    from pyoppt.problem.build import build

    built = build(loaded)
    model, solver = built.planning, built.solver
    calls_step, calls_h = [], []
    if wrap:
        step, h = model.simulate, model.heuristic_value

        def rec_step(s, a, rand):
            calls_step.append((s, a))
            return step(s, a, rand)

        def rec_h(s):
            calls_h.append(s)
            return h(s)

        model.simulate, model.heuristic_value = rec_step, rec_h
    world = built.execution
    from pyoppt.running.runner import episode_streams

    start, plan_rng, world_rand = episode_streams(1, 0)
    state = world.state_space.to_single(world.initial_batch(1, start)[0])
    solver.reset(plan_rng)
    cpu = 0.0
    n = 0
    for t in range(steps):
        t0 = time.process_time()
        a, stats = solver.plan(loaded.problem.steps - t)
        cpu += time.process_time() - t0
        n += stats["episodes"]
        state, o, r, term, _ = world.simulate(state, a, world_rand)
        if term:
            break
        solver.update(a, o)
    return cpu, n, calls_step, calls_h, model


def replay(model, calls_step, calls_h) -> float:
    import random

    step, h = model.simulate, model.heuristic_value
    rand = random.Random(0)
    t0 = time.process_time()
    for s, a in calls_step:
        step(s, a, rand)
    for s in calls_h:
        h(s)
    return time.process_time() - t0


def main() -> int:
    from pyoppt.problem.config import load_problem

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", default="rocksample_7_8,tag")
    ap.add_argument("--episodes", type=int, default=5000)
    ap.add_argument("--steps", type=int, default=5)
    args = ap.parse_args()
    rows = []
    for name in args.problems.split(","):
        loaded = load_problem(
            ROOT / "problems" / f"{name}.toml", [f"solver.options.episodes={args.episodes}"]
        )
        cpu, n, _, _, _ = plan_steps(loaded, args.steps, wrap=False)
        _, n2, calls_step, calls_h, model = plan_steps(loaded, args.steps, wrap=True)
        # The wrapped run records its inputs; the timed replay uses the unwrapped functions.
        from pyoppt.problem.build import build

        model = build(loaded).planning
        model_cpu = replay(model, calls_step, calls_h)
        rows.append((name, n, cpu, len(calls_step), len(calls_h), model_cpu))
    print(
        f"{'problem':16} {'episodes':>9} {'ABT eps/CPU s':>14} {'model calls':>12} "
        f"{'model-only CPU s':>17} {'ABT CPU s':>10} {'solver share':>13}"
    )
    for name, n, cpu, ns, nh, mc in rows:
        print(
            f"{name:16} {n:9d} {n / cpu:14.0f} {ns + nh:12d} {mc:17.3f} {cpu:10.3f} "
            f"{(cpu - mc) / cpu:13.1%}"
        )
    print("solver share = (ABT CPU - model-only CPU) / ABT CPU, the same calls replayed bare")
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
