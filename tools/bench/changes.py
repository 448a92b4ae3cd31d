"""A changing world: ABT's on_change = adapt, rebuild and ignore, and the same problem without
changes, side by side at one budget: a fixed number of search episodes per step, or CPU
seconds per step.

    python tools/bench/changes.py [--problem rocksample|tag] --runs 25 --seed 7 --episodes 1000
    python tools/bench/changes.py --problem tag --runs 25 --seed 7 --time 0.1

Each configuration is a `pyoppt run` of ``problems/rocksample_7_8_changes.toml`` (TAPIR's
changes-7-8) or ``problems/tag_changes.toml`` (TAPIR's tag-changes) with
``--set solver.options.on_change=...``, and of the same problem without changes; two run at a
time, one per core. The table gives the mean discounted return ± standard error over
every episode and over the episodes no change invalidated (TAPIR ends a run whose true state a
change made impossible), how many were invalidated, the CPU seconds spent on changes per
episode and the histories revised and deleted per episode.

The change CPU alone flatters rebuild: it only filters the belief, and the histories it throws
away are regrown by later searches, inside their planning budget. The second table sets, for
each change, the CPU each mode spent at the change beside the CPU rebuild's dropped histories
cost to grow again at the run's own search rate (histories dropped over episodes per planning
CPU second), and the histories adapt kept untouched.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import folder, mean_se, run_settings  # noqa: E402

PROBLEMS = {  # name: (with changes, without), and TAPIR's change file
    "rocksample": ("rocksample_7_8_changes.toml", "rocksample_7_8.toml", "changes-7-8"),
    "tag": ("tag_changes.toml", "tag.toml", "tag-changes"),
}


def configs(problem: str) -> dict[str, tuple[str, list[str]]]:
    changing, static, _ = PROBLEMS[problem]
    return {
        "adapt": (changing, ["solver.options.on_change=adapt"]),
        "rebuild": (changing, ["solver.options.on_change=rebuild"]),
        "ignore": (changing, ["solver.options.on_change=ignore"]),
        "without changes": (static, []),
    }


def summarise(folder: Path) -> dict:
    episodes = [json.loads(x) for x in (folder / "episodes.jsonl").read_text().splitlines()]
    steps = [json.loads(x) for x in (folder / "steps.jsonl").read_text().splitlines()]
    valid = [e["discounted_return"] for e in episodes if not e.get("invalidated_by_change")]
    changes = [s["changes"]["solver"] for s in steps if "changes" in s]
    n = max(len(episodes), 1)
    cpu = sum(e.get("planning_cpu_s", 0.0) for e in episodes)
    searched = sum(e.get("search_episodes", 0) for e in episodes)
    return {
        "n_changes": len(changes),
        "rate": searched / cpu if cpu > 0 else math.nan,
        "untouched": sum(c.get("histories_untouched", 0) for c in changes),
        "dropped": sum(c.get("histories_dropped", 0) for c in changes),
        "change_cpu_total": sum(c.get("change_cpu_s", 0.0) for c in changes),
        "all": mean_se([e["discounted_return"] for e in episodes]),
        "valid": mean_se(valid),
        "invalidated": len(episodes) - len(valid),
        "episodes": len(episodes),
        "change_cpu_s": sum(c.get("change_cpu_s", 0.0) for c in changes) / n,
        "revised": sum(c.get("histories_revised", 0) for c in changes) / n,
        "deleted": sum(c.get("histories_deleted", 0) for c in changes) / n,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=25)
    ap.add_argument("--seed", type=int, default=7)
    budget = ap.add_mutually_exclusive_group()
    budget.add_argument("--episodes", type=int, default=1000, help="search episodes per step")
    budget.add_argument("--time", type=float, help="CPU seconds per step instead")
    ap.add_argument("--out", type=Path, help="keep the runs here")
    ap.add_argument("--problem", choices=sorted(PROBLEMS), default="rocksample")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY.PATH=VALUE",
        help="a value for every setting's problem file (repeatable), as pyoppt run --set",
    )
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="pyoppt-changes-"))
    CONFIGS = configs(args.problem)
    names = list(CONFIGS)
    budget = [
        "--set",
        f"solver.options.planning_time={args.time}"
        if args.time
        else f"solver.options.episodes={args.episodes}",
    ]
    common = ["--runs", str(args.runs), "--seed", str(args.seed), *budget]
    common += [x for value in args.set for x in ("--set", value)]
    if run_settings(CONFIGS, names, out, common):
        return 1
    per_step = f"{args.time} CPU s" if args.time else f"{args.episodes} search episodes"
    print(
        f"{args.problem}, TAPIR's {PROBLEMS[args.problem][2]}, {per_step} per step, "
        f"{args.runs} episodes, seed {args.seed}"
    )
    print(
        "| on_change | return ± s.e., every episode | episodes no change invalidated | "
        "invalidated | change CPU s per episode | histories revised / deleted per episode |"
    )
    print("|---|---|---|---|---|---|")
    for name in names:
        s = summarise(folder(out, name))
        print(
            f"| {name} | {s['all'][0]:.2f} ± {s['all'][1]:.2f} | {s['valid'][0]:.2f} ± "
            f"{s['valid'][1]:.2f} | {s['invalidated']} of {s['episodes']} | "
            f"{s['change_cpu_s']:.3f} | {s['revised']:.0f} / {s['deleted']:.0f} |"
        )
    print()
    print(
        "| on_change | changes | CPU at the change, ms per change | histories untouched / "
        "dropped per change | CPU to regrow the dropped, ms per change |"
    )
    print("|---|---|---|---|---|")
    for name in ("adapt", "rebuild"):
        s = summarise(out / name)
        k = max(s["n_changes"], 1)
        regrow = 1000 * s["dropped"] / k / s["rate"] if s["dropped"] else 0.0
        print(
            f"| {name} | {s['n_changes']} | {1000 * s['change_cpu_total'] / k:.2f} | "
            f"{s['untouched'] / k:.0f} / {s['dropped'] / k:.0f} | {regrow:.2f} |"
        )
    print(f"runs in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
