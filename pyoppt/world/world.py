"""A pybullet world in DIRECT mode: loads a scene and answers kinematic and collision queries.

Plugins ask it for forward kinematics of named links, collision and distance queries between
named bodies and links, and pictures of the scene (pybullet's software renderer, no GPU).

One pybullet client per process: :meth:`World.shared` returns the process's world for a spec,
so the planning and execution components of a run share it. Parallel runs therefore use one
process each (the sweep backends start one worker process per run); never share a World
across threads.
"""

from __future__ import annotations

import contextlib
import importlib.resources
import json
import os
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from pyoppt.world.spec import BodySpec, WorldSpec

_SHARED: dict[str, "World"] = {}

#: The message when pybullet, an optional extra, is missing.
WORLD_NEEDS = 'a pybullet world needs pybullet: pip install "pyoppt[world]"'


@contextlib.contextmanager
def _quiet_banner():
    """Silence C-level writes to stdout and stderr while pybullet loads and connects: its build
    banner would interleave with the CLI's progress output. Python errors still raise."""
    fds = []
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
            fds.append(stream.fileno())
        except (AttributeError, OSError, ValueError):  # no real file (captured in tests)
            pass
    saved = [os.dup(fd) for fd in fds]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            os.dup2(devnull, fd)
        yield
    finally:
        for fd, keep in zip(fds, saved):
            os.dup2(keep, fd)
            os.close(keep)
        os.close(devnull)


def resolve_urdf(ref: str, base_dir: Path | None) -> Path:
    """``package:path`` inside an importable package, or a path (relative to ``base_dir``)."""
    if ":" in ref and not Path(ref).exists() and not ref[1:3] == ":\\":
        package, _, rel = ref.partition(":")
        try:
            path = Path(str(importlib.resources.files(package) / rel))
        except ModuleNotFoundError:
            raise FileNotFoundError(f"no package {package!r} for URDF {ref!r}") from None
    else:
        path = Path(ref)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
    if not path.exists():
        raise FileNotFoundError(f"URDF {ref!r} not found at {path}")
    return path


class World:
    """A scene in its own pybullet DIRECT client."""

    def __init__(self, spec: WorldSpec, base_dir: Path | None = None) -> None:
        with _quiet_banner():
            try:
                import pybullet as pb
            except ImportError as exc:
                raise ModuleNotFoundError(WORLD_NEEDS, name="pybullet") from exc
            self.client = pb.connect(pb.DIRECT)
        self.pb = pb
        self.spec = spec
        self.bodies: dict[str, int] = {}
        self._links: dict[str, dict[str, int]] = {}
        self._joints: dict[str, dict[str, int]] = {}
        for name, body in spec.bodies.items():
            self.bodies[name] = self._load(body, base_dir)
            self._index(name)

    @classmethod
    def shared(cls, spec: WorldSpec, base_dir: Path | None = None) -> "World":
        key = json.dumps(spec.model_dump(), sort_keys=True) + f"@{base_dir}"
        world = _SHARED.get(key)
        if world is None:
            world = _SHARED[key] = cls(spec, base_dir)
        return world

    # Loading -------------------------------------------------------------------------------
    def _load(self, body: BodySpec, base_dir: Path | None) -> int:
        pb, c = self.pb, self.client
        orn = pb.getQuaternionFromEuler(body.rpy)
        if body.urdf is not None:
            path = resolve_urdf(body.urdf, base_dir)
            return pb.loadURDF(str(path), body.position, orn, useFixedBase=body.fixed,
                               physicsClientId=c)
        if body.box is not None:
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=body.box, physicsClientId=c)
            vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=body.box, rgbaColor=body.color,
                                       physicsClientId=c)
        elif body.cylinder is not None:
            r, h = body.cylinder.radius, body.cylinder.height
            col = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=r, height=h, physicsClientId=c)
            vis = pb.createVisualShape(pb.GEOM_CYLINDER, radius=r, length=h,
                                       rgbaColor=body.color, physicsClientId=c)
        else:
            col = pb.createCollisionShape(pb.GEOM_SPHERE, radius=body.sphere, physicsClientId=c)
            vis = pb.createVisualShape(pb.GEOM_SPHERE, radius=body.sphere, rgbaColor=body.color,
                                       physicsClientId=c)
        return pb.createMultiBody(0.0 if body.fixed else 1.0, col, vis, body.position, orn,
                                  physicsClientId=c)

    def _index(self, name: str) -> None:
        pb, c, bid = self.pb, self.client, self.bodies[name]
        links = {pb.getBodyInfo(bid, physicsClientId=c)[0].decode(): -1}
        joints = {}
        for j in range(pb.getNumJoints(bid, physicsClientId=c)):
            info = pb.getJointInfo(bid, j, physicsClientId=c)
            joints[info[1].decode()] = j
            links[info[12].decode()] = j
        self._links[name], self._joints[name] = links, joints

    # Names ---------------------------------------------------------------------------------
    def body(self, name: str) -> int:
        try:
            return self.bodies[name]
        except KeyError:
            from pyoppt.contracts.errors import did_you_mean

            raise KeyError(f"no body {name!r} in the world{did_you_mean(name, self.bodies)}; "
                           f"bodies: {', '.join(self.bodies)}") from None

    def link(self, body: str, link: str) -> int:
        links = self._links[self._name(body)]
        if link not in links:
            from pyoppt.contracts.errors import did_you_mean

            raise KeyError(f"no link {link!r} in body {body!r}{did_you_mean(link, links)}")
        return links[link]

    def joint(self, body: str, joint: str) -> int:
        joints = self._joints[self._name(body)]
        if joint not in joints:
            from pyoppt.contracts.errors import did_you_mean

            raise KeyError(f"no joint {joint!r} in body {body!r}{did_you_mean(joint, joints)}")
        return joints[joint]

    def _name(self, body: str) -> str:
        self.body(body)
        return body

    # State ---------------------------------------------------------------------------------
    def set_joints(self, body: str, joints: Sequence[str], values: Sequence[float]) -> None:
        bid = self.body(body)
        for name, v in zip(joints, values):
            self.pb.resetJointState(bid, self.joint(body, name), float(v),
                                    physicsClientId=self.client)

    def set_pose(self, body: str, position: Sequence[float],
                 rpy: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        pb = self.pb
        pb.resetBasePositionAndOrientation(self.body(body), list(position),
                                           pb.getQuaternionFromEuler(list(rpy)),
                                           physicsClientId=self.client)

    # Queries -------------------------------------------------------------------------------
    def link_pose(self, body: str, link: str) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and rotation matrix (3, 3) of a link frame."""
        pb, bid, li = self.pb, self.body(body), self.link(body, link)
        if li == -1:
            pos, orn = pb.getBasePositionAndOrientation(bid, physicsClientId=self.client)
        else:
            state = pb.getLinkState(bid, li, computeForwardKinematics=True,
                                    physicsClientId=self.client)
            pos, orn = state[4], state[5]
        rot = np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)
        return np.array(pos), rot

    def distance(self, body_a: str, body_b: str, link_a: str | None = None,
                 link_b: str | None = None, max_distance: float = 1.0) -> float:
        """Smallest distance between two bodies (or links), negative when they penetrate;
        ``max_distance`` when they are farther apart than that."""
        pb = self.pb
        kw = {}
        if link_a is not None:
            kw["linkIndexA"] = self.link(body_a, link_a)
        if link_b is not None:
            kw["linkIndexB"] = self.link(body_b, link_b)
        pts = pb.getClosestPoints(self.body(body_a), self.body(body_b), max_distance,
                                  physicsClientId=self.client, **kw)
        return min((p[8] for p in pts), default=max_distance)

    def in_collision(self, body_a: str, body_b: str, link_a: str | None = None,
                     link_b: str | None = None, margin: float = 0.0) -> bool:
        return self.distance(body_a, body_b, link_a, link_b, max_distance=margin + 1e-3) <= margin

    def render(self, width: int = 480, height: int = 360, target=(0.9, -0.1, 0.8),
               distance: float = 1.8, yaw: float = 90.0, pitch: float = -35.0) -> np.ndarray:
        """An RGB picture ``(height, width, 3)`` from pybullet's software renderer."""
        pb = self.pb
        view = pb.computeViewMatrixFromYawPitchRoll(list(target), distance, yaw, pitch, 0, 2)
        proj = pb.computeProjectionMatrixFOV(50, width / height, 0.05, 10.0)
        _, _, rgba, _, _ = pb.getCameraImage(width, height, view, proj,
                                             renderer=pb.ER_TINY_RENDERER,
                                             physicsClientId=self.client)
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[..., :3]

    def close(self) -> None:
        try:
            self.pb.disconnect(physicsClientId=self.client)
        except Exception:  # already gone
            pass
        for key, w in list(_SHARED.items()):
            if w is self:
                del _SHARED[key]
