"""The world of a problem file: its :class:`~pyoppt.world.scene.Scene` (kinematics and exact
collision and distance queries, no pybullet), and pictures of it through pybullet.

Plugins ask it for forward kinematics of named links, collision and distance queries between
named bodies and links (python-fcl), and pictures of the scene (pybullet's software renderer,
no GPU). pybullet is only the renderer: the client is made on the first picture, or when a
caller asks for ``pb``, ``client`` or ``bodies`` (the pybullet ids of the bodies, which
pybullet code such as playback's pose saving uses); until then the world needs neither
pybullet nor a display. While the client exists the world and it follow each other: a change
made through the world is copied to pybullet, and one made to pybullet's bodies directly is
read back before the next query.

One world per process and spec: :meth:`World.shared` returns the process's world for a spec,
so the planning and execution components of a run share it. Parallel runs therefore use one
process each (the sweep backends start one worker process per run); never share a World
across threads.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pyoppt.world.collision import Closest, PlacedShape
from pyoppt.world.errors import unknown
from pyoppt.world.files import resolve_urdf
from pyoppt.world.render import Mirror, quiet_banner
from pyoppt.world.scene import Joints, Links, Poses, Scene
from pyoppt.world.spec import WorldSpec

_SHARED: dict[str, World] = {}

#: The message when pybullet, an optional extra, is missing.
WORLD_NEEDS = 'a pybullet world needs pybullet: pip install "pyoppt[world]"'

# Kept for callers of the earlier module.
_quiet_banner = quiet_banner
__all__ = ["World", "WORLD_NEEDS", "resolve_urdf"]


class World:
    """A scene, its queries, and its pictures.

    ``World(spec, base_dir)`` loads every body of a ``[world]`` table (``base_dir``: the
    folder relative files are found in, the problem file's); ``world.scene`` is the
    :class:`~pyoppt.world.scene.Scene`, whose queries the world offers too.
    """

    def __init__(self, spec: WorldSpec, base_dir: Path | None = None) -> None:
        self.spec = spec
        self.base_dir = base_dir
        self.scene = Scene(spec, base_dir)
        self._mirror: Mirror | None = None

    @classmethod
    def shared(cls, spec: WorldSpec, base_dir: Path | None = None) -> World:
        key = json.dumps(spec.model_dump(), sort_keys=True) + f"@{base_dir}"
        world = _SHARED.get(key)
        if world is None:
            world = _SHARED[key] = cls(spec, base_dir)
        return world

    # pybullet, the renderer -------------------------------------------------------------------
    def _pybullet(self) -> Mirror:
        if self._mirror is None:
            try:
                self._mirror = Mirror(self.scene)
            except ModuleNotFoundError as exc:
                if exc.name != "pybullet":
                    raise
                raise ModuleNotFoundError(WORLD_NEEDS, name="pybullet") from exc
        else:
            self._mirror.sync()
        return self._mirror

    def _follow(self) -> None:
        """Before a query or a change: read back what pybullet code did to the mirror."""
        if self._mirror is not None:
            self._mirror.sync()

    @property
    def pb(self) -> Any:
        """The pybullet module (made on first use)."""
        return self._pybullet().pb

    @property
    def client(self) -> int:
        """The pybullet client id of the mirror."""
        return self._pybullet().client

    @property
    def bodies(self) -> dict[str, int]:
        """The pybullet body id of each body, by name."""
        return self._pybullet().ids

    @property
    def body_names(self) -> tuple[str, ...]:
        """The bodies, without making the pybullet client."""
        return tuple(self.scene.bodies)

    # Names (pybullet indices, for pybullet code) ----------------------------------------------
    def body(self, name: str) -> int:
        """The pybullet id of a body."""
        self.scene.body(name)
        return self.bodies[name]

    def link(self, body: str, link: str) -> int:
        """The pybullet link index of a link (-1 for the base)."""
        b = self.scene.body(body)
        b.model.check_link(link)
        return self._pybullet().link_index(body, link)

    def joint(self, body: str, joint: str) -> int:
        """The pybullet joint index of a joint."""
        b = self.scene.body(body)
        if joint not in b.model.joints:
            raise unknown("joint", joint, b.model.joints, b.model.where())
        return self._pybullet().joint_index(body, joint)

    # State ------------------------------------------------------------------------------------
    def set_joints(
        self,
        body: str,
        joints: Sequence[str] | dict[str, float],
        values: Sequence[float] | None = None,
    ) -> None:
        """``set_joints(body, names, values)`` or ``set_joints(body, {name: value})``."""
        self._follow()
        self.scene.set_joints(body, joints, values)
        self._follow()

    def set_pose(
        self,
        body: str,
        position: Sequence[float] | np.ndarray,
        rpy: Sequence[float] = (0.0, 0.0, 0.0),
    ) -> None:
        """Place a body's base: a position and roll, pitch, yaw, or one 4x4 transform."""
        self._follow()
        self.scene.set_pose(body, position, rpy)
        self._follow()

    def joint_values(self, body: str) -> dict[str, float]:
        self._follow()
        return self.scene.joint_values(body)

    def pose(self, body: str) -> np.ndarray:
        self._follow()
        return self.scene.pose(body)

    # Queries ----------------------------------------------------------------------------------
    def link_pose(
        self, body: str, link: str, joints: dict[str, float] | None = None, pose: Any = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and rotation matrix (3, 3) of a link frame."""
        self._follow()
        return self.scene.link_pose(body, link, joints, pose)

    def link_transforms(
        self, body: str, joints: dict[str, float] | None = None, pose: Any = None
    ) -> dict[str, np.ndarray]:
        """World-from-link 4x4 transforms of every link of a body."""
        self._follow()
        return self.scene.link_transforms(body, joints, pose)

    def shapes(
        self,
        body: str,
        links: Links = None,
        joints: dict[str, float] | None = None,
        pose: Any = None,
    ) -> list[PlacedShape]:
        self._follow()
        return self.scene.shapes(body, links, joints, pose)

    def closest(
        self,
        body_a: str,
        body_b: str,
        link_a: Links = None,
        link_b: Links = None,
        *,
        joints: Joints | None = None,
        poses: Poses | None = None,
        max_distance: float = math.inf,
    ) -> Closest | None:
        """See :meth:`pyoppt.world.scene.Scene.closest`."""
        self._follow()
        return self.scene.closest(
            body_a, body_b, link_a, link_b, joints=joints, poses=poses, max_distance=max_distance
        )

    def distance(
        self,
        body_a: str,
        body_b: str,
        link_a: Links = None,
        link_b: Links = None,
        max_distance: float = 1.0,
        *,
        joints: Joints | None = None,
        poses: Poses | None = None,
    ) -> float:
        """Smallest distance between two bodies (or links), negative when they penetrate;
        ``max_distance`` when they are farther apart than that."""
        self._follow()
        return self.scene.distance(
            body_a, body_b, link_a, link_b, joints=joints, poses=poses, max_distance=max_distance
        )

    def in_collision(
        self,
        body_a: str,
        body_b: str,
        link_a: Links = None,
        link_b: Links = None,
        margin: float = 0.0,
        *,
        joints: Joints | None = None,
        poses: Poses | None = None,
    ) -> bool:
        """Whether two bodies (or links) overlap, or come closer than ``margin`` > 0."""
        self._follow()
        return self.scene.in_collision(
            body_a, body_b, link_a, link_b, margin=margin, joints=joints, poses=poses
        )

    # Pictures ---------------------------------------------------------------------------------
    def render(
        self,
        width: int = 480,
        height: int = 360,
        target=(0.9, -0.1, 0.8),
        distance: float = 1.8,
        yaw: float = 90.0,
        pitch: float = -35.0,
    ) -> np.ndarray:
        """An RGB picture ``(height, width, 3)`` from pybullet's software renderer."""
        return self._pybullet().render(width, height, target, distance, yaw, pitch)

    def close(self) -> None:
        if self._mirror is not None:
            self._mirror.close()
            self._mirror = None
        for key, w in list(_SHARED.items()):
            if w is self:
                del _SHARED[key]
