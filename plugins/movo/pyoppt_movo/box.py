"""A box that appears on the table during an episode (issue #13, "MOVO"): its change model, its
geometry against the arm's capsules and the object, and its bodies in the pybullet world.

A problem file adds boxes with a ``[[changes]]`` table::

    [[changes]]
    step = 3
    add_boxes = [{ centre = [0.80, -0.27, 0.83], half_extents = [0.04, 0.04, 0.09], yaw = 0.0 }]

A box stands on the table top (its bottom face at ``table_top``) with its footprint inside the
table; ``yaw`` turns it about the vertical axis through its centre.

Geometry. The right arm's capsules meet a box exactly as they meet the table: the capsule's
end points are turned into the box's frame (a rotation about z by ``-yaw`` about the centre),
where the box is axis-aligned, and :func:`pyoppt_movo.collision.capsule_box_gap` (analytic,
the same function as the table's) gives the signed gap. The object, an upright cylinder on the
table as the box is, meets a box where its circle meets the box's footprint in the table plane
(both stand on the table top, so their heights always overlap): an object the arm pushes or a
failed grasp moves slides until it touches the box, and stops there
(:func:`clamp_motion`), as the lowered wall stops it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from . import collision as col

#: The spec's table (the defaults of :class:`pyoppt_movo.scene.SceneOptions`): a change is
#: checked against these when it is read; the components check it again against their own
#: options when they apply it.
TABLE_TOP = col.TABLE_TOP
TABLE_X = (col.TABLE_BOX_MIN[0], col.TABLE_BOX_MAX[0])
TABLE_Y = (col.TABLE_BOX_MIN[1], col.TABLE_BOX_MAX[1])
#: How far a box's bottom may be from the table top (m).
ON_TABLE_TOLERANCE = 0.002
#: Largest half-extent of a box (m): the table's half-size.
MAX_HALF = 0.4


class Box(BaseModel):
    """One box on the table (metres, radians)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    centre: tuple[float, float, float] = Field(
        description="the box's centre (x, y, z); z is the table top plus the half height"
    )
    half_extents: tuple[float, float, float] = Field(
        description="half the box's size along its own x, y and z (m), each in (0, 0.4]"
    )
    yaw: float = Field(
        0.0, ge=-math.pi, le=math.pi, description="turn about the vertical axis (rad)"
    )

    @field_validator("half_extents")
    @classmethod
    def _halves(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        for name, h in zip("xyz", v):
            if not 0.0 < h <= MAX_HALF:
                raise ValueError(f"the half extent along {name} is {h:g}: it must be in (0, 0.4]")
        return v

    @model_validator(mode="after")
    def _on_the_table(self) -> Box:
        problem = off_table(self, TABLE_TOP, TABLE_X, TABLE_Y)
        if problem:
            raise ValueError(problem)
        return self

    # Geometry ---------------------------------------------------------------------------------
    def corners_xy(self) -> list[tuple[float, float]]:
        """The footprint's four corners in the table plane."""
        cx, cy, _ = self.centre
        hx, hy, _ = self.half_extents
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return [(cx + c * u - s * v, cy + s * u + c * v) for u, v in _SIGNS2(hx, hy)]

    def aabb(self) -> tuple[float, float, float, float, float, float]:
        """World axis-aligned bounds (minx, miny, minz, maxx, maxy, maxz)."""
        xs, ys = zip(*self.corners_xy())
        cz, hz = self.centre[2], self.half_extents[2]
        return (min(xs), min(ys), cz - hz, max(xs), max(ys), cz + hz)


def _SIGNS2(hx: float, hy: float) -> list[tuple[float, float]]:
    return [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]


def off_table(box: Box, table_top: float, table_x, table_y) -> str | None:
    """Why ``box`` does not stand on the table, or None."""
    bottom = box.centre[2] - box.half_extents[2]
    if abs(bottom - table_top) > ON_TABLE_TOLERANCE:
        return (
            f"the box is not on the table: its bottom (centre z - half height = {bottom:.4g}) "
            f"must be at the table top z = {table_top:g}; give centre z = "
            f"{table_top + box.half_extents[2]:.4g}"
        )
    for x, y in box.corners_xy():
        if not (
            table_x[0] - 1e-9 <= x <= table_x[1] + 1e-9
            and table_y[0] - 1e-9 <= y <= table_y[1] + 1e-9
        ):
            return (
                f"the box is not on the table: its corner ({x:.4g}, {y:.4g}) lies outside the "
                f"table top x {table_x[0]:g}..{table_x[1]:g}, y {table_y[0]:g}..{table_y[1]:g}"
            )
    return None


class BoxChange(BaseModel):
    """``[[changes]]`` of the MOVO components: boxes that appear on the table."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    add_boxes: list[Box] = Field(
        min_length=1,
        max_length=16,
        description="boxes that appear on the table: each { centre = [x, y, z], "
        "half_extents = [hx, hy, hz], yaw = 0.0 }",
    )


class PlacedBox:
    """A box with its frame precomputed for the collision checks."""

    __slots__ = ("box", "cx", "cy", "c", "s", "lo", "hi", "aabb", "half_xy")

    def __init__(self, box: Box) -> None:
        self.box = box
        self.cx, self.cy, cz = box.centre
        hx, hy, hz = box.half_extents
        self.c, self.s = math.cos(box.yaw), math.sin(box.yaw)
        # the box in its own frame: origin at the centre's (x, y), z as in the world
        self.lo = (-hx, -hy, cz - hz)
        self.hi = (hx, hy, cz + hz)
        self.half_xy = (hx, hy)
        self.aabb = box.aabb()

    # points into the box frame
    def local(self, p: Sequence[float]) -> tuple[float, float, float]:
        dx, dy = p[0] - self.cx, p[1] - self.cy
        return (self.c * dx + self.s * dy, -self.s * dx + self.c * dy, p[2])

    def local_batch(self, p: np.ndarray) -> np.ndarray:
        dx, dy = p[:, 0] - self.cx, p[:, 1] - self.cy
        return np.stack((self.c * dx + self.s * dy, -self.s * dx + self.c * dy, p[:, 2]), axis=1)

    # the arm
    def capsule_gap(self, p0, p1, r: float) -> float:
        """Signed gap between a capsule and the box (negative: they overlap)."""
        return col.capsule_box_gap(self.local(p0), self.local(p1), r, self.lo, self.hi)

    def capsule_gap_batch(self, p0: np.ndarray, p1: np.ndarray, r) -> np.ndarray:
        return col.capsule_box_gap_batch(
            self.local_batch(np.asarray(p0, float)),
            self.local_batch(np.asarray(p1, float)),
            r,
            self.lo,
            self.hi,
        )

    # the object, a circle of radius ``rad`` in the table plane
    def circle_gap(self, x: float, y: float, rad: float) -> float:
        """Signed gap between the object's circle and the box's footprint."""
        u, v, _ = self.local((x, y, 0.0))
        hx, hy = self.half_xy
        ex, ey = abs(u) - hx, abs(v) - hy
        if ex > 0.0 and ey > 0.0:
            return math.hypot(ex, ey) - rad
        return max(ex, ey) - rad

    def circle_gap_batch(self, x: np.ndarray, y: np.ndarray, rad: float) -> np.ndarray:
        dx, dy = np.asarray(x, float) - self.cx, np.asarray(y, float) - self.cy
        u, v = self.c * dx + self.s * dy, -self.s * dx + self.c * dy
        hx, hy = self.half_xy
        ex, ey = np.abs(u) - hx, np.abs(v) - hy
        out = np.hypot(np.maximum(ex, 0.0), np.maximum(ey, 0.0))
        return np.where((ex > 0.0) & (ey > 0.0), out, np.maximum(ex, ey)) - rad

    def entry_time(self, x: float, y: float, dx: float, dy: float, rad: float) -> float:
        """The first t in [0, 1] at which the circle moving from (x, y) by t (dx, dy) touches
        the footprint; 1.0 when it never does (or starts overlapping it and moves away)."""
        u, v, _ = self.local((x, y, 0.0))
        du, dv = self.c * dx + self.s * dy, -self.s * dx + self.c * dy
        hx, hy = self.half_xy
        if self.circle_gap(x, y, rad) <= 0.0:
            # overlapping at the start (an impossible state, or touching): no motion deeper in
            end = self.circle_gap(x + dx, y + dy, rad)
            return 1.0 if end >= self.circle_gap(x, y, rad) else 0.0
        # The footprint widened by the radius is the union of two rectangles and four discs.
        t = 1.0
        for ax, ay in ((hx + rad, hy), (hx, hy + rad)):
            t = min(t, _ray_rect(u, v, du, dv, ax, ay))
        for cu, cv in _SIGNS2(hx, hy):
            t = min(t, _ray_disc(u - cu, v - cv, du, dv, rad))
        return t


def _ray_rect(u: float, v: float, du: float, dv: float, ax: float, ay: float) -> float:
    """First t in [0, 1] at which (u, v) + t (du, dv) is in |u| <= ax, |v| <= ay; else 1."""
    t0, t1 = 0.0, 1.0
    for p, d, h in ((u, du, ax), (v, dv, ay)):
        if d == 0.0:
            if abs(p) > h:
                return 1.0
            continue
        a, b = (-h - p) / d, (h - p) / d
        if a > b:
            a, b = b, a
        t0, t1 = max(t0, a), min(t1, b)
        if t0 > t1:
            return 1.0
    return t0


def _ray_disc(u: float, v: float, du: float, dv: float, r: float) -> float:
    """First t in [0, 1] at which (u, v) + t (du, dv) is within r of the origin; else 1."""
    a = du * du + dv * dv
    b = u * du + v * dv
    c = u * u + v * v - r * r
    if c <= 0.0:
        return 0.0
    if a == 0.0 or b >= 0.0:
        return 1.0
    disc = b * b - a * c
    if disc < 0.0:
        return 1.0
    t = (-b - math.sqrt(disc)) / a
    return t if t <= 1.0 else 1.0


def clamp_motion(boxes: Sequence[PlacedBox], x, y, nx, ny, rad: float) -> tuple[float, float]:
    """Where the object moving in a straight line from (x, y) to (nx, ny) stops: at the first
    box it touches, else at (nx, ny)."""
    if not boxes or (nx == x and ny == y):
        return nx, ny
    dx, dy = nx - x, ny - y
    t = 1.0
    for b in boxes:
        t = min(t, b.entry_time(x, y, dx, dy, rad))
    if t >= 1.0:
        return nx, ny
    return x + t * dx, y + t * dy


def clamp_motion_batch(boxes: Sequence[PlacedBox], x, y, nx, ny, rad: float):
    """:func:`clamp_motion` over a batch (plain Python on the rows that reach a box)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    nx, ny = np.array(nx, float), np.array(ny, float)
    if not boxes:
        return nx, ny
    moved = (nx != x) | (ny != y)
    reach = np.hypot(nx - x, ny - y)
    near = np.zeros(len(x), bool)
    for b in boxes:
        near |= moved & (b.circle_gap_batch(x, y, rad) <= reach)
    for i in np.flatnonzero(near).tolist():
        nx[i], ny[i] = clamp_motion(boxes, x[i], y[i], nx[i], ny[i], rad)
    return nx, ny


def overlapping_batch(
    boxes: Sequence[PlacedBox], states: np.ndarray, object_radius: float, tolerance: float
) -> np.ndarray:
    """(B,) bool: MOVO states whose right arm or object overlaps one of ``boxes`` by more than
    ``tolerance`` (states that a box makes impossible)."""
    from .robot.kinematics import arm
    from .scene import OX, OY, arm_capsules_batch

    s = np.asarray(states, dtype=float).reshape(len(states), -1)
    bad = np.zeros(len(s), bool)
    if not boxes or not len(s):
        return bad
    frames, rot = arm("right").fk6_batch(s[:, 6:12])
    caps = arm_capsules_batch(frames, rot)
    for b in boxes:
        for p0, p1, r in caps:
            bad |= b.capsule_gap_batch(p0, p1, r) < -tolerance
        bad |= b.circle_gap_batch(s[:, OX], s[:, OY], object_radius) < -tolerance
    return bad


# The pybullet world ---------------------------------------------------------------------------
#: Body names of the boxes in the world: ``box_0``, ``box_1``, ...
BOX_PREFIX = "box_"
BOX_COLOR = (0.20, 0.45, 0.85, 1.0)


def sync_world(world: Any, boxes: Sequence[Box]) -> None:
    """Make the world's box bodies (``box_0``, ...) those of ``boxes``: added to its scene (the
    python-fcl queries see them) and, once pybullet is running, to its pybullet copy (so that
    :meth:`~pyoppt.world.World.render` shows them); boxes no longer listed are removed.

    The world layer has no public way yet to add or remove a body once pybullet holds a copy, so
    this keeps the copy's bookkeeping (``ids`` and the link and joint indices) itself."""
    if world is None:
        return
    scene = world.scene
    mirror = getattr(world, "_mirror", None)
    want = {f"{BOX_PREFIX}{i}": b for i, b in enumerate(boxes)}
    for name in [n for n in scene.bodies if n.startswith(BOX_PREFIX)]:
        body = scene.bodies[name]
        if name in want and getattr(body, "movo_box", None) == want[name]:
            want.pop(name)
            continue
        del scene.bodies[name]
        scene.version += 1
        if mirror is not None and name in mirror.ids:
            mirror.pb.removeBody(mirror.ids.pop(name), physicsClientId=mirror.client)
            for table in (mirror._links, mirror._joints, mirror._inertial):
                table.pop(name, None)
    for name, b in want.items():
        body = scene.add_box(
            name,
            b.half_extents,
            position=b.centre,
            rpy=(0.0, 0.0, b.yaw),
            fixed=True,
            color=BOX_COLOR,
        )
        body.movo_box = b
        if mirror is not None:
            mirror.ids[name] = mirror._load(body)
            mirror._index(name)
    if mirror is not None:
        mirror.push()


def world_boxes(world: Any) -> list[str]:
    """The names of the box bodies in a world."""
    return [] if world is None else [n for n in world.scene.bodies if n.startswith(BOX_PREFIX)]
