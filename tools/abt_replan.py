"""Does more search change what ABT chooses? Replan from recorded beliefs at several fixed
episode budgets and several seeds, and count the root's choices.

    python tools/abt_replan.py runs/wall_behaviour/runs/key_cells/0024 \
        --at 0:14 --at 4:12 --budgets 3500,14000,56000 --seeds 4 --compare open,wall_down,wall_up

Each ``--at EPISODE:STEP`` is one recorded step (it needs ``output.save_particles``); without
any, every step of the run whose recorded action is one of ``--actions`` is used, or with
``--run-of ACTION:N`` every step that is the N-th of ACTION in a row (a stall: ``open:5`` is the
MOVO planner's fifth wait in a row). Several run folders pool their steps; each is replanned
with its own problem file. Per budget it
prints how often each action was chosen over all beliefs and seeds, and for ``--compare A,B,..``
the mean and standard deviation of each later action's root value minus the first's, where both
were tried. The run's own problem file is used, with ``solver.options.episodes`` set to each
budget (and any ``--set``), so only the search effort differs. The wall study used it to show
that 16 times the search did not stop wall toggles from winning over waits
(studies/wall_behaviour/report.md).
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from pyoppt.problem.build import build
from pyoppt.problem.config import load_problem
from pyoppt.running.recording import read_jsonl


def recorded_steps(
    run: Path, at: list[str], actions: set[str], run_of: tuple[str, int] | None = None
) -> list[dict]:
    wanted = {tuple(int(v) for v in a.split(":")) for a in at}
    out = []
    episode, streak = None, 0
    for rec in read_jsonl(run / "steps.jsonl"):
        key = (rec["episode"], rec["step"])
        if run_of is not None:
            # the length of the run of run_of[0] that this step ends, within its episode
            if rec["action"] != run_of[0]:
                streak = 0
            else:
                streak = streak + 1 if rec["episode"] == episode else 1
            episode = rec["episode"]
        if (
            (key in wanted)
            if wanted
            else (streak == run_of[1] if run_of is not None else rec["action"] in actions)
        ):
            if not rec.get("particles"):
                sys.exit(f"{run}: episode {key[0]}, step {key[1]} has no saved particles")
            out.append(rec)
    return out


def replan(built, loaded, rec: dict, seed: int) -> dict[str, float]:
    """The root's action values after one search from the recorded belief."""
    solver, model = built.solver, built.planning
    particles = [tuple(p) for p in rec["particles"]]
    solver.reset(np.random.default_rng(seed), particles)
    solver.plan(loaded.problem.steps - rec["step"])
    best = solver.root.best_entry()
    names = model.action_space.names
    values = {names[e[2]]: e[0] for e in solver.root.entries}
    return {"_best": names[best[2]], **values}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, nargs="+", help="run folders with saved particles")
    ap.add_argument("--at", action="append", default=[], metavar="EPISODE:STEP")
    ap.add_argument(
        "--actions",
        default="wall_down,wall_up",
        help="without --at: the recorded actions whose steps to replan",
    )
    ap.add_argument(
        "--run-of",
        metavar="ACTION:N",
        help="without --at: the steps that are the N-th of ACTION in a row",
    )
    ap.add_argument("--budgets", default="3500,14000,56000", help="search episodes per plan")
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--compare", default="", help="actions whose root values to compare")
    ap.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE")
    args = ap.parse_args()
    run_of = None
    if args.run_of:
        name, _, n = args.run_of.rpartition(":")
        if not name or not n.isdigit() or int(n) < 1:
            ap.error(f"--run-of {args.run_of!r}: expected ACTION:N, N a positive whole number")
        run_of = (name, int(n))
    recs = {
        run: recorded_steps(run, args.at, set(args.actions.split(",")), run_of) for run in args.run
    }
    if not any(recs.values()):
        sys.exit(f"{', '.join(map(str, args.run))}: no recorded step matches")
    compare = [a for a in args.compare.split(",") if a]
    print(f"{sum(map(len, recs.values()))} recorded beliefs x {args.seeds} seeds")
    for budget in (int(b) for b in args.budgets.split(",")):
        chosen: Counter = Counter()
        gaps: dict[str, list[float]] = {a: [] for a in compare[1:]}
        for run, run_recs in recs.items():
            loaded = load_problem(
                run / "problem.toml", [f"solver.options.episodes={budget}", *args.set]
            )
            built = build(loaded)
            for rec in run_recs:
                for seed in range(args.seeds):
                    values = replan(built, loaded, rec, 1000 + seed)
                    chosen[values["_best"]] += 1
                    for a in compare[1:]:
                        if a in values and compare[0] in values:
                            gaps[a].append(values[a] - values[compare[0]])
        total = sum(chosen.values())
        top = ", ".join(f"{a} {n}/{total}" for a, n in chosen.most_common(6))
        print(f"budget {budget}: chosen {top}")
        for a, g in gaps.items():
            if g:
                print(
                    f"  {a} - {compare[0]}: mean {np.mean(g):+.1f}, sd {np.std(g):.1f} "
                    f"({len(g)} plans)"
                )


if __name__ == "__main__":
    main()
