"""When do MOVO episodes grasp, and do they wait? A summary of `pyoppt run` records for the
step-limit question of issue 16 (docs/results/movo.md, "The step-limit effect").

For each run folder (its episodes.jsonl and steps.jsonl): grasps, the steps at which they came,
how many came in the last three steps of the limit, the first CLOSE of each episode (numbered
from 0, so the last step of 40 is 39; -1: none), episodes that ran out of steps (the limit, not
a terminal state, ended them), the CLOSEs (in all, and with the object outside the grasp window
in the true state before the step), and the waits: OPEN with the hand already open, the one
action that spends a step without moving an arm, in all and with the object in the grasp window
(true state). "Stalled" counts episodes with at least --run waits in a row with the object
outside the window. The step limit is the folder's problem.toml `problem.steps` unless --limit
gives it.

    python plugins/movo/tools/movo_step_limit.py runs/ball_far runs/ball_centre
"""

from __future__ import annotations

import argparse
import json
import tomllib
from collections import defaultdict
from pathlib import Path

from pyoppt.contracts.components import ModelContext
from pyoppt.running.recording import read_jsonl
from pyoppt_movo import compiled
from pyoppt_movo.scene import CLOSE, GRIPPER, OPEN, OX, OY
from pyoppt_movo.transition import MovoWall


class NoRecords(Exception):
    """A folder without the records this summary reads."""


def read(folder: Path) -> tuple[list[dict], dict[int, list[dict]]]:
    """The finished episodes and each one's executed steps (a line cut short by a kill and a
    step line a change invalidated, which has no action, are left out)."""
    for name in ("episodes.jsonl", "steps.jsonl"):
        if not (folder / name).is_file():
            raise NoRecords(f"{folder}: no {name} (not a pyoppt run record folder)")
    episodes = read_jsonl(folder / "episodes.jsonl")
    if not episodes:
        raise NoRecords(f"{folder}: no finished episode in episodes.jsonl")
    steps: dict[int, list[dict]] = defaultdict(list)
    for record in read_jsonl(folder / "steps.jsonl"):
        if "action_index" in record:
            steps[record["episode"]].append(record)
    return episodes, steps


def step_limit(folder: Path) -> int:
    try:
        with (folder / "problem.toml").open("rb") as f:
            return int(tomllib.load(f)["problem"]["steps"])
    except (OSError, KeyError, TypeError, ValueError) as e:  # TOMLDecodeError is a ValueError
        raise NoRecords(f"{folder}: no problem.toml with problem.steps; give --limit") from e


def summary(folder: Path, limit: int | None, run: int) -> dict:
    tr = MovoWall(MovoWall.Options(), ModelContext(problem="movo", role="planning", discount=0.95))

    def in_window(s: list[float]) -> bool:
        ee, ax, cl, _ = compiled.pose(tuple(s[6:12]))
        return tr.in_window(s[OX], s[OY], ee, ax, cl)

    episodes, steps = read(folder)
    limit = step_limit(folder) if limit is None else limit
    grasped = [e for e in episodes if e["success"]]
    stalled = waits = waits_in_window = closes = closes_outside = 0
    for e in episodes:
        longest = current = 0
        for s in steps[e["episode"]]:
            wait = s["action_index"] == OPEN and s["state"][GRIPPER] == 0
            inside = in_window(s["state"])
            if s["action_index"] == CLOSE:
                closes += 1
                closes_outside += not inside
            waits += wait
            waits_in_window += wait and inside
            current = current + 1 if wait and not inside else 0
            longest = max(longest, current)
        stalled += longest >= run
    first = [e["first_close_step"] for e in episodes]
    n = len(episodes)
    return {
        "run": str(folder),
        "episodes": n,
        "grasped": len(grasped),
        "steps_at_grasp": sorted(e["steps"] for e in grasped),
        f"grasped_in_steps_{limit - 2}_{limit}": sum(e["steps"] >= limit - 2 for e in grasped),
        "first_close": sorted(-1 if f is None else f for f in first),
        "first_close_at_last_step": sum(f == limit - 1 for f in first),
        "ran_out": sum(e["steps"] == limit and not e["terminated"] for e in episodes),
        "out_of_bounds": sum(bool(e.get("out_of_bounds")) for e in episodes),
        "closes": closes,
        "closes_with_the_object_outside_the_window": closes_outside,
        "waits": waits,
        "waits_with_the_object_in_the_window": waits_in_window,
        f"stalled_{run}_waits": stalled,
        "mean_discounted_return": round(sum(e["discounted_return"] for e in episodes) / n, 1),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("runs", nargs="+", type=Path, help="folders of pyoppt run records")
    parser.add_argument(
        "--limit", type=int, help="the problem's step limit (default: the folder's problem.toml)"
    )
    parser.add_argument("--run", type=int, default=5, help="waits in a row that count as a stall")
    args = parser.parse_args(argv)
    for folder in args.runs:
        try:
            print(json.dumps(summary(folder, args.limit, args.run)))
        except NoRecords as e:
            raise SystemExit(f"movo_step_limit: {e}") from None


if __name__ == "__main__":
    main()
