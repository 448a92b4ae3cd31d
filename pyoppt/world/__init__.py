"""The optional physical world (``pip install "pyoppt[world]"``) that robot plugins use: a scene
built from a problem file's ``[world]`` table (URDF bodies, mesh objects, boxes, cylinders,
spheres), forward kinematics in numpy, exact collision and distance queries through
python-fcl, meshes read through trimesh, and pictures through pybullet.

Nothing here knows any one robot: a robot is a URDF named in the problem file's ``[world]``, an
object a mesh file or a primitive shape. ``docs/world.md`` has a worked example.

- :class:`World`: the world of a problem file (``pyoppt.problem.build.make_world``): its scene's
  queries and its pictures.
- :class:`Scene`: bodies, their poses and joint values; ``link_pose``, ``link_transforms``,
  ``shapes``, ``closest``, ``distance``, ``in_collision`` (no pybullet).
- :func:`load_urdf`, :class:`RobotModel`: a URDF's links, joints and forward kinematics.
- :class:`Closest`, :class:`PlacedShape`, :func:`closest`, :func:`collides`: fcl queries
  between sets of placed shapes.
- :class:`WorldSpec`, :class:`BodySpec`: the ``[world]`` table.

The names are imported on first use, and pybullet, trimesh and python-fcl only when a query,
a mesh or a picture needs them: ``import pyoppt.world.spec`` (problem-file validation) needs
none of them.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "BodySpec": "spec",
    "WorldSpec": "spec",
    "World": "world",
    "WORLD_NEEDS": "world",
    "Scene": "scene",
    "SceneBody": "scene",
    "RobotModel": "model",
    "Link": "model",
    "Joint": "model",
    "Shape": "model",
    "Geometry": "model",
    "load_urdf": "urdf",
    "parse_urdf": "urdf",
    "load_mesh": "meshes",
    "MeshData": "meshes",
    "Closest": "collision",
    "PlacedShape": "collision",
    "closest": "collision",
    "collides": "collision",
    "pair_closest": "collision",
    "WorldError": "errors",
    "WorldFileError": "errors",
    "UnknownName": "errors",
    "resolve_urdf": "files",
    "resolve_file": "files",
    "render_scene": "render",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'pyoppt.world' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"pyoppt.world.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
