"""Every pyoppt hook, documented in one place.

A plugin is a module named by an entry point in the group ``pyoppt``::

    [project.entry-points.pyoppt]
    my_plugin = "my_package.plugin"

and implements any of the hooks below with ``@pyoppt.hookimpl``. pyoppt's own solver is
registered through the same hooks as any third-party plugin.

Three families of hooks:

- **Registration** hooks run once, when the plugin manager starts: they tell pyoppt which
  components and command-line subcommands a plugin offers.
- **Lifecycle** hooks run around a run, an episode and a step. They observe and record; they
  never run inside the tree search, which calls components directly.
- **Tool** hooks let a plugin draw its problem in ``pyoppt playback`` and ``pyoppt plot``,
  from records alone.
"""

from __future__ import annotations

from typing import Any

import pluggy

PROJECT = "pyoppt"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


# Registration --------------------------------------------------------------------------------
@hookspec
def pyoppt_register_components() -> list[type]:  # type: ignore[empty-body]
    """Return the component classes this plugin offers.

    Each class subclasses a base of :mod:`pyoppt.contracts.components` and sets ``kind`` and
    ``name``. Two components of one kind and one name are an error naming both packages.
    """


@hookspec
def pyoppt_register_commands(subparsers: Any) -> None:
    """Add subcommands to the ``pyoppt`` command line.

    ``subparsers`` is the ``argparse`` sub-parser action of the ``pyoppt`` parser. A command sets
    ``func`` with ``parser.set_defaults(func=...)``; ``func(args)`` returns the exit status.
    An implementation that raises loses its plugin's commands, with a warning that names the
    plugin; every other command still works.
    """


# Lifecycle -----------------------------------------------------------------------------------
@hookspec
def pyoppt_run_start(run: Any) -> None:
    """A run begins. ``run`` is the :class:`pyoppt.running.runner.RunContext` (problem, output
    folder)."""


@hookspec
def pyoppt_episode_start(run: Any, episode: int) -> None:
    """Episode ``episode`` begins, its true start state drawn and its belief reset."""


@hookspec
def pyoppt_after_plan(run: Any, episode: int, step: int, tree: Any, stats: dict) -> None:
    """The solver has planned one step and not yet acted.

    ``tree`` is a read-only view of the search tree (for ABT, :class:`pyoppt.solvers.abt.TreeView`)
    so that a tool can inspect or draw the search as a run goes. ``stats`` are the solver's
    statistics for the step. Do not keep ``tree``: it changes at the next update.
    """


@hookspec
def pyoppt_step_end(run: Any, episode: int, record: dict) -> None:
    """A step has been executed and recorded. ``record`` is the line written to steps.jsonl."""


@hookspec
def pyoppt_episode_end(run: Any, episode: int, record: dict) -> dict | None:
    """An episode has ended. Return a dict of extra metrics to add to its record, or ``None``."""


@hookspec
def pyoppt_run_end(run: Any, summary: dict) -> None:
    """A run has ended, ``summary`` written."""


# Tools ---------------------------------------------------------------------------------------
@hookspec(firstresult=True)
def pyoppt_playback_view(problem: Any) -> Any:
    """Offer the pictures ``pyoppt playback`` draws for a recorded problem, or ``None``.

    ``problem`` is the :class:`pyoppt.problem.config.LoadedProblem` of the run folder's
    ``problem.toml``. A plugin that knows the problem (say, by its transition plugin's name)
    returns an object following :class:`pyoppt.lab.playback.PlaybackView`:

    - ``scene(world, state) -> None`` puts the bodies of the :class:`pyoppt.world.World` in the
      configuration of ``state`` (a list of numbers, as recorded); playback then renders it;
    - ``draw_belief(ax, particles, state, record) -> None`` draws the belief the step was
      planned from on a matplotlib ``Axes``: ``particles`` an ``(N, d)`` array (``N`` may be 0),
      ``state`` the true state, ``record`` the whole ``steps.jsonl`` line;
    - optionally ``camera``, a dict of keyword arguments for :meth:`World.render` (``target``,
      ``distance``, ``yaw``, ``pitch``).

    The first plugin that answers wins; when none does, playback uses a generic view (the world
    as loaded, and the first two state dimensions of the particles). Playback reads records
    only: a view must not plan or simulate.
    """


@hookspec
def pyoppt_sweep_figures(results: Any, out_dir: Any) -> list | None:
    """Draw a sweep's problem-specific figures and tables, for ``pyoppt plot``.

    ``results`` is the :class:`pyoppt.lab.plots.SweepResults` of the sweep folder: ``results.done``
    its episode rows (``results.csv`` with numbers, booleans, ``None`` and JSON lists restored),
    ``results.grid_keys``, and ``results.problem_of(row)``, the resolved ``problem.toml`` of a
    row's combination as a dict (``None`` when missing). ``out_dir`` is the
    :class:`pathlib.Path` of the figures folder; it exists, and the generic figures
    (``by_*.png``, ``summary.csv``) are already in it.

    Return the paths written, or ``None`` (or ``[]``) when the sweep is not of this plugin's
    problem; decide from the problem data (say, the transition plugin's name), not from folder
    names. Every plugin is called in turn: one that raises is reported by ``pyoppt plot`` (exit
    status 1) and the others still draw.
    """
