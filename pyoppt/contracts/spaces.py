"""State, action and observation spaces: named dimensions, bounds and how observations group.

A state or observation has two forms, and every component speaks both:

- one value is a plain ``tuple`` of Python numbers, used one at a time inside the tree search;
- a batch is a ``numpy.ndarray`` of shape ``(B, d)``, batch axis first, used over many particles.

``Space.to_batch`` and ``Space.to_single`` convert between them, so that the core can adapt a
component that offers only one of the two shapes.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Dimension:
    """One named dimension of a state or observation."""

    name: str
    low: float = -np.inf
    high: float = np.inf
    discrete: bool = False
    #: Observations only: whether this dimension separates observations in the belief tree.
    #: Discrete grouped dimensions must match exactly; continuous ones are compared by distance.
    group: bool = True


@dataclass(frozen=True)
class Space:
    """A box of named dimensions. ``dtype`` is int64 when every dimension is discrete."""

    dims: tuple[Dimension, ...]

    def __post_init__(self) -> None:
        names = [d.name for d in self.dims]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate dimension names in {names}")

    @classmethod
    def of(cls, *dims: Dimension) -> Space:
        return cls(tuple(dims))

    @property
    def size(self) -> int:
        return len(self.dims)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(d.name for d in self.dims)

    @property
    def dtype(self) -> np.dtype:
        return np.dtype(np.int64) if all(d.discrete for d in self.dims) else np.dtype(np.float64)

    @property
    def low(self) -> np.ndarray:
        return np.array([d.low for d in self.dims], dtype=float)

    @property
    def high(self) -> np.ndarray:
        return np.array([d.high for d in self.dims], dtype=float)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(
                f"no dimension {name!r}; dimensions are {', '.join(self.names)}"
            ) from None

    def contains(self, batch: np.ndarray) -> np.ndarray:
        """Which rows of ``batch`` lie within the bounds, as a boolean array of shape (B,)."""
        batch = np.asarray(batch, dtype=float)
        return np.all((batch >= self.low) & (batch <= self.high), axis=1)

    def to_batch(self, values: Sequence[Sequence[float]]) -> np.ndarray:
        return np.asarray(values, dtype=self.dtype).reshape(len(values), self.size)

    def to_single(self, row: np.ndarray) -> tuple:
        return tuple(row.tolist())

    # Observation grouping ---------------------------------------------------------------
    @property
    def exact_group_dims(self) -> tuple[int, ...]:
        return tuple(i for i, d in enumerate(self.dims) if d.group and d.discrete)

    @property
    def distance_group_dims(self) -> tuple[int, ...]:
        return tuple(i for i, d in enumerate(self.dims) if d.group and not d.discrete)


@dataclass(frozen=True)
class ActionSpace:
    """A finite set of named actions, indexed 0..n-1. ABT plans over discrete actions."""

    names: tuple[str, ...]
    _index: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not self.names:
            raise ValueError("an action space needs at least one action")
        if len(set(self.names)) != len(self.names):
            raise ValueError("duplicate action names")
        self._index.update({n: i for i, n in enumerate(self.names)})

    @property
    def n(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"no action {name!r}") from None

    def name(self, action: int) -> str:
        return self.names[int(action)]
