"""The bundled ASCII maps of RockSample and Tag, parsed into plain coordinate tables.

Coordinates are ``(col, row)`` with row 0 the top row as printed, so "north" is ``row - 1``.
Maps are read from the ``maps/`` folder next to this module (package data) and parsed once.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path

MAP_DIR = Path(__file__).resolve().parent / "maps"

#: The RockSample maps shipped with the package, by the name a problem file uses.
ROCKSAMPLE_MAPS: dict[str, str] = {"7_8": "rocksample_7_8.txt", "11_11": "rocksample_11_11.txt"}


def _read_rows(filename: str) -> list[str]:
    text = (MAP_DIR / filename).read_text(encoding="utf-8")
    rows = [line.rstrip() for line in text.splitlines() if line.strip()]
    if not rows or len({len(r) for r in rows}) != 1:
        raise ValueError(f"map {filename}: rows must be non-empty and of equal length")
    return rows


@dataclass(frozen=True)
class RockSampleMap:
    """An ``n x n`` grid; ``rocks[i]`` is the ``(col, row)`` of rock ``i``, in reading order."""

    n: int
    rocks: tuple[tuple[int, int], ...]
    start: tuple[int, int]

    @property
    def k(self) -> int:
        return len(self.rocks)


def parse_rocksample(rows: list[str]) -> RockSampleMap:
    """``.`` free, ``o`` rock, ``S`` start; the last column is all ``G`` (the exit)."""
    n = len(rows)
    if any(len(r) != n + 1 or r[-1] != "G" for r in rows):
        raise ValueError("a RockSample map is n rows of n cells followed by the exit column 'G'")
    rocks: list[tuple[int, int]] = []
    starts: list[tuple[int, int]] = []
    for row, line in enumerate(rows):
        for col, ch in enumerate(line[:-1]):
            if ch == "o":
                rocks.append((col, row))
            elif ch == "S":
                starts.append((col, row))
            elif ch != ".":
                raise ValueError(f"unexpected {ch!r} at column {col}, row {row}")
    if len(starts) != 1:
        raise ValueError(f"a RockSample map needs exactly one 'S', found {len(starts)}")
    return RockSampleMap(n=n, rocks=tuple(rocks), start=starts[0])


@cache
def rocksample_map(name: str) -> RockSampleMap:
    """The bundled RockSample map ``name`` (``"7_8"`` or ``"11_11"``)."""
    try:
        filename = ROCKSAMPLE_MAPS[name]
    except KeyError:
        raise KeyError(
            f"no RockSample map {name!r}; maps are {', '.join(ROCKSAMPLE_MAPS)}"
        ) from None
    return parse_rocksample(_read_rows(filename))


@dataclass(frozen=True)
class GridMap:
    """A walled grid. Its free cells are indexed ``0..len(cells)-1`` in reading order, and its
    walls after them, also in reading order, so that every cell has an index (a wall may be
    removed during a run) while the free cells keep theirs."""

    n_rows: int
    n_cols: int
    cells: tuple[tuple[int, int], ...]  # free cell index -> (col, row)

    @property
    def walls(self) -> tuple[tuple[int, int], ...]:
        free = set(self.cells)
        return tuple(
            (c, r) for r in range(self.n_rows) for c in range(self.n_cols) if (c, r) not in free
        )

    @property
    def all_cells(self) -> tuple[tuple[int, int], ...]:
        """Every cell: the free ones first, then the walls."""
        return self.cells + self.walls

    @property
    def index(self) -> dict[tuple[int, int], int]:
        return {c: i for i, c in enumerate(self.all_cells)}


def parse_grid(rows: list[str]) -> GridMap:
    """``X`` is a wall, ``.`` a free cell."""
    cells = []
    for row, line in enumerate(rows):
        for col, ch in enumerate(line):
            if ch == ".":
                cells.append((col, row))
            elif ch != "X":
                raise ValueError(f"unexpected {ch!r} at column {col}, row {row}")
    return GridMap(n_rows=len(rows), n_cols=len(rows[0]), cells=tuple(cells))


@cache
def tag_map() -> GridMap:
    """The standard Tag map: 29 free cells."""
    return parse_grid(_read_rows("tag.txt"))
