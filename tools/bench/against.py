"""One `pyoppt run` command on this checkout and on a baseline commit, side by side.

    python tools/bench/against.py 3d393a3 -- problems/tag.toml --runs 50 \
        --set solver.options.episodes=1000

The baseline is checked out as a detached git worktree in a temporary folder (removed at the
end), and both sides run from their own source trees (``PYTHONPATH``), whatever is installed.
By default the two runs go at the same time, one per core, so that both see the same machine;
``--sequential`` runs them one after the other. The table gives, for each side, the summary
measures and the ratio current / baseline, plus two figures the summary lacks:

- process CPU s per step: all the CPU the run's process used (``getrusage`` of the child)
  over its executed steps, beside the planning CPU the solver reported, so time spent outside
  the planning timer shows;
- model steps per search episode, where the solver reports tree depths (ABT's ``depth``).

``--json FILE`` writes both summaries and the table's figures.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def source_path(tree: Path) -> str:
    """PYTHONPATH for running pyoppt and its bundled plugins from the source tree ``tree``:
    the tree itself, ``plugins/`` (the older layout) and each plugin's own folder, and its
    ``src/`` where it has one."""
    parts = [tree, tree / "plugins"]
    plugins = tree / "plugins"
    if plugins.is_dir():
        for d in sorted(plugins.iterdir()):
            parts += [d, d / "src"]
    return os.pathsep.join(str(p) for p in parts if p.is_dir())


def run_side(tree: Path, args: list[str], out: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=source_path(tree))
    env.pop("PYTHONHASHSEED", None)
    cmd = [sys.executable, "-m", "pyoppt.cli", "run", *args, "--out", str(out), "--quiet"]
    return subprocess.Popen(
        cmd, env=env, cwd=tree, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )


def wait_cpu(proc: subprocess.Popen) -> float:
    """Wait for ``proc``; return the CPU seconds (user + system) it used."""
    _pid, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return usage.ru_utime + usage.ru_stime


def figures(out: Path, cpu: float) -> dict:
    summary = json.loads((out / "summary.json").read_text())
    steps = [json.loads(line) for line in (out / "steps.jsonl").read_text().splitlines()]
    depths = [s["solver"].get("depth") for s in steps if isinstance(s.get("solver"), dict)]
    planning = [
        s["solver"].get("planning_cpu_s", 0.0) for s in steps if isinstance(s.get("solver"), dict)
    ]
    n = max(len(steps), 1)
    return {
        "episodes": summary["n_episodes"],
        "return": summary["mean_discounted_return"],
        "stderr": summary.get("stderr_discounted_return"),
        "success": summary.get("success_rate"),
        "steps": summary.get("mean_steps"),
        "search episodes per step": summary.get("mean_episodes_per_step"),
        "search episodes per CPU s": summary.get("episodes_per_cpu_s"),
        "planning CPU s per step": sum(planning) / n,
        "process CPU s per step": cpu / n,
        "deepest level per step": (
            sum(d for d in depths if d is not None) / len(depths)
            if depths and None not in depths
            else None
        ),
    }


def table(base: dict, cur: dict, base_name: str) -> str:
    def fmt(v) -> str:
        if v is None:
            return "-"
        if isinstance(v, float):
            return f"{v:,.4g}" if abs(v) < 1000 else f"{v:,.0f}"
        return str(v)

    rows = [
        f"| measure | baseline {base_name} | this checkout | this / baseline |",
        "|---|---|---|---|",
    ]
    for key in base:
        b, c = base[key], cur[key]
        if key == "return":
            bs = f"{b:.2f} ± {base['stderr']:.2f}" if base["stderr"] is not None else f"{b:.2f}"
            cs = f"{c:.2f} ± {cur['stderr']:.2f}" if cur["stderr"] is not None else f"{c:.2f}"
            diff = c - b
            se = math.hypot(base["stderr"] or 0.0, cur["stderr"] or 0.0)
            rows.append(
                f"| mean discounted return ± s.e. | {bs} | {cs} | difference "
                f"{diff:+.2f} ({diff / se:+.1f} s.e.) |"
                if se
                else f"| mean discounted return | {bs} | {cs} | {diff:+.2f} |"
            )
            continue
        if key == "stderr":
            continue
        ratio = (
            f"{c / b:.3f}"
            if isinstance(b, (int, float)) and isinstance(c, (int, float)) and b
            else "-"
        )
        rows.append(f"| {key} | {fmt(b)} | {fmt(c)} | {ratio} |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if "--" not in argv:
        print(
            "usage: against.py BASELINE [--sequential] [--json FILE] -- PYOPPT-RUN-ARGS",
            file=sys.stderr,
        )
        return 2
    cut = argv.index("--")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("baseline", help="a commit of this repository, or a source folder")
    ap.add_argument("--sequential", action="store_true")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--keep", type=Path, help="keep both run folders under this folder")
    opts = ap.parse_args(argv[:cut])
    run_args = argv[cut + 1 :]
    work = Path(tempfile.mkdtemp(prefix="pyoppt-against-"))
    worktree = None
    try:
        if Path(opts.baseline).is_dir():
            base_tree = Path(opts.baseline).resolve()
        else:
            worktree = work / "baseline-src"
            subprocess.run(
                [
                    "git",
                    "-C",
                    str(ROOT),
                    "worktree",
                    "add",
                    "--detach",
                    "--quiet",
                    str(worktree),
                    opts.baseline,
                ],
                check=True,
            )
            base_tree = worktree
        # Problem files given relative to this checkout mean the same file in the baseline.
        outs = {
            "baseline": (opts.keep or work) / "baseline",
            "current": (opts.keep or work) / "current",
        }
        for out in outs.values():
            if out.exists():
                shutil.rmtree(out)
        cpu = {}
        sides = [("baseline", base_tree), ("current", ROOT)]
        if opts.sequential:
            for name, tree in sides:
                proc = run_side(tree, run_args, outs[name])
                cpu[name] = wait_cpu(proc)
                if proc.returncode:
                    print(f"{name} run failed:\n{proc.stderr.read()}", file=sys.stderr)
                    return 1
        else:
            procs = {name: run_side(tree, run_args, outs[name]) for name, tree in sides}
            for name, proc in procs.items():
                cpu[name] = wait_cpu(proc)
            for name, proc in procs.items():
                if proc.returncode:
                    print(f"{name} run failed:\n{proc.stderr.read()}", file=sys.stderr)
                    return 1
        base, cur = (figures(outs[n], cpu[n]) for n in ("baseline", "current"))
        print("pyoppt run " + " ".join(run_args))
        print(table(base, cur, opts.baseline))
        if opts.json:
            opts.json.write_text(
                json.dumps(
                    {
                        "baseline": opts.baseline,
                        "args": run_args,
                        "figures": {"baseline": base, "current": cur},
                    },
                    indent=1,
                )
            )
        return 0
    finally:
        if worktree is not None:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(worktree)],
                check=False,
            )
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    raise SystemExit(main())
