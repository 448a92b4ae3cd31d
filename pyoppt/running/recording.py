"""Run records, written as the run goes.

A run folder holds:

- ``steps.jsonl``: one JSON line per executed step, appended and flushed at once, so that a run
  killed at any moment leaves every completed step readable;
- ``episodes.jsonl``: one line per finished episode;
- ``summary.json``: the figures over the finished episodes, rewritten atomically after each one;
- ``problem.toml``: the resolved problem file; ``versions.json``: the plugin packages used.

Every file is standard JSON that strict readers accept: a NaN or infinite number is written as
``null``. A folder that cannot hold the records, or a write that fails (a full disk), is a
:class:`~pyoppt.contracts.errors.RecordsError` with one line saying which file and why; the
lines written before it stay readable.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from pyoppt.contracts.errors import RecordsError

#: The files of a run folder that hold an earlier run's records.
RECORD_FILES: tuple[str, ...] = ("steps.jsonl", "episodes.jsonl", "summary.json")


def _default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (set, frozenset)):
        return sorted(obj)
    raise TypeError(
        f"cannot record a {type(obj).__name__} value: records hold numbers, strings, "
        "booleans, None, lists and dicts"
    )


def _strict(obj: Any) -> Any:
    """``obj`` with every NaN and infinite number replaced by ``None``."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_strict(v) for v in obj]
    if isinstance(obj, (np.generic, np.ndarray, set, frozenset)):
        return _strict(_default(obj))
    return obj


def _json(data: Any, **kw: Any) -> str:
    """Standard JSON (no ``NaN``, ``Infinity``): non-finite numbers become ``null``."""
    try:
        return json.dumps(data, default=_default, allow_nan=False, **kw)
    except ValueError:  # a non-finite number somewhere: the rare case pays for the walk
        return json.dumps(_strict(data), default=_default, allow_nan=False, **kw)


def dumps(record: dict) -> str:
    return _json(record, separators=(",", ":"))


def _open_append(path: Path):
    """The file object a JSON-lines file appends through (tests replace it to fill a disk)."""
    return open(path, "a", encoding="utf-8", buffering=1)


class JsonLines:
    """An append-only JSON-lines file, flushed after every line."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._f = _open_append(path)

    def write(self, record: dict) -> None:
        line = dumps(record) + "\n"  # a value that cannot be recorded fails before a write
        self._f.write(line)
        self._f.flush()

    def close(self) -> None:
        """Close the file; a flush that fails again (a full disk) is not raised twice."""
        try:
            self._f.close()
        except OSError:
            pass


def write_json_atomic(path: Path, data: Any) -> None:
    """Replace ``path`` with ``data`` as JSON: a kill or a failed write leaves the old file."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    try:
        tmp.write_text(_json(data, indent=2) + "\n", encoding="utf-8")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_jsonl_atomic(path: Path, records: Iterable[dict]) -> None:
    """Replace a JSON-lines file whole (tools that rewrite records), in the format the runner
    appends them in; a kill leaves the old file or the new one, never a mix."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            for rec in records:
                f.write(dumps(rec) + "\n")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _reason(exc: OSError) -> str:
    return exc.strerror if exc.strerror else f"{type(exc).__name__}: {exc}"


def check_out(out: Path) -> None:
    """Raise a RecordsError when ``out`` cannot become a run folder: it is a file, it lies
    under a file, or the folder that would hold it is not writable. Creates nothing."""
    if out.exists() and not out.is_dir():
        raise RecordsError(f"cannot write the records to {out}: it is a file, not a folder")
    here = out
    while not here.exists():
        if here.parent == here:
            break
        here = here.parent
    if here != out and not here.is_dir():
        raise RecordsError(
            f"cannot write the records to {out}: {here} is a file, so no folder can be made "
            "under it"
        )
    if not os.access(here, os.W_OK | os.X_OK):
        raise RecordsError(f"cannot write the records to {out}: {here} is read-only")


def earlier_records(out: Path) -> str | None:
    """What earlier records ``out`` holds (``"episodes.jsonl: 4 episodes, ..."``), or ``None``."""
    if not out.is_dir():
        return None
    found = []
    for name in RECORD_FILES:
        path = out / name
        if not path.exists():
            continue
        if name.endswith(".jsonl"):
            try:
                with open(path, "rb") as f:
                    n = sum(1 for _ in f)
            except OSError:
                n = -1
            what = {"steps.jsonl": "step", "episodes.jsonl": "episode"}[name]
            found.append(f"{name}: {n} {what}{'s' if n != 1 else ''}" if n >= 0 else name)
        else:
            found.append(name)
    return ", ".join(found) if found else None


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
        "metrics": _metric_means(eps),
        "counts": _metric_counts(eps),
    }


#: The fields every episode record has; the others come from the problem's components.
STANDARD_FIELDS = frozenset(
    {
        "run",
        "episode",
        "discounted_return",
        "return",
        "steps",
        "success",
        "terminated",
        "planning_cpu_s",
        "search_episodes",
        "start_state",
        "invalidated_by_change",
    }
)


def _metric_means(eps: list[dict]) -> dict[str, float]:
    """The mean per episode of each number the problem's own components add to the records
    (a yes/no one as a share), over the episodes where it applies (not None)."""
    out: dict[str, float] = {}
    keys = [k for k in dict.fromkeys(k for e in eps for k in e) if k not in STANDARD_FIELDS]
    for key in keys:
        values = [e.get(key) for e in eps]
        numbers = [float(v) for v in values if isinstance(v, (bool, int, float)) and v == v]
        if numbers and all(v is None or isinstance(v, (bool, int, float)) for v in values):
            out[key] = sum(numbers) / len(numbers)
    return out


def _metric_counts(eps: list[dict]) -> dict[str, dict[str, float]]:
    """The same numbers as counts, for the summary to say what a run did in the problem's own
    terms ("grasped in 5 of 6 episodes, 3 collisions in all"): for a yes/no metric, the
    episodes where it held (``yes``); for a whole-number one, its ``total``; each with the
    ``episodes`` it applies to. Metrics with fractions (a step index's mean, say) have none."""
    out: dict[str, dict[str, float]] = {}
    means = _metric_means(eps)
    for key in means:
        values = [e.get(key) for e in eps]
        present = [v for v in values if v is not None and v == v]
        if all(isinstance(v, bool) for v in present):
            out[key] = {"episodes": len(present), "yes": sum(bool(v) for v in present)}
        elif all(isinstance(v, int) for v in present) and not key.endswith("_step"):
            out[key] = {"episodes": len(present), "total": sum(present)}
    return out


class RunRecorder:
    """Writes one run's folder. ``out=None`` records nothing but still summarises.

    Earlier records in ``out`` are replaced (the command line refuses such a folder unless
    given ``--overwrite``; a sweep resumes a combination into its own folder). A folder that
    cannot be made or written raises a RecordsError; so does a write that fails during the
    run (``during_run``), after which every line written before it is intact.
    """

    def __init__(self, out: Path | None, about: dict | None = None) -> None:
        self.out = out
        #: Put into every summary (what success means for the problem, say).
        self.about = dict(about or {})
        self.episodes: list[dict] = []
        self._steps: JsonLines | None = None
        self._eps: JsonLines | None = None
        if out is not None:
            try:
                out.mkdir(parents=True, exist_ok=True)
                for name in RECORD_FILES:
                    (out / name).unlink(missing_ok=True)
                self._steps = JsonLines(out / "steps.jsonl")
                self._eps = JsonLines(out / "episodes.jsonl")
            except OSError as exc:
                self.close()
                raise RecordsError(
                    f"cannot write the records to {out}: {_where(exc, out)}{_reason(exc)}"
                ) from exc

    def write_problem(self, toml_text: str, versions: dict[str, str]) -> None:
        if self.out is not None:
            try:
                (self.out / "problem.toml").write_text(toml_text, encoding="utf-8")
                write_json_atomic(self.out / "versions.json", versions)
            except OSError as exc:
                raise RecordsError(
                    f"cannot write the records to {self.out}: {_where(exc, self.out)}{_reason(exc)}"
                ) from exc

    def step(self, record: dict) -> None:
        if self._steps is not None:
            self._write(self._steps, record)

    def episode(self, record: dict) -> dict:
        self.episodes.append(record)
        summary = {**summarise(self.episodes), **self.about}
        if self._eps is not None and self.out is not None:
            self._write(self._eps, record)
            self._summary(summary)
        return summary

    def finish(self, extra: dict | None = None, *, quiet: bool = False) -> dict:
        """Write the final summary and close the files. ``quiet``: after a failure, a summary
        that cannot be written (the disk is full) leaves the last one and raises nothing."""
        summary = {**summarise(self.episodes), **self.about}
        if extra:
            summary.update(extra)
        try:
            if self.out is not None:
                self._summary(summary)
        except RecordsError:
            if not quiet:
                raise
        finally:
            self.close()
        return summary

    def close(self) -> None:
        for lines in (self._steps, self._eps):
            if lines is not None:
                lines.close()

    def _write(self, lines: JsonLines, record: dict) -> None:
        try:
            lines.write(record)
        except OSError as exc:
            raise RecordsError(
                f"writing {lines.path} failed",
                during_run=True,
                reason=_reason(exc),
                kept="every line written before it is kept",
            ) from exc

    def _summary(self, summary: dict) -> None:
        assert self.out is not None
        path = self.out / "summary.json"
        try:
            write_json_atomic(path, summary)
        except OSError as exc:
            raise RecordsError(
                f"writing {path} failed",
                during_run=True,
                reason=_reason(exc),
                kept="the summary written before it is kept",
            ) from exc


def _where(exc: OSError, out: Path) -> str:
    """``"x.jsonl: "`` when the error names a file inside ``out``."""
    name = getattr(exc, "filename", None)
    if name is None or Path(name) == out:
        return ""
    return f"{Path(name).name}: "
