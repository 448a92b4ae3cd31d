"""How many arm actions does the grasp window really take, where the heuristic's ``reach``
count stops at "3 or more"? The evidence behind the option ``reach_offset``.

Beyond two actions the heuristic counts max(3, d / step_length + reach_offset), d its window
distance. For the true states of recorded runs with the hand open and d / step_length at most
--max-length, this prints the exact count (:func:`pyoppt_movo.compiled.actions_to_window`, up
to --k-max actions; more is shown as "> k_max"), grouped by d / step_length, and for each offset
of --offsets the mean absolute error of the heuristic's count against the exact one over the
states whose exact count is 3 or more (where it is more than --k-max, the least the error can
be). Each run's own problem file is used, with any --set.

    python plugins/movo/tools/movo_reach_counts.py runs/reach/runs/map/00* --offsets 0,1,2,3
"""

from __future__ import annotations

import argparse
import math
import statistics
from collections import defaultdict
from pathlib import Path

import numpy as np

from pyoppt.problem.build import build_model
from pyoppt.problem.config import load_problem
from pyoppt.running.recording import read_jsonl
from pyoppt_movo import compiled
from pyoppt_movo.scene import GRIPPER, OX, OY


def counts(run: Path, max_length: float, k_max: int, sets: list[str]) -> list[tuple[float, int]]:
    """(d / step_length, exact count) of ``run``'s recorded true states with the hand open and
    d / step_length at most ``max_length``."""
    h = build_model(load_problem(run / "problem.toml", sets), "planning").heuristic
    if not getattr(h.options, "reach", False):
        raise SystemExit(f"{run}: the heuristic is not movo_markov_chain with reach on")
    out = []
    for rec in read_jsonl(run / "steps.jsonl"):
        if "action" not in rec:
            continue
        s = tuple(rec["state"])
        if s[GRIPPER]:
            continue
        length = h.approach_distance(s) / h.options.step_length
        if length > max_length:
            continue
        q = np.array(s[6:12], float)
        n = compiled.actions_to_window(q, s[OX], s[OY], h._win, h._lo6, h._hi6, k_max)
        out.append((length, int(n)))
    return out


def heuristic_count(length: float, exact_two: int, offset: float) -> float:
    """What ``reach`` counts for a state whose exact count is ``exact_two`` (0-2, or 3 for
    more) at d / step_length ``length``."""
    return float(exact_two) if exact_two < 3 else max(3.0, length + offset)


def errors(rows: list[tuple[float, int]], k_max: int, offsets: list[float]) -> dict[float, float]:
    """Mean absolute error of the heuristic's count, for each offset, over the states whose
    exact count is 3 or more. Where it is more than ``k_max``, only k_max + 1 is known, and
    the error is counted as the least it can be: what the heuristic's count falls short of
    k_max + 1 (0 if it does not)."""
    far = [(length, n) for length, n in rows if n >= 3]
    if not far:
        return {}

    def error(length: float, n: int, off: float) -> float:
        h = heuristic_count(length, 3, off)
        return abs(h - n) if n <= k_max else max(0.0, k_max + 1 - h)

    return {off: statistics.fmean(error(length, n, off) for length, n in far) for off in offsets}


def table(rows: list[tuple[float, int]], k_max: int) -> list[str]:
    """One line per unit of d / step_length: states, and how many need each count."""
    by: dict[int, list[int]] = defaultdict(list)
    for length, n in rows:
        by[math.floor(length)].append(n)
    head = "d/L      states  " + "  ".join(f"{k:>4}" for k in range(k_max + 1)) + f"  >{k_max:<3}"
    lines = [head]
    for b in sorted(by):
        ns = by[b]
        more = sum(n > k_max for n in ns)
        cells = "  ".join(f"{ns.count(k):>4}" for k in range(k_max + 1)) + f"  {more:>4}"
        lines.append(f"{b}-{b + 1:<5} {len(ns):>7}  {cells}")
    return lines


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", type=Path, nargs="+", help="run folders with steps.jsonl")
    ap.add_argument("--max-length", type=float, default=7.0, help="largest d / step_length")
    ap.add_argument("--k-max", type=int, default=6, help="most actions tried (7**6 steps at 6)")
    ap.add_argument("--offsets", default="0,1,2,3", help="reach_offset values to score")
    ap.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE")
    args = ap.parse_args(argv)
    rows = [r for run in args.runs for r in counts(run, args.max_length, args.k_max, args.set)]
    if not rows:
        raise SystemExit("no recorded state has the hand open within --max-length")
    print(f"{len(rows)} states with the hand open, d / step_length <= {args.max_length:g}")
    print("\n".join(table(rows, args.k_max)))
    far = [(length, n) for length, n in rows if 3 <= n <= args.k_max]
    if far:
        gap = statistics.fmean(n - length for length, n in far)
        print(f"exact count 3-{args.k_max}: {len(far)} states, mean (count - d/L) {gap:+.2f}")
    censored = sum(n > args.k_max for _, n in rows)
    print(f"more than {args.k_max}: {censored} states (scored at the least error they can have)")
    for off, err in errors(rows, args.k_max, [float(x) for x in args.offsets.split(",")]).items():
        print(f"reach_offset {off:g}: mean |heuristic count - exact| {err:.2f}")


if __name__ == "__main__":
    main()
