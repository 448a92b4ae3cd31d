"""Exact collision and distance queries through python-fcl.

Each collision shape of a link becomes an fcl geometry once (``fcl.Box``, ``fcl.Cylinder``,
``fcl.Capsule``, ``fcl.Sphere``, or a ``fcl.BVHModel`` of a mesh's triangles); a query places
it at the link's pose (:class:`PlacedShape`). Between two sets of placed shapes
:func:`closest` finds the closest pair, with the distance and a point on each, and
:func:`collides` says whether any pair overlaps (or comes within a margin). A bounding-sphere
test skips pairs that cannot be the closest or cannot touch.

Conventions:

- a distance is >= 0 when the solids are apart and negative when they overlap: then it is
  minus the penetration depth fcl's EPA finds for two primitive shapes. A mesh is its surface
  (a BVH of triangles): overlapping a mesh gives minus the deepest contact fcl reports (0 when
  it reports none), and a solid wholly inside a closed mesh touches no triangle, so it is not
  in collision;
- points are in the world frame, ``point_a`` on the first set's shape, ``point_b`` on the
  second's.

python-fcl 0.7 returns the nearest points of a shape and a mesh in the mesh-first order
whatever the order asked, and those of a sphere and a mesh in the two objects' own frames;
:func:`pair_closest` puts them back (it checks which reading is consistent with the distance,
so a python-fcl that fixes either still reads right). Its GJK distance between curved shapes
(cylinders, capsules, spheres) can stop up to about 1e-3 m long (8.4e-4 m measured between a
cylinder and a box); for two primitive shapes that are apart, :func:`pair_closest` finishes
fcl's answer by alternating projections from fcl's closest points (each step projects onto
one solid the point last found on the other; the distance never grows, and converges to the
exact one for convex solids), which brings it to 1e-9 m, in two or three steps as a rule.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pyoppt.world.errors import need
from pyoppt.world.model import Geometry

_GEOMETRY: weakref.WeakKeyDictionary[Geometry, Any] = weakref.WeakKeyDictionary()
_RADIUS: weakref.WeakKeyDictionary[Geometry, float] = weakref.WeakKeyDictionary()
_REQUESTS: dict[str, Any] = {}
_POINT: dict[str, Any] = {}
#: how far fcl's GJK distance between curved primitives may stop short of converging
_GJK_SLACK = 2e-3


def fcl_module():
    """python-fcl, or the one-line error naming the world extra."""
    return need("fcl", "a collision query of the world")


def _requests():
    if not _REQUESTS:
        fcl = fcl_module()
        _REQUESTS["distance"] = fcl.DistanceRequest(
            enable_nearest_points=True, enable_signed_distance=True
        )
        _REQUESTS["plain"] = fcl.DistanceRequest()
        _REQUESTS["collide"] = fcl.CollisionRequest()
        _REQUESTS["contacts"] = fcl.CollisionRequest(num_max_contacts=1000, enable_contact=True)
    return _REQUESTS


def fcl_geometry(geometry: Geometry, body: str = "") -> Any:
    """The fcl geometry of a :class:`Geometry`, built once."""
    g = _GEOMETRY.get(geometry)
    if g is not None:
        return g
    fcl = fcl_module()
    kind, size = geometry.kind, geometry.size
    if kind == "box":
        g = fcl.Box(*size)
    elif kind == "cylinder":
        g = fcl.Cylinder(size[0], size[1])
    elif kind == "capsule":
        g = fcl.Capsule(size[0], size[1])
    elif kind == "sphere":
        g = fcl.Sphere(size[0])
    elif kind == "mesh":
        from pyoppt.world.meshes import load_mesh

        mesh = load_mesh(geometry.mesh_file, geometry.scale, body)
        g = fcl.BVHModel()
        g.beginModel(len(mesh.vertices), len(mesh.faces))
        g.addSubModel(mesh.vertices, mesh.faces)
        g.endModel()
    else:
        raise ValueError(f"no fcl geometry for a {kind}")
    _GEOMETRY[geometry] = g
    return g


def bounding_radius(geometry: Geometry) -> float:
    r = _RADIUS.get(geometry)
    if r is None:
        r = _RADIUS[geometry] = geometry.bounding_radius()
    return r


@dataclass(eq=False)
class PlacedShape:
    """One collision shape of a link at a pose: ``transform`` is world from shape (4x4)."""

    body: str
    link: str
    index: int  # among the link's collision shapes
    geometry: Geometry
    transform: np.ndarray

    def fcl_object(self) -> Any:
        fcl = fcl_module()
        t = self.transform
        return fcl.CollisionObject(
            fcl_geometry(self.geometry, self.body), fcl.Transform(t[:3, :3], t[:3, 3])
        )

    @property
    def center(self) -> np.ndarray:
        return self.transform[:3, 3]

    def __repr__(self) -> str:
        return (
            f"PlacedShape({self.body}/{self.link}#{self.index}, {self.geometry!r}, "
            f"at {np.round(self.center, 4).tolist()})"
        )


@dataclass(frozen=True)
class Closest:
    """The closest pair of shapes of two sets, and how far apart they are.

    ``distance`` is negative when they overlap (see the module's conventions); ``point_a`` and
    ``point_b`` (world frame) are the closest points, on the shape ``shape_a`` of link ``link_a``
    of ``body_a`` and on ``shape_b`` of ``link_b`` of ``body_b``.
    """

    distance: float
    point_a: np.ndarray
    point_b: np.ndarray
    body_a: str
    link_a: str
    shape_a: int
    body_b: str
    link_b: str
    shape_b: int

    @property
    def in_collision(self) -> bool:
        return self.distance < 0.0

    def __repr__(self) -> str:
        return (
            f"Closest({self.distance:.6g} m between {self.body_a}/{self.link_a} at "
            f"{np.round(self.point_a, 5).tolist()} and {self.body_b}/{self.link_b} at "
            f"{np.round(self.point_b, 5).tolist()})"
        )


def _world(shape: PlacedShape, p: np.ndarray) -> np.ndarray:
    return shape.transform[:3, :3] @ p + shape.transform[:3, 3]


def _project(shape: PlacedShape, x: np.ndarray) -> np.ndarray:
    """The point of a primitive solid nearest to ``x`` (``x`` itself inside it)."""
    rot, t = shape.transform[:3, :3], shape.transform[:3, 3]
    p = rot.T @ (x - t)
    g = shape.geometry
    if g.kind == "box":
        h = np.asarray(g.half_extents)
        p = np.clip(p, -h, h)
    elif g.kind == "sphere":
        n = float(np.linalg.norm(p))
        if n > g.size[0]:
            p = p * (g.size[0] / n)
    elif g.kind == "cylinder":
        r, half = g.size[0], 0.5 * g.size[1]
        n = math.hypot(p[0], p[1])
        p = np.array(
            [
                p[0] * r / n if n > r else p[0],
                p[1] * r / n if n > r else p[1],
                min(max(p[2], -half), half),
            ]
        )
    elif g.kind == "capsule":
        r, half = g.size[0], 0.5 * g.size[1]
        c = np.array([0.0, 0.0, min(max(p[2], -half), half)])
        v = p - c
        n = float(np.linalg.norm(v))
        if n > r:
            p = c + v * (r / n)
    return rot @ p + t


def _signed(shape: PlacedShape, x: np.ndarray) -> float:
    """Signed distance from ``x`` to a primitive solid."""
    rot, t = shape.transform[:3, :3], shape.transform[:3, 3]
    p = rot.T @ (x - t)
    g = shape.geometry
    if g.kind == "sphere":
        return float(np.linalg.norm(p)) - g.size[0]
    if g.kind == "capsule":
        half = 0.5 * g.size[1]
        c = np.array([0.0, 0.0, min(max(p[2], -half), half)])
        return float(np.linalg.norm(p - c)) - g.size[0]
    if g.kind == "box":
        e = np.abs(p) - np.asarray(g.half_extents)
    else:  # cylinder
        e = np.array([math.hypot(p[0], p[1]) - g.size[0], abs(p[2]) - 0.5 * g.size[1]])
    return float(np.linalg.norm(np.maximum(e, 0.0))) + min(float(e.max()), 0.0)


def _off(shape: PlacedShape, x: np.ndarray) -> float:
    """How far ``x`` is from the surface of a shape (for a mesh, from its triangles)."""
    if shape.geometry.kind != "mesh":
        return abs(_signed(shape, x))
    fcl = fcl_module()
    dot = fcl.CollisionObject(_dot(), fcl.Transform(np.eye(3), x))
    return abs(
        float(fcl.distance(shape.fcl_object(), dot, _requests()["plain"], fcl.DistanceResult()))
    )


def _dot():
    """A sphere of 1 nm: a point for fcl."""
    if "dot" not in _POINT:
        _POINT["dot"] = fcl_module().Sphere(1e-9)
    return _POINT["dot"]


def _primitive(a: PlacedShape, b: PlacedShape) -> bool:
    return a.geometry.kind != "mesh" and b.geometry.kind != "mesh"


def _refine(a: PlacedShape, b: PlacedShape, c: Closest, steps: int = 100) -> Closest:
    """Alternating projections from fcl's closest points of two primitive solids apart."""
    p, q, d = c.point_a, c.point_b, c.distance  # every accepted step is a pair of solid points
    for _ in range(steps):
        p2 = _project(a, q)
        q2 = _project(b, p2)
        d2 = float(np.linalg.norm(p2 - q2))
        if d2 < d:
            p, q, done, d = p2, q2, d - d2 < 1e-12, d2
        else:
            break
        if done:
            break
    if d >= c.distance:
        return c
    return Closest(d, p, q, c.body_a, c.link_a, c.shape_a, c.body_b, c.link_b, c.shape_b)


def pair_closest(a: PlacedShape, b: PlacedShape, exact: bool = True) -> Closest:
    """Distance and closest points of two placed shapes (see the module's conventions);
    ``exact=False`` leaves out the refinement of fcl's distance between primitives."""
    fcl = fcl_module()
    req = _requests()
    oa, ob = a.fcl_object(), b.fcl_object()
    mesh = a.geometry.kind == "mesh" or b.geometry.kind == "mesh"
    if mesh:  # fcl has no signed distance for a mesh: ask whether they touch first
        cres = fcl.CollisionResult()
        if fcl.collide(oa, ob, req["contacts"], cres):
            deepest = max(cres.contacts, key=lambda c: c.penetration_depth)
            p = np.array(deepest.pos, dtype=float)
            return Closest(
                -max(float(deepest.penetration_depth), 0.0),
                p,
                p.copy(),
                a.body,
                a.link,
                a.index,
                b.body,
                b.link,
                b.index,
            )
    res = fcl.DistanceResult()
    d = float(fcl.distance(oa, ob, req["distance"], res))
    p, q = (np.array(v, dtype=float) for v in res.nearest_points)
    if (
        res.o1 is not None
        and res.o1 != fcl_geometry(a.geometry)
        and res.o1 == fcl_geometry(b.geometry)
    ):
        p, q = q, p  # fcl answered in the other order
    if mesh:
        d = max(d, 0.0)  # a denormal instead of -1 when a sphere meets a mesh; not reached
        if not (a.geometry.kind == b.geometry.kind == "mesh"):
            # the points may be in the shapes' own frames: keep the reading that puts them on
            # the shapes
            pw, qw = _world(a, p), _world(b, q)
            if _off(a, pw) + _off(b, qw) < _off(a, p) + _off(b, q):
                p, q = pw, qw
    c = Closest(d, p, q, a.body, a.link, a.index, b.body, b.link, b.index)
    if exact and d > 0.0 and _primitive(a, b):
        c = _refine(a, b, c)
    return c


def pair_collides(a: PlacedShape, b: PlacedShape) -> bool:
    """Whether two placed shapes overlap (fcl's boolean collision test)."""
    fcl = fcl_module()
    return bool(
        fcl.collide(a.fcl_object(), b.fcl_object(), _requests()["collide"], fcl.CollisionResult())
    )


Skip = Callable[[PlacedShape, PlacedShape], bool]


def _pairs(
    shapes_a: Sequence[PlacedShape], shapes_b: Sequence[PlacedShape], skip: Skip | None
) -> list[tuple[float, PlacedShape, PlacedShape]]:
    """Pairs with a lower bound on their distance (bounding spheres), nearest first."""
    out = []
    for a in shapes_a:
        ra, ca = bounding_radius(a.geometry), a.center
        for b in shapes_b:
            if skip is not None and skip(a, b):
                continue
            d = ca - b.center
            out.append((math.sqrt(float(d @ d)) - ra - bounding_radius(b.geometry), a, b))
    out.sort(key=lambda x: x[0])
    return out


def closest(
    shapes_a: Iterable[PlacedShape],
    shapes_b: Iterable[PlacedShape],
    max_distance: float = math.inf,
    skip: Skip | None = None,
) -> Closest | None:
    """The closest pair between two sets of shapes, or ``None`` when every pair is farther
    than ``max_distance`` (or there is no pair). With overlaps, the deepest one."""
    found: list[tuple[Closest, PlacedShape, PlacedShape]] = []
    best = math.inf
    for bound, a, b in _pairs(list(shapes_a), list(shapes_b), skip):
        # the bound is below the signed distance too (separating the spheres separates the
        # shapes), so no later pair can beat the best
        if bound > max_distance or bound >= best:
            break
        c = pair_closest(a, b, exact=False)
        found.append((c, a, b))
        best = min(best, c.distance)
    # fcl's distance between curved primitives may be long by up to ~1e-3 m: refine every
    # pair that could be the closest
    near = [
        _refine(a, b, c) if c.distance > 0.0 and _primitive(a, b) else c
        for c, a, b in found
        if c.distance <= best + _GJK_SLACK
    ]
    nearest = min(near, key=lambda x: x.distance, default=None)
    return nearest if nearest is not None and nearest.distance <= max_distance else None


def collides(
    shapes_a: Iterable[PlacedShape],
    shapes_b: Iterable[PlacedShape],
    margin: float = 0.0,
    skip: Skip | None = None,
) -> bool:
    """Whether any pair overlaps, or comes closer than ``margin`` when ``margin > 0``."""
    for bound, a, b in _pairs(list(shapes_a), list(shapes_b), skip):
        if bound > max(margin, 0.0):
            break
        if pair_collides(a, b) or (margin > 0 and pair_closest(a, b).distance < margin):
            return True
    return False
