"""Helpers shared by the RockSample and Tag components."""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field

from pyoppt.contracts.components import ModelContext, Options


def frozen(a: np.ndarray) -> np.ndarray:
    # Cached tables are shared by every component of a map: make accidental writes fail.
    a = np.array(a)
    a.setflags(write=False)
    return a


def component_option(context: ModelContext, cls: type, field: str, default: Any) -> Any:
    """``field`` of the problem's own component of type ``cls``, if the core has built one.

    Heuristics use this so that they value states under the rewards the model really uses,
    even when those were set in the reward's own table rather than in ``[model]``.
    """
    for comp in (context.components or {}).values():
        if isinstance(comp, cls):
            return getattr(comp.options, field)
    return default


#: A rectangle of grid cells as TAPIR's change files give it: ``[row0, column0, row1,
#: column1]``, both corners included, row 0 at the top.
Rectangle = tuple[int, int, int, int]


class ObstacleChange(Options):
    """Obstacles (walls) added or removed, each a rectangle of cells given as in TAPIR's change
    files: ``[row0, column0, row1, column1]``, both corners included (row 0 at the top)."""

    add_obstacles: list[Rectangle] = Field(
        default_factory=list, description="rectangles that become obstacles"
    )
    remove_obstacles: list[Rectangle] = Field(
        default_factory=list, description="rectangles that become free again"
    )


def rectangle_cells(rect: Rectangle, grow: int = 0) -> set[tuple[int, int]]:
    """The ``(col, row)`` cells of ``rect``, widened by ``grow`` cells on every side."""
    r0, c0, r1, c1 = rect
    return {
        (x, y)
        for y in range(min(r0, r1) - grow, max(r0, r1) + grow + 1)
        for x in range(min(c0, c1) - grow, max(c0, c1) + grow + 1)
    }


class BeforeChanges:
    """What a component was before the changes of one step, for its ``change_flags``.

    The core applies every change of a step, then asks for the flags of each. With two
    changes at one step, the flags of the first must still compare against the model before
    both: so ``remember`` keeps a value only at the first change after the last flags.
    """

    def __init__(self) -> None:
        self._values: dict[str, Any] = {}
        self._open = False

    def remember(self, **values: Any) -> None:
        """Call in ``apply_change`` before changing: the values as they are now."""
        if not self._open:
            self._values, self._open = dict(values), True

    def get(self, name: str) -> Any:
        """Call in ``change_flags``: the value as it was before this step's changes."""
        self._open = False
        return self._values[name]
