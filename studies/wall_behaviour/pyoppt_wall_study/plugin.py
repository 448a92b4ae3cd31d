"""The study's entry point (``[project.entry-points.pyoppt]`` in its pyproject.toml).

- ``pyoppt_sweep_figures``: the study's figures, tables and ``claims.json`` of any sweep of
  ``movo_wall`` problems (:func:`.figures.write_figures`); None for any other sweep.
- ``pyoppt_step_end`` and ``pyoppt_episode_end``: every episode of a ``movo_wall`` problem
  gains the claim-3 fields of :func:`.context.wall_context`, computed from its steps' states,
  actions and belief means (the runner's ``belief_mean``) as the episode ends. Other problems'
  episodes are left as they are.
"""

from __future__ import annotations

from typing import Any

from pyoppt.contracts.hookspecs import hookimpl

from .claims import TRANSITION
from .context import wall_context

#: (id of the run context, episode) -> the steps seen so far: (state, action, next state,
#: belief mean). An episode's entry is dropped when it ends (or starts again).
_STEPS: dict[tuple[int, int], list[tuple]] = {}


def _is_movo(run: Any) -> bool:
    data = getattr(getattr(run, "loaded", None), "data", None) or {}
    planning = data.get("planning") if isinstance(data, dict) else None
    transition = planning.get("transition") if isinstance(planning, dict) else None
    return isinstance(transition, dict) and transition.get("plugin") == TRANSITION


@hookimpl
def pyoppt_sweep_figures(results, out_dir):
    """The wall study's figures, for sweeps of ``movo_wall`` problems; None for any other."""
    from .figures import write_figures

    return write_figures(results, out_dir) or None


@hookimpl
def pyoppt_episode_start(run, episode):
    _STEPS.pop((id(run), episode), None)


@hookimpl
def pyoppt_step_end(run, episode, record):
    if _is_movo(run):
        _STEPS.setdefault((id(run), episode), []).append(
            (
                record["state"],
                record["action_index"],
                record["next_state"],
                record.get("belief_mean"),
            )
        )


@hookimpl
def pyoppt_episode_end(run, episode, record):
    """The claim-3 fields of a ``movo_wall`` episode; None for any other problem's."""
    steps = _STEPS.pop((id(run), episode), None)
    if not _is_movo(run):
        return None
    states, actions, nexts, beliefs = (list(c) for c in zip(*steps)) if steps else ([],) * 4
    return wall_context(states, actions, nexts, beliefs)
