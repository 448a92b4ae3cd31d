"""pyoppt's ABT against TAPIR's ABT on RockSample(7,8) and Tag, side by side on this machine.

    python tools/bench/tapir_compare.py --tapir PATH/TO/tapir --time 1.0 --runs 20 --seed 1
    python tools/bench/tapir_compare.py --episodes 1000 --runs 50 --out runs/tapir_cmp

TAPIR is not part of this project: build it from its public sources (rdl-algorithm/tapir) and
give its root folder, the one holding ``problems/rocksample/simulate``, with ``--tapir DIR`` or
the ``TAPIR_DIR`` environment variable. If its libspatialindex is not a system library, put
its folder on ``LD_LIBRARY_PATH``.

For each problem the two planners run at the same time, one process each, so that the load of
the machine (two cores) falls on both alike:

- pyoppt: ``python -m pyoppt.cli run problems/<problem>.toml --runs N --seed S`` with
  ``--set solver.options.planning_time=T`` (``--time``) or
  ``--set solver.options.episodes=N`` (``--episodes``); its ``summary.json``,
  ``episodes.jsonl`` and ``steps.jsonl`` are read afterwards.
- TAPIR: ``problems/<problem>/simulate --no-load -v -r N -s S -n STEPS`` with ``-t MS -i 0``
  or ``-i N -t 0``, run in its problem folder with its ``default.cfg``. ``--no-load`` starts
  from an empty tree, as pyoppt does (the default configuration loads a policy precomputed by
  ``solve``). ``-n`` is set to the pyoppt problem's ``steps`` so both have the same horizon.
  Its standard output is parsed: ``N histories in X ms.`` for every step, and each run's
  ``Total discounted reward``, ``# of steps`` and ``Time spent on ...`` lines.

The table gives, per problem and side: the mean discounted return ± standard error, how many
runs reached a terminal state, the mean steps, search episodes (pyoppt) or histories (TAPIR)
per step and per CPU second of planning, the pyoppt / TAPIR ratio of that rate, and the CPU
per step as each side's timers and the operating system count it:

- planning CPU per step by the solver's own timer (pyoppt's step ``planning_cpu_s``, TAPIR's
  ``histories in X ms``), and the largest single step, against the budget;
- planning CPU per step as the caller times it (pyoppt's episode ``planning_cpu_s``, timed by
  the runner around ``plan()``; TAPIR's ``Time spent on policy updates``, timed by its
  simulator around ``improvePolicy``);
- all the CPU of the process (``getrusage`` of the child) per step: this adds the belief
  update, records and start-up, and for TAPIR the verbose printing this script needs.

Both budgets are CPU time (pyoppt ``time.process_time()``, TAPIR ``std::clock``). A pyoppt
search episode and a TAPIR history are the same unit of work: one descent from the current
belief with one sampled state, extended by one new node and valued by the same heuristic, and
backed up. ``--out DIR`` keeps TAPIR's output, pyoppt's run folders and
``DIR/tapir_compare.json`` with every parsed figure.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import mean_se  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]

PROBLEMS = {  # name: (pyoppt problem file, TAPIR problem folder)
    "rocksample": ("rocksample_7_8.toml", "rocksample"),
    "tag": ("tag.toml", "tag"),
}

_HISTORIES = re.compile(r"^(\d+) histories in ([-+0-9.eE]+)ms\.\s*$")
_RUN = re.compile(r"^Run #(\d+)\s*$")
_RUN_FIELDS = {
    "discounted_return": re.compile(r"^Total discounted reward: ([-+0-9.eE]+|-?nan|-?inf)\s*$"),
    "steps": re.compile(r"^# of steps: (\d+)\s*$"),
    "change_ms": re.compile(r"^Time spent on changes: ([-+0-9.eE]+)ms\s*$"),
    "improvement_ms": re.compile(r"^Time spent on policy updates: ([-+0-9.eE]+)ms\s*$"),
    "replenish_ms": re.compile(r"^Time spent replenishing particles: ([-+0-9.eE]+)ms\s*$"),
    "total_ms": re.compile(r"^Total time taken: ([-+0-9.eE]+)ms\s*$"),
}


def parse_tapir(text: str) -> list[dict]:
    """The runs in the standard output of TAPIR's ``simulate -v``, in order: for each, its
    discounted return, steps, ``histories`` and ``histories_ms`` (one entry per planning step),
    the times it reports (``change_ms``, ``improvement_ms``, ``replenish_ms``, ``total_ms``),
    whether it reached a terminal state, how many model changes it applied and the ``ERROR``
    lines it printed (a run whose true state a change made impossible ends with one)."""
    runs: list[dict] = []
    run: dict | None = None
    for line in text.splitlines():
        m = _RUN.match(line)
        if m:
            run = {
                "run": int(m.group(1)),
                "histories": [],
                "histories_ms": [],
                "terminal": False,
                "changes": 0,
                "errors": [],
            }
            runs.append(run)
            continue
        if run is None:
            continue
        m = _HISTORIES.match(line)
        if m:
            run["histories"].append(int(m.group(1)))
            run["histories_ms"].append(float(m.group(2)))
            continue
        if line.startswith("Reached a terminal state!"):
            run["terminal"] = True
        elif line.startswith("Model changing."):
            run["changes"] += 1
        elif line.startswith("ERROR"):
            run["errors"].append(line.strip())
        else:
            for key, pattern in _RUN_FIELDS.items():
                m = pattern.match(line)
                if m:
                    run[key] = int(m.group(1)) if key == "steps" else float(m.group(1))
                    break
    return [r for r in runs if "discounted_return" in r]  # a run cut short has no result


def tapir_figures(runs: list[dict], process_cpu_s: float) -> dict:
    """The comparison's figures for TAPIR from its parsed runs and the process's CPU seconds."""
    ret, se = mean_se([r["discounted_return"] for r in runs])
    histories = [h for r in runs for h in r["histories"]]
    step_s = [ms / 1000.0 for r in runs for ms in r["histories_ms"]]
    steps = sum(len(r["histories"]) for r in runs)
    n = max(steps, 1)
    planning = sum(step_s)
    return {
        "runs": len(runs),
        "return": ret,
        "stderr": se,
        "terminal": sum(r["terminal"] for r in runs),
        "steps": steps / max(len(runs), 1),
        "work per step": sum(histories) / n,
        "work per planning CPU s": sum(histories) / planning if planning else math.nan,
        "planning CPU s per step (solver)": planning / n,
        "largest step CPU s (solver)": max(step_s, default=math.nan),
        "planning CPU s per step (caller)": sum(r.get("improvement_ms", 0.0) for r in runs)
        / 1000.0
        / n,
        "process CPU s per step": process_cpu_s / n,
        "change CPU s per run": sum(r.get("change_ms", 0.0) for r in runs)
        / 1000.0
        / max(len(runs), 1),
        "runs ended by an error": sum(bool(r["errors"]) for r in runs),
    }


def pyoppt_figures(folder: Path, process_cpu_s: float) -> dict:
    """The comparison's figures for one pyoppt run folder and its process's CPU seconds."""
    summary = json.loads((folder / "summary.json").read_text())
    episodes = [json.loads(x) for x in (folder / "episodes.jsonl").read_text().splitlines()]
    steps = [json.loads(x) for x in (folder / "steps.jsonl").read_text().splitlines()]
    solver = [s["solver"] for s in steps if isinstance(s.get("solver"), dict)]
    step_s = [s.get("planning_cpu_s", 0.0) for s in solver]
    work = sum(s.get("episodes", 0) for s in solver)
    n = max(len(steps), 1)
    planning = sum(step_s)
    return {
        "runs": summary["n_episodes"],
        "return": summary["mean_discounted_return"],
        "stderr": summary.get("stderr_discounted_return"),
        "terminal": sum(bool(e.get("terminated")) for e in episodes),
        "steps": len(steps) / max(len(episodes), 1),
        "work per step": work / n,
        "work per planning CPU s": work / planning if planning else math.nan,
        "planning CPU s per step (solver)": planning / n,
        "largest step CPU s (solver)": max(step_s, default=math.nan),
        "planning CPU s per step (caller)": sum(e.get("planning_cpu_s", 0.0) for e in episodes) / n,
        "process CPU s per step": process_cpu_s / n,
    }


def _wait_cpu(proc: subprocess.Popen) -> float:
    """Wait for ``proc``; return the CPU seconds (user + system) it used."""
    _pid, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return usage.ru_utime + usage.ru_stime


def budget_args(time_s: float | None, episodes: int | None) -> tuple[list[str], list[str]]:
    """The pyoppt ``--set`` arguments and TAPIR options for one per-step budget."""
    if episodes is not None:
        return ["--set", f"solver.options.episodes={episodes}"], ["-i", str(episodes), "-t", "0"]
    assert time_s is not None
    return (
        ["--set", f"solver.options.planning_time={time_s}"],
        ["-i", "0", "-t", f"{time_s * 1000.0:g}"],
    )


def compare(problem: str, args: argparse.Namespace, tapir: Path, out: Path) -> dict:
    """Run one problem on both sides at once; return both sides' figures."""
    toml_name, tapir_name = PROBLEMS[problem]
    toml_file = ROOT / "problems" / toml_name
    horizon = tomllib.loads(toml_file.read_text())["problem"]["steps"]
    py_set, tapir_budget = budget_args(args.time, args.episodes)
    py_out = out / f"pyoppt_{problem}"
    py_cmd = [
        sys.executable,
        "-m",
        "pyoppt.cli",
        "run",
        str(toml_file),
        "--runs",
        str(args.runs),
        "--seed",
        str(args.seed),
        "--out",
        str(py_out),
        "--overwrite",
        "--quiet",
        *py_set,
    ]
    tapir_dir = tapir / "problems" / tapir_name
    tapir_log = out / f"tapir_{problem}.txt"
    tapir_cmd = [
        "./simulate",
        "--no-load",
        "-v",
        "-r",
        str(args.runs),
        "-s",
        str(args.seed),
        "-n",
        str(horizon),
        *tapir_budget,
        "--log",
        str((out / f"tapir_{problem}_histories.log").resolve()),
        *args.tapir_arg,
    ]
    if args.verbose:
        print("pyoppt:", " ".join(py_cmd), flush=True)
        print(f"TAPIR (in {tapir_dir}):", " ".join(tapir_cmd), flush=True)
    py_err = out / f"pyoppt_{problem}_stderr.txt"
    with tapir_log.open("w") as log, py_err.open("w") as err:
        py_proc = subprocess.Popen(py_cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=err)
        tapir_proc = subprocess.Popen(
            tapir_cmd, cwd=tapir_dir, stdout=log, stderr=subprocess.STDOUT
        )
        cpu = {"pyoppt": _wait_cpu(py_proc), "TAPIR": _wait_cpu(tapir_proc)}
    if py_proc.returncode:
        raise RuntimeError(f"pyoppt failed on {problem}:\n{py_err.read_text()}")
    runs = parse_tapir(tapir_log.read_text())
    if tapir_proc.returncode or len(runs) != args.runs:
        raise RuntimeError(
            f"TAPIR exited {tapir_proc.returncode} with {len(runs)} of {args.runs} runs on "
            f"{problem}; see {tapir_log}"
        )
    return {
        "commands": {"pyoppt": py_cmd, "TAPIR": tapir_cmd, "TAPIR folder": str(tapir_dir)},
        "pyoppt": pyoppt_figures(py_out, cpu["pyoppt"]),
        "TAPIR": tapir_figures(runs, cpu["TAPIR"]),
        "TAPIR runs": runs,
    }


def table(results: dict[str, dict], budget: str) -> str:
    """A markdown table of both sides' figures for every problem."""

    def fmt(v: float) -> str:
        if isinstance(v, float) and math.isnan(v):
            return "-"
        if isinstance(v, int):
            return str(v)
        if abs(v) >= 1000:
            return f"{v:,.0f}"
        return f"{v:.1f}" if abs(v) >= 10 else f"{v:.4f}"

    rows = [
        f"| problem ({budget}) | measure | pyoppt ABT | TAPIR ABT | pyoppt / TAPIR |",
        "|---|---|---|---|---|",
    ]
    for problem, r in results.items():
        p, t = r["pyoppt"], r["TAPIR"]
        rows.append(
            f"| {problem} | mean discounted return ± s.e. | {p['return']:.2f} ± "
            f"{p['stderr']:.2f} | {t['return']:.2f} ± {t['stderr']:.2f} | difference "
            f"{p['return'] - t['return']:+.2f} |"
        )
        rows.append(
            f"| | runs / reached a terminal state | {p['runs']} / {p['terminal']} | "
            f"{t['runs']} / {t['terminal']} | |"
        )
        for key, label in [
            ("steps", "steps per run"),
            ("work per step", "search episodes (pyoppt) / histories (TAPIR) per step"),
            ("work per planning CPU s", "... per CPU second of planning"),
            ("planning CPU s per step (solver)", "planning CPU s per step, solver's timer"),
            ("largest step CPU s (solver)", "largest step, solver's timer"),
            ("planning CPU s per step (caller)", "planning CPU s per step, caller's timer"),
            ("process CPU s per step", "process CPU s per step"),
        ]:
            ratio = p[key] / t[key] if key == "work per planning CPU s" and t[key] else None
            rows.append(
                f"| | {label} | {fmt(p[key])} | {fmt(t[key])} | "
                f"{'' if ratio is None else f'{ratio:.2f}'} |"
            )
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--tapir",
        type=Path,
        default=os.environ.get("TAPIR_DIR"),
        help="TAPIR's built source folder (default: $TAPIR_DIR)",
    )
    budget = ap.add_mutually_exclusive_group()
    budget.add_argument("--time", type=float, help="CPU seconds per step (default 1.0)")
    budget.add_argument("--episodes", type=int, help="search episodes / histories per step")
    ap.add_argument("--runs", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--problems", default="rocksample,tag", help="comma-separated: rocksample,tag")
    ap.add_argument("--out", type=Path, help="keep every output under this folder")
    ap.add_argument(
        "--tapir-arg",
        action="append",
        default=[],
        help="one more argument for TAPIR's simulate (repeatable)",
    )
    ap.add_argument("-v", "--verbose", action="store_true", help="print the commands")
    args = ap.parse_args(argv)
    if args.time is None and args.episodes is None:
        args.time = 1.0
    if args.tapir is None:
        ap.error("give TAPIR's folder with --tapir DIR or TAPIR_DIR")
    tapir = args.tapir.resolve()
    problems = [p.strip() for p in args.problems.split(",") if p.strip()]
    for p in problems:
        if p not in PROBLEMS:
            ap.error(f"unknown problem {p!r}; choose from {', '.join(PROBLEMS)}")
        if not (tapir / "problems" / PROBLEMS[p][1] / "simulate").exists():
            ap.error(f"no {tapir / 'problems' / PROBLEMS[p][1] / 'simulate'}: build TAPIR first")
    out = args.out or Path(tempfile.mkdtemp(prefix="pyoppt-tapir-"))
    out.mkdir(parents=True, exist_ok=True)
    label = f"{args.episodes:,} per step" if args.episodes else f"{args.time:g} s per step"
    results = {}
    for p in problems:
        if args.verbose:
            print(f"{p}: {label}, {args.runs} runs each, side by side", flush=True)
        results[p] = compare(p, args, tapir, out)
    text = table(results, label)
    print(text)
    (out / "tapir_compare.json").write_text(
        json.dumps(
            {
                "budget": label,
                "runs": args.runs,
                "seed": args.seed,
                "machine": {"cpus": os.cpu_count()},
                "results": results,
            },
            indent=1,
        )
    )
    (out / "table.md").write_text(text + "\n")
    print(f"records in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
