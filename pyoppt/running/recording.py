"""Run records, written as the run goes.

A run folder holds:

- ``steps.jsonl``: one JSON line per executed step, appended and flushed at once, so that a run
  killed at any moment leaves every completed step readable;
- ``episodes.jsonl``: one line per finished episode;
- ``summary.json``: the figures over the finished episodes, rewritten atomically after each one;
- ``problem.toml``: the resolved problem file; ``versions.json``: the plugin packages used.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np


def _default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (set, frozenset)):
        return sorted(obj)
    raise TypeError(f"cannot record {type(obj).__name__}")


def dumps(record: dict) -> str:
    return json.dumps(record, default=_default, separators=(",", ":"), allow_nan=True)


class JsonLines:
    """An append-only JSON-lines file, flushed after every line."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._f = open(path, "a", encoding="utf-8", buffering=1)

    def write(self, record: dict) -> None:
        self._f.write(dumps(record) + "\n")
        self._f.flush()

    def close(self) -> None:
        self._f.close()


def write_json_atomic(path: Path, data: Any) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, default=_default, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def write_jsonl_atomic(path: Path, records: Iterable[dict]) -> None:
    """Replace a JSON-lines file whole (tools that rewrite records), in the format the runner
    appends them in; a kill leaves the old file or the new one, never a mix."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        for rec in records:
            f.write(dumps(rec) + "\n")
    os.replace(tmp, path)


def read_jsonl(path: str | Path) -> list[dict]:
    """Every complete line of a JSON-lines file; a line cut short by a kill is skipped."""
    out = []
    with open(path, encoding="utf-8") as f:
        for line in f:
            if not line.endswith("\n"):
                break
            out.append(json.loads(line))
    return out


def summarise(episodes: Iterable[dict]) -> dict:
    eps = list(episodes)
    n = len(eps)
    if n == 0:
        return {"n_episodes": 0}
    dr = np.array([e["discounted_return"] for e in eps], float)
    steps = np.array([e["steps"] for e in eps], float)
    se = float(dr.std(ddof=1) / math.sqrt(n)) if n > 1 else float("nan")
    planning = [e["planning_cpu_s"] for e in eps]
    n_search = [e["search_episodes"] for e in eps]
    total_cpu = float(sum(planning))
    return {
        "n_episodes": n,
        "mean_discounted_return": float(dr.mean()),
        "stderr_discounted_return": se,
        "mean_return": float(np.mean([e["return"] for e in eps])),
        "success_rate": float(np.mean([bool(e["success"]) for e in eps])),
        "mean_steps": float(steps.mean()),
        "mean_episodes_per_step": float(sum(n_search) / max(steps.sum(), 1)),
        "episodes_per_cpu_s": float(sum(n_search) / total_cpu) if total_cpu > 0 else None,
        "planning_cpu_s": total_cpu,
    }


class RunRecorder:
    """Writes one run's folder. ``out=None`` records nothing but still summarises."""

    def __init__(self, out: Path | None) -> None:
        self.out = out
        self.episodes: list[dict] = []
        self._steps: JsonLines | None = None
        self._eps: JsonLines | None = None
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            for name in ("steps.jsonl", "episodes.jsonl", "summary.json"):
                (out / name).unlink(missing_ok=True)
            self._steps = JsonLines(out / "steps.jsonl")
            self._eps = JsonLines(out / "episodes.jsonl")

    def write_problem(self, toml_text: str, versions: dict[str, str]) -> None:
        if self.out is not None:
            (self.out / "problem.toml").write_text(toml_text, encoding="utf-8")
            write_json_atomic(self.out / "versions.json", versions)

    def step(self, record: dict) -> None:
        if self._steps is not None:
            self._steps.write(record)

    def episode(self, record: dict) -> dict:
        self.episodes.append(record)
        summary = summarise(self.episodes)
        if self._eps is not None and self.out is not None:
            self._eps.write(record)
            write_json_atomic(self.out / "summary.json", summary)
        return summary

    def finish(self, extra: dict | None = None) -> dict:
        summary = summarise(self.episodes)
        if extra:
            summary.update(extra)
        if self.out is not None:
            write_json_atomic(self.out / "summary.json", summary)
        for lines in (self._steps, self._eps):
            if lines is not None:
                lines.close()
        return summary
