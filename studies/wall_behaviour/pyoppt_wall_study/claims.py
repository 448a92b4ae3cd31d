"""The wall study's claims: its episodes read from a sweep, the measures, the spec's five claims
("What must be shown" of ``movo_2arm.md``) and the tables of their numbers.

``pyoppt plot`` writes, through this package's hook (:mod:`.plugin`, figures in
:mod:`.figures`):

- ``wall_behaviour.csv`` / ``wall_behaviour.md``: per object, variant and start cell, the wall
  before the first grasp attempt and success, with 95% intervals (:func:`write_tables`);
- ``claims.json``: the numbers of the five claims (:func:`claim_numbers`), and of the answer to
  a push (:func:`push_numbers`).

Terms, used everywhere below:

- **object**: the grasp-success probability p of the real object, from the resolved problem
  (execution transition options, else planning transition options, else ``[model]``, else the
  transition's default): 0.8 the tube, 0.5 the ball;
- **start cell**: the episode's ``object_start_xy`` on the 5 x 5 grid of the Markov-chain
  heuristic (:func:`pyoppt_movo.markov_chain.cell_of`: x 0.70..1.10 in rows of 8 cm from the
  robot, y -0.30..0.10 in columns of 8 cm, column 4 the edge column y > 0.02; positions off the
  grid take the nearest cell), laid out as ``pyoppt movo heuristic-table`` prints it;
- **variant**: the planning heuristic plugin and whether the wall actions are offered
  (``wall_actions``), and the planner's wall-move cost; the *default* variant is
  ``movo_markov_chain`` with wall actions and the sweep's main wall-move cost. The maps,
  the step distributions and claims 1-4 use the default variant only; claim 5 and the ablation
  figure compare variants. Other grid keys (planning time, say) are pooled within a variant.

The measures and the claims are defined once, in :data:`MEASURES` and :data:`CLAIMS`.
"""

from __future__ import annotations

import csv
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from pyoppt.lab.plots import SweepResults, mean_summary, rate_summary
from pyoppt_movo import markov_chain as mc

#: The transition plugin that marks a MOVO problem.
TRANSITION = "movo_wall"
#: The heuristic of the default variant.
DEFAULT_HEURISTIC = "movo_markov_chain"
#: Cells per side and the working area, as the heuristic's grid.
N = mc.N
AREA = mc.AREA
EDGE_COLUMN = N - 1


# Episodes ------------------------------------------------------------------------------------
@dataclass(frozen=True, order=True)
class Variant:
    """The planner's configuration an ablation changes. ``wall_move`` is the planner's extra
    cost of a wall action (reward option), ``planning_time`` its CPU seconds per step
    (solver option, None where the problem sets an episode budget instead) and ``episodes``
    that episode budget (solver option ``episodes``, None under a CPU budget). ``main`` marks
    the three of them that most of the sweep's Markov-chain episodes with wall actions planned with
    (set by :func:`movo_episodes`), so a part that changes only these is an ablation of its
    own; ``differs`` then says how, for its label."""

    heuristic: str
    wall_actions: bool
    wall_move: float = 0.0
    planning_time: float | None = None
    episodes: int | None = None
    main: bool = True
    differs: str = ""

    @property
    def is_default(self) -> bool:
        return self.heuristic == DEFAULT_HEURISTIC and self.wall_actions and self.main

    @property
    def label(self) -> str:
        name = self.heuristic.removeprefix("movo_")
        label = name + (", wall actions" if self.wall_actions else ", no wall actions")
        return label if self.main else label + self.differs


@dataclass(frozen=True)
class Episode:
    """One episode row of a MOVO sweep, with what the figures need."""

    p: float
    variant: Variant
    cell: tuple[int, int]
    wall_down_step: int | None
    first_close_step: int | None
    steps: int | None
    success: bool
    discounted_return: float | None
    wall_at_first_close: bool | None = None  # None: never closed, or not recorded
    wall_actions: int | None = None  # WALL-DOWN and WALL-UP actions executed
    # claim 3's fields (.context); None where not recorded or not applicable
    object_column_at_wall: int | None = None
    belief_column_at_wall: int | None = None
    push_column: int | None = None
    wall_after_push: bool | None = None


def _options(problem: dict, role: str, kind: str) -> dict:
    section = problem.get(role)
    comp = section.get(kind) if isinstance(section, dict) else None
    opts = comp.get("options") if isinstance(comp, dict) else None
    return opts if isinstance(opts, dict) else {}


def _plugin(problem: dict, role: str, kind: str) -> str | None:
    section = problem.get(role)
    comp = section.get(kind) if isinstance(section, dict) else None
    return comp.get("plugin") if isinstance(comp, dict) else None


def _transition_default(name: str) -> Any:
    from pyoppt_movo.transition import WallOptions

    return WallOptions.model_fields[name].default


def problem_facts(problem: dict | None) -> tuple[float, Variant] | None:
    """``(p, variant)`` of a resolved MOVO problem, or None when it is not one (its planning
    transition is not ``movo_wall``). A solver whose ``leaf_estimate`` is ``zero`` or
    ``rollout`` uses no heuristic: its variant is named after that estimate."""
    if not isinstance(problem, dict) or _plugin(problem, "planning", "transition") != TRANSITION:
        return None
    model = problem.get("model") if isinstance(problem.get("model"), dict) else {}

    def option(name: str, roles: tuple[str, ...]) -> Any:
        for role in roles:
            if role == "execution" and _plugin(problem, role, "transition") != TRANSITION:
                continue
            opts = _options(problem, role, "transition")
            if name in opts:
                return opts[name]
        return model.get(name, _transition_default(name))

    p = float(option("grasp_probability", ("execution", "planning")))
    wall = bool(option("wall_actions", ("planning",)))
    wall_move = float(_options(problem, "planning", "reward").get("wall_move", 0.0))
    solver = problem.get("solver") if isinstance(problem.get("solver"), dict) else {}
    solver_opts = solver.get("options") if isinstance(solver.get("options"), dict) else {}
    leaf = solver_opts.get("leaf_estimate", "heuristic")
    heuristic = (
        _plugin(problem, "planning", "heuristic") or "no heuristic"
        if leaf == "heuristic"
        else f"{leaf} leaf estimate"
    )
    budget = solver_opts.get("planning_time")
    episodes = _int(solver_opts.get("episodes"))
    # an episode budget overrides the CPU one (ABT's options)
    planning_time = float(budget) if isinstance(budget, (int, float)) and not episodes else None
    return p, Variant(str(heuristic), wall, wall_move, planning_time, episodes)


def _int(v: Any) -> int | None:
    return int(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else None


def episode_of(row: dict, facts: tuple[float, Variant]) -> Episode | None:
    """One results row of a MOVO combination (``facts``: its :func:`problem_facts`) as an
    Episode; None for a row without ``object_start_xy``."""
    xy = row.get("object_start_xy")
    if not (
        isinstance(xy, list) and len(xy) >= 2 and all(isinstance(v, (int, float)) for v in xy[:2])
    ):
        return None
    ret = row.get("discounted_return")
    return Episode(
        p=facts[0],
        variant=facts[1],
        cell=mc.cell_of(float(xy[0]), float(xy[1])),
        wall_down_step=_int(row.get("wall_down_step")),
        first_close_step=_int(row.get("first_close_step")),
        steps=_int(row.get("steps")),
        success=row.get("success") is True,
        discounted_return=float(ret)
        if isinstance(ret, (int, float)) and not isinstance(ret, bool)
        else None,
        wall_at_first_close=row.get("wall_at_first_close")
        if isinstance(row.get("wall_at_first_close"), bool)
        else None,
        wall_actions=_int(row.get("wall_actions")),
        object_column_at_wall=_int(row.get("object_column_at_wall")),
        belief_column_at_wall=_int(row.get("belief_column_at_wall")),
        push_column=_int(row.get("push_column")),
        wall_after_push=row.get("wall_after_push")
        if isinstance(row.get("wall_after_push"), bool)
        else None,
    )


def movo_episodes(results: SweepResults) -> tuple[list[Episode], int]:
    """The episodes of finished MOVO combinations, and how many MOVO rows were left out for
    having no ``object_start_xy``."""
    out, skipped = [], 0
    for row in results.done:
        facts = problem_facts(results.problem_of(row))
        if facts is None:
            continue
        episode = episode_of(row, facts)
        if episode is None:
            skipped += 1
            continue
        out.append(episode)

    # The main (wall-move cost, planning time, episode budget): the three most default-heuristic
    # episodes with wall actions used; ties go to the smaller cost and the shorter search.
    def ablatable(e: Episode) -> bool:
        return e.variant.heuristic == DEFAULT_HEURISTIC and e.variant.wall_actions

    configs = Counter(
        (e.variant.wall_move, e.variant.planning_time, e.variant.episodes)
        for e in out
        if ablatable(e)
    )
    if len(configs) > 1:
        wm, pt, ne = max(
            configs, key=lambda c: (configs[c], -abs(c[0]), -(c[1] or 0.0), -(c[2] or 0))
        )

        def marked(v: Variant) -> Variant:
            differs = (
                (f", wall_move {v.wall_move:g}" if v.wall_move != wm else "")
                + (
                    f", {v.planning_time:g} s per step"
                    if v.planning_time != pt and v.planning_time is not None
                    else ""
                )
                + (
                    f", {v.episodes:,} search episodes per step"
                    if v.episodes != ne and v.episodes is not None
                    else ""
                )
            )
            return replace(v, main=not differs, differs=differs)

        out = [replace(e, variant=marked(e.variant)) if ablatable(e) else e for e in out]
    return out, skipped


# Measures and claims: the one place they are defined -------------------------------------------
#: "Within the first few steps" of claim 2: the first WALL-DOWN is one of steps 0, 1, 2.
EARLY_STEPS = 3
#: Claim 1: the two columns farthest from the edge.
FAR_COLUMNS = (0, 1)
#: Claim 3: the centre column.
MIDDLE_COLUMNS = (2,)
#: Claim 5: the two columns nearest the edge.
NEAR_EDGE_COLUMNS = (EDGE_COLUMN - 1, EDGE_COLUMN)


def wall_before_grasp(e: Episode) -> bool:
    """Lowered the wall before the first grasp attempt: a WALL-DOWN was executed, and either no
    CLOSE was, or the first WALL-DOWN came at an earlier step than the first CLOSE."""
    return e.wall_down_step is not None and (
        e.first_close_step is None or e.wall_down_step < e.first_close_step
    )


def direct_grasp(e: Episode) -> bool:
    """Went for the grasp with the wall up: a CLOSE was executed, and no WALL-DOWN before the
    first one. An episode with no grasp attempt at all is not a direct grasp."""
    return e.first_close_step is not None and not wall_before_grasp(e)


def early_wall(e: Episode) -> bool:
    """Lowered the wall within the first ``EARLY_STEPS`` (3) steps: first WALL-DOWN at step 0,
    1 or 2."""
    return e.wall_down_step is not None and e.wall_down_step < EARLY_STEPS


def late_wall(e: Episode) -> bool:
    """Approached first, then lowered the wall: the first WALL-DOWN at step 1 or later. Before the
    first WALL-DOWN the only legal actions are right-arm moves, CLOSE and (after a CLOSE) OPEN,
    so at least one arm move or grasp attempt came first."""
    return e.wall_down_step is not None and e.wall_down_step >= 1


def wall_after_grasp_attempt(e: Episode) -> bool:
    """Lowered the wall after a grasp attempt: the first CLOSE came before the first WALL-DOWN
    (a failed CLOSE pushes the object a cell towards the edge)."""
    return (
        e.wall_down_step is not None
        and e.first_close_step is not None
        and e.first_close_step < e.wall_down_step
    )


def late_wall_nearer_edge(e: Episode) -> bool | None:
    """Approached first (``late_wall``), and when the first WALL-DOWN was chosen the object, or
    the mean of the belief, was in a column nearer the edge than the start: the wall came after
    the object was pushed, or was believed to be, nearer the edge. A late wall whose record
    has no ``object_column_at_wall`` (recorded without the study's package installed, or
    before the field existed) is left out (None)."""
    if not late_wall(e):
        return False
    if e.object_column_at_wall is None:
        return None
    return e.object_column_at_wall > e.cell[1] or (
        e.belief_column_at_wall is not None and e.belief_column_at_wall > e.cell[1]
    )


def wall_after_push_near_edge(e: Episode) -> bool | None:
    """Of the episodes whose object was pushed, with the wall up, into one of the two columns
    nearest the edge, and that went on after the push: the wall was down when the hand next
    closed (``wall_after_push``). Left out (None) for every other episode, so its ``n`` counts those
    pushes."""
    if e.push_column is None or e.push_column < EDGE_COLUMN - 1 or e.wall_after_push is None:
        return None
    return e.wall_after_push


def closed_wall_down(e: Episode) -> bool:
    """The wall was down when the hand first closed. Unlike ``wall_before_grasp``, a WALL-DOWN
    taken back by a WALL-UP before the grasp (the planner's way of waiting a step to look
    again) does not count."""
    return e.wall_at_first_close is True


def closed_wall_up(e: Episode) -> bool:
    """The hand first closed with the wall up (a CLOSE was executed)."""
    return e.wall_at_first_close is False


def wall_toggled(e: Episode) -> bool:
    """Lowered and raised the wall again (two or more wall actions): the wall used as a way to
    spend a step without moving the arm, while the observations sharpen the belief."""
    return e.wall_actions is not None and e.wall_actions >= 2


def any_wall(e: Episode) -> bool:
    """Lowered the wall at some step of the episode."""
    return e.wall_down_step is not None


def succeeded(e: Episode) -> bool:
    """The episode ended with the object grasped (the record's ``success``)."""
    return e.success


#: Every measure: name -> function of an episode (its docstring is the definition).
MEASURES: dict[str, Callable[[Episode], bool | None]] = {
    "wall_before_grasp": wall_before_grasp,
    "direct_grasp": direct_grasp,
    "early_wall": early_wall,
    "late_wall": late_wall,
    "wall_after_grasp_attempt": wall_after_grasp_attempt,
    "any_wall": any_wall,
    "closed_wall_down": closed_wall_down,
    "closed_wall_up": closed_wall_up,
    "wall_toggled": wall_toggled,
    "late_wall_nearer_edge": late_wall_nearer_edge,
    "wall_after_push_near_edge": wall_after_push_near_edge,
    "success": succeeded,
}


@dataclass(frozen=True)
class Claim:
    """One claim of the spec and how it is measured: the share of episodes started in
    ``columns`` (every row) for which each of ``measures`` holds, per object, and also per
    column or per variant (``by``); default variant only unless ``by`` is ``"variant"``."""

    number: int
    name: str
    statement: str
    columns: tuple[int, ...]
    measures: tuple[str, ...]
    by: str | None = None  # None, "column" or "variant"


CLAIMS: tuple[Claim, ...] = (
    Claim(
        1,
        "direct_grasp",
        "started in the two columns farthest from the edge, the robot goes "
        "for the grasp without lowering the wall in most episodes",
        FAR_COLUMNS,
        ("direct_grasp", "closed_wall_up", "wall_toggled"),
    ),
    Claim(
        2,
        "early_wall",
        "started in the edge column, the robot lowers the wall within its "
        "first few steps in most episodes",
        (EDGE_COLUMN,),
        ("early_wall",),
    ),
    Claim(
        3,
        "late_wall",
        "started in the centre column, the robot sometimes approaches first "
        "and lowers the wall after the object has been pushed, or is believed to be, near the "
        "edge",
        MIDDLE_COLUMNS,
        (
            "late_wall",
            "wall_after_grasp_attempt",
            "late_wall_nearer_edge",
            "wall_after_push_near_edge",
        ),
    ),
    Claim(
        4,
        "slippery_object",
        "with p = 0.5 the wall is used from columns farther from the edge than with p = 0.8",
        tuple(range(N)),
        ("wall_before_grasp", "any_wall", "closed_wall_down"),
        by="column",
    ),
    Claim(
        5,
        "ablations",
        "without the wall actions, or with the distance heuristic, success "
        "near the edge (the two edge columns) drops",
        NEAR_EDGE_COLUMNS,
        ("success",),
        by="variant",
    ),
)


def _objects(episodes: list[Episode]) -> list[float]:
    return sorted({e.p for e in episodes}, reverse=True)


def _variants(episodes: list[Episode]) -> list[Variant]:
    return sorted({e.variant for e in episodes}, key=lambda v: (not v.is_default, v.label))


def claim_numbers(episodes: list[Episode]) -> dict:
    """``claims.json``: each claim's definition and its numbers (``n``, ``count``, ``rate``,
    Wilson 95% ``ci_low``/``ci_high``) per object, and per column or variant."""
    out = []
    for c in CLAIMS:
        pool = [
            e
            for e in episodes
            if e.cell[1] in c.columns and (c.by == "variant" or e.variant.is_default)
        ]
        rows = []
        for p in _objects(episodes):
            mine = [e for e in pool if e.p == p]
            splits: list[tuple[dict, list[Episode]]]
            if c.by == "column":
                splits = [
                    ({"column": col}, [e for e in mine if e.cell[1] == col]) for col in c.columns
                ]
            elif c.by == "variant":
                splits = [
                    (
                        {"variant": v.label, "default": v.is_default},
                        [e for e in mine if e.variant == v],
                    )
                    for v in _variants(mine)
                ]
            else:
                splits = [({}, mine)]
            for extra, eps in splits:
                for m in c.measures:
                    rows.append(
                        {
                            "object_p": p,
                            **extra,
                            "measure": m,
                            **rate_summary(MEASURES[m](e) for e in eps),
                        }
                    )
        out.append(
            {
                "claim": c.number,
                "name": c.name,
                "statement": c.statement,
                "columns": list(c.columns),
                "variants": "all" if c.by == "variant" else "default",
                "measures": {m: " ".join(MEASURES[m].__doc__.split()) for m in c.measures},
                "results": rows,
            }
        )
    return {
        "grid": {"area": list(AREA), "cells": N, "layout": mc.LAYOUT, "edge_column": EDGE_COLUMN},
        "default_variant": Variant(DEFAULT_HEURISTIC, True).label,
        "interval": "Wilson score, 95%",
        "claims": out,
        "pushes": push_numbers(episodes),
        "pushes_definition": " ".join(push_numbers.__doc__.split()),
    }


def push_numbers(episodes: list[Episode]) -> list[dict]:
    """How the default variant answered a push: per object and the column a push towards the
    edge reached (with the wall up, the episode going on), ``n`` such episodes and how often the
    wall was down when the hand next closed (count, rate, Wilson 95%). Claim 3 expects the wall
    after pushes near the edge, and no more than a direct grasp would use after pushes that
    leave the object far from it."""
    groups: dict[tuple[float, int], list[bool]] = {}
    for e in episodes:
        if e.variant.is_default and e.push_column is not None and e.wall_after_push is not None:
            groups.setdefault((e.p, e.push_column), []).append(e.wall_after_push)
    return [
        {"object_p": p, "push_column": col, **rate_summary(flags)}
        for (p, col), flags in sorted(groups.items(), key=lambda kv: (-kv[0][0], kv[0][1]))
    ]


# Tables --------------------------------------------------------------------------------------
def _cell_ranges(row: int, col: int) -> tuple[str, str]:
    x0, x1, y0, y1 = AREA
    dx, dy = (x1 - x0) / N, (y1 - y0) / N
    return (
        f"{x0 + row * dx:.2f}..{x0 + (row + 1) * dx:.2f}",
        f"{y0 + col * dy:+.2f}..{y0 + (col + 1) * dy:+.2f}",
    )


def cell_numbers(episodes: list[Episode]) -> list[dict]:
    """One record per (object, variant, start cell) with episodes: ``n``, the wall measure
    ``wall_before_grasp`` (count, rate, Wilson 95%), ``any_wall``, success (count, rate,
    Wilson 95%) and the mean discounted return (Student-t 95%)."""
    groups: dict[tuple, list[Episode]] = {}
    for e in episodes:
        groups.setdefault((e.p, e.variant, e.cell), []).append(e)
    order = {v: i for i, v in enumerate(_variants(episodes))}
    out = []
    for (p, v, (r, c)), eps in sorted(
        groups.items(), key=lambda kv: (-kv[0][0], order[kv[0][1]], kv[0][2])
    ):
        wall = rate_summary(wall_before_grasp(e) for e in eps)
        succ = rate_summary(e.success for e in eps)
        ret = mean_summary(e.discounted_return for e in eps)
        xr, yr = _cell_ranges(r, c)
        out.append(
            {
                "object_p": p,
                "variant": v.label,
                "default": v.is_default,
                "row": r,
                "col": c,
                "x_range": xr,
                "y_range": yr,
                "n": len(eps),
                "wall_before_grasp": wall["count"],
                "wall_rate": wall["rate"],
                "wall_ci_low": wall["ci_low"],
                "wall_ci_high": wall["ci_high"],
                "any_wall": sum(any_wall(e) for e in eps),
                "successes": succ["count"],
                "success_rate": succ["rate"],
                "success_ci_low": succ["ci_low"],
                "success_ci_high": succ["ci_high"],
                "mean_return": ret["mean"],
                "return_ci_low": ret["ci_low"],
                "return_ci_high": ret["ci_high"],
            }
        )
    return out


CELL_FIELDS = (
    "object_p",
    "variant",
    "default",
    "row",
    "col",
    "x_range",
    "y_range",
    "n",
    "wall_before_grasp",
    "wall_rate",
    "wall_ci_low",
    "wall_ci_high",
    "any_wall",
    "successes",
    "success_rate",
    "success_ci_low",
    "success_ci_high",
    "mean_return",
    "return_ci_low",
    "return_ci_high",
)


def ablation_keys(cells: list[dict]) -> list[tuple[float, int, int]]:
    """The (object, row, col) that more than one variant started from, in table order."""
    seen: dict[tuple, set] = {}
    for c in cells:
        seen.setdefault((c["object_p"], c["row"], c["col"]), set()).add(c["variant"])
    return [k for k, vs in seen.items() if len(vs) > 1]


def _rate_text(rate: float | None, lo: float | None, hi: float | None) -> str:
    return "-" if rate is None else f"{rate:.2f} [{lo:.2f}, {hi:.2f}]"


def write_tables(cells: list[dict], claims: dict, out_dir: Path, skipped: int) -> list[Path]:
    """``wall_behaviour.csv`` (:data:`CELL_FIELDS`, one line per object, variant and cell) and
    ``wall_behaviour.md`` (grids of the default variant, the ablation cells, the claims)."""
    csv_path, md_path = out_dir / "wall_behaviour.csv", out_dir / "wall_behaviour.md"
    with open(csv_path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=CELL_FIELDS)
        w.writeheader()
        for c in cells:
            w.writerow({k: ("" if c[k] is None else c[k]) for k in CELL_FIELDS})
    lines = [
        "# MOVO: wall behaviour",
        "",
        f"Start cells: {mc.LAYOUT}; working area x {AREA[0]:.2f}..{AREA[1]:.2f}, "
        f"y {AREA[2]:+.2f}..{AREA[3]:+.2f}, 8 cm cells. Rates with Wilson 95% intervals, "
        f"mean discounted return with Student-t 95% intervals. Definitions: "
        f"studies/wall_behaviour/README.md.",
    ]
    if skipped:
        lines.append(f"{skipped} episode(s) without object_start_xy are left out.")
    default = [c for c in cells if c["default"]]
    for p in sorted({c["object_p"] for c in default}, reverse=True):
        for title, key in (
            ("lowered the wall before the first grasp attempt", "wall"),
            ("success", "success"),
        ):
            lines += [
                "",
                f"## p = {p:g}, default variant: {title} (rate [95% CI], count/n)",
                "",
                "| x \\ y | "
                + " | ".join(
                    _cell_ranges(0, col)[1] + (" (edge)" if col == EDGE_COLUMN else "")
                    for col in range(N)
                )
                + " |",
                "|---" * (N + 1) + "|",
            ]
            table = {(c["row"], c["col"]): c for c in default if c["object_p"] == p}
            for r in range(N):
                row = []
                for col in range(N):
                    c = table.get((r, col))
                    if c is None:
                        row.append("n = 0")
                        continue
                    k = c["wall_before_grasp"] if key == "wall" else c["successes"]
                    rate = c["wall_rate"] if key == "wall" else c["success_rate"]
                    lo = c[f"{key}_ci_low"]
                    hi = c[f"{key}_ci_high"]
                    row.append(f"{_rate_text(rate, lo, hi)} {k}/{c['n']}")
                lines.append(f"| {_cell_ranges(r, 0)[0]} | " + " | ".join(row) + " |")
    keys = ablation_keys(cells)
    if keys:
        lines += [
            "",
            "## Variants at the cells more than one variant started from",
            "",
            "| p | cell (row, col) | variant | n | success rate [95% CI] | mean discounted "
            "return [95% CI] | wall before grasp |",
            "|---|---|---|---:|---:|---:|---:|",
        ]
        for p, r, col in keys:
            for c in cells:
                if (c["object_p"], c["row"], c["col"]) == (p, r, col):
                    ret = (
                        "-"
                        if c["mean_return"] is None
                        else f"{c['mean_return']:.1f}"
                        + (
                            f" [{c['return_ci_low']:.1f}, {c['return_ci_high']:.1f}]"
                            if c["return_ci_low"] is not None
                            else ""
                        )
                    )
                    lines.append(
                        f"| {p:g} | ({r}, {col}) | {c['variant']} | {c['n']} | "
                        + _rate_text(c["success_rate"], c["success_ci_low"], c["success_ci_high"])
                        + f" | {ret} | {c['wall_before_grasp']}/{c['n']} |"
                    )
    if claims.get("pushes"):
        lines += [
            "",
            "## After a push towards the edge with the wall up (default variant)",
            "",
            "The wall down at the next CLOSE, by the column the push reached (column "
            f"{EDGE_COLUMN} the edge); episodes whose push ended them are left out.",
            "",
            "| p | column reached | count/n | rate [95% CI] |",
            "|---|---:|---:|---:|",
        ]
        for r in claims["pushes"]:
            lines.append(
                f"| {r['object_p']:g} | {r['push_column']} | {r['count']}/{r['n']} | "
                f"{_rate_text(r['rate'], r['ci_low'], r['ci_high'])} |"
            )
    lines += [
        "",
        "## The five claims",
        "",
        "| claim | p | split | measure | count/n | rate [95% CI] |",
        "|---|---|---|---|---:|---:|",
    ]
    for c in claims["claims"]:
        for r in c["results"]:
            split = (f"column {r['column']}" if "column" in r else r.get("variant", "")) or (
                "column " if len(c["columns"]) == 1 else "columns "
            ) + ", ".join(map(str, c["columns"]))
            lines.append(
                f"| {c['claim']} {c['name']} | {r['object_p']:g} | {split} | "
                f"{r['measure']} | {r['count']}/{r['n']} | "
                f"{_rate_text(r['rate'], r['ci_low'], r['ci_high'])} |"
            )
    md_path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return [csv_path, md_path]
