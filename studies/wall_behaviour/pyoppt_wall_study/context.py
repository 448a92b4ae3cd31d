"""What came before the wall: the episode fields behind claim 3 of the wall study.

Claim 3 (``shared/spec/movo_2arm.md``, "What must be shown"): started near the middle, the
robot sometimes approaches first and lowers the wall *after the object has been pushed, or is
believed to be, near the edge*. ``wall_down_step`` alone says when the wall came down, not why.
These fields say where the object and the belief were at that moment, and what the robot did
after a push. Columns are those of the Markov-chain grid (:func:`pyoppt_movo.markov_chain.cell_of`,
column 4 the edge).

A MOVO run records them in every episode record while this package is installed: its
:mod:`.plugin` collects each step's state, action and belief mean (``pyoppt_step_end``) and
adds :func:`wall_context` of them when the episode ends (``pyoppt_episode_end``). The
archive's older records got the same fields from their step records, once, with the same
function.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from pyoppt_movo.markov_chain import cell_of
from pyoppt_movo.scene import CLOSE, OX, OY, WALL, WALL_DOWN

#: The fields :func:`wall_context` adds to an episode record.
FIELDS = (
    "object_column_at_wall",
    "belief_column_at_wall",
    "push_step",
    "push_column",
    "wall_after_push",
)


def _column(x: float, y: float) -> int:
    return cell_of(x, y)[1]


def wall_context(
    states: Sequence[Sequence[float]],
    actions: Sequence[int],
    next_states: Sequence[Sequence[float]],
    belief_means: Sequence[Sequence[float] | None],
) -> dict[str, Any]:
    """The claim-3 fields of one episode, from its steps (numbered from 0):

    - ``object_column_at_wall``: the column the object was in when the first WALL-DOWN was
      chosen (None: no WALL-DOWN);
    - ``belief_column_at_wall``: the column of the mean of the belief it was chosen from (None:
      no WALL-DOWN, or no belief recorded);
    - ``push_step``: the first step whose action, with the wall up, moved the object into a
      column nearer the edge (a failed CLOSE or an arm sweeping into it); None if none did;
    - ``push_column``: the column that push reached;
    - ``wall_after_push``: was the wall down when the hand next closed after that push (or,
      with no CLOSE after it, at the end)? A WALL-DOWN taken back by a WALL-UP before the grasp
      does not count. None when there was no push, or the push was the episode's last step
      (it left the working area, say, or the step limit came), leaving no step to answer it.

    Only the first push counts: an object pushed into column 1 and later into column 3 has
    ``push_column`` 1.
    """
    wall_step = next((i for i, a in enumerate(actions) if a == WALL_DOWN), None)
    out: dict[str, Any] = dict.fromkeys(FIELDS)
    if wall_step is not None:
        s = states[wall_step]
        out["object_column_at_wall"] = _column(s[OX], s[OY])
        b = belief_means[wall_step] if wall_step < len(belief_means) else None
        if b is not None:
            out["belief_column_at_wall"] = _column(b[OX], b[OY])
    for i, (s, n) in enumerate(zip(states, next_states)):
        if s[WALL] == 0 and _column(n[OX], n[OY]) > _column(s[OX], s[OY]):
            out["push_step"], out["push_column"] = i, _column(n[OX], n[OY])
            if i + 1 < len(actions):
                close = next((k for k in range(i + 1, len(actions)) if actions[k] == CLOSE), None)
                wall = states[close][WALL] if close is not None else next_states[-1][WALL]
                out["wall_after_push"] = bool(wall)
            break
    return out
