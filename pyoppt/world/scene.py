"""The scene: named bodies (URDF robots, meshes, boxes, cylinders, spheres), where they are and
how their joints are set; forward kinematics and exact collision and distance queries.

Nothing here needs pybullet. Forward kinematics is numpy (:mod:`pyoppt.world.model`); the
collision and distance queries need python-fcl (:mod:`pyoppt.world.collision`), mesh bodies
trimesh (:mod:`pyoppt.world.meshes`), both imported on first use.

A scene has a state (each body's base pose and joint values, set with :meth:`Scene.set_pose`
and :meth:`Scene.set_joints`), and every query can override it for that query only:
``joints={"robot": {"elbow": 0.3}}`` and ``poses={"cup": ((x, y, z), (roll, pitch, yaw))}``
(a pose is also a 4x4 transform), so a model can ask about a configuration it is considering
without changing the scene.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pyoppt.world.collision import Closest, PlacedShape, closest, collides
from pyoppt.world.errors import UnknownName, WorldFileError, unknown
from pyoppt.world.files import resolve_file, resolve_urdf
from pyoppt.world.model import Geometry, RobotModel, Shape
from pyoppt.world.spec import BodySpec, WorldSpec
from pyoppt.world.transforms import PoseLike, as_transform, transform
from pyoppt.world.urdf import load_urdf

#: Per-body joint values for one query: ``{body: {joint: value}}``.
Joints = Mapping[str, Mapping[str, float]]
#: Per-body poses for one query: ``{body: pose}``.
Poses = Mapping[str, PoseLike]
#: Links of one body: a name, several, or ``None`` for every link with collision geometry.
Links = str | Iterable[str] | None


@dataclass(eq=False)
class SceneBody:
    """One body of a scene: its model, base pose (world from root link) and joint values."""

    name: str
    model: RobotModel
    kind: str  # "urdf", "box", "cylinder", "sphere", "mesh"
    source: Path | None = None
    fixed: bool = True
    color: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    q: dict[str, float] = field(default_factory=dict)

    @property
    def links(self) -> tuple[str, ...]:
        return tuple(self.model.links)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.model.joint_names


class Scene:
    """Bodies by name, with kinematics and collision queries (see the module docstring)."""

    def __init__(
        self, spec: WorldSpec | Mapping | None = None, base_dir: Path | str | None = None
    ) -> None:
        self.bodies: dict[str, SceneBody] = {}
        #: bumped on every change of a pose or joint (a renderer uses it to follow the scene)
        self.version = 0
        if spec is not None:
            spec = spec if isinstance(spec, WorldSpec) else WorldSpec.model_validate(spec)
            base = None if base_dir is None else Path(base_dir)
            for name, body in spec.bodies.items():
                self.add_spec(name, body, base)

    # Building -------------------------------------------------------------------------------
    def add(
        self,
        name: str,
        model: RobotModel,
        kind: str = "urdf",
        position: Sequence[float] = (0.0, 0.0, 0.0),
        rpy: Sequence[float] = (0.0, 0.0, 0.0),
        fixed: bool = True,
        color: Sequence[float] = (0.7, 0.7, 0.7, 1.0),
        source: Path | None = None,
    ) -> SceneBody:
        if name in self.bodies:
            raise ValueError(f"the scene already has a body {name!r}")
        model.body = name
        r, g, b, a = (float(c) for c in color)
        body = SceneBody(
            name,
            model,
            kind,
            source if source is not None else model.source,
            fixed,
            (r, g, b, a),
            transform(position, rpy),
        )
        self.bodies[name] = body
        self.version += 1
        return body

    def add_spec(self, name: str, spec: BodySpec, base_dir: Path | None = None) -> SceneBody:
        """A body of the ``[world]`` table (files relative to ``base_dir``)."""
        where = dict(position=spec.position, rpy=spec.rpy, fixed=spec.fixed, color=spec.color)
        if spec.urdf is not None:
            try:
                path = resolve_urdf(spec.urdf, base_dir)
            except FileNotFoundError as exc:
                raise WorldFileError(name, spec.urdf, str(exc)) from None
            return self.add_urdf(name, path, **where)
        if spec.mesh is not None:
            try:
                path = resolve_file(spec.mesh, base_dir, "mesh")
            except FileNotFoundError as exc:
                raise WorldFileError(name, spec.mesh, str(exc)) from None
            return self.add_mesh(name, path, spec.scale3(), **where)
        if spec.box is not None:
            return self.add_box(name, spec.box, **where)
        if spec.cylinder is not None:
            return self.add_cylinder(name, spec.cylinder.radius, spec.cylinder.height, **where)
        return self.add_sphere(name, float(spec.sphere), **where)  # type: ignore[arg-type]

    def add_urdf(self, name: str, path: Path | str, **where: Any) -> SceneBody:
        """A robot (or any articulated body) from a URDF file."""
        return self.add(name, load_urdf(path, body=name), "urdf", **where)

    def add_mesh(
        self, name: str, path: Path | str, scale: float | Sequence[float] = 1.0, **where: Any
    ) -> SceneBody:
        """A rigid body of one mesh file (read by trimesh), scaled."""
        from pyoppt.world.meshes import load_mesh

        scale3 = (
            (float(scale),) * 3
            if isinstance(scale, (int, float))
            else tuple(float(s) for s in scale)
        )
        path = Path(path)
        load_mesh(path, scale3, name)  # a bad file fails here, not at the first query
        geometry = Geometry("mesh", (), path, scale3)  # type: ignore[arg-type]
        return self._add_shape(name, "mesh", geometry, path, where)

    def add_box(self, name: str, half_extents: Sequence[float], **where: Any) -> SceneBody:
        return self._add_shape(name, "box", Geometry.box(half_extents), None, where)

    def add_cylinder(self, name: str, radius: float, height: float, **where: Any) -> SceneBody:
        """An upright cylinder (axis along the body's z), centred on its position."""
        return self._add_shape(
            name, "cylinder", Geometry("cylinder", (radius, height)), None, where
        )

    def add_sphere(self, name: str, radius: float, **where: Any) -> SceneBody:
        return self._add_shape(name, "sphere", Geometry("sphere", (radius,)), None, where)

    def _add_shape(
        self, name: str, kind: str, geometry: Geometry, source: Path | None, where: dict
    ) -> SceneBody:
        r, g, b, a = (float(v) for v in where.get("color", (0.7, 0.7, 0.7, 1.0)))
        model = RobotModel.single(name, Shape(geometry, np.eye(4), (r, g, b, a)), source)
        return self.add(name, model, kind, source=source, **where)

    # Names ----------------------------------------------------------------------------------
    def body(self, name: str) -> SceneBody:
        try:
            return self.bodies[name]
        except KeyError:
            raise unknown("body", name, self.bodies, " in the world") from None

    def link_names(self, body: str) -> tuple[str, ...]:
        return self.body(body).links

    def joint_names(self, body: str) -> tuple[str, ...]:
        """The movable joints of a body, in file order."""
        return self.body(body).joint_names

    # State ----------------------------------------------------------------------------------
    def set_joints(
        self,
        body: str,
        joints: Mapping[str, float] | Sequence[str],
        values: Sequence[float] | None = None,
    ) -> None:
        """Set joint values: ``set_joints("robot", {"elbow": 0.3})`` or
        ``set_joints("robot", ["elbow"], [0.3])``."""
        b = self.body(body)
        items = _joint_items(joints, values)
        for name, _ in items:
            b.model.check_joint(name)
        for name, v in items:
            b.q[name] = float(v)
        self.version += 1

    def joint_values(self, body: str) -> dict[str, float]:
        """Every movable joint's value (0 unless set)."""
        b = self.body(body)
        return {n: b.q.get(n, 0.0) for n in b.joint_names}

    def set_pose(
        self, body: str, position: Sequence[float] | np.ndarray, rpy: Sequence[float] | None = None
    ) -> None:
        """Place a body's base: a position and roll, pitch, yaw, or one 4x4 transform."""
        b = self.body(body)
        pos = np.asarray(position, dtype=float)
        b.pose = pos.copy() if pos.shape == (4, 4) else transform(pos, rpy or (0.0, 0.0, 0.0))
        self.version += 1

    def pose(self, body: str) -> np.ndarray:
        """World from the body's root link (4x4)."""
        return self.body(body).pose.copy()

    # Kinematics -----------------------------------------------------------------------------
    def _config(
        self, b: SceneBody, joints: Mapping[str, float] | None, pose: PoseLike | None
    ) -> tuple[dict[str, float], np.ndarray]:
        q = b.q if not joints else {**b.q, **{k: float(v) for k, v in joints.items()}}
        return q, b.pose if pose is None else as_transform(pose)

    def link_transforms(
        self, body: str, joints: Mapping[str, float] | None = None, pose: PoseLike | None = None
    ) -> dict[str, np.ndarray]:
        """World-from-link 4x4 transforms of every link of a body, at its state or at the
        given joint values (the others as set) and base pose."""
        b = self.body(body)
        return b.model.link_transforms(*self._config(b, joints, pose))

    def link_transform(
        self,
        body: str,
        link: str,
        joints: Mapping[str, float] | None = None,
        pose: PoseLike | None = None,
    ) -> np.ndarray:
        self.body(body).model.check_link(link)
        return self.link_transforms(body, joints, pose)[link]

    def link_pose(
        self,
        body: str,
        link: str,
        joints: Mapping[str, float] | None = None,
        pose: PoseLike | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and rotation matrix (3, 3) of a link frame."""
        t = self.link_transform(body, link, joints, pose)
        return t[:3, 3].copy(), t[:3, :3].copy()

    # Collision ------------------------------------------------------------------------------
    def _links(self, b: SceneBody, links: Links) -> list[str]:
        if links is None:
            return [n for n, link in b.model.links.items() if link.collisions]
        names = [links] if isinstance(links, str) else list(links)
        for n in names:
            b.model.check_link(n)
            if not b.model.links[n].collisions:
                raise ValueError(f"link {n!r} of body {b.name!r} has no collision geometry")
        return names

    def shapes(
        self,
        body: str,
        links: Links = None,
        joints: Mapping[str, float] | None = None,
        pose: PoseLike | None = None,
    ) -> list[PlacedShape]:
        """The collision shapes of a body's links (all by default), placed at its state or at
        the given joint values and base pose."""
        b = self.body(body)
        names = self._links(b, links)
        ts = b.model.link_transforms(*self._config(b, joints, pose))
        return [
            PlacedShape(b.name, n, i, s.geometry, ts[n] @ s.origin)
            for n in names
            for i, s in enumerate(b.model.links[n].collisions)
        ]

    def _sets(
        self,
        body_a: str,
        body_b: str,
        link_a: Links,
        link_b: Links,
        joints: Joints | None,
        poses: Poses | None,
    ):
        joints, poses = joints or {}, poses or {}
        for name in (*joints, *poses):
            self.body(name)
        a = self.shapes(body_a, link_a, joints.get(body_a), poses.get(body_a))
        b = self.shapes(body_b, link_b, joints.get(body_b), poses.get(body_b))
        skip = None
        if body_a == body_b:
            model = self.body(body_a).model
            if link_a is None and link_b is None:  # self-collision: links meeting at a joint

                def skip(x, y):  # noqa: E306 - touch by construction, and each pair once
                    return x.link >= y.link or model.adjacent(x.link, y.link)
            else:

                def skip(x, y):  # noqa: E306
                    return x.link == y.link

        return a, b, skip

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
        """The closest pair of collision shapes between two bodies (or some of their links),
        with the distance (negative when they overlap) and the closest points; ``None`` when
        they are farther apart than ``max_distance``.

        The same body twice is a self-collision query: every pair of its links that do not
        meet at a joint, or the pairs of the links given.
        """
        a, b, skip = self._sets(body_a, body_b, link_a, link_b, joints, poses)
        return closest(a, b, max_distance, skip)

    def distance(
        self,
        body_a: str,
        body_b: str,
        link_a: Links = None,
        link_b: Links = None,
        *,
        joints: Joints | None = None,
        poses: Poses | None = None,
        max_distance: float = math.inf,
    ) -> float:
        """The smallest distance (negative when they overlap), ``max_distance`` if farther."""
        c = self.closest(
            body_a, body_b, link_a, link_b, joints=joints, poses=poses, max_distance=max_distance
        )
        return max_distance if c is None else c.distance

    def in_collision(
        self,
        body_a: str,
        body_b: str,
        link_a: Links = None,
        link_b: Links = None,
        *,
        margin: float = 0.0,
        joints: Joints | None = None,
        poses: Poses | None = None,
    ) -> bool:
        """Whether the bodies (or links) overlap, or come closer than ``margin`` > 0."""
        a, b, skip = self._sets(body_a, body_b, link_a, link_b, joints, poses)
        return collides(a, b, margin, skip)


def _joint_items(
    joints: Mapping[str, float] | Sequence[str], values: Sequence[float] | None
) -> list[tuple[str, float]]:
    if isinstance(joints, Mapping):
        if values is not None:
            raise TypeError("give joint values in the mapping or as values, not both")
        return [(str(k), float(v)) for k, v in joints.items()]
    if isinstance(joints, str):
        joints = [joints]
    names = list(joints)
    vals = [] if values is None else [float(v) for v in values]
    if len(names) != len(vals):
        raise ValueError(f"{len(names)} joint names but {len(vals)} values")
    return list(zip(names, vals))


__all__ = ["Scene", "SceneBody", "UnknownName"]
