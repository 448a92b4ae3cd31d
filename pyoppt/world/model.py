"""A body's kinematic model: links with their collision and visual shapes, joints with origins,
axes and limits, and forward kinematics in pure numpy.

A URDF becomes a :class:`RobotModel` (:func:`pyoppt.world.urdf.load_urdf`); a box, cylinder,
sphere or mesh body of the ``[world]`` table is a model of one link (:meth:`RobotModel.single`).

Forward kinematics (:meth:`RobotModel.link_transforms`) walks the joints from the root link:
``T_child = T_parent @ origin @ motion(q)``, the motion being a rotation of ``q`` about the
joint's axis (``revolute``, ``continuous``) or a translation of ``q`` along it (``prismatic``);
``fixed`` joints (and ``floating`` and ``planar`` ones, which take no value here) add their
origin only. Transforms are 4x4 arrays, world from link.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pyoppt.world.errors import describe, unknown
from pyoppt.world.transforms import axis_rotation

#: Joint types that take a value.
MOVABLE = ("revolute", "continuous", "prismatic")
#: Joint types a URDF may use.
JOINT_TYPES = MOVABLE + ("fixed", "floating", "planar")
#: Geometry kinds and the sizes each takes.
GEOMETRY_KINDS = {
    "box": "size: full extents (x, y, z), metres",
    "cylinder": "size: (radius, length), the length along the shape's z axis",
    "capsule": "size: (radius, length of the cylindrical part), along z",
    "sphere": "size: (radius,)",
    "mesh": "mesh: the file; scale: per axis",
}


@dataclass(frozen=True, eq=False)
class Geometry:
    """One solid, in its own frame (box, cylinder and capsule centred at the origin, the
    cylinder's and capsule's axis along z, as in URDF)."""

    kind: str
    size: tuple[float, ...] = ()
    mesh: Path | None = None
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)

    @staticmethod
    def box(half_extents: Iterable[float]) -> Geometry:
        """A box from its half extents (the ``[world]`` table's convention)."""
        return Geometry("box", tuple(2.0 * float(v) for v in half_extents))

    @property
    def half_extents(self) -> tuple[float, float, float]:
        if self.kind != "box":
            raise AttributeError(f"a {self.kind} has no half extents")
        x, y, z = self.size
        return (0.5 * x, 0.5 * y, 0.5 * z)

    @property
    def radius(self) -> float:
        if self.kind not in ("cylinder", "capsule", "sphere"):
            raise AttributeError(f"a {self.kind} has no radius")
        return self.size[0]

    @property
    def length(self) -> float:
        if self.kind not in ("cylinder", "capsule"):
            raise AttributeError(f"a {self.kind} has no length")
        return self.size[1]

    @property
    def mesh_file(self) -> Path:
        if self.mesh is None:
            raise AttributeError(f"a {self.kind} has no mesh file")
        return self.mesh

    def bounding_radius(self) -> float:
        """Radius of a sphere about the frame's origin that holds the solid (broad phase)."""
        if self.kind == "box":
            return 0.5 * float(np.linalg.norm(self.size))
        if self.kind == "cylinder":
            return float(np.hypot(self.size[0], 0.5 * self.size[1]))
        if self.kind == "capsule":
            return self.size[0] + 0.5 * self.size[1]
        if self.kind == "sphere":
            return self.size[0]
        from pyoppt.world.meshes import load_mesh

        v = load_mesh(self.mesh_file, self.scale).vertices
        return float(np.sqrt((v * v).sum(axis=1).max())) if len(v) else 0.0

    def __repr__(self) -> str:
        if self.kind == "mesh":
            return f"Geometry(mesh={str(self.mesh)!r}, scale={self.scale})"
        return f"Geometry({self.kind}, size={self.size})"


@dataclass(frozen=True, eq=False)
class Shape:
    """A geometry placed in a link's frame (``origin``, 4x4), with a colour for rendering."""

    geometry: Geometry
    origin: np.ndarray = field(default_factory=lambda: np.eye(4))
    color: tuple[float, float, float, float] | None = None


@dataclass(eq=False)
class Link:
    name: str
    collisions: tuple[Shape, ...] = ()
    visuals: tuple[Shape, ...] = ()


@dataclass(eq=False)
class Joint:
    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray = field(default_factory=lambda: np.eye(4))
    axis: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    lower: float = -np.inf
    upper: float = np.inf

    @property
    def movable(self) -> bool:
        return self.type in MOVABLE

    def motion(self, q: float) -> np.ndarray:
        """The joint's own transform at value ``q`` (after its origin)."""
        t = np.eye(4)
        if self.type in ("revolute", "continuous"):
            t[:3, :3] = axis_rotation(self.axis, q)
        elif self.type == "prismatic":
            t[:3, 3] = self.axis * q
        return t


@dataclass(eq=False)
class RobotModel:
    """Links and joints of one body, with forward kinematics.

    ``body`` names the model in messages (the scene sets it to the body's name), ``source`` is
    the file it came from.
    """

    name: str
    links: dict[str, Link]
    joints: dict[str, Joint]
    root: str
    source: Path | None = None
    body: str = ""

    def __post_init__(self) -> None:
        if not self.body:
            self.body = self.name
        by_parent: dict[str, list[Joint]] = {}
        for j in self.joints.values():
            by_parent.setdefault(j.parent, []).append(j)
        order, todo = [], [self.root]
        while todo:  # depth first, children in file order
            link = todo.pop()
            kids = by_parent.get(link, [])
            order += kids
            todo += [j.child for j in reversed(kids)]
        #: joints in an order where each parent comes before its children
        self.order: tuple[Joint, ...] = tuple(order)
        self._parent_of = {j.child: j for j in self.joints.values()}

    # Building -------------------------------------------------------------------------------
    @staticmethod
    def single(name: str, shape: Shape, source: Path | None = None) -> RobotModel:
        """A model of one link called ``name`` holding ``shape`` (a box, a mesh...)."""
        link = Link(name, collisions=(shape,), visuals=(shape,))
        return RobotModel(name, {name: link}, {}, name, source, name)

    # Names ----------------------------------------------------------------------------------
    @property
    def joint_names(self) -> tuple[str, ...]:
        """The movable joints, in file order."""
        return tuple(n for n, j in self.joints.items() if j.movable)

    @property
    def limits(self) -> dict[str, tuple[float, float]]:
        """``(lower, upper)`` of each movable joint (``-inf, inf`` for ``continuous``)."""
        return {n: (j.lower, j.upper) for n, j in self.joints.items() if j.movable}

    def where(self) -> str:
        return describe(self.body, self.source)

    def check_link(self, link: str) -> str:
        if link not in self.links:
            raise unknown("link", link, self.links, self.where())
        return link

    def check_joint(self, joint: str, movable: bool = True) -> Joint:
        j = self.joints.get(joint)
        if j is None:
            raise unknown("joint", joint, self.joints, self.where())
        if movable and not j.movable:
            from pyoppt.world.errors import UnknownName

            raise UnknownName(
                f"joint {joint!r}{self.where()} is {j.type}: it takes no value; "
                f"movable joints: {', '.join(self.joint_names) or 'none'}"
            )
        return j

    def parent_link(self, link: str) -> str | None:
        j = self._parent_of.get(link)
        return None if j is None else j.parent

    def solid_parent(self, link: str) -> str | None:
        """The nearest ancestor of a link that has collision geometry (links without any, such
        as frames and tool points, are skipped)."""
        parent = self.parent_link(link)
        while parent is not None and not self.links[parent].collisions:
            parent = self.parent_link(parent)
        return parent

    def adjacent(self, a: str, b: str) -> bool:
        """Whether one link is the other's parent, counting only links with collision
        geometry: such links meet at a joint by construction."""
        return self.solid_parent(a) == b or self.solid_parent(b) == a

    # Forward kinematics ---------------------------------------------------------------------
    def link_transforms(
        self, q: Mapping[str, float] | None = None, base: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """World-from-link 4x4 transforms of every link for joint values ``q`` (by joint name;
        joints not given are at 0) and the root link's transform ``base`` (default identity)."""
        q = {} if q is None else q
        for name in q:
            if name not in self.joints or not self.joints[name].movable:
                self.check_joint(name)
        out = {self.root: np.eye(4) if base is None else np.asarray(base, dtype=float)}
        for j in self.order:
            t = out[j.parent] @ j.origin
            if j.movable:
                v = q.get(j.name, 0.0)
                if v:
                    t = t @ j.motion(float(v))
            out[j.child] = t
        return out

    def link_transform(
        self, link: str, q: Mapping[str, float] | None = None, base: np.ndarray | None = None
    ) -> np.ndarray:
        """The world-from-link transform of one link (see :meth:`link_transforms`)."""
        self.check_link(link)
        return self.link_transforms(q, base)[link]
