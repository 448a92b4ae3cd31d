"""The wall study's figures of a sweep, drawn by ``pyoppt plot`` through this package's
``pyoppt_sweep_figures`` hook (:mod:`.plugin`): where the robot lowers the wall, and what it
buys. Terms and numbers are those of :mod:`.claims`.

- ``movo_behaviour_map.png``: per start cell, the fraction of episodes that lowered the wall
  before their first grasp attempt (:func:`.claims.wall_before_grasp`), one panel per object;
- ``movo_success_map.png``: per start cell, success rate and mean discounted return;
- ``movo_steps_to_grasp.png``: the steps of successful episodes, with and without the wall;
- ``movo_ablation.png``: success rate and mean return per variant, at every (object, start
  cell) that more than one variant started from (only when there is one);
- ``movo_push_response.png``: after a push towards the edge with the wall up, how often the
  wall was down at the next CLOSE, by the column reached (:func:`.claims.push_numbers`; only
  when the records have the claim-3 fields of :mod:`.context`);
- ``wall_behaviour.csv`` / ``wall_behaviour.md`` and ``claims.json``: the numbers behind them
  (:func:`.claims.write_tables`, :func:`.claims.claim_numbers`).

The maps are the lab's generic :func:`~pyoppt.lab.plots.cell_map` over the heuristic's grid.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from pyoppt.lab.plots import SweepResults, cell_map, error_bars, new_figure

from .claims import (
    EDGE_COLUMN,
    Episode,
    N,
    _cell_ranges,
    ablation_keys,
    any_wall,
    cell_numbers,
    claim_numbers,
    movo_episodes,
    write_tables,
)


# Figures -------------------------------------------------------------------------------------
def _cell_map(
    ax,
    values: list[list[float]],
    texts: list[list[str]],
    title: str,
    vmin: float,
    vmax: float,
    cmap: str,
):
    """One 5 x 5 map of the start cells (the lab's :func:`~pyoppt.lab.plots.cell_map`), laid
    out as ``pyoppt movo heuristic-table`` prints the grid."""
    return cell_map(
        ax,
        values,
        texts,
        vmin=vmin,
        vmax=vmax,
        cmap=cmap,
        x_ticks=[_cell_ranges(0, c)[1] + ("\nedge" if c == EDGE_COLUMN else "") for c in range(N)],
        y_ticks=[_cell_ranges(r, 0)[0] for r in range(N)],
        x_label="object y (m), column; the edge is at the right",
        y_label="object x (m), row; the robot is at the top",
        title=title,
    )


def _default_cells(cells: list[dict], p: float) -> dict:
    return {(c["row"], c["col"]): c for c in cells if c["default"] and c["object_p"] == p}


def behaviour_map(cells: list[dict], path: Path) -> Path | None:
    """Figure 1: fraction of episodes that lowered the wall before the first grasp attempt."""
    objects = sorted({c["object_p"] for c in cells if c["default"]}, reverse=True)
    if not objects:
        return None
    fig = new_figure(4.6 * len(objects) + 1.0, 4.8)
    axes = fig.subplots(1, len(objects), squeeze=False)[0]
    img = None
    for ax, p in zip(axes, objects):
        table = _default_cells(cells, p)
        vals = [
            [table[(r, c)]["wall_rate"] if (r, c) in table else math.nan for c in range(N)]
            for r in range(N)
        ]
        texts = [
            [
                (
                    f"{table[(r, c)]['wall_rate']:.2f}\nn={table[(r, c)]['n']}"
                    if (r, c) in table
                    else "n=0"
                )
                for c in range(N)
            ]
            for r in range(N)
        ]
        img = _cell_map(
            ax,
            vals,
            texts,
            f"p = {p:g}: wall lowered before the first grasp attempt",
            0.0,
            1.0,
            "viridis",
        )
    fig.colorbar(img, ax=list(axes), shrink=0.8, label="fraction of episodes")
    fig.suptitle("MOVO, default variant: where the robot lowers the wall first", fontsize=10)
    fig.savefig(path, dpi=110)
    return path


def success_map(cells: list[dict], path: Path) -> Path | None:
    """Figure 2: success rate and mean discounted return per start cell, per object."""
    objects = sorted({c["object_p"] for c in cells if c["default"]}, reverse=True)
    if not objects:
        return None
    means = [c["mean_return"] for c in cells if c["default"] and c["mean_return"] is not None]
    lo, hi = (min(means), max(means)) if means else (0.0, 1.0)
    if hi <= lo:
        lo, hi = lo - 1.0, hi + 1.0
    fig = new_figure(4.6 * len(objects) + 1.0, 9.0)
    axes = fig.subplots(2, len(objects), squeeze=False)
    for j, p in enumerate(objects):
        table = _default_cells(cells, p)
        for i, (key, name, vmin, vmax, cmap, fmt) in enumerate(
            (
                ("success_rate", "success rate", 0.0, 1.0, "viridis", "{:.2f}"),
                ("mean_return", "mean discounted return", lo, hi, "cividis", "{:.0f}"),
            )
        ):
            vals = [
                [
                    (
                        table[(r, c)][key]
                        if (r, c) in table and table[(r, c)][key] is not None
                        else math.nan
                    )
                    for c in range(N)
                ]
                for r in range(N)
            ]
            texts = [
                [
                    (
                        fmt.format(table[(r, c)][key]) + f"\nn={table[(r, c)]['n']}"
                        if (r, c) in table and table[(r, c)][key] is not None
                        else "n=0"
                    )
                    for c in range(N)
                ]
                for r in range(N)
            ]
            img = _cell_map(axes[i][j], vals, texts, f"p = {p:g}: {name}", vmin, vmax, cmap)
            if j == len(objects) - 1:
                fig.colorbar(img, ax=list(axes[i]), shrink=0.8, label=name)
    fig.suptitle("MOVO, default variant: outcome by start cell", fontsize=10)
    fig.savefig(path, dpi=110)
    return path


def steps_figure(episodes: list[Episode], path: Path) -> Path | None:
    """Figure 3: episode steps of the successful episodes, wall lowered or not."""
    default = [e for e in episodes if e.variant.is_default and e.success and e.steps is not None]
    objects = sorted({e.p for e in default}, reverse=True)
    if not objects:
        return None
    top = max(e.steps for e in default)
    bins = [b - 0.5 for b in range(1, top + 2)]
    fig = new_figure(5.0 * len(objects), 4.0)
    axes = fig.subplots(1, len(objects), squeeze=False)[0]
    for ax, p in zip(axes, objects):
        groups = []
        for name, test in (("wall lowered", True), ("wall not lowered", False)):
            steps = sorted(e.steps for e in default if e.p == p and any_wall(e) == test)
            med = f", median {steps[len(steps) // 2]}" if steps else ""
            groups.append((steps, f"{name} (n={len(steps)}{med})"))
        ax.hist(
            [g[0] for g in groups],
            bins=bins,
            label=[g[1] for g in groups],
            color=["#C44E52", "#4C72B0"],
        )
        ax.set_xlabel("steps of the episode (successful episodes)")
        ax.set_ylabel("episodes")
        ax.set_title(f"p = {p:g}: steps to grasp", fontsize=9)
        ax.legend(fontsize=7)
    fig.suptitle("MOVO, default variant: steps to a successful grasp", fontsize=10)
    fig.savefig(path, dpi=110)
    return path


def ablation_figure(cells: list[dict], path: Path) -> Path | None:
    """Figure 4: success rate, mean return and how often the wall came down before the first
    grasp attempt, per variant at each cell several variants share."""
    keys = ablation_keys(cells)
    if not keys:
        return None
    variants = []
    for c in cells:
        if c["variant"] not in variants:
            variants.append(c["variant"])
    by = {(c["object_p"], c["row"], c["col"], c["variant"]): c for c in cells}
    width = 0.8 / len(variants)
    colors = ["#4C72B0", "#C44E52", "#55A868", "#8172B2", "#CCB974", "#64B5CD"]
    fig = new_figure(min(40.0, max(8.0, 2.0 + 1.3 * len(keys))), 11.0)
    axes = fig.subplots(3, 1)
    for ax, (est, lo, hi, name) in zip(
        axes,
        (
            ("success_rate", "success_ci_low", "success_ci_high", "success rate"),
            ("mean_return", "return_ci_low", "return_ci_high", "mean discounted return"),
            # what the ablations of the planner's wall cost and search change (claim 1)
            ("wall_rate", "wall_ci_low", "wall_ci_high", "wall before the first CLOSE"),
        ),
    ):
        for j, v in enumerate(variants):
            got = [by.get((p, r, col, v)) for p, r, col in keys]
            h, yerr = error_bars(
                [g[est] if g else None for g in got],
                [g[lo] if g else None for g in got],
                [g[hi] if g else None for g in got],
            )
            xs = [i - 0.4 + width * (j + 0.5) for i in range(len(keys))]
            ax.bar(
                xs,
                h,
                width=width,
                yerr=yerr,
                capsize=3,
                label=v,
                color=colors[j % len(colors)],
                edgecolor="black",
                linewidth=0.5,
            )
            for x, g in zip(xs, got):
                if g:  # n just above the bottom of the panel
                    ax.text(
                        x,
                        0.01,
                        f"n={g['n']}",
                        transform=ax.get_xaxis_transform(),
                        ha="center",
                        va="bottom",
                        fontsize=6,
                    )
        ax.set_xticks(
            range(len(keys)), [f"p={p:g}\ncell ({r}, {col})" for p, r, col in keys], fontsize=8
        )
        ax.set_ylabel(name + " (95% CI)")
        ax.axhline(0, color="black", linewidth=0.5)
        ax.grid(axis="y", alpha=0.3)
        if est != "mean_return":
            ax.set_ylim(0, 1.05)
        if est == "success_rate":
            ax.legend(fontsize=7)
    fig.suptitle(
        "MOVO ablations by start cell (row, col; col 4 at the edge), 95% intervals", fontsize=10
    )
    fig.savefig(path, dpi=110)
    return path


def push_figure(pushes: list[dict], path: Path) -> Path | None:
    """Figure 5: after a push towards the edge with the wall up, how often the wall came down
    by the next CLOSE, by the column the push reached, per object."""
    if not pushes:
        return None
    objects = sorted({r["object_p"] for r in pushes}, reverse=True)
    columns = sorted({r["push_column"] for r in pushes})
    by = {(r["object_p"], r["push_column"]): r for r in pushes}
    width = 0.8 / len(objects)
    fig = new_figure(max(5.0, 1.6 * len(columns) + 2.0), 4.0)
    ax = fig.subplots()
    colors = ("#4C72B0", "#C44E52", "#55A868", "#8172B2")
    for j, p in enumerate(objects):
        color = colors[j % len(colors)]
        got = [by.get((p, col)) for col in columns]
        h, yerr = error_bars(
            [g["rate"] if g else None for g in got],
            [g["ci_low"] if g else None for g in got],
            [g["ci_high"] if g else None for g in got],
        )
        xs = [i - 0.4 + width * (j + 0.5) for i in range(len(columns))]
        ax.bar(
            xs,
            h,
            width=width,
            yerr=yerr,
            capsize=3,
            color=color,
            edgecolor="black",
            linewidth=0.5,
            label=f"p = {p:g}",
        )
        for x, g in zip(xs, got):
            if g:
                ax.text(
                    x,
                    0.01,
                    f"{g['count']}/{g['n']}",
                    transform=ax.get_xaxis_transform(),
                    ha="center",
                    va="bottom",
                    fontsize=7,
                )
    ax.set_xticks(
        range(len(columns)),
        [f"column {c}" + (" (edge)" if c == EDGE_COLUMN else "") for c in columns],
    )
    ax.set_xlabel("column the push reached")
    ax.set_ylabel("wall down at the next CLOSE (95% CI)")
    ax.set_ylim(0, 1.05)
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title(
        "MOVO, default variant: the answer to a push towards the edge, wall up", fontsize=9
    )
    fig.savefig(path, dpi=110)
    return path


# The hook ------------------------------------------------------------------------------------
def write_figures(results: SweepResults, out_dir: Path) -> list[Path]:
    """Every MOVO figure and table of a sweep into ``out_dir``; ``[]`` when it has no MOVO
    episode."""
    episodes, skipped = movo_episodes(results)
    if not episodes:
        return []
    out_dir = Path(out_dir)
    cells = cell_numbers(episodes)
    claims = claim_numbers(episodes)
    written = write_tables(cells, claims, out_dir, skipped)
    claims_path = out_dir / "claims.json"
    claims_path.write_text(json.dumps(claims, indent=2) + "\n", encoding="utf-8")
    written.append(claims_path)
    for draw, name in (
        (behaviour_map, "movo_behaviour_map.png"),
        (success_map, "movo_success_map.png"),
        (ablation_figure, "movo_ablation.png"),
    ):
        path = draw(cells, out_dir / name)
        if path:
            written.append(path)
    for path in (
        steps_figure(episodes, out_dir / "movo_steps_to_grasp.png"),
        push_figure(claims["pushes"], out_dir / "movo_push_response.png"),
    ):
        if path:
            written.append(path)
    return written
