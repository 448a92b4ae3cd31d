"""Pictures of a scene: a pybullet DIRECT client that mirrors it, drawn by pybullet's software
renderer (no GPU, no window).

The mirror holds one pybullet body per scene body: a URDF through ``loadURDF`` (with its mesh
files given to pybullet as absolute paths, converted to OBJ by trimesh when pybullet cannot
read their format), a box, cylinder or sphere as that pybullet shape, and a mesh body as a
pybullet mesh of the triangles trimesh read. Poses and joint values are copied between the
scene and the mirror (:meth:`Mirror.push`, :meth:`Mirror.pull`); pybullet is never stepped.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np

from pyoppt.world.errors import WorldFileError, need
from pyoppt.world.scene import Scene, SceneBody
from pyoppt.world.transforms import as_transform, invert, matrix_quaternion, quaternion_matrix

#: Mesh formats pybullet's URDF loader reads itself.
_PYBULLET_MESHES = (".obj", ".stl", ".dae")


@contextlib.contextmanager
def quiet_banner():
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


def pybullet_module(what: str = "rendering the world"):
    with quiet_banner():
        return need("pybullet", what)


class Mirror:
    """A pybullet DIRECT client holding a copy of a :class:`Scene`."""

    def __init__(self, scene: Scene) -> None:
        pb = pybullet_module()
        self.pb = pb
        self.scene = scene
        with quiet_banner():
            self.client = pb.connect(pb.DIRECT)
        self._tmp: Path | None = None
        #: pybullet body id of each scene body
        self.ids: dict[str, int] = {}
        self._links: dict[str, dict[str, int]] = {}
        self._joints: dict[str, dict[str, int]] = {}
        self._inertial: dict[str, np.ndarray] = {}
        try:
            for name, body in scene.bodies.items():
                self.ids[name] = self._load(body)
                self._index(name)
        except Exception:
            self.close()
            raise
        self.version = -1
        self.push()

    # Loading --------------------------------------------------------------------------------
    def _load(self, body: SceneBody) -> int:
        pb, c = self.pb, self.client
        if body.kind == "urdf":
            path = self._urdf_for_pybullet(body)
            with quiet_banner():
                try:
                    return pb.loadURDF(str(path), useFixedBase=body.fixed, physicsClientId=c)
                except pb.error as exc:
                    raise WorldFileError(
                        body.name, body.source, f"pybullet cannot load the URDF to render it: {exc}"
                    ) from None
        (shape,) = body.model.links[body.name].collisions
        g = shape.geometry
        col = vis = -1
        if g.kind == "box":
            half = list(g.half_extents)
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
            vis = pb.createVisualShape(
                pb.GEOM_BOX, halfExtents=half, rgbaColor=body.color, physicsClientId=c
            )
        elif g.kind == "cylinder":
            r, h = g.size
            col = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=r, height=h, physicsClientId=c)
            vis = pb.createVisualShape(
                pb.GEOM_CYLINDER, radius=r, length=h, rgbaColor=body.color, physicsClientId=c
            )
        elif g.kind == "sphere":
            col = pb.createCollisionShape(pb.GEOM_SPHERE, radius=g.radius, physicsClientId=c)
            vis = pb.createVisualShape(
                pb.GEOM_SPHERE, radius=g.radius, rgbaColor=body.color, physicsClientId=c
            )
        else:  # a mesh: its triangles, as trimesh read them
            from pyoppt.world.meshes import load_mesh

            mesh = load_mesh(g.mesh_file, g.scale, body.name)
            vis = pb.createVisualShape(
                pb.GEOM_MESH,
                vertices=mesh.vertices.tolist(),
                indices=mesh.faces.ravel().tolist(),
                rgbaColor=body.color,
                physicsClientId=c,
            )
        return pb.createMultiBody(0.0 if body.fixed else 1.0, col, vis, physicsClientId=c)

    def _urdf_for_pybullet(self, body: SceneBody) -> Path:
        """The URDF, or a copy whose mesh files are absolute paths pybullet reads."""
        meshes = [
            s.geometry
            for link in body.model.links.values()
            for s in (*link.collisions, *link.visuals)
            if s.geometry.kind == "mesh"
        ]
        if not meshes:
            return body.source  # type: ignore[return-value]
        tree = ET.parse(body.source)  # type: ignore[arg-type]
        files = iter(meshes)
        # the same walk as the parser: links in order, collisions then visuals
        for link in tree.getroot().findall("link"):
            for part in (*link.findall("collision"), *link.findall("visual")):
                mesh = part.find("geometry/mesh")
                if mesh is not None:
                    mesh.set("filename", str(self._mesh_file(next(files).mesh_file)))
        if self._tmp is None:
            self._tmp = Path(tempfile.mkdtemp(prefix="pyoppt-world-"))
        out = self._tmp / f"{body.name}.urdf"
        tree.write(out)
        return out

    def _mesh_file(self, path: Path) -> Path:
        if path.suffix.lower() in _PYBULLET_MESHES:
            return path.resolve()
        trimesh = need("trimesh", "rendering a mesh")
        if self._tmp is None:
            self._tmp = Path(tempfile.mkdtemp(prefix="pyoppt-world-"))
        out = self._tmp / f"{len(list(self._tmp.iterdir()))}-{path.stem}.obj"
        trimesh.load(str(path), force="mesh").export(str(out))
        return out

    def _index(self, name: str) -> None:
        pb, c, bid = self.pb, self.client, self.ids[name]
        links = {pb.getBodyInfo(bid, physicsClientId=c)[0].decode(): -1}
        joints = {}
        for j in range(pb.getNumJoints(bid, physicsClientId=c)):
            info = pb.getJointInfo(bid, j, physicsClientId=c)
            joints[info[1].decode()] = j
            links[info[12].decode()] = j
        body = self.scene.bodies[name]
        if body.kind != "urdf":  # pybullet calls the one link "link0"; the scene the body
            links[body.name] = -1
        self._links[name], self._joints[name] = links, joints
        # pybullet's base pose is that of the base's inertial frame; the scene's the link's
        pos, orn = pb.getDynamicsInfo(bid, -1, physicsClientId=c)[3:5]
        t = np.eye(4)
        t[:3, :3], t[:3, 3] = quaternion_matrix(orn), pos
        self._inertial[name] = t

    def link_index(self, body: str, link: str) -> int:
        return self._links[body][link]

    def joint_index(self, body: str, joint: str) -> int:
        return self._joints[body][joint]

    # Following the scene --------------------------------------------------------------------
    def push(self) -> None:
        """Put every body of the mirror where the scene has it."""
        pb, c = self.pb, self.client
        for name, body in self.scene.bodies.items():
            bid = self.ids[name]
            t = body.pose @ self._inertial[name]
            pb.resetBasePositionAndOrientation(
                bid, t[:3, 3].tolist(), matrix_quaternion(t[:3, :3]), physicsClientId=c
            )
            for joint, index in self._joints[name].items():
                if joint in body.model.joints and body.model.joints[joint].movable:
                    pb.resetJointState(bid, index, body.q.get(joint, 0.0), physicsClientId=c)
        self.version = self.scene.version

    def pull(self) -> None:
        """Take the mirror's poses and joint values into the scene (someone moved pybullet's
        bodies directly, as pybullet code does)."""
        pb, c = self.pb, self.client
        for name, body in self.scene.bodies.items():
            bid = self.ids[name]
            pos, orn = pb.getBasePositionAndOrientation(bid, physicsClientId=c)
            body.pose = as_transform((pos, quaternion_matrix(orn))) @ invert(self._inertial[name])
            joints = [
                (j, i)
                for j, i in self._joints[name].items()
                if j in body.model.joints and body.model.joints[j].movable
            ]
            if joints:
                states = pb.getJointStates(bid, [i for _, i in joints], physicsClientId=c)
                for (j, _), s in zip(joints, states):
                    body.q[j] = float(s[0])
        self.scene.version += 1
        self.version = self.scene.version

    def sync(self) -> None:
        """Push the scene when it changed since the last sync, else pull the mirror."""
        if self.scene.version != self.version:
            self.push()
        else:
            self.pull()

    # Pictures -------------------------------------------------------------------------------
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
        pb = self.pb
        view = pb.computeViewMatrixFromYawPitchRoll(list(target), distance, yaw, pitch, 0, 2)
        proj = pb.computeProjectionMatrixFOV(50, width / height, 0.05, 10.0)
        _, _, rgba, _, _ = pb.getCameraImage(
            width, height, view, proj, renderer=pb.ER_TINY_RENDERER, physicsClientId=self.client
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[..., :3]

    def close(self) -> None:
        try:
            self.pb.disconnect(physicsClientId=self.client)
        except Exception:  # already gone
            pass
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None


def render_scene(scene: Scene, **camera: Any) -> np.ndarray:
    """One picture of a scene (a mirror made, drawn from, and closed)."""
    mirror = Mirror(scene)
    try:
        return mirror.render(**camera)
    finally:
        mirror.close()
