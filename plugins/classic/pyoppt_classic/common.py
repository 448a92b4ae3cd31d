"""Helpers shared by the RockSample and Tag components."""

from __future__ import annotations

from typing import Any

import numpy as np

from pyoppt.contracts.components import ModelContext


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
