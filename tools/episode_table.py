"""Tell one recorded episode step by step, as a Markdown table, from the run's records alone.

    python tools/episode_table.py RUN_DIR [--episode 0] [--dims 0,1] [--top 3]

Each row: the step, the action, the reward, the true value of the chosen state dimensions after
the step, the belief over those dimensions the step was planned from (mean ± standard deviation
of the saved particles; needs ``output.save_particles``), and the planner's top actions with
their values. Works for any problem; ``--dims`` picks the state dimensions by index.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pyoppt.running.recording import read_jsonl  # noqa: E402


def table(run_dir: Path, episode: int, dims: list[int], top: int) -> str:
    steps = [s for s in read_jsonl(run_dir / "steps.jsonl") if s["episode"] == episode]
    if not steps:
        raise SystemExit(f"no steps of episode {episode} in {run_dir / 'steps.jsonl'}")
    head = [
        "step",
        "action",
        "reward",
        "true " + ",".join(map(str, dims)),
        "belief mean ± sd",
        "planner's top actions (value, visits)",
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in steps:
        true = ", ".join(f"{s['next_state'][d]:.3f}" for d in dims)
        if "particles" in s:
            p = np.asarray(s["particles"], float)[:, dims]
            belief = ", ".join(f"{m:.3f} ± {sd:.3f}" for m, sd in zip(p.mean(0), p.std(0)))
        else:
            belief = "(not saved)"
        acts = "; ".join(
            f"{a['action']} ({a['value']:.0f}, {a['visits']})"
            for a in s["solver"]["action_values"][:top]
        )
        lines.append(
            f"| {s['step']} | {s['action']} | {s['reward']:.0f} | {true} | {belief} | {acts} |"
        )
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--episode", type=int, default=0)
    ap.add_argument("--dims", default="0,1", help="state dimensions to show, by index")
    ap.add_argument("--top", type=int, default=3)
    args = ap.parse_args()
    print(table(args.run_dir, args.episode, [int(d) for d in args.dims.split(",")], args.top))
    return 0


if __name__ == "__main__":
    sys.exit(main())
