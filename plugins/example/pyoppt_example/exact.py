"""Exact optimal values of Tiger by dynamic programming over the belief, as a yardstick.

After k listens the belief depends only on d, the number of "heard left" less the number of
"heard right", so a finite horizon has a finite belief set and the Bellman recursion over
(d, steps left) is exact. ``repeating=False`` is this package's Tiger, where opening a door
ends the episode; ``repeating=True`` is the textbook version, where the tiger is placed anew
and the episode goes on (its value tends to 19.37 as the horizon grows, at discount 0.95).
"""

from __future__ import annotations

import math


def optimal_value(
    steps: int = 30,
    discount: float = 0.95,
    accuracy: float = 0.85,
    listen: float = -1.0,
    treasure: float = 10.0,
    tiger: float = -100.0,
    repeating: bool = False,
) -> float:
    """The optimal expected discounted return from the uniform prior over ``steps`` steps."""
    log_odds = math.log(accuracy / (1.0 - accuracy))

    def p_left(d: int) -> float:  # P(tiger left | d), without overflow at large |d|
        z = d * log_odds
        return 1.0 / (1.0 + math.exp(-z)) if z >= 0 else math.exp(z) / (1.0 + math.exp(z))

    span = range(-steps, steps + 1)
    later = {d: 0.0 for d in range(-steps - 1, steps + 2)}  # no steps left
    for _left in range(1, steps + 1):
        after_open = discount * later[0] if repeating else 0.0
        now = {}
        for d in span:
            p = p_left(d)
            hear_left = p * accuracy + (1 - p) * (1 - accuracy)
            listening = listen + discount * (
                hear_left * later[d + 1] + (1 - hear_left) * later[d - 1]
            )
            opening = max(p, 1 - p) * treasure + min(p, 1 - p) * tiger + after_open
            now[d] = max(listening, opening)
        later = {**later, **now}
    return later[0]
