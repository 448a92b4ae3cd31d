"""How observations map to belief-tree children.

Discrete grouped dimensions must match exactly; continuous grouped dimensions match when they lie
within ``max_observation_distance`` (Euclidean) of a child's representative, the first
observation that created it. Dimensions with ``group=False`` (such as joint encoders) never
split the tree.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from operator import itemgetter
from typing import Any

from pyoppt.contracts.spaces import Space


def _tuple_getter(idx: tuple[int, ...]) -> Callable[[tuple], tuple]:
    if not idx:
        return lambda o: ()
    if len(idx) == 1:
        i = idx[0]
        return lambda o: (o[i],)
    return itemgetter(*idx)


@dataclass
class Grouping:
    continuous: bool
    key: Callable[[tuple], Any]
    find_child: Callable[[dict, tuple], Any]
    add_child: Callable[[dict, tuple, Any], None]
    #: Whether a child stands for exactly one observation (every dimension grouped and
    #: discrete). Only then are the states the search brought to it samples of the posterior
    #: belief after that observation, which the belief update may use as they are.
    posterior_samples: bool = False


def make_grouping(space: Space, threshold: float) -> Grouping:
    exact, dist = space.exact_group_dims, space.distance_group_dims
    if not dist:
        if exact == tuple(range(space.size)):
            key = lambda o: o  # noqa: E731 - the observation is its own key: no work per step
        else:
            key = _tuple_getter(exact)
        return Grouping(
            False,
            key,
            lambda c, o: c.get(key(o)),
            lambda c, o, n: c.__setitem__(key(o), n),
            posterior_samples=exact == tuple(range(space.size)),
        )

    flags_of = _tuple_getter(exact)
    vec_of = _tuple_getter(dist)
    thr2 = threshold * threshold

    def find_child(children: dict, o: tuple):
        group = children.get(flags_of(o))
        if group is None:
            return None
        v = vec_of(o)
        best, best_d2 = None, thr2
        for rep, node in group:
            d2 = 0.0
            for a, b in zip(v, rep):
                d2 += (a - b) * (a - b)
            if d2 <= best_d2:
                best, best_d2 = node, d2
        return best

    def add_child(children: dict, o: tuple, node) -> None:
        children.setdefault(flags_of(o), []).append((vec_of(o), node))

    return Grouping(True, flags_of, find_child, add_child)
