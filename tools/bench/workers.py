"""ABT's ``workers`` option: search episodes per wall-second, and the return at one wall budget.

    python tools/bench/workers.py [--problems rocksample_7_8,tag,movo_2arm]
        [--workers 1,2] [--episodes rocksample_7_8=20000,tag=10000,movo_2arm=2000]
        [--throughput-runs 2] [--time 0.1] [--runs 10] [--seed 1] [--out DIR]

Two measurements for each problem and each worker count, in one command so that the ratios
against ``workers = 1`` are taken under the same load (run it on an otherwise idle machine:
``workers = 2`` needs both cores of a 2-core machine; where several benchmarks share one
machine, hold their common lock file for the whole run: ``flock LOCKFILE python ...``):

1. **Throughput at a fixed episode budget**: ``--throughput-runs`` seeded episodes of the
   problem at ``solver.options.episodes = E`` per step (split among the workers). Every
   ``plan()`` call is timed by the wall clock; episodes per wall-second is the search episodes
   of all steps over the wall time of all ``plan()`` calls (the belief update, the world step
   and the records are left out; they are the same work for every worker count, done by each
   worker in parallel for its own belief).
2. **Return at the same wall-clock budget**: ``--runs`` seeded episodes at
   ``solver.options.planning_time = T``. One worker searches ``T`` CPU seconds in the process
   itself; with ``W`` workers each worker searches ``T`` of its own CPU at the same time, so a
   step costs about ``T`` of wall time either way (the table gives the measured wall time per
   step) and ``W T`` of CPU. Mean discounted return ± its standard error, the success rate and
   the search episodes per step.

The default worker counts are 1, 2 and every count up to ``os.cpu_count()``; more workers
than cores only share the cores. ``--out DIR`` writes ``DIR/workers.json`` with every figure
and the settings. Figures for ``docs/results/workers.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]

DEFAULT_EPISODES = {"rocksample_7_8": 20000, "tag": 10000, "movo_2arm": 2000}

#: (wall s, search episodes, planning CPU s) of every plan() call in this process.
PLANS: list[tuple[float, int, float]] = []


def _timed(plan):
    def timed_plan(self, steps_left):
        t0 = time.perf_counter()
        action, stats = plan(self, steps_left)
        PLANS.append((time.perf_counter() - t0, stats["episodes"], stats["planning_cpu_s"]))
        return action, stats

    return timed_plan


def instrument() -> None:
    """Time every plan() by the wall clock, for one worker (ABT) and for several."""
    from pyoppt.solvers.abt.parallel import ParallelABT
    from pyoppt.solvers.abt.solver import ABT

    ABT.plan = _timed(ABT.plan)  # type: ignore[method-assign]
    ParallelABT.plan = _timed(ParallelABT.plan)  # type: ignore[method-assign]


def measure(problem: str, sets: list[str], runs: int, seed: int) -> dict[str, Any]:
    from pyoppt.problem.config import load_problem
    from pyoppt.running.runner import run

    loaded = load_problem(ROOT / "problems" / f"{problem}.toml", sets)
    returns: list[float] = []
    successes: list[bool] = []
    first = len(PLANS)
    wall0 = time.perf_counter()
    run(
        loaded,
        runs=runs,
        seed=seed,
        on_episode=lambda _i, record, _s: (
            returns.append(record["discounted_return"]),
            successes.append(bool(record["success"])),
        ),
    )
    run_wall = time.perf_counter() - wall0
    plans = PLANS[first:]
    wall = sum(p[0] for p in plans)
    episodes = sum(p[1] for p in plans)
    cpu = sum(p[2] for p in plans)
    n = len(returns)
    mean = sum(returns) / n
    se = math.sqrt(sum((r - mean) ** 2 for r in returns) / (n - 1) / n) if n > 1 else 0.0
    return {
        "plans": len(plans),
        "plan_wall_s": wall,
        "plan_cpu_s": cpu,
        "search_episodes": episodes,
        "episodes_per_wall_s": episodes / wall if wall else None,
        "episodes_per_cpu_s": episodes / cpu if cpu else None,
        "wall_s_per_step": wall / len(plans) if plans else None,
        "episodes_per_step": episodes / len(plans) if plans else None,
        "returns": returns,
        "mean_return": mean,
        "se_return": se,
        "success_rate": sum(successes) / n,
        "run_wall_s": run_wall,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problems", default="rocksample_7_8,tag,movo_2arm")
    cores = os.cpu_count() or 1
    ap.add_argument(
        "--workers",
        default=",".join(str(w) for w in sorted({1, 2, *range(1, cores + 1)})),
        help="worker counts, comma-separated (default: 1, 2 and up to os.cpu_count())",
    )
    ap.add_argument(
        "--episodes",
        default=",".join(f"{k}={v}" for k, v in DEFAULT_EPISODES.items()),
        help="search episodes per step for the throughput measurement, problem=E,...",
    )
    ap.add_argument("--throughput-runs", type=int, default=2)
    ap.add_argument("--time", type=float, default=0.1, help="wall budget per step, seconds")
    ap.add_argument("--runs", type=int, default=10, help="episodes at the wall budget")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--skip-budget", action="store_true", help="throughput only")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    problems = args.problems.split(",")
    workers = [int(w) for w in args.workers.split(",")]
    budgets = dict(DEFAULT_EPISODES)
    for item in args.episodes.split(","):
        name, _, value = item.partition("=")
        budgets[name] = int(value)
    instrument()
    results: dict[str, Any] = {
        "settings": {**vars(args), "out": str(args.out) if args.out else None},
        "machine": {"cpu_count": cores, "python": platform.python_version()},
        "throughput": {},
        "budget": {},
    }
    for problem in problems:
        for w in workers:
            sets = [f"solver.options.episodes={budgets[problem]}", f"solver.options.workers={w}"]
            r = measure(problem, sets, args.throughput_runs, args.seed)
            results["throughput"][f"{problem}/{w}"] = r
            print(
                f"throughput {problem} workers={w}: {r['episodes_per_wall_s']:.0f} episodes "
                f"per wall s ({r['plans']} plans)",
                file=sys.stderr,
                flush=True,
            )
        if args.skip_budget:
            continue
        for w in workers:
            sets = [f"solver.options.planning_time={args.time}", f"solver.options.workers={w}"]
            r = measure(problem, sets, args.runs, args.seed)
            results["budget"][f"{problem}/{w}"] = r
            print(
                f"budget {problem} workers={w}: return {r['mean_return']:.2f} "
                f"± {r['se_return']:.2f}",
                file=sys.stderr,
                flush=True,
            )
    print(f"## Throughput at a fixed episode budget ({args.throughput_runs} episodes each)\n")
    print(
        "| problem | workers | episodes/step | plans | wall s/plan | episodes per wall s "
        "| ratio | episodes per CPU s |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|")
    for problem in problems:
        base = results["throughput"][f"{problem}/{workers[0]}"]["episodes_per_wall_s"]
        for w in workers:
            r = results["throughput"][f"{problem}/{w}"]
            print(
                f"| {problem} | {w} | {budgets[problem]} | {r['plans']} "
                f"| {r['wall_s_per_step']:.3f} | {r['episodes_per_wall_s']:.0f} "
                f"| {r['episodes_per_wall_s'] / base:.2f} | {r['episodes_per_cpu_s']:.0f} |"
            )
    if not args.skip_budget:
        print(f"\n## Return at {args.time} s of wall time per step ({args.runs} episodes each)\n")
        print(
            "| problem | workers | mean discounted return | success | episodes/step "
            "| wall s/step | ratio of episodes/step |"
        )
        print("|---|---:|---:|---:|---:|---:|---:|")
        for problem in problems:
            base = results["budget"][f"{problem}/{workers[0]}"]["episodes_per_step"]
            for w in workers:
                r = results["budget"][f"{problem}/{w}"]
                print(
                    f"| {problem} | {w} | {r['mean_return']:.2f} ± {r['se_return']:.2f} "
                    f"| {r['success_rate']:.0%} | {r['episodes_per_step']:.0f} "
                    f"| {r['wall_s_per_step']:.3f} | {r['episodes_per_step'] / base:.2f} |"
                )
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "workers.json").write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
