"""Mesh files read through trimesh (STL, OBJ, PLY, GLB, ...; any file it reads), scaled, and
kept once per process (by file, modification time and scale)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pyoppt.world.errors import WorldFileError, need

_CACHE: dict[tuple, MeshData] = {}


@dataclass(frozen=True, eq=False)
class MeshData:
    """Triangles of a mesh: ``vertices (n, 3)`` in metres (scale applied), ``faces (m, 3)``."""

    path: Path
    vertices: np.ndarray
    faces: np.ndarray

    @property
    def watertight(self) -> bool:
        """Whether every edge is shared by exactly two triangles (a closed surface)."""
        edges = np.sort(self.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
        _, counts = np.unique(edges, axis=0, return_counts=True)
        return bool(len(counts)) and bool((counts == 2).all())


def load_mesh(path: Path | str, scale=(1.0, 1.0, 1.0), body: str = "") -> MeshData:
    """The triangles of a mesh file, scaled per axis; a :class:`WorldFileError` naming the body
    and file when it is missing or holds no triangles trimesh can read."""
    path = Path(path)
    scale = tuple(float(s) for s in scale)
    try:
        stamp = path.stat().st_mtime_ns
    except OSError:
        raise WorldFileError(body or path.stem, path, "the mesh file is not there") from None
    key = (str(path.resolve()), stamp, scale)
    mesh = _CACHE.get(key)
    if mesh is not None:
        return mesh
    trimesh = need("trimesh", "a mesh body")
    try:
        loaded = trimesh.load(str(path), force="mesh")
    except Exception as exc:  # trimesh raises many kinds for a file it cannot read
        raise WorldFileError(
            body or path.stem, path, f"trimesh cannot read the mesh ({type(exc).__name__}: {exc})"
        ) from None
    vertices = np.asarray(getattr(loaded, "vertices", ()), dtype=float).reshape(-1, 3)
    faces = np.asarray(getattr(loaded, "faces", ()), dtype=np.int64).reshape(-1, 3)
    if not len(faces):
        raise WorldFileError(body or path.stem, path, "the mesh file holds no triangles")
    mesh = _CACHE[key] = MeshData(path, vertices * np.asarray(scale), faces)
    return mesh
