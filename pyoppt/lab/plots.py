"""Figures and tables of a sweep: ``pyoppt plot SWEEP_DIR [--out DIR]``.

The core reads a sweep folder (``sweep.json``, ``results.csv`` and the combinations' folders under
``runs/``) into a :class:`SweepResults` and draws what any sweep can show: for every grid key
that takes more than one value, and for all such keys together, the success rate and the mean
discounted return of each group of episodes with 95% intervals (bars in ``by_*.png``, numbers in
``summary.csv`` and ``summary.md``). Figures of one problem come from plugins, through the
``pyoppt_sweep_figures`` hook; the core knows no problem.

Statistics (see :func:`wilson_interval` and :func:`mean_interval`): a success rate gets the
Wilson score interval, a mean the Student-t interval, both at 95%. Episodes of one combination
are counted as independent draws, as the runner seeds them independently.

Figures use Matplotlib's Agg canvas directly (no ``pyplot`` state), so they can be drawn in any
process, with or without a display.
"""

from __future__ import annotations

import csv
import json
import math
import re
import shlex
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

#: The normal quantile of a two-sided 95% interval.
Z95 = 1.959963984540054

#: results.csv columns kept as text (identifiers and messages, never numbers).
TEXT_COLUMNS = frozenset({"combination", "part", "status", "error", "run"})
#: Columns the sweep writes before the grid values.
BASE_COLUMNS = ("combination", "seed", "status", "part")
#: The first columns that can follow the grid values: episode fields, or a failure's error.
AFTER_GRID = frozenset(
    {"run", "episode", "discounted_return", "return", "steps", "success", "error"}
)


class SweepFolderError(Exception):
    """A sweep folder that cannot be plotted: the message says what is missing and what to do."""


# Statistics ----------------------------------------------------------------------------------
def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion ``successes / n`` (95% by default).

    With ``p = successes / n``::

        centre = (p + z^2 / (2n)) / (1 + z^2 / n)
        half   = z / (1 + z^2 / n) * sqrt(p (1 - p) / n + z^2 / (4 n^2))

    Unlike the normal (Wald) interval it stays inside [0, 1] and does not collapse to a point at
    0 or n successes, which matters for the small counts of one start cell. Raises
    ``ValueError`` unless ``0 <= successes <= n`` and ``n >= 1``.
    """
    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n and n >= 1, got {successes} of {n}")
    p = successes / n
    z2 = z * z
    denom = 1 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def _t_central(t: float, df: int) -> float:
    """P(|T| < t) for Student's t with integer ``df``, by the finite series in theta = atan(t /
    sqrt(df)) (even df: sin(theta) times a series in cos^2; odd df: (2 / pi)(theta + ...))."""
    theta = math.atan(t / math.sqrt(df))
    c2 = math.cos(theta) ** 2
    total, term = 1.0, 1.0
    if df % 2 == 0:
        for k in range(1, (df - 2) // 2 + 1):
            term *= (2 * k - 1) / (2 * k) * c2
            total += term
        return math.sin(theta) * total
    if df == 1:
        return 2 * theta / math.pi
    for k in range(1, (df - 3) // 2 + 1):
        term *= (2 * k) / (2 * k + 1) * c2
        total += term
    return 2 / math.pi * (theta + math.sin(theta) * math.cos(theta) * total)


@lru_cache(maxsize=512)
def t_quantile(df: int, confidence: float = 0.95) -> float:
    """The ``t`` with P(|T| < t) = ``confidence`` for Student's t with ``df`` degrees of freedom:
    12.706 for df = 1, 2.776 for 4, 2.262 for 9, tending to 1.960 (at 95%).

    Exact (bisection on the distribution function) up to df = 1000; beyond, the expansion
    ``z + (z^3 + z) / (4 df) + (5 z^5 + 16 z^3 + 3 z) / (96 df^2)`` in the normal quantile z,
    within 1e-8 of the exact value there.
    """
    if df < 1:
        raise ValueError(f"need df >= 1, got {df}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if df > 1000:
        z = _normal_quantile(confidence)
        return z + (z**3 + z) / (4 * df) + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * df**2)
    lo, hi = 0.0, 1.0
    while _t_central(hi, df) < confidence:
        hi *= 2
    for _ in range(200):
        mid = (lo + hi) / 2
        if _t_central(mid, df) < confidence:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-12:
            break
    return (lo + hi) / 2


def _normal_quantile(confidence: float) -> float:
    """The z with P(|Z| < z) = confidence, by bisection on erf."""
    lo, hi = 0.0, 40.0
    for _ in range(200):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if math.erf(mid / math.sqrt(2)) < confidence else (lo, mid)
    return (lo + hi) / 2


def mean_interval(values: Sequence[float], confidence: float = 0.95) -> tuple[float, float, float]:
    """``(mean, low, high)``: the Student-t interval ``mean +- t(n - 1) * s / sqrt(n)``.

    ``s`` is the sample standard deviation (divisor ``n - 1``) and ``t(n - 1)`` the quantile of
    :func:`t_quantile`; for large n this is the normal interval ``mean +- 1.96 s / sqrt(n)``.
    One value has no interval: ``low`` and ``high`` are NaN. Raises ``ValueError`` on no values.
    """
    xs = [float(v) for v in values]
    n = len(xs)
    if n == 0:
        raise ValueError("the mean of no values")
    mean = math.fsum(xs) / n
    if n == 1:
        return mean, math.nan, math.nan
    s = math.sqrt(math.fsum((x - mean) ** 2 for x in xs) / (n - 1))
    half = t_quantile(n - 1, confidence) * s / math.sqrt(n)
    return mean, mean - half, mean + half


def rate_summary(flags: Iterable[bool | None]) -> dict:
    """``n``, ``count`` (of true flags), ``rate`` and its Wilson 95% ``ci_low`` / ``ci_high``;
    rate and interval are ``None`` when ``n`` is 0. A ``None`` flag (the measure does not apply
    to that episode) is left out of ``n``."""
    known = [bool(f) for f in flags if f is not None]
    n, k = len(known), sum(known)
    if n == 0:
        return {"n": 0, "count": 0, "rate": None, "ci_low": None, "ci_high": None}
    lo, hi = wilson_interval(k, n)
    return {"n": n, "count": k, "rate": k / n, "ci_low": lo, "ci_high": hi}


def mean_summary(values: Iterable[float]) -> dict:
    """``n``, ``mean`` and its Student-t 95% ``ci_low`` / ``ci_high`` over the finite values
    (``None`` where undefined: no values, or one value for the interval)."""
    xs = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    if not xs:
        return {"n": 0, "mean": None, "ci_low": None, "ci_high": None}
    mean, lo, hi = mean_interval(xs)
    return {
        "n": len(xs),
        "mean": mean,
        "ci_low": None if math.isnan(lo) else lo,
        "ci_high": None if math.isnan(hi) else hi,
    }


# Reading a sweep folder -----------------------------------------------------------------------
def parse_value(text: str | None) -> Any:
    """One results.csv cell with its type restored: ``""`` -> None, ``True``/``False`` (and the
    TOML spellings ``true``/``false``) -> bool, numbers -> int or float, JSON lists, objects
    and quoted strings -> their values; anything else stays text."""
    if text is None or text == "":
        return None
    if text in ("True", "true"):
        return True
    if text in ("False", "false"):
        return False
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        pass
    if text[0] in "[{" or (len(text) > 1 and text[0] == text[-1] == '"'):
        try:
            return json.loads(text)
        except json.JSONDecodeError:
            pass
    return text


def _grid_keys_in(spec: Any) -> list[str]:
    """Grid keys named anywhere in sweep.json: every ``"grid"`` entry, a list of ``[key,
    values]`` pairs or a table of key -> values (one per part in a sweep of parts)."""
    keys: list[str] = []

    def add(k: Any) -> None:
        if isinstance(k, str) and k not in keys:
            keys.append(k)

    def walk(node: Any) -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                if k == "grid":
                    if isinstance(v, dict):
                        for key in v:
                            add(key)
                    elif isinstance(v, list):
                        for item in v:
                            if isinstance(item, (list, tuple)) and item:
                                add(item[0])
                            elif isinstance(item, dict):
                                add(item.get("key"))
                else:
                    walk(v)
        elif isinstance(node, list):
            for item in node:
                walk(item)

    walk(spec)
    return keys


def _resume_hint(folder: Path, spec: dict | None) -> str:
    """The command that resumes the sweep, from sweep.json: ``--experiment FILE`` for an
    experiment, or FILE with its grid, seeds and overrides (both sweep.json layouts)."""
    spec = spec if isinstance(spec, dict) else {}
    started = spec.get("started_in")
    # paths in sweep.json are relative to the folder the sweep was started in
    where = f" (from {started})" if isinstance(started, str) else ""
    lead = "; run or resume the sweep (finished combinations are kept)" + where + ": "
    about = spec.get("experiment")
    if isinstance(about, dict) and isinstance(about.get("file"), str):
        cmd = ["pyoppt", "sweep", "--experiment", about["file"], "--out", str(folder)]
        return lead + shlex.join(cmd)
    one = spec.get("spec", spec)
    if (
        isinstance(one, dict)
        and isinstance(one.get("file"), str)
        and isinstance(one.get("grid"), list)
    ):
        try:
            cmd = ["pyoppt", "sweep", one["file"]]
            for key, values in one["grid"]:
                cmd += ["--grid", f"{key}={','.join(values)}"]
            cmd += ["--seeds", str(one.get("seeds", 1)), "--seed", str(one.get("base_seed", 1))]
            for s in one.get("sets") or []:
                cmd += ["--set", s]
            cmd += ["--out", str(folder)]
            return lead + shlex.join(cmd)
        except (TypeError, ValueError):
            pass
    return (
        f"; run or resume the sweep with the same `pyoppt sweep` command and --out {folder} "
        f"(finished combinations are kept)"
    )


@dataclass
class SweepResults:
    """A sweep folder read back: episode rows with types restored, the grid keys, and the
    resolved problem of each combination.

    ``rows`` holds every row of ``results.csv`` (typed by :func:`parse_value`; ``combination``,
    ``part``, ``status``, ``error`` and ``run`` stay text, or None when empty), ``text_rows``
    the same rows as written (for labels), ``done`` the rows of finished combinations,
    ``grid_keys`` the grid's keys in order, ``has_parts`` whether the sweep has a ``part``
    column.
    """

    folder: Path
    spec: dict
    fields: list[str]
    rows: list[dict]
    text_rows: list[dict]
    grid_keys: list[str]
    _problems: dict = field(default_factory=dict, repr=False)

    @classmethod
    def load(cls, folder: str | Path) -> SweepResults:
        """Read ``folder``; raises :class:`SweepFolderError` when it is no sweep folder or has no
        ``results.csv`` yet."""
        folder = Path(folder)
        if not folder.is_dir():
            raise SweepFolderError(
                f"no sweep folder {folder}" + ("" if not folder.exists() else " (it is a file)")
            )
        spec: dict = {}
        try:
            loaded = json.loads((folder / "sweep.json").read_text(encoding="utf-8"))
            spec = loaded if isinstance(loaded, dict) else {}
        except (FileNotFoundError, json.JSONDecodeError):
            pass
        path = folder / "results.csv"
        if not path.is_file():
            if not spec and not (folder / "runs").is_dir():
                raise SweepFolderError(
                    f"{folder} is not a sweep folder: no results.csv, "
                    f"sweep.json or runs/; make one with `pyoppt sweep FILE "
                    f"--out {folder} ...`"
                )
            raise SweepFolderError(
                f"{folder} has no results.csv (it is written when a sweep "
                f"ends)" + _resume_hint(folder, spec)
            )
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            text_rows = [dict(r) for r in reader]
            fields = list(reader.fieldnames or [])
        if not fields:
            raise SweepFolderError(f"{path} is empty" + _resume_hint(folder, spec))
        rows = [
            {k: ((v or None) if k in TEXT_COLUMNS else parse_value(v)) for k, v in r.items()}
            for r in text_rows
        ]
        keys = [k for k in _grid_keys_in(spec) if k in fields]
        if not keys:  # no or unknown sweep.json: the columns between the base and the episode
            keys = []
            for name in fields:
                if name in BASE_COLUMNS:
                    continue
                if name in AFTER_GRID:
                    break
                keys.append(name)
        return cls(folder, spec, fields, rows, text_rows, keys)

    @property
    def has_parts(self) -> bool:
        return "part" in self.fields

    @property
    def done(self) -> list[dict]:
        """The episode rows of finished combinations."""
        return [r for r in self.rows if r.get("status") == "done"]

    def combinations(self) -> list[tuple[str | None, str]]:
        """``(part, combination)`` of every combination in results.csv, in order (part None
        without parts)."""
        seen: dict = {}
        for r in self.rows:
            seen.setdefault((r.get("part") or None, r.get("combination")), None)
        return list(seen)

    def listed(self, combination: str, part: str | None = None) -> dict | None:
        """The entry of one combination in sweep.json's ``combinations`` (its ``folder``,
        ``problem`` and ``status``, relative to the sweep folder); None when it has none."""
        listed = self.spec.get("combinations")
        for c in listed if isinstance(listed, list) else []:
            if (
                isinstance(c, dict)
                and c.get("id") == combination
                and (c.get("part") or None) == (part or None)
            ):
                return c
        return None

    def combination_folder(self, combination: str, part: str | None = None) -> Path | None:
        """The records folder of one combination: the folder sweep.json names for it (when it
        lists ``combinations``), else ``runs/<part>/<id>/`` or ``runs/<id>/``, whichever
        exists; None when none does."""
        candidates = []
        entry = self.listed(combination, part)
        if entry is not None and isinstance(entry.get("folder"), str):
            candidates.append(self.folder / entry["folder"])
        if part:
            candidates.append(self.folder / "runs" / str(part) / str(combination))
        candidates.append(self.folder / "runs" / str(combination))
        for c in candidates:
            if c.is_dir():
                return c
        return None

    def problem_file(self, combination: str, part: str | None = None) -> Path | None:
        """The resolved problem file of one combination: the file sweep.json names for it (its
        ``problem``; an archive keeps each distinct file once, ``problems/<hash>.toml``), else
        ``problem.toml`` in its folder; None when there is none."""
        entry = self.listed(combination, part)
        if entry is not None and isinstance(entry.get("problem"), str):
            path = self.folder / entry["problem"]
            if path.is_file():
                return path
        folder = self.combination_folder(combination, part)
        if folder is not None and (folder / "problem.toml").is_file():
            return folder / "problem.toml"
        return None

    def problem(self, combination: str, part: str | None = None) -> dict | None:
        """The resolved problem data (its problem file read with tomllib, see
        :meth:`problem_file`) of one combination, read once and cached, and shared by the
        combinations of one file (do not change it); None when the file is missing or
        unreadable."""
        key = (part or None, combination)
        if key not in self._problems:
            path = self.problem_file(combination, part)
            if path not in self._problems:
                data = None
                if path is not None:
                    try:
                        data = tomllib.loads(path.read_text(encoding="utf-8"))
                    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError):
                        data = None
                self._problems[path] = data
            self._problems[key] = self._problems[path]
        return self._problems[key]

    def problem_of(self, row: dict) -> dict | None:
        """The resolved problem of a row's combination (see :meth:`problem`)."""
        return self.problem(str(row.get("combination")), row.get("part") or None)

    def label(self, index: int, key: str) -> str | None:
        """Row ``index``'s value of ``key`` as written in results.csv; None when empty."""
        v = self.text_rows[index].get(key)
        return v if v not in (None, "") else None


# Grouped numbers -----------------------------------------------------------------------------
def _groupings(results: SweepResults, indices: list[int]) -> list[tuple[str, ...]]:
    """Each grid key with more than one value among these rows, then all of them together."""
    varying = [
        k for k in results.grid_keys if len({results.label(i, k) for i in indices} - {None}) > 1
    ]
    out: list[tuple[str, ...]] = [(k,) for k in varying]
    if len(varying) > 1:
        out.append(tuple(varying))
    return out or [()]


def group_numbers(
    results: SweepResults, indices: list[int], keys: tuple[str, ...], part: str | None = None
) -> list[dict]:
    """One record per group of rows by ``keys`` (groups in order of first appearance): ``n``
    episodes, ``successes``, ``success_rate`` with Wilson 95% interval, ``mean_return`` (of
    ``discounted_return``) with Student-t 95% interval, and ``failed`` combinations."""
    groups: dict[tuple, list[int]] = {}
    for i in indices:
        labels = tuple(results.label(i, k) for k in keys)
        if None in labels:
            continue  # a row of another part, without this key
        groups.setdefault(labels, []).append(i)
    out = []
    for labels, members in groups.items():
        done = [results.rows[i] for i in members if results.rows[i].get("status") == "done"]
        failed = {
            (results.rows[i].get("part"), results.rows[i].get("combination"))
            for i in members
            if results.rows[i].get("status") != "done"
        }
        succ = rate_summary(r["success"] for r in done if isinstance(r.get("success"), bool))
        ret = mean_summary(
            r["discounted_return"]
            for r in done
            if isinstance(r.get("discounted_return"), (int, float))
            and not isinstance(r.get("discounted_return"), bool)
        )
        out.append(
            {
                "part": part or "",
                "grouping": " x ".join(keys) if keys else "(all)",
                "group": ", ".join(f"{k}={v}" for k, v in zip(keys, labels)) if keys else "all",
                "values": dict(zip(keys, labels)),
                "n": succ["n"],
                "successes": succ["count"],
                "success_rate": succ["rate"],
                "success_ci_low": succ["ci_low"],
                "success_ci_high": succ["ci_high"],
                "n_return": ret["n"],
                "mean_return": ret["mean"],
                "return_ci_low": ret["ci_low"],
                "return_ci_high": ret["ci_high"],
                "failed": len(failed),
            }
        )
    return out


def summary_tables(results: SweepResults) -> list[tuple[str | None, tuple[str, ...], list[dict]]]:
    """``(part, keys, groups)`` for every grouping: per part (or the whole sweep), each varying
    grid key and all varying keys together; with parts, also the parts against each other."""
    scopes: dict[str | None, list[int]] = {}
    for i, r in enumerate(results.rows):
        scopes.setdefault(r.get("part") or None if results.has_parts else None, []).append(i)
    tables = []
    for part, idx in scopes.items():
        for keys in _groupings(results, idx):
            tables.append((part, keys, group_numbers(results, idx, keys, part)))
    if results.has_parts and len(scopes) > 1:
        tables.append(
            (None, ("part",), group_numbers(results, list(range(len(results.rows))), ("part",)))
        )
    return tables


SUMMARY_FIELDS = (
    "part",
    "grouping",
    "group",
    "n",
    "successes",
    "success_rate",
    "success_ci_low",
    "success_ci_high",
    "n_return",
    "mean_return",
    "return_ci_low",
    "return_ci_high",
    "failed",
)


def _fmt(v: Any, digits: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def write_summary(results: SweepResults, tables, out_dir: Path) -> list[Path]:
    """``summary.csv`` (one line per group, :data:`SUMMARY_FIELDS`) and ``summary.md`` (one
    table per grouping) of :func:`summary_tables`."""
    csv_path, md_path = out_dir / "summary.csv", out_dir / "summary.md"
    with open(csv_path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=SUMMARY_FIELDS, extrasaction="ignore")
        w.writeheader()
        for _, _, groups in tables:
            for g in groups:
                w.writerow({k: ("" if g[k] is None else g[k]) for k in SUMMARY_FIELDS})
    lines = [
        f"# Sweep {results.folder}",
        "",
        "n: episodes of finished combinations. Success rate with its Wilson 95% interval; "
        "mean discounted return with its Student-t 95% interval; failed: combinations "
        "that failed.",
        "",
    ]
    for part, keys, groups in tables:
        title = ("by " + " x ".join(f"`{k}`" for k in keys)) if keys else "all episodes"
        lines += [
            f"## {'part ' + part + ', ' if part else ''}{title}",
            "",
            "| group | n | successes | success rate [95% CI] | mean discounted return "
            "[95% CI] | failed |",
            "|---|---:|---:|---:|---:|---:|",
        ]
        for g in groups:
            rate = (
                f"{g['success_rate']:.3f} [{g['success_ci_low']:.3f}, {g['success_ci_high']:.3f}]"
                if g["success_rate"] is not None
                else "-"
            )
            ret = _fmt(g["mean_return"], 2)
            if g["return_ci_low"] is not None:
                ret += f" [{g['return_ci_low']:.2f}, {g['return_ci_high']:.2f}]"
            group = g["group"].replace("|", "\\|")
            lines.append(
                f"| {group} | {g['n']} | {g['successes']} | {rate} | {ret} | {g['failed']} |"
            )
        lines.append("")
    md_path.write_text("\n".join(lines), encoding="utf-8")
    return [csv_path, md_path]


# Figures -------------------------------------------------------------------------------------
def require_matplotlib(who: str = "pyoppt's figures") -> None:
    """Raise ModuleNotFoundError naming the lab extra when Matplotlib cannot be imported (it is
    optional: the core installs without it)."""
    try:
        import matplotlib  # noqa: F401
    except ImportError as exc:
        raise ModuleNotFoundError(
            f'{who} need matplotlib: pip install "pyoppt[lab]"', name="matplotlib"
        ) from exc


def new_figure(width: float, height: float):
    """A Matplotlib figure on an Agg canvas, outside pyplot's global state."""
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def safe_name(text: str) -> str:
    """A file-name stem from a key: runs of other characters than letters, digits, ``.``, ``_``
    and ``-`` become ``_``."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("_") or "all"


def error_bars(
    estimates: Sequence[float | None], lows: Sequence[float | None], highs: Sequence[float | None]
) -> tuple[list[float], list[list[float]]]:
    """Bar heights (NaN where undefined) and matplotlib's ``yerr`` (distances below, above)."""
    h, below, above = [], [], []
    for e, lo, hi in zip(estimates, lows, highs):
        h.append(math.nan if e is None else e)
        below.append(0.0 if e is None or lo is None else max(0.0, e - lo))
        above.append(0.0 if e is None or hi is None else max(0.0, hi - e))
    return h, [below, above]


def grouping_figure(groups: list[dict], keys: tuple[str, ...], path: Path, title: str = "") -> Path:
    """Two panels of horizontal bars, one bar per group (in the grid's order, top down): success
    rate with its Wilson 95% interval and mean discounted return with its t 95% interval; each
    group is labelled with its values and its number of episodes."""
    labels = [
        (", ".join(g["values"].values()) if keys else "all") + f"  (n={g['n']})" for g in groups
    ]
    longest = max(len(s) for s in labels)
    fig = new_figure(min(30.0, 9.0 + 0.07 * longest), min(80.0, 1.6 + 0.32 * len(groups)))
    axes = fig.subplots(1, 2, sharey=True)
    ys = list(range(len(groups)))
    for ax, (est, lo, hi, name) in zip(
        axes,
        (
            ("success_rate", "success_ci_low", "success_ci_high", "success rate"),
            ("mean_return", "return_ci_low", "return_ci_high", "mean discounted return"),
        ),
    ):
        w, err = error_bars(
            [g[est] for g in groups], [g[lo] for g in groups], [g[hi] for g in groups]
        )
        ax.barh(
            ys,
            w,
            xerr=err,
            capsize=3,
            height=0.7,
            edgecolor="black",
            linewidth=0.5,
            color="#4C72B0" if est == "success_rate" else "#55A868",
        )
        ax.set_xlabel(name + " (95% CI)")
        if est == "success_rate":
            ax.set_xlim(0, 1.02)
        ax.axvline(0, color="black", linewidth=0.5)
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(ys, labels, fontsize=8)
    axes[0].set_ylim(len(groups) - 0.5, -0.5)  # first group on top
    axes[0].set_ylabel(" x ".join(keys) if keys else "")
    fig.suptitle(title or ("by " + " x ".join(keys) if keys else "all episodes"), fontsize=10)
    fig.savefig(path, dpi=110)
    return path


def cell_map(
    ax,
    values: Sequence[Sequence[float]],
    texts: Sequence[Sequence[str]],
    *,
    vmin: float,
    vmax: float,
    cmap: str = "viridis",
    x_ticks: Sequence[str] = (),
    y_ticks: Sequence[str] = (),
    x_label: str = "",
    y_label: str = "",
    title: str = "",
    fontsize: float = 7,
):
    """Draw a map on ``ax``: ``values[r][c]`` (NaN where a cell has no episodes) coloured from
    ``vmin`` to ``vmax``, ``texts[r][c]`` written in each cell (white on the darker colours),
    row 0 at the top, the columns labelled ``x_ticks`` and the rows ``y_ticks``. Returns the
    image, for a colour bar."""
    import numpy as np

    img = ax.imshow(np.array(values, dtype=float), vmin=vmin, vmax=vmax, cmap=cmap, origin="upper")
    for r, row in enumerate(values):
        for c, v in enumerate(row):
            light = math.isnan(v) or (v - vmin) / ((vmax - vmin) or 1) < 0.55
            ax.text(
                c,
                r,
                texts[r][c],
                ha="center",
                va="center",
                fontsize=fontsize,
                color="white" if (light and not math.isnan(v)) else "black",
            )
    ax.set_xticks(range(len(x_ticks)), list(x_ticks), fontsize=fontsize)
    ax.set_yticks(range(len(y_ticks)), list(y_ticks), fontsize=fontsize)
    ax.set_xlabel(x_label)
    ax.set_ylabel(y_label)
    ax.set_title(title, fontsize=9)
    return img


#: What :func:`measure_map` draws unless told otherwise: the success rate and the mean
#: discounted return, as ``summary.csv`` has them.
MAP_MEASURES = ("success", "discounted_return")


def map_cells(
    results: SweepResults, x_key: str, y_key: str, measure: Any, part: str | None = None
) -> tuple[list[str], list[str], dict]:
    """The numbers of a map of one per-episode ``measure`` over two grid keys: the values of
    ``x_key`` and of ``y_key`` (as written in results.csv, in the order the sweep ran them)
    and, per cell ``(y, x)``, :func:`rate_summary` of the measure when its values are
    booleans, else :func:`mean_summary`. ``measure`` is an episode field's name or a function
    of a typed row (``None``: the measure does not apply to that episode). Only finished
    episodes count; with ``part``, only that part's."""
    get = measure if callable(measure) else (lambda row: row.get(measure))
    xs: dict[str, None] = {}
    ys: dict[str, None] = {}
    values: dict[tuple[str, str], list] = {}
    for i, row in enumerate(results.rows):
        if row.get("status") != "done" or (part is not None and row.get("part") != part):
            continue
        x, y = results.label(i, x_key), results.label(i, y_key)
        if x is None or y is None:
            continue
        xs.setdefault(x, None)
        ys.setdefault(y, None)
        v = get(row)
        if v is not None and not (isinstance(v, float) and math.isnan(v)):
            values.setdefault((y, x), []).append(v)
    rates = all(isinstance(v, bool) for vs in values.values() for v in vs)
    cells = {
        k: rate_summary(vs)
        if rates
        else mean_summary([float(v) for v in vs if isinstance(v, (int, float))])
        for k, vs in values.items()
    }
    return list(xs), list(ys), cells


def measure_map(
    results: SweepResults,
    x_key: str,
    y_key: str,
    path: Path,
    measures: Sequence[Any] = MAP_MEASURES,
    part: str | None = None,
    title: str = "",
) -> Path | None:
    """A figure of maps over two grid keys, one panel per measure (:func:`map_cells`): each
    cell coloured by the rate (or mean) of its finished episodes, and labelled with it and its
    n. Rates run from 0 to 1, means over their range. Any sweep with two grid keys has one;
    ``pyoppt plot`` draws the success rate and mean discounted return of every part with two
    varying keys. Returns ``path``, or None when no episode has both keys."""
    panels = []
    for m in measures:
        xs, ys, cells = map_cells(results, x_key, y_key, m, part)
        if not xs or not ys:
            return None
        rate = any("rate" in c for c in cells.values())
        est = "rate" if rate else "mean"
        got = [c[est] for c in cells.values() if c[est] is not None]
        lo, hi = (0.0, 1.0) if rate else ((min(got), max(got)) if got else (0.0, 1.0))
        if hi <= lo:
            lo, hi = lo - 1.0, hi + 1.0
        name = m if isinstance(m, str) else getattr(m, "__name__", "measure")
        panels.append(
            (xs, ys, cells, est, lo, hi, f"{name}: {'rate' if rate else 'mean'} (n per cell)")
        )
    xs, ys = panels[0][0], panels[0][1]
    fig = new_figure(min(40.0, len(panels) * (3.0 + 0.8 * len(xs))), min(40.0, 2.5 + 0.5 * len(ys)))
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, (xs, ys, cells, est, lo, hi, label) in zip(axes, panels):
        vals = [
            [
                (
                    cells[(y, x)][est]
                    if (y, x) in cells and cells[(y, x)][est] is not None
                    else math.nan
                )
                for x in xs
            ]
            for y in ys
        ]
        texts = [
            [
                (
                    _map_text(cells[(y, x)][est]) + f"\nn={cells[(y, x)]['n']}"
                    if (y, x) in cells and cells[(y, x)][est] is not None
                    else "n=0"
                )
                for x in xs
            ]
            for y in ys
        ]
        img = cell_map(
            ax,
            vals,
            texts,
            vmin=lo,
            vmax=hi,
            cmap="viridis" if est == "rate" else "cividis",
            x_ticks=xs,
            y_ticks=ys,
            x_label=x_key,
            y_label=y_key,
            title=label,
        )
        if max(len(x) for x in xs) > 6:
            ax.tick_params(axis="x", labelrotation=45)
        fig.colorbar(img, ax=ax, shrink=0.8)
    fig.suptitle(title or f"{y_key} x {x_key}", fontsize=10)
    fig.savefig(path, dpi=110)
    return path


def _map_text(v: float) -> str:
    return f"{v:.2f}" if abs(v) < 10 else f"{v:.0f}"


# The command ---------------------------------------------------------------------------------
@dataclass
class PlotReport:
    """What ``pyoppt plot`` wrote, and the plugins whose figures failed (``"plugin: error"``)."""

    files: list[Path] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)


def plot_sweep(
    folder: str | Path, out_dir: str | Path | None = None, hook: Any = None
) -> PlotReport:
    """Write the generic figures and tables of a sweep into ``out_dir`` (default
    ``folder/figures``), then every plugin's ``pyoppt_sweep_figures``.

    Raises :class:`SweepFolderError` when the folder cannot be plotted (not a sweep, no
    results.csv, no finished episode). Each plugin is called on its own: one that raises is
    listed in :attr:`PlotReport.errors` and the others still draw. ``hook`` is a pluggy hook
    relay (default: the installed plugins'). Needs Matplotlib (the ``lab`` extra).
    """
    require_matplotlib("pyoppt plot's figures")
    results = SweepResults.load(folder)
    if not results.done:
        states: dict[str, int] = {}
        for r in results.rows:
            states[str(r.get("status"))] = states.get(str(r.get("status")), 0) + 1
        errors = [r.get("error") for r in results.rows if r.get("error")]
        raise SweepFolderError(
            f"{results.folder / 'results.csv'} has no finished episodes ("
            + (", ".join(f"{n} row(s) {s}" for s, n in states.items()) or "no rows")
            + ")"
            + (f"; first error: {errors[0]}" if errors else "")
            + _resume_hint(results.folder, results.spec)
        )
    out = Path(out_dir) if out_dir is not None else results.folder / "figures"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SweepFolderError(
            f"cannot write the figures into {out}: {err.strerror or err}"
        ) from None
    report = PlotReport()
    tables = summary_tables(results)
    report.files += write_summary(results, tables, out)
    for part, keys, groups in tables:
        if not groups:
            continue
        stem = (
            (safe_name(part) + "__" if part else "")
            + "by_"
            + ("__".join(safe_name(k) for k in keys) if keys else "all")
        )
        title = (f"part {part}: " if part else "") + (
            "by " + " x ".join(keys) if keys else "all episodes"
        )
        report.files.append(grouping_figure(groups, keys, out / f"{stem}.png", title))
        if len(keys) == 2:  # two varying keys: maps over them too
            name = (
                (safe_name(part) + "__" if part else "")
                + "map_"
                + "__".join(safe_name(k) for k in keys)
            )
            drawn = measure_map(
                results,
                keys[1],
                keys[0],
                out / f"{name}.png",
                part=part,
                title=(f"part {part}: " if part else "") + "map over " + " x ".join(keys),
            )
            if drawn:
                report.files.append(drawn)
    if hook is None:
        from pyoppt.contracts.registry import default_manager

        hook = default_manager().hook
    caller = hook.pyoppt_sweep_figures
    for impl in reversed(caller.get_hookimpls()):  # pluggy's order: last registered first
        kwargs = {"results": results, "out_dir": out}
        try:
            written = impl.function(*[kwargs[a] for a in impl.argnames])
        except Exception as err:  # one plugin's figures must not stop the others
            report.errors.append(f"{impl.plugin_name}: {type(err).__name__}: {err}")
            continue
        report.files += [Path(p) for p in (written or [])]
    return report
