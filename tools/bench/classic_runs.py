"""Run the classic benchmarks at the reference settings and tabulate them for docs/results.

    python tools/bench/classic_runs.py --runs 25 --out runs/classic [--only NAME ...]

Each configuration is one `pyoppt run` with its own records under OUT/NAME; finished ones are
skipped on a second call, so an interrupted sweep resumes. The table printed at the end (and
written to OUT/table.md) gives the mean discounted return ± standard error, steps, search
episodes per step and per CPU second.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

CONFIGS = {
    # name: (problem file, --set overrides)
    "rocksample_7_8-1000eps": ("rocksample_7_8.toml", ["solver.options.episodes=1000"]),
    "tag-1000eps": ("tag.toml", ["solver.options.episodes=1000"]),
    "rocksample_7_8-10000eps": ("rocksample_7_8.toml", ["solver.options.episodes=10000"]),
    "tag-10000eps": ("tag.toml", ["solver.options.episodes=10000"]),
    "rocksample_7_8-1s": ("rocksample_7_8.toml", ["solver.options.planning_time=1.0"]),
    "tag-1s": ("tag.toml", ["solver.options.planning_time=1.0"]),
    "rocksample_11_11-1s": ("rocksample_11_11.toml", ["solver.options.planning_time=1.0"]),
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=25)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default="runs/classic")
    ap.add_argument("--only", nargs="*", choices=sorted(CONFIGS))
    args = ap.parse_args()
    out = Path(args.out)
    rows = []
    for name in args.only or list(CONFIGS):
        problem, sets = CONFIGS[name]
        folder = out / name
        summary_file = folder / "summary.json"
        done = (
            summary_file.exists()
            and json.loads(summary_file.read_text()).get("n_episodes") == args.runs
            and "failed" not in json.loads(summary_file.read_text())
        )
        if not done:
            cmd = [
                sys.executable,
                "-m",
                "pyoppt.cli",
                "run",
                str(ROOT / "problems" / problem),
                "--runs",
                str(args.runs),
                "--seed",
                str(args.seed),
                "--out",
                str(folder),
                "--quiet",
            ] + [x for s in sets for x in ("--set", s)]
            print("running", name, flush=True)
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        s = json.loads(summary_file.read_text())
        rows.append((name, s))
    lines = [
        "| configuration | episodes | mean discounted return ± s.e. | success | steps | "
        "search episodes per step | per CPU second |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, s in rows:
        lines.append(
            f"| {name} | {s['n_episodes']} | {s['mean_discounted_return']:.2f} ± "
            f"{s['stderr_discounted_return']:.2f} | {s['success_rate']:.0%} | "
            f"{s['mean_steps']:.1f} | {s['mean_episodes_per_step']:.0f} | "
            f"{s['episodes_per_cpu_s']:.0f} |"
        )
    table = "\n".join(lines)
    print(table)
    (out / "table.md").write_text(table + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
