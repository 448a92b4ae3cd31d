"""The wall study's measures for several sweeps side by side, part by part and cell by cell: a
run before a model change beside the runs after it, or one budget beside another.

    python studies/wall_behaviour/tools/compare_runs.py \\
        "fourth run, 1 s=studies/wall_behaviour/data/fourth_sweep" \\
        "6,300 per step=runs/fixed_budget" "0.5 s=runs/cpu_budget" \\
        --parts key_cells no_wall distance_heuristic --seeds 1 2 3

Each argument is ``LABEL=SWEEP_FOLDER``. One markdown row per part, object, start cell and
sweep: episodes, grasps, direct grasps (a CLOSE with no WALL-DOWN before it), early walls (the
first WALL-DOWN at step 0-2), walls before the first CLOSE, mean steps, the mean discounted
return ± s.e., and search episodes per step. ``--seeds`` keeps the combinations of those seeds
only (the same starts in each sweep); ``--by-start`` groups by the belief's mean an episode
started from rather than the cell its object's true start fell in. ``--totals`` gives instead one
row per sweep and object, pooled over the chosen parts and every cell (success over the map): grasps
with their 95% (Wilson) interval, and how the others ended, out of bounds or out of steps.
``--paired`` takes two sweeps run with the same seeds and pairs their episodes that started from
the same state (same part, seed, grid point, run and episode): per object, the episodes grasped
by both, by one only and by neither, with McNemar's exact test on the ones that differ. The
definitions are the study's (``pyoppt_wall_study.claims``).
"""

from __future__ import annotations

import argparse
import difflib
import math
import sys
from collections import defaultdict
from pathlib import Path

from pyoppt.lab.plots import SweepResults, wilson_interval
from pyoppt_wall_study import claims

OBJECTS = {0.8: "tube", 0.5: "ball"}


def _share(k: int, n: int) -> str:
    return f"{k}/{n}" if n else "—"


def _mean_se(values: list[float]) -> str:
    if not values:
        return "—"
    m = sum(values) / len(values)
    if len(values) < 2:
        return f"{m:.0f}"
    se = math.sqrt(sum((v - m) ** 2 for v in values) / (len(values) - 1) / len(values))
    return f"{m:.0f} ± {se:.0f}"


START = "planning.initial_belief.options.object_xy"


def rows_of(
    folder: Path, seeds: set[int] | None, by_start: bool = False
) -> dict[tuple, list[tuple[dict, claims.Episode]]]:
    """(part, object probability, cell) -> the finished episodes there, each with its row; with
    ``by_start`` the belief's mean the episode started from stands for the cell."""
    results = SweepResults.load(folder)
    out: dict[tuple, list] = defaultdict(list)
    for row in results.done:
        if seeds is not None and row.get("seed") not in seeds:
            continue
        facts = claims.problem_facts(results.problem_of(row))
        episode = claims.episode_of(row, facts) if facts is not None else None
        if episode is not None:
            where = tuple(row.get(START) or ()) if by_start else episode.cell
            out[(row.get("part") or "", episode.p, where)].append((row, episode))
    return out


def table(
    runs: list[tuple[str, Path]],
    parts: list[str] | None,
    seeds: set[int] | None,
    by_start: bool = False,
) -> str:
    read = [(label, rows_of(folder, seeds, by_start)) for label, folder in runs]
    keys = sorted({k for _label, got in read for k in got}, key=lambda k: (k[0], -k[1], k[2]))
    if parts:
        keys = sorted((k for k in keys if k[0] in parts), key=lambda k: (parts.index(k[0]),))
    lines = [
        f"| part | object | {'start (x, y)' if by_start else 'cell (row, column)'} | run | "
        "episodes | grasped | direct grasp | "
        "early wall | wall before the first CLOSE | mean steps | discounted return | "
        "search episodes per step |",
        "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for key in keys:
        part, p, cell = key
        for label, got in read:
            eps = got.get(key, [])
            if not eps:
                continue
            n = len(eps)
            es = [e for _r, e in eps]
            steps = [e.steps for e in es if e.steps is not None]
            searched = sum(r.get("search_episodes") or 0 for r, _e in eps)
            per_step = f"{searched / sum(steps):,.0f}" if steps and searched else "—"
            returns = [e.discounted_return for e in es if e.discounted_return is not None]
            lines.append(
                f"| {part} | {OBJECTS.get(p, p)} | {cell} | {label} | {n} | "
                f"{_share(sum(e.success for e in es), n)} | "
                f"{_share(sum(claims.direct_grasp(e) for e in es), n)} | "
                f"{_share(sum(claims.early_wall(e) for e in es), n)} | "
                f"{_share(sum(claims.wall_before_grasp(e) for e in es), n)} | "
                f"{sum(steps) / len(steps):.1f} | {_mean_se(returns)} | {per_step} |"
                if steps
                else f"| {part} | {OBJECTS.get(p, p)} | {cell} | {label} | {n} | — | — | — | — | — "
                f"| — | — |"
            )
    return "\n".join(lines)


def totals(runs: list[tuple[str, Path]], parts: list[str] | None, seeds: set[int] | None) -> str:
    """One row per sweep and object over the chosen parts' episodes, every cell pooled."""
    lines = [
        "| run | object | episodes | grasped | 95% interval | out of bounds | out of steps | "
        "mean steps |",
        "|---|---|---:|---:|---|---:|---:|---:|",
    ]
    for label, folder in runs:
        pooled: dict[float, list[tuple[dict, claims.Episode]]] = defaultdict(list)
        for (part, p, _cell), eps in rows_of(folder, seeds).items():
            if not parts or part in parts:
                pooled[p].extend(eps)
        for p in sorted(pooled, reverse=True):
            eps = pooled[p]
            n, k = len(eps), sum(e.success for _r, e in eps)
            lo, hi = wilson_interval(k, n)
            oob = sum(str(r.get("out_of_bounds")) == "True" for r, _e in eps)
            steps = [e.steps for _r, e in eps if e.steps is not None]
            mean_steps = f"{sum(steps) / len(steps):.1f}" if steps else "—"
            lines.append(
                f"| {label} | {OBJECTS.get(p, p)} | {n} | {k}/{n} ({k / n:.2f}) | "
                f"[{lo:.2f}, {hi:.2f}] | {oob} | {n - k - oob} | {mean_steps} |"
            )
    return "\n".join(lines)


def mcnemar_p(b: int, c: int) -> float:
    """McNemar's exact two-sided p-value for ``b`` and ``c`` discordant pairs."""
    n, k = b + c, min(b, c)
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def _paired_key(row: dict) -> tuple:
    return (
        row.get("part") or "",
        row.get("seed"),
        str(row.get(START)),
        row.get("model.grasp_probability"),
        row.get("run"),
        row.get("episode"),
    )


def paired(runs: list[tuple[str, Path]], parts: list[str] | None, seeds: set[int] | None) -> str:
    """Two sweeps' episodes paired by their start: per object, grasped by both, by one only, by
    neither, and McNemar's exact p. Pairs whose recorded start states differ are an error."""
    (la, fa), (lb, fb) = runs
    got = []
    for folder in (fa, fb):
        eps = {}
        for (part, _p, _cell), found in rows_of(folder, seeds).items():
            if not parts or part in parts:
                eps.update({_paired_key(r): (r, e) for r, e in found})
        got.append(eps)
    keys = sorted(set(got[0]) & set(got[1]), key=str)
    counts: dict[float, list[int]] = defaultdict(lambda: [0, 0, 0, 0])
    for key in keys:
        (ra, ea), (rb, eb) = got[0][key], got[1][key]
        if str(ra.get("start_state")) != str(rb.get("start_state")):
            raise SystemExit(f"error: {key} started from different states in the two sweeps")
        counts[ea.p][(not ea.success) * 2 + (not eb.success)] += 1
    lines = [
        f"| object | pairs | both | {la} only | {lb} only | neither | McNemar exact p |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    total = [0, 0, 0, 0]
    for p in sorted(counts, reverse=True):
        c = counts[p]
        total = [t + v for t, v in zip(total, c)]
        lines.append(
            f"| {OBJECTS.get(p, p)} | {sum(c)} | {c[0]} | {c[1]} | {c[2]} | {c[3]} | "
            f"{mcnemar_p(c[1], c[2]):.2g} |"
        )
    lines.append(
        f"| all | {sum(total)} | {total[0]} | {total[1]} | {total[2]} | {total[3]} | "
        f"{mcnemar_p(total[1], total[2]):.2g} |"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", metavar="LABEL=SWEEP_FOLDER")
    ap.add_argument("--parts", nargs="*", help="these parts only, in this order")
    ap.add_argument("--seeds", nargs="*", type=int, help="these combination seeds only")
    ap.add_argument(
        "--by-start",
        action="store_true",
        help="group by the belief's mean each episode started from (the part's object_xy), not "
        "by the cell of the object's true start",
    )
    ap.add_argument(
        "--totals",
        action="store_true",
        help="one row per sweep and object, pooled over the parts and cells: success over the map",
    )
    ap.add_argument(
        "--paired",
        action="store_true",
        help="two sweeps with the same seeds: their episodes paired by start, and McNemar's test",
    )
    args = ap.parse_args(argv)
    if args.paired and len(args.runs) != 2:
        print("error: --paired compares exactly two sweeps", file=sys.stderr)
        return 2
    runs = []
    for arg in args.runs:
        label, sep, folder = arg.rpartition("=")
        if not sep or not label:
            print(f"error: {arg!r} is not LABEL=SWEEP_FOLDER", file=sys.stderr)
            return 2
        if not (Path(folder) / "results.csv").is_file():
            print(f"error: {folder} holds no sweep (no results.csv)", file=sys.stderr)
            return 2
        runs.append((label, Path(folder)))
    if args.parts:
        known = {row.get("part") or "" for _l, f in runs for row in SweepResults.load(f).rows}
        for part in args.parts:
            if part not in known:
                close = difflib.get_close_matches(part, sorted(known), n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                print(
                    f"error: no sweep given has a part {part!r} (parts: "
                    f"{', '.join(sorted(known))}){hint}",
                    file=sys.stderr,
                )
                return 2
    seeds = set(args.seeds) if args.seeds else None
    if args.paired:
        print(paired(runs, args.parts, seeds))
    elif args.totals:
        print(totals(runs, args.parts, seeds))
    else:
        print(table(runs, args.parts, seeds, args.by_start))
    return 0


if __name__ == "__main__":
    sys.exit(main())
