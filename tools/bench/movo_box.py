"""MOVO with a box that appears on the table: ABT's on_change = adapt, rebuild and ignore, and
the same problem without the box, side by side at one fixed budget.

    python tools/bench/movo_box.py --runs 6 --seed 1 --episodes 1000

Each configuration is a `pyoppt run` of ``problems/movo_2arm_box.toml`` with
``--set solver.options.on_change=...``; "without the box" runs ``problems/movo_2arm.toml`` with the
same solver options (``episodes``, ``reuse_tree = true``). Two run at a time, one per core. The
table gives, over the episodes: grasps, collisions of the right arm (all, and with the box),
the mean discounted and undiscounted return ± standard error, the episodes a change
invalidated (the true arm or tube inside the new box), the CPU seconds spent on the change and
the histories revised and deleted per episode, and the planning CPU per episode.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import folder, mean_se, run_settings  # noqa: E402

CONFIGS = {  # name: (problem file, extra --set values)
    "adapt": ("movo_2arm_box.toml", ["solver.options.on_change=adapt"]),
    "rebuild": ("movo_2arm_box.toml", ["solver.options.on_change=rebuild"]),
    "ignore": ("movo_2arm_box.toml", ["solver.options.on_change=ignore"]),
    "without the box": ("movo_2arm.toml", ["solver.options.reuse_tree=true"]),
}


def summarise(folder: Path) -> dict:
    episodes = [json.loads(x) for x in (folder / "episodes.jsonl").read_text().splitlines()]
    steps = [json.loads(x) for x in (folder / "steps.jsonl").read_text().splitlines()]
    changes = [s["changes"]["solver"] for s in steps if "changes" in s]
    n = max(len(episodes), 1)
    return {
        "episodes": len(episodes),
        "grasped": sum(bool(e.get("grasped")) for e in episodes),
        "collisions": sum(e.get("collisions", 0) for e in episodes),
        "box_collisions": sum(e.get("box_collisions", 0) for e in episodes),
        "discounted": mean_se([e["discounted_return"] for e in episodes]),
        "return": mean_se([e["return"] for e in episodes]),
        "invalidated": sum(bool(e.get("invalidated_by_change")) for e in episodes),
        "change_cpu_s": sum(c.get("change_cpu_s", 0.0) for c in changes) / n,
        "revised": sum(c.get("histories_revised", 0) for c in changes) / n,
        "deleted": sum(c.get("histories_deleted", 0) for c in changes) / n,
        "particles_deleted": sum(c.get("particles_deleted", 0) for c in changes) / n,
        "planning_cpu_s": sum(e.get("planning_cpu_s", 0.0) for e in episodes) / n,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=6)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--episodes", type=int, default=1000, help="search episodes per step")
    ap.add_argument("--out", type=Path, help="keep the runs here")
    ap.add_argument("--only", nargs="*", choices=sorted(CONFIGS), help="run these only")
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="pyoppt-movo-box-"))
    names = [n for n in CONFIGS if not args.only or n in args.only]
    common = ["--runs", str(args.runs), "--seed", str(args.seed)]
    if run_settings(
        CONFIGS, names, out, [*common, "--set", f"solver.options.episodes={args.episodes}"]
    ):
        return 1
    print(
        f"movo_2arm_box, {args.episodes} search episodes per step, {args.runs} episodes, "
        f"seed {args.seed}"
    )
    print(
        "| on_change | grasped | collisions (with the box) | discounted return ± s.e. | "
        "return ± s.e. | invalidated | change CPU s per episode | histories revised / deleted "
        "per episode | planning CPU s per episode |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name in names:
        s = summarise(folder(out, name))
        d, r = s["discounted"], s["return"]
        change = "—" if name == "without the box" else f"{s['change_cpu_s']:.4f}"
        hist = "—" if name == "without the box" else f"{s['revised']:.1f} / {s['deleted']:.1f}"
        print(
            f"| {name} | {s['grasped']} of {s['episodes']} | {s['collisions']} "
            f"({s['box_collisions']}) | {d[0]:.1f} ± {d[1]:.1f} | {r[0]:.0f} ± {r[1]:.0f} | "
            f"{s['invalidated']} | {change} | {hist} | {s['planning_cpu_s']:.1f} |"
        )
    print(f"runs in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
