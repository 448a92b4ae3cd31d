"""The ``pyoppt`` command: run, check, plugins, schema, playback, plot, and plugins'
subcommands.

Exit status: 0 success, 1 a run that failed inside a plugin, 2 a bad problem file or command
line. User mistakes never show a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import inspect
import json
import os
import re
import signal
import sys
import textwrap
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from pyoppt.contracts.errors import PluginError, ProblemFileError, did_you_mean


class _Parser(argparse.ArgumentParser):
    """argparse with "did you mean" for mistyped subcommands and options."""

    def error(self, message: str):
        m = re.search(r"invalid choice: '([^']+)' \(choose from (.+)\)", message)
        if m:
            choices = re.findall(r"'([^']+)'", m.group(2))
            message += did_you_mean(m.group(1), choices)
        m = re.search(r"unrecognized arguments: (--?[\w-]+)", message)
        if m:
            opts = [o for a in self._actions for o in a.option_strings]
            message += did_you_mean(m.group(1), opts)
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def _count(text: str) -> int:
    """argparse type: a whole number >= 0 (seeds and episode indices)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {value}")
    return value


def _positive(text: str) -> int:
    value = _count(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a number >= 1, got {value}")
    return value


def _console(stderr: bool = False):
    from rich.console import Console

    return Console(stderr=stderr, highlight=False)


def _load(args) -> Any:
    from pyoppt.problem.config import load_problem

    return load_problem(args.file, list(args.set or []), registry=_manager().registry)


def _manager():
    from pyoppt.contracts.registry import default_manager

    return default_manager()


# optional extras ------------------------------------------------------------------------------
#: The extra that brings each optional top-level module, and the name pip knows it by.
EXTRAS: dict[str, tuple[str, str]] = {
    "matplotlib": ("lab", "matplotlib"),
    "PIL": ("lab", "Pillow"),
    "pybullet": ("world", "pybullet"),
    "trimesh": ("world", "trimesh"),
    "fcl": ("world", "python-fcl"),
    "ray": ("ray", "ray"),
}


class MissingExtra(Exception):
    """A command needs an optional extra that is not installed; the message is the one line
    the user sees."""


def extra_message(module: str, who: str, why: str = "") -> str:
    """``pyoppt plot needs matplotlib: pip install "pyoppt[lab]"``."""
    extra, dist = EXTRAS[module]
    return f'{who} needs {dist}{why}: pip install "pyoppt[{extra}]"'


def _importable(module: str) -> bool:
    """Whether ``module`` can be found, without importing it (pybullet prints a banner)."""
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a blocked or half-removed module
        return False


def _need(module: str, who: str, why: str = "") -> None:
    if not _importable(module):
        raise MissingExtra(extra_message(module, who, why))


def _need_world(loaded, file) -> None:
    if loaded.world:
        _need("pybullet", str(file), " for its [world] table")


# run ------------------------------------------------------------------------------------------
def _default_out(name: str) -> Path:
    """``runs/NAME/TIMESTAMP``, with ``-2``, ``-3``... when a run of the same second has it."""
    base = Path("runs") / name / time.strftime("%Y%m%d-%H%M%S")
    out, n = base, 1
    while out.exists():
        n += 1
        out = base.with_name(f"{base.name}-{n}")
    return out


def _check_out(out: Path, overwrite: bool) -> None:
    """Before the run: a RecordsError when ``out`` cannot hold the records, or holds an earlier
    run's records and ``--overwrite`` was not given."""
    from pyoppt.contracts.errors import RecordsError
    from pyoppt.running.recording import check_out, earlier_records

    check_out(out)
    found = earlier_records(out)
    if found and not overwrite:
        raise RecordsError(
            f"{out} holds the records of an earlier run ({found}); give another --out, "
            "or --overwrite to replace them"
        )


def cmd_run(args) -> int:
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from pyoppt.contracts.errors import RecordsError
    from pyoppt.running.runner import RunError, run

    loaded = _load(args)
    _need_world(loaded, args.file)
    out = Path(args.out) if args.out else _default_out(loaded.problem.name)
    try:
        _check_out(out, args.overwrite)
    except RecordsError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    runs = args.runs if args.runs is not None else loaded.problem.runs
    if args.episode:
        runs = len(args.episode)
    manager = _manager()
    console = _console()
    console.print(
        f"[bold]{loaded.problem.name}[/]: {runs} episode(s), seed "
        f"{args.seed if args.seed is not None else loaded.problem.seed}, "
        f"records in {out}"
    )
    progress = Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        console=console,
        disable=args.quiet,
    )
    with progress:
        task = progress.add_task("episodes", total=runs, info="")

        def on_step(ep: int, step: int, ret: float) -> None:
            progress.update(task, info=f"episode {ep} step {step} return {ret:.2f}")

        def on_episode(ep: int, record: dict, summary: dict) -> None:
            progress.update(
                task,
                advance=1,
                info=f"mean discounted return {summary['mean_discounted_return']:.2f}",
            )
            if not console.is_terminal and not args.quiet:
                console.print(
                    f"episode {ep}: discounted return {record['discounted_return']:.3f}"
                    f", {record['steps']} steps, success {record['success']}"
                )

        try:
            summary = run(
                loaded,
                runs=runs,
                seed=args.seed,
                episodes=args.episode,
                out=out,
                hook=manager.hook,
                versions=manager.registry.versions,
                on_step=on_step,
                on_episode=on_episode,
            )
        except RunError as err:
            progress.stop()
            print(f"error: {err}\nrecords so far are in {out}", file=sys.stderr)
            return 1
        except RecordsError as err:
            progress.stop()
            if not err.during_run:  # the folder could not be used: nothing ran
                print(f"error: {err}", file=sys.stderr)
                return 2
            print(f"error: {err}\nrecords so far are in {out}", file=sys.stderr)
            return 1
    print_summary(console, loaded.problem.name, summary)
    return 0


def print_summary(console, title: str, s: dict) -> None:
    from rich.table import Table

    t = Table(title=f"{title}: summary over {s.get('n_episodes', 0)} episode(s)")
    t.add_column("measure")
    t.add_column("value", justify="right")
    if s.get("n_episodes"):
        t.add_row(
            "mean discounted return",
            f"{s['mean_discounted_return']:.3f} ± {s['stderr_discounted_return']:.3f} (s.e.)",
        )
        t.add_row("mean return", f"{s['mean_return']:.3f}")
        means = s.get("success_means", "success")
        t.add_row(
            f"{means} (success rate)" if means != "success" else "success rate",
            f"{s['success_rate']:.1%} ({round(s['success_rate'] * s['n_episodes'])} of "
            f"{s['n_episodes']})",
        )
        counts = s.get("counts") or {}
        for key, value in (s.get("metrics") or {}).items():
            name, count = key.replace("_", " "), counts.get(key)
            if count is not None and "yes" in count:  # a yes/no one: in how many episodes
                t.add_row(f"{name} (episodes)", f"{count['yes']} of {count['episodes']}")
            elif count is not None:  # a count: in all, and per episode
                t.add_row(f"{name} (in all)", f"{count['total']} ({value:.3g} per episode)")
            else:
                t.add_row(f"{name} (mean per episode)", f"{value:.3g}")
        t.add_row("mean steps", f"{s['mean_steps']:.2f}")
        t.add_row("planning episodes per step", f"{s['mean_episodes_per_step']:.1f}")
        if s.get("episodes_per_cpu_s"):
            t.add_row("planning episodes per CPU second", f"{s['episodes_per_cpu_s']:.0f}")
    console.print(t)


# sweep ----------------------------------------------------------------------------------------
def _duration(seconds: float) -> str:
    m = int(round(seconds / 60))
    return "under a minute" if m < 1 else f"{m // 60} h {m % 60:02d} min" if m >= 60 else f"{m} min"


class PlainProgress:
    """One line per finished combination, for output that is not a terminal: the counts, the
    time since this call started and an estimate of the time left from this call's pace."""

    def __init__(self, console, clock=time.monotonic) -> None:
        self.console, self.clock = console, clock
        self.start = clock()
        self.finished: int | None = None  # finished when this call began (skipped ones)

    def update(self, c: dict) -> None:
        finished = c["done"] + c["failed"]
        if self.finished is None:
            self.finished = self.first = finished
            if finished:
                self.console.print(
                    f"combinations {finished}/{c['total']}: {c['skipped']} "
                    f"finished by an earlier call",
                    soft_wrap=True,
                )
            return
        if finished == self.finished:
            return
        self.finished = finished
        elapsed = self.clock() - self.start
        line = (
            f"combinations {finished}/{c['total']}: done {c['done']}, running "
            f"{c['running']}, failed {c['failed']}; {_duration(elapsed)} elapsed"
        )
        if finished < c["total"]:
            pace = elapsed / (finished - self.first)
            left = _duration(pace * (c["total"] - finished))
            line += f", {left} left" if left.startswith("under") else f", about {left} left"
        self.console.print(line, soft_wrap=True)


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """SIGTERM (kill, a batch system's stop) raises KeyboardInterrupt here, so that a sweep
    stops its workers and says where it got to, as for Ctrl-C."""

    def handler(signum, frame):
        raise KeyboardInterrupt

    try:
        old = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread: leave the signal alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def cmd_sweep(args) -> int:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from pyoppt.lab.backends import BackendUnavailable, make_backend
    from pyoppt.lab.sweep import SweepInterrupted, sweep

    if args.experiment and (
        args.file or args.grid or args.seeds is not None or args.seed is not None
    ):
        args.sweep_parser.error(
            "--experiment names the problem files, grids and seeds: give "
            "no FILE, --grid, --seeds or --seed with it"
        )
    if not args.experiment and not args.file:
        args.sweep_parser.error(
            "give a problem FILE (with --grid KEY=V1,V2,...) or --experiment EXPERIMENT.toml"
        )
    _sweep_needs_world(args)
    try:
        backend = make_backend(args.backend, args.workers, args.address)
    except BackendUnavailable as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    console = _console()
    # A bar redraws in place on a terminal; into a log file (nohup, CI) it would print nothing
    # until the end, so there each finished combination gets a line of its own instead.
    plain = None if args.quiet or console.is_terminal else PlainProgress(console)
    progress = Progress(
        TextColumn("combinations"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        TextColumn("left"),
        TimeRemainingColumn(),
        console=console,
        disable=args.quiet or plain is not None,
    )
    last: dict = {}
    with progress, _sigterm_as_interrupt():
        task = progress.add_task("sweep", total=None, info="")

        def on_progress(c: dict) -> None:
            last.update(c)
            progress.update(
                task,
                total=c["total"],
                completed=c["done"] + c["failed"],
                info=f"done {c['done']}, running {c['running']}, failed {c['failed']}",
            )
            if plain is not None:
                plain.update(c)

        try:
            if args.experiment:
                from pyoppt.lab.experiments import run_experiment

                counts = run_experiment(
                    args.experiment,
                    args.out,
                    backend=backend,
                    sets=args.set or [],
                    on_progress=on_progress,
                )
            else:
                counts = sweep(
                    args.file,
                    args.grid or [],
                    args.seeds or 1,
                    args.out,
                    base_seed=1 if args.seed is None else args.seed,
                    sets=args.set or [],
                    on_progress=on_progress,
                    backend=backend,
                )
        except SweepInterrupted as err:
            progress.stop()
            print(f"error: {err}", file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            progress.stop()
            if last:
                print(
                    f"interrupted: {last['done']} of {last['total']} combinations finished "
                    f"and kept; the same command resumes the sweep (records in {args.out})",
                    file=sys.stderr,
                )
            else:
                print(
                    f"interrupted before the sweep started; combinations finished earlier in "
                    f"{args.out} are kept",
                    file=sys.stderr,
                )
            return 130
        except BackendUnavailable as err:
            progress.stop()
            print(f"error: {err}", file=sys.stderr)
            return 2
    console.print(
        f"{counts['done']} of {counts['total']} combinations done "
        f"({counts['skipped']} from an earlier call), {counts['failed']} failed; "
        f"results in {Path(args.out) / 'results.csv'}"
    )
    return 1 if counts["failed"] else 0


def _sweep_needs_world(args) -> None:
    """A sweep of a problem file with a [world] table stops here, without pybullet, rather
    than fail every combination in its worker."""
    if _importable("pybullet"):
        return
    from pyoppt.problem.config import load_problem

    registry = _manager().registry
    try:
        if args.experiment:
            from pyoppt.lab.experiments import load_experiment

            parts = load_experiment(args.experiment, args.set or [], check=False).parts
            files = [(part.file, list(part.sets)) for part in parts]
        else:
            files = [(args.file, list(args.set or []))]
        worlds = [file for file, sets in files if load_problem(file, sets, registry=registry).world]
    except (ProblemFileError, PluginError, OSError):
        return  # the sweep itself reports what is wrong with the files
    if worlds:
        _need("pybullet", str(worlds[0]), " for its [world] table")


# plot -----------------------------------------------------------------------------------------
def cmd_plot(args) -> int:
    _need("matplotlib", "pyoppt plot")
    from pyoppt.lab.plots import SweepFolderError, plot_sweep

    try:
        report = plot_sweep(args.sweep_dir, args.out, hook=_manager().hook)
    except SweepFolderError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    print(f"{len(report.files)} file(s) written:")
    for path in report.files:
        print(f"  {path}")
    for message in report.errors:
        print(f"error: figures of plugin {message}", file=sys.stderr)
    return 1 if report.errors else 0


# check ----------------------------------------------------------------------------------------
def cmd_check(args) -> int:
    from rich.table import Table

    from pyoppt.problem.build import build

    loaded = _load(args)
    _need_world(loaded, args.file)
    built = build(loaded)
    console = _console()
    t = Table(title=f"{args.file}: problem {loaded.problem.name!r} is valid")
    for col in ("role", "kind", "plugin", "package"):
        t.add_column(col)
    for role, model in (("planning", built.planning), ("execution", built.execution)):
        for comp in model.components:
            t.add_row(role, comp.kind, comp.name, type(comp).package)
    t.add_row("", "solver", built.solver.name, type(built.solver).package)
    console.print(t)
    sp = built.planning
    console.print(
        f"state: {sp.state_space.size} dims ({', '.join(sp.state_space.names)}); "
        f"actions: {sp.action_space.n}; observation: {sp.observation_space.size} dims"
    )
    for warning in built.solver.warnings():
        print(f"warning: solver {built.solver.name}: {warning}", file=sys.stderr)
    if args.deep:
        from pyoppt.running.checker import check_changes, check_model

        report = check_model(built.planning, seed=0)
        if loaded.changes:  # they change the model they are checked on: the last check
            check_changes(built.planning, loaded.changes, report, seed=0)
        console.print(report.render())
        return 0 if report.ok else 1
    return 0


# plugins --------------------------------------------------------------------------------------
#: The width of ``pyoppt plugins`` when its output is not a terminal and COLUMNS is not set.
PLAIN_WIDTH = 100


def cmd_plugins(args) -> int:
    reg = _manager().registry
    if args.schema:
        kind, _, name = args.schema.partition(":")
        if not name:
            matches = [(k, n) for k, n, _ in reg.all() if n == kind]
            if not matches:
                raise ProblemFileError(
                    [
                        _cli_problem(
                            f'no plugin "{kind}"' + did_you_mean(kind, [n for _, n, _ in reg.all()])
                        )
                    ]
                )
            kind, name = matches[0]
        try:
            cls = reg.get(kind, name)
        except KeyError as exc:
            raise ProblemFileError([_cli_problem(exc.args[0])]) from None
        print(json.dumps(cls.Options.model_json_schema(), indent=2))
        return 0
    rows = [
        {
            "kind": k,
            "name": n,
            "package": c.package,
            "version": reg.versions.get(c.package, "unknown"),
            "description": (c.__doc__ or "").strip().splitlines()[0] if c.__doc__ else "",
        }
        for k, n, c in reg.all()
    ]
    if args.json:
        print(
            json.dumps(
                {"components": rows, "failures": [f.__dict__ for f in reg.failures]}, indent=2
            )
        )
        return 0
    summaries = [_summary(c) for _, _, c in reg.all()]
    console = _console()
    if console.is_terminal:
        from rich.text import Text

        for line, style in plugin_listing(rows, summaries, reg.failures, console.width):
            console.print(Text(line, style=style), soft_wrap=True)
    else:  # a pipe or a file: plain text at a fixed width, whatever the terminal's
        for line, _ in plugin_listing(rows, summaries, reg.failures, _plain_width()):
            print(line)
        sys.stdout.flush()  # here, where a closed pipe is caught, not at exit
    return 0


def _summary(cls: type) -> str:
    """The first paragraph of a component's docstring, on one line (``--json`` keeps its first
    line alone)."""
    doc = inspect.cleandoc(cls.__doc__ or "")
    return " ".join(doc.split("\n\n")[0].split())


def _plain_width() -> int:
    try:
        columns = int(os.environ.get("COLUMNS", ""))
    except ValueError:
        return PLAIN_WIDTH
    return columns if columns >= 40 else PLAIN_WIDTH


def _wrapped(text: str, width: int, indent: str) -> list[str]:
    return textwrap.wrap(
        text, width=width, initial_indent=indent, subsequent_indent=indent, break_on_hyphens=False
    ) or [indent.rstrip()]


def plugin_listing(
    rows: list[dict], summaries: list[str], failures: list, width: int
) -> list[tuple[str, str]]:
    """The lines of ``pyoppt plugins``, each with a rich style: components grouped by kind,
    each name with its package and version, its description wrapped under it; then the plugins
    that failed to load, each with why. No line is wider than ``width`` (a name line only when
    the name alone is)."""
    width = max(40, width)
    packages = sorted({r["package"] for r in rows})
    lines: list[tuple[str, str]] = []
    title = (
        f"installed pyoppt components: {len(rows)} from {len(packages)} "
        f"package{'s' if len(packages) != 1 else ''} ({', '.join(packages)})"
        if rows
        else "no pyoppt components installed"
    )
    lines += [(t, "bold") for t in _wrapped(title, width, "")]
    name_w = max([len(r["name"]) for r in rows] + [0])
    kind = None
    for r, summary in zip(rows, summaries):
        if r["kind"] != kind:
            kind = r["kind"]
            lines += [("", ""), (kind, "bold cyan")]
        origin = f"{r['package']} {r['version']}"
        head = f"  {r['name']:<{name_w}}  {origin}"
        if len(head) <= width:
            lines.append((head, ""))
        else:  # a name too long to align beside the others
            lines += [(h, "") for h in _wrapped(f"{r['name']}  {origin}", width, "  ")]
        lines += [(d, "dim") for d in _wrapped(summary or "(no description)", width, "      ")]
    if failures:
        lines += [
            ("", ""),
            (
                f"failed to load: {len(failures)} plugin{'s' if len(failures) != 1 else ''}",
                "bold red",
            ),
        ]
        for f in failures:
            lines += [(h, "") for h in _wrapped(f"{f.entry_point} ({f.package})", width, "  ")]
            lines += [(d, "red") for d in _wrapped(_failure_text(f.error), width, "      ")]
    return lines


def _failure_text(error: str) -> str:
    """A load failure's error, with the extra to install when it is a missing optional
    library."""
    m = re.search(r"No module named '([^'.]+)", error)
    if m and m.group(1) in EXTRAS:
        extra, dist = EXTRAS[m.group(1)]
        return f'{error}; {dist} comes with pyoppt\'s {extra} extra: pip install "pyoppt[{extra}]"'
    return error


def _cli_problem(message: str):
    from pyoppt.contracts.errors import Problem

    return Problem("command line", "", message)


def cmd_schema(args) -> int:
    from pyoppt.problem.config import problem_schema

    print(json.dumps(problem_schema(), indent=2))
    return 0


# playback -------------------------------------------------------------------------------------
def _size(text: str) -> tuple[int, int]:
    """argparse type: WIDTHxHEIGHT in pixels, e.g. 480x360."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m or min(int(m.group(1)), int(m.group(2))) < 16:
        raise argparse.ArgumentTypeError(
            f"expected WIDTHxHEIGHT in pixels (each >= 16), e.g. 480x360, got {text!r}"
        )
    return int(m.group(1)), int(m.group(2))


def cmd_playback(args) -> int:
    _need("matplotlib", "pyoppt playback")
    _need("PIL", "pyoppt playback")
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from pyoppt.lab.playback import PlaybackError, open_playback

    try:
        pb = open_playback(
            args.run_dir, args.episode, size=args.size, top=args.top, registry=_manager().registry
        )
    except PlaybackError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    console = _console()
    progress = Progress(
        TextColumn(f"episode {pb.episode}: frames"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        disable=args.quiet,
    )
    with progress:
        task = progress.add_task("frames", total=len(pb))

        def on_frame(done: int, n: int) -> None:
            progress.update(task, completed=done)

        if args.gif:
            written = [pb.write_gif(args.gif, frame_ms=args.frame_ms, on_frame=on_frame)]
        else:
            written = pb.write_pngs(args.png_dir, on_frame=on_frame)
    where = args.gif if args.gif else f"{args.png_dir} ({len(written)} PNG files)"
    if not args.quiet:
        console.print(f"wrote {where}")
    return 0


# main -----------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="pyoppt",
        description="Online POMDP planning: run, check and list problems and plugins.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def problem_args(p):
        p.add_argument("file", help="the TOML problem file")
        p.add_argument(
            "--set",
            action="append",
            metavar="KEY.PATH=VALUE",
            help="override one value of the problem file (repeatable)",
        )

    p = sub.add_parser("run", help="run the episodes of a problem and record them")
    problem_args(p)
    p.add_argument("--runs", type=_positive, help="episodes to run (default: problem.runs)")
    p.add_argument("--seed", type=_count, help="base seed (default: problem.seed)")
    p.add_argument(
        "--episode",
        type=_count,
        action="append",
        metavar="I",
        help="run only episode I (repeatable): replays it exactly, since episode I "
        "depends on the seed and I alone",
    )
    p.add_argument(
        "--out",
        help="folder for the records (default: runs/NAME/TIMESTAMP); a folder that holds "
        "earlier records is refused unless --overwrite is given",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the records of an earlier run in the --out folder",
    )
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "sweep",
        help="run every combination of grid values and seeds, "
        "resumably, each with its own records (docs/sweeps.md)",
    )
    p.add_argument("file", nargs="?", help="the TOML problem file (or give --experiment)")
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY.PATH=VALUE",
        help="override one value of the problem file (repeatable)",
    )
    p.add_argument(
        "--experiment",
        metavar="EXPERIMENT.toml",
        help="run every part of an experiment file, each a problem file with its "
        "own grid and seeds, as one sweep",
    )
    p.add_argument(
        "--grid",
        action="append",
        metavar="KEY=V1,V2,...",
        help="a key of the problem file and its values (repeatable); values are "
        "TOML, commas inside [...] belong to the value",
    )
    p.add_argument("--seeds", type=_positive, help="seeds per grid point (default 1)")
    p.add_argument("--seed", type=_count, help="the first seed (default 1)")
    p.add_argument("--out", required=True, help="the sweep's folder; the same command resumes")
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="where combinations run: local worker processes, or Ray tasks "
        "(pip install 'pyoppt[ray]'); default local",
    )
    p.add_argument(
        "--address",
        metavar="ADDR",
        help="ray: join this Ray cluster (e.g. auto) instead of starting a local Ray",
    )
    p.add_argument(
        "--workers",
        type=_positive,
        help="combinations at a time (default 1; with --address, the cluster's CPUs)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=cmd_sweep, sweep_parser=p)

    p = sub.add_parser(
        "plot",
        help="figures and tables of a sweep: success and return by grid "
        "value with 95%% intervals, and plugins' figures",
    )
    p.add_argument("sweep_dir", metavar="SWEEP_DIR", help="a sweep folder (pyoppt sweep --out)")
    p.add_argument(
        "--out", metavar="DIR", help="folder for the figures (default SWEEP_DIR/figures)"
    )
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("check", help="validate a problem file and construct every component")
    problem_args(p)
    p.add_argument(
        "--deep", action="store_true", help="also run the component checker on the planning model"
    )
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("plugins", help="list installed components by kind")
    p.add_argument("--json", action="store_true", help="machine-readable listing")
    p.add_argument("--schema", metavar="[KIND:]NAME", help="print one component's options schema")
    p.set_defaults(func=cmd_plugins)

    p = sub.add_parser("schema", help="print the JSON schema of problem files")
    p.set_defaults(func=cmd_schema)

    p = sub.add_parser(
        "playback",
        help="replay a recorded episode as pictures, from the "
        "records alone (needs output.save_particles = true)",
    )
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (pyoppt run ... --out DIR)")
    p.add_argument(
        "--episode",
        type=_count,
        metavar="E",
        help="the episode to replay (default: the first recorded)",
    )
    to = p.add_mutually_exclusive_group(required=True)
    to.add_argument("--gif", metavar="FILE", help="write one animated GIF")
    to.add_argument("--png-dir", metavar="DIR", help="write one PNG per step into DIR")
    p.add_argument(
        "--size",
        type=_size,
        default=(480, 360),
        metavar="WxH",
        help="scene picture in pixels (default 480x360); the belief panel is as tall",
    )
    p.add_argument(
        "--top",
        type=_positive,
        default=5,
        metavar="N",
        help="root actions of the planner to list per step (default 5)",
    )
    p.add_argument(
        "--frame-ms",
        type=_positive,
        default=800,
        metavar="MS",
        help="GIF: milliseconds per frame (default 800)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=cmd_playback)

    _register_plugin_commands(sub)
    return parser


def _register_plugin_commands(sub: Any) -> None:
    """Each plugin's commands in turn, in pluggy's call order. A plugin whose hook raises
    loses its commands, with a warning that names it; every other command still works."""
    caller = _manager().hook.pyoppt_register_commands
    for impl in reversed(caller.get_hookimpls()):
        # what argparse holds of the commands, to take back what a failing hook added
        names, listed = dict(sub.choices), list(sub._choices_actions)
        try:
            impl.function(*[{"subparsers": sub}[name] for name in impl.argnames])
        except Exception as exc:  # noqa: BLE001 - any plugin fault; reported, not raised
            from pyoppt.running.runner import plugin_hook_error

            sub.choices.clear()
            sub.choices.update(names)
            sub._choices_actions[:] = listed
            err = plugin_hook_error("pyoppt_register_commands", impl.plugin, exc)
            print(f"warning: {err}; its commands are left out", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    args = None
    try:
        # plugin discovery takes most of a second: a Ctrl-C during it ends as quietly as one
        # during a run
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except ProblemFileError as err:
        print(err.render(), file=sys.stderr)  # plain text: messages must not be re-wrapped
        return 2
    except PluginError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except MissingExtra as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as err:  # an optional library imported deeper down
        module = (err.name or "").partition(".")[0]
        if module not in EXTRAS:
            raise
        who = f"pyoppt {args.command}" if args is not None else "pyoppt"
        print(f"error: {extra_message(module, who)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            "interrupted" + ("; records so far are kept" if args is not None else ""),
            file=sys.stderr,
        )
        return 130
    except BrokenPipeError:  # the reader went away (`pyoppt plugins | head`): end quietly
        # Python flushes stdout again at exit: point it at devnull, where that cannot fail
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # as a shell reports a command ended by SIGPIPE


if __name__ == "__main__":
    sys.exit(main())
