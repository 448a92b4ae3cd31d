"""``pyoppt movo ...``: command-line tools of the MOVO plugin.

``pyoppt movo heuristic-table --p P --wall up|down`` prints the 5 x 5 table of the Markov-chain
heuristic, ``gamma^t (P_S R_S - P_F R_F) - t c``, in the layout the spec asks for ("rows across
the table, last column at the edge") so that it can be set beside the published tables for
p = 0.8 and p = 0.5. ``--what`` prints P_S, P_F or t instead; ``--format json`` prints only a
list of 5 rows of 5 numbers, for scripts.

``--push-split A,B,C`` sets how a failed attempt pushes the object (towards the robot, straight,
away; default 0.25,0.5,0.25, which prints the seed report's wall-up Tables 1 and 3; its text's
1/3 each is ``--push-split 1/3,1/3,1/3``). ``--steps-from wall-up`` takes t from the wall-up
chain, the reading that prints the seed's wall-down Tables 2 and 4 (docs/results/movo.md).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from typing import Any

from pyoppt.contracts.hookspecs import hookimpl

from . import markov_chain as mc

#: --what -> (title, number format) of the printed quantity.
WHAT: dict[str, tuple[str, str]] = {
    "value": ("value gamma^t (P_S R_S - P_F R_F) - t c", "{:.2f}"),
    "success": ("P_S, probability of ending in SUCCESS", "{:.4f}"),
    "fail": ("P_F, probability of ending in FAIL", "{:.4f}"),
    "steps": ("t, expected grasp attempts until absorption", "{:.3f}"),
}


def _interval(name: str, lo: float, hi: float, lo_open: bool) -> Callable[[str], float]:
    """An argparse ``type`` accepting a float in ``(lo, hi]`` or ``[lo, hi]``, with a clear
    error."""
    shown = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{name} must be a number in {shown}, got {text!r}"
            ) from None
        if not ((lo < v) if lo_open else (lo <= v)) or not v <= hi:  # also rejects NaN
            raise argparse.ArgumentTypeError(f"{name} must be in {shown}, got {text}")
        return v

    parse.__name__ = name  # argparse names the type in some messages
    return parse


def _number(text: str) -> float:
    """A float, or a fraction such as ``1/3``."""
    num, sep, den = text.strip().partition("/")
    return float(num) / float(den) if sep else float(num)


def parse_split(text: str) -> tuple[float, float, float]:
    """``--push-split``: three comma-separated numbers (fractions allowed) that
    :func:`.markov_chain.check_split` accepts."""
    try:
        values = [_number(v) for v in text.split(",")]
    except (ValueError, ZeroDivisionError):
        raise argparse.ArgumentTypeError(
            f"push split must be three comma-separated numbers, such as 0.25,0.5,0.25; got {text!r}"
        ) from None
    try:
        return mc.check_split(values)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


parse_split.__name__ = "push split"


def _table(args: argparse.Namespace):
    wall = args.wall == "down"
    if args.what == "value":
        return mc.value_table(
            args.p,
            wall,
            gamma=args.gamma,
            r_success=args.r_success,
            r_fail=args.r_fail,
            step_cost=args.step_cost,
            p_support=args.p_support,
            split=args.push_split,
            steps_from_wall_up=args.steps_from == "wall-up",
        )
    res = mc.chain(args.p, wall, args.p_support, split=args.push_split)
    if args.what == "steps" and args.steps_from == "wall-up":
        return mc.chain(args.p, False, args.p_support, split=args.push_split).t
    return {"success": res.p_success, "fail": res.p_fail, "steps": res.t}[args.what]


def format_text(table: Any, args: argparse.Namespace) -> str:
    """The table with a header (quantity, p, wall, constants, layout) and x / y cell labels."""
    title, fmt = WHAT[args.what]
    x0, x1, y0, y1 = mc.AREA
    n = len(table)
    dx, dy = (x1 - x0) / n, (y1 - y0) / n
    lines = [
        f"MOVO Markov-chain heuristic: {title}",
        f"p = {args.p:g}, wall {args.wall}, p_support = {args.p_support:g}, push split "
        + "/".join(f"{v:.4g}" for v in args.push_split)
        + (" (towards the robot/straight/away)")
        + (", t from the wall-up chain" if args.steps_from == "wall-up" else "")
        + (
            f", gamma = {args.gamma:g}, R_S = {args.r_success:g}, R_F = {args.r_fail:g}, "
            f"c = {args.step_cost:g}"
            if args.what == "value"
            else ""
        ),
        f"layout: {mc.LAYOUT}",
    ]
    row_labels = [f"row {r}  x {x0 + r * dx:.2f}..{x0 + (r + 1) * dx:.2f}" for r in range(n)]
    col_names = [f"col {c}" for c in range(n)]
    col_names[-1] += " (edge)"
    col_ranges = [f"y {y0 + c * dy:+.2f}..{y0 + (c + 1) * dy:+.2f}" for c in range(n)]
    cells = [[fmt.format(float(v)) for v in row] for row in table]
    lw = max(len(s) for s in row_labels)
    cw = max(len(s) for s in col_names + col_ranges + [c for row in cells for c in row])
    for header in (col_names, col_ranges):
        lines.append(" " * lw + "  " + "  ".join(s.rjust(cw) for s in header))
    for label, row in zip(row_labels, cells):
        lines.append(label.ljust(lw) + "  " + "  ".join(s.rjust(cw) for s in row))
    return "\n".join(lines)


def cmd_heuristic_table(args: argparse.Namespace) -> int:
    """Print one table; exit status 0."""
    table = _table(args)
    if args.format == "json":
        print(json.dumps([[float(v) for v in row] for row in table]))
    else:
        print(format_text(table, args))
    return 0


@hookimpl
def pyoppt_register_commands(subparsers: Any) -> None:
    """Add ``pyoppt movo`` and its ``heuristic-table`` subcommand."""
    movo = subparsers.add_parser(
        "movo",
        help="tools of the MOVO two-arm wall-grasping problem",
        description="Tools of the MOVO two-arm wall-grasping problem.",
    )
    sub = movo.add_subparsers(dest="movo_command", required=True, metavar="COMMAND")
    p = sub.add_parser(
        "heuristic-table",
        help="print the 5 x 5 Markov-chain heuristic table for one p and wall",
        description="Print the 5 x 5 table gamma^t (P_S R_S - P_F R_F) - t c of the Markov-chain "
        "heuristic (or P_S, P_F, t with --what), laid out with rows across the "
        "table and the last column at the edge.",
    )
    p.add_argument(
        "--p",
        type=_interval("p", 0.0, 1.0, lo_open=True),
        required=True,
        help="grasp-success probability of the object, in (0, 1] (0.8 tube, 0.5 ball)",
    )
    p.add_argument("--wall", choices=("up", "down"), required=True, help="left-arm wall state")
    p.add_argument(
        "--format",
        choices=("text", "json"),
        default="text",
        help="text: an aligned table with a header; json: only a list of 5 rows",
    )
    p.add_argument(
        "--what",
        choices=tuple(WHAT),
        default="value",
        help="value (default), success (P_S), fail (P_F) or steps (t)",
    )
    p.add_argument(
        "--gamma",
        type=_interval("gamma", 0.0, 1.0, lo_open=True),
        default=mc.GAMMA,
        help=f"discount factor (default {mc.GAMMA})",
    )
    p.add_argument(
        "--p-support",
        type=_interval("p-support", 0.0, 1.0, lo_open=False),
        default=mc.P_SUPPORT,
        help=f"grasp-success probability against the wall (default {mc.P_SUPPORT})",
    )
    p.add_argument(
        "--push-split",
        type=parse_split,
        default=mc.PUSH_SPLIT,
        metavar="A,B,C",
        help="how a failed attempt pushes the object: probabilities of diagonally towards the "
        "robot, straight and diagonally away (along a lowered wall: towards the robot, stay, "
        "away), non-negative, summing to 1; fractions such as 1/3 allowed (default "
        + ",".join(f"{v:g}" for v in mc.PUSH_SPLIT)
        + ", which reproduces the seed's tables; its text says 1/3,1/3,1/3)",
    )
    p.add_argument(
        "--steps-from",
        choices=("own", "wall-up"),
        default="own",
        help="own (default): t of the chain of the wall state; wall-up: t of the wall-up chain "
        "with the wall state's P_S and P_F, the reading that reproduces the seed's wall-down "
        "tables (it counts one attempt where the wall column needs 1/p_support)",
    )
    p.add_argument(
        "--r-success",
        type=float,
        default=mc.R_SUCCESS,
        help=f"reward of a successful grasp R_S (default {mc.R_SUCCESS:g})",
    )
    p.add_argument(
        "--r-fail",
        type=float,
        default=mc.R_FAIL,
        help=f"penalty of losing the object R_F (default {mc.R_FAIL:g})",
    )
    p.add_argument(
        "--step-cost",
        type=float,
        default=mc.STEP_COST,
        help=f"cost of one step c (default {mc.STEP_COST:g})",
    )
    p.set_defaults(func=cmd_heuristic_table)
