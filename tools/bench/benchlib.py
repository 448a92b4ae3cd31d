"""What the benchmark scripts share: the mean and its standard error, and running several
settings of a problem as `pyoppt run`s two at a time, one per core (this machine has two), so
that each pair meets the same load."""

from __future__ import annotations

import math
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def mean_se(values: Sequence[float]) -> tuple[float, float]:
    """Mean and standard error of the mean (nan where undefined)."""
    n = len(values)
    if n == 0:
        return math.nan, math.nan
    m = sum(values) / n
    if n == 1:
        return m, math.nan
    return m, math.sqrt(sum((v - m) ** 2 for v in values) / (n - 1) / n)


def folder(out: Path, name: str) -> Path:
    """Where the run of the setting ``name`` keeps its records."""
    return out / name.replace(" ", "_")


def run_settings(
    settings: dict[str, tuple[str, list[str]]],
    names: Sequence[str],
    out: Path,
    common: Sequence[str],
) -> int:
    """Run each of ``names`` (``settings[name]`` = problem file under problems/, its --set
    values) with the ``common`` arguments (runs, seed, budget), two at a time. Each run's
    warnings go to ``<folder>.stderr`` beside its records rather than to the terminal. Returns
    0, or 1 after naming a run that failed."""
    for i in range(0, len(names), 2):
        procs = []
        for name in names[i : i + 2]:
            problem, sets = settings[name]
            where = folder(out, name)
            cmd = [sys.executable, "-m", "pyoppt.cli", "run", str(ROOT / "problems" / problem)]
            cmd += [*common, "--quiet", "--overwrite", "--out", str(where)]
            cmd += [x for s in sets for x in ("--set", s)]
            where.parent.mkdir(parents=True, exist_ok=True)
            err = open(where.with_name(where.name + ".stderr"), "w", encoding="utf-8")  # noqa: SIM115
            procs.append((name, err, subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err)))
        failed = False
        for name, err, proc in procs:
            failed |= proc.wait() != 0
            err.close()
            if proc.returncode:
                print(f"the run of {name!r} failed: see {err.name}", file=sys.stderr)
        if failed:
            return 1
    return 0
