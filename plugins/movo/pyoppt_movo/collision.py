"""Capsule collision primitives for the MOVO two-arm wall problem (spec ``movo_2arm.md``).

The arms are approximated by capsules (a segment ``p0 -> p1`` plus a radius; link ``k`` of
:mod:`pyoppt_movo.robot.kinematics` runs between frame origins ``k`` and ``k + 1``, radii in
:mod:`pyoppt_movo.robot.geometry`). The checks of the spec's transition are

- right-arm capsule vs the table, an axis-aligned box (:func:`capsule_box_gap`),
- right-arm capsule vs left-arm capsule (:func:`capsule_capsule`),
- right-arm capsule vs the object, an upright cylinder (:func:`capsule_vertical_cylinder`),

with an axis-aligned bounding-box broad phase (:func:`segment_aabb`, :func:`aabb_overlap`) in
front of them.

**Speed.** The single-query functions run in the planner's hot path at batch size 1, so they are
plain Python on tuples/floats (``math.sqrt`` only; no numpy, no allocation beyond small tuples).
On the development machine (2 shared cores, under load; ``tools/bench/movo_collision.py``
measures them against python-fcl and pybullet): capsule-capsule ~0.7-0.8 us, capsule-box
~0.6 us when apart (~2.5 us when the axis enters the box), capsule-cylinder ~0.75 us, broad
phase ~0.3 us; python-fcl is ~8-27x and pybullet ~5-9x slower per query. Points are 3-sequences
of *Python* floats, tuples fastest (``numpy.float64`` scalars make the arithmetic 2-3x slower:
convert with ``tolist()``). The ``*_batch`` functions are numpy versions for ``(B, 3)`` segment
batches (belief updates); they compute the same quantities.

**Signed gaps.** A *gap* is the separation distance between the two solids (>= 0) when they are
apart and negative when they overlap; ``gap < 0`` is a collision, ``gap == 0`` touching. When
the capsule's *axis* (segment) stays outside the other solid the gap is exact (up to the
cylinder approximation below): ``distance(segment, solid) - r``. When the axis itself enters the
solid, the negative value is ``min over the axis of the solid's signed distance function - r``,
i.e. ``-(depth of the deepest axis point + r)``. That is a lower bound on the true penetration
depth (minimum translation distance), so the sign, and hence every collision decision, is exact,
and the value is continuous across contact. (Capsule-capsule gaps are always exact.)

**Cylinder approximation** (:func:`capsule_vertical_cylinder`): the upright cylinder is the
intersection of its bounding capsule (axis segment ``z0..z1``, radius ``rc``: round ends that
bulge ``rc`` beyond the flat ends) and the horizontal slab ``z0 <= z <= z1``. The signed
distance to an intersection is at least the larger of the signed distances to the two
supersets, so ``max(d_capsule, d_slab) - r`` is a conservative gap (never larger than the true
one; it can report a contact that is not there, never miss one). It is exact whenever the
closest point of the cylinder lies on its side wall (the usual case: the hand and the links meet
the object from the side) and when the capsule sits above/below a flat end within the rim;
the error is only near the rim of a flat end, bounded by ``rc`` (the Hausdorff distance between
the capsule and the cylinder; 37.5 mm for the spec's object). Over random capsules around the
object it is 0 in 55-70 % of the queries, 1.5-3 mm on average and at most ~2.5-2.8 cm;
``tests/test_collision.py`` measures it against python-fcl and against the slow exact reference
:func:`capsule_vertical_cylinder_exact` (a caller that wants exact rim contacts can re-check a
negative gap with it).

Scene defaults from the spec ("Frames and scene") are given as constants; the plugin's options
may override them.
"""

from __future__ import annotations

import math

import numpy as np

# --------------------------------------------------------------------------- scene defaults

TABLE_TOP = 0.74
#: The table as an axis-aligned box from the floor to its top (spec: x 0.55..1.35, y -0.60..0.20).
TABLE_BOX_MIN = (0.55, -0.60, 0.0)
TABLE_BOX_MAX = (1.35, 0.20, TABLE_TOP)
#: The object: an upright cylinder standing on the table.
OBJECT_RADIUS = 0.0375
OBJECT_HEIGHT = 0.23

_sqrt = math.sqrt
_INF = math.inf

# Relative threshold on sin^2(angle) below which two segments are treated as parallel
# (sin(angle) < 1e-6: the distance error of treating them as parallel is < 1e-6 * length).
_PARALLEL_EPS = 1e-12
# Squared lengths below this are point segments (1e-12 m^2: segments shorter than 1 um).
_POINT_EPS = 1e-24
# Segment-box distances up to this count as contact (the analytic minimum of a segment that
# enters the box can land on the box surface with a rounding residue of ~1e-17 m).
_TOUCH = 1e-10


# --------------------------------------------------------------------------- segment-segment


def segment_segment_distance(p0, p1, q0, q1):
    """Closest distance between segments ``p0 -> p1`` and ``q0 -> q1``: ``(distance, s, t)``.

    The closest points are ``p0 + s (p1 - p0)`` and ``q0 + t (q1 - q0)`` with ``s, t`` in
    [0, 1]. This is the standard clamped closest-point algorithm (Ericson, *Real-Time Collision
    Detection*, 5.1.9): solve the unconstrained 2x2 system for ``s``, clamp, solve ``t`` for that
    ``s``, and if ``t`` was clamped re-solve ``s``. Degenerate segments (length < 1e-12 m) are
    points; segments within 1e-6 rad of parallel take the best of each end of one segment
    against the other (exact when parallel). When several pairs are closest (parallel overlap)
    one of them is returned.
    """
    px, py, pz = p0
    ux, uy, uz = p1
    qx, qy, qz = q0
    vx, vy, vz = q1
    ux -= px
    uy -= py
    uz -= pz
    vx -= qx
    vy -= qy
    vz -= qz
    wx = px - qx
    wy = py - qy
    wz = pz - qz
    a = ux * ux + uy * uy + uz * uz
    e = vx * vx + vy * vy + vz * vz
    f = vx * wx + vy * wy + vz * wz
    if a <= _POINT_EPS:
        s = 0.0
        if e <= _POINT_EPS:
            t = 0.0
        else:
            t = f / e
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
    else:
        c = ux * wx + uy * wy + uz * wz
        if e <= _POINT_EPS:
            t = 0.0
            s = -c / a
            s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
        else:
            b = ux * vx + uy * vy + uz * vz
            denom = a * e - b * b
            if denom <= _PARALLEL_EPS * a * e:
                return _parallel(wx, wy, wz, ux, uy, uz, vx, vy, vz, a, b, c, e, f)
            s = (b * f - c * e) / denom
            s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = -c / a
                s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
            elif t > 1.0:
                t = 1.0
                s = (b - c) / a
                s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
    dx = wx + s * ux - t * vx
    dy = wy + s * uy - t * vy
    dz = wz + s * uz - t * vz
    return _sqrt(dx * dx + dy * dy + dz * dz), s, t


def _parallel(wx, wy, wz, ux, uy, uz, vx, vy, vz, a, b, c, e, f):
    """Closest pair of (near-)parallel segments: the best of each end of one segment against
    the other segment. Exact for parallel segments; taking s = 0 alone missed a shared
    endpoint at the far end by up to length x angle."""
    best = None
    for s, t in ((0.0, f / e), (1.0, (b + f) / e), (-c / a, 0.0), ((b - c) / a, 1.0)):
        s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
        dx = wx + s * ux - t * vx
        dy = wy + s * uy - t * vy
        dz = wz + s * uz - t * vz
        d2 = dx * dx + dy * dy + dz * dz
        if best is None or d2 < best[0]:
            best = (d2, s, t)
    return _sqrt(best[0]), best[1], best[2]


def capsule_capsule(p0, p1, r1, q0, q1, r2):
    """Signed gap between capsules (``p0 -> p1``, radius ``r1``) and (``q0 -> q1``, ``r2``).

    ``segment distance - r1 - r2``: exact, negative = penetration depth (for capsules the
    minimum translation distance is exactly ``r1 + r2 - segment distance``). Same code as
    :func:`segment_segment_distance`, inlined (saves a call in the hot path).
    """
    px, py, pz = p0
    ux, uy, uz = p1
    qx, qy, qz = q0
    vx, vy, vz = q1
    ux -= px
    uy -= py
    uz -= pz
    vx -= qx
    vy -= qy
    vz -= qz
    wx = px - qx
    wy = py - qy
    wz = pz - qz
    a = ux * ux + uy * uy + uz * uz
    e = vx * vx + vy * vy + vz * vz
    f = vx * wx + vy * wy + vz * wz
    if a <= _POINT_EPS:
        s = 0.0
        if e <= _POINT_EPS:
            t = 0.0
        else:
            t = f / e
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
    else:
        c = ux * wx + uy * wy + uz * wz
        if e <= _POINT_EPS:
            t = 0.0
            s = -c / a
            s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
        else:
            b = ux * vx + uy * vy + uz * vz
            denom = a * e - b * b
            if denom <= _PARALLEL_EPS * a * e:
                return _parallel(wx, wy, wz, ux, uy, uz, vx, vy, vz, a, b, c, e, f)[0] - r1 - r2
            s = (b * f - c * e) / denom
            s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = -c / a
                s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
            elif t > 1.0:
                t = 1.0
                s = (b - c) / a
                s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
    dx = wx + s * ux - t * vx
    dy = wy + s * uy - t * vy
    dz = wz + s * uz - t * vz
    return _sqrt(dx * dx + dy * dy + dz * dz) - r1 - r2


# --------------------------------------------------------------------------- capsule-box


def segment_box_distance(p0, p1, box_min, box_max):
    """Exact distance between segment ``p0 -> p1`` and an axis-aligned box: ``(distance, t)``.

    ``t`` in [0, 1] is the parameter of a closest point of the segment. Distance 0 means the
    segment touches or enters the box (``t`` is then a point inside or on it).

    Method (analytic, no iteration tolerance): the squared point-box distance along the segment,
    ``f(t) = sum_i e_i(t)^2`` with ``e_i`` the excess of coordinate ``i`` beyond the box slab, is
    convex and piecewise quadratic; its pieces are separated by the (at most 6) times the segment
    crosses a slab plane. Walking the pieces in order, the first one on which the (linear,
    non-decreasing) derivative reaches 0 holds the minimum, solved in closed form. Before that,
    the derivative's sign at the two ends settles the common cases (a closest end point, e.g. the
    lower end of a link above the table top) without computing any crossing.
    """
    ax, ay, az = p0
    bx, by, bz = p1
    lx, ly, lz = box_min
    hx, hy, hz = box_max
    dx = bx - ax
    dy = by - ay
    dz = bz - az
    # Excess beyond the slabs at p0; g(0) = e . d is the derivative of f/2 at t = 0.
    ex = ax - lx if ax < lx else (ax - hx if ax > hx else 0.0)
    ey = ay - ly if ay < ly else (ay - hy if ay > hy else 0.0)
    ez = az - lz if az < lz else (az - hz if az > hz else 0.0)
    if ex * dx + ey * dy + ez * dz >= 0.0:
        return _sqrt(ex * ex + ey * ey + ez * ez), 0.0
    ex = bx - lx if bx < lx else (bx - hx if bx > hx else 0.0)
    ey = by - ly if by < ly else (by - hy if by > hy else 0.0)
    ez = bz - lz if bz < lz else (bz - hz if bz > hz else 0.0)
    if ex * dx + ey * dy + ez * dz <= 0.0:
        return _sqrt(ex * ex + ey * ey + ez * ez), 1.0
    ts = None
    if dx != 0.0:
        t1 = (lx - ax) / dx
        t2 = (hx - ax) / dx
        if 0.0 < t1 < 1.0:
            ts = [t1]
        if 0.0 < t2 < 1.0:
            if ts is None:
                ts = [t2]
            else:
                ts.append(t2)
    if dy != 0.0:
        t1 = (ly - ay) / dy
        t2 = (hy - ay) / dy
        if 0.0 < t1 < 1.0:
            if ts is None:
                ts = [t1]
            else:
                ts.append(t1)
        if 0.0 < t2 < 1.0:
            if ts is None:
                ts = [t2]
            else:
                ts.append(t2)
    if dz != 0.0:
        t1 = (lz - az) / dz
        t2 = (hz - az) / dz
        if 0.0 < t1 < 1.0:
            if ts is None:
                ts = [t1]
            else:
                ts.append(t1)
        if 0.0 < t2 < 1.0:
            if ts is None:
                ts = [t2]
            else:
                ts.append(t2)
    if ts is None:
        ts = (1.0,)
    else:
        ts.sort()
        ts.append(1.0)
    ta = 0.0
    t = 1.0
    for tb in ts:
        # Active set on the piece (ta, tb), read at its midpoint; there the derivative of f/2 is
        # the linear g(t) = cc + ss * t.
        tm = 0.5 * (ta + tb)
        ss = 0.0
        cc = 0.0
        v = ax + dx * tm
        if v < lx:
            ss = dx * dx
            cc = dx * (ax - lx)
        elif v > hx:
            ss = dx * dx
            cc = dx * (ax - hx)
        v = ay + dy * tm
        if v < ly:
            ss += dy * dy
            cc += dy * (ay - ly)
        elif v > hy:
            ss += dy * dy
            cc += dy * (ay - hy)
        v = az + dz * tm
        if v < lz:
            ss += dz * dz
            cc += dz * (az - lz)
        elif v > hz:
            ss += dz * dz
            cc += dz * (az - hz)
        if cc + ss * tb >= 0.0:
            if ss > 0.0:
                t = -cc / ss
                if t < ta:
                    t = ta
            else:
                # f is constant on this piece (every moving coordinate inside its slab): take
                # the midpoint, so that a segment entering the box gives exactly 0.
                t = tm
            break
        ta = tb
    x = ax + dx * t
    y = ay + dy * t
    z = az + dz * t
    d2 = 0.0
    if x < lx:
        d2 = (lx - x) * (lx - x)
    elif x > hx:
        d2 = (x - hx) * (x - hx)
    if y < ly:
        d2 += (ly - y) * (ly - y)
    elif y > hy:
        d2 += (y - hy) * (y - hy)
    if z < lz:
        d2 += (lz - z) * (lz - z)
    elif z > hz:
        d2 += (z - hz) * (z - hz)
    return _sqrt(d2), t


def _segment_box_depth(p0, p1, box_min, box_max):
    """Min over the segment of the box's signed distance, for a segment that meets the box.

    Inside the box the signed distance is ``h(t) = max_k L_k(t)`` over the six face lines
    ``L_k`` (``lo_i - x_i(t)`` and ``x_i(t) - hi_i``). Minimising it over the part ``[ta, tb]``
    of the segment inside the box is a 1-D linear program; by Helly's theorem (in 1-D, intervals
    meet iff they meet pairwise) its value is the largest over pairs of lines of
    ``min_[ta, tb] max(L_k, L_l)``, and only rising/falling pairs (crossing, clamped to
    ``[ta, tb]``) and constant lines (axes the segment does not move along) can be the largest.
    Exact; only called on collisions.
    """
    ta, tb = 0.0, 1.0
    rising = []
    falling = []
    best = -_INF
    for i in range(3):
        a = p0[i]
        d = p1[i] - a
        lo = box_min[i]
        hi = box_max[i]
        if d == 0.0:
            c = lo - a if lo - a > a - hi else a - hi
            if c > best:
                best = c
            continue
        t1 = (lo - a) / d
        t2 = (hi - a) / d
        if d > 0.0:
            rising.append((a - hi, d))
            falling.append((lo - a, -d))
        else:
            t1, t2 = t2, t1
            rising.append((lo - a, -d))
            falling.append((a - hi, d))
        if t1 > ta:
            ta = t1
        if t2 < tb:
            tb = t2
    if ta > tb:  # grazing within rounding
        ta = tb = min(max(0.5 * (ta + tb), 0.0), 1.0)
    for a1, b1 in rising:
        for a2, b2 in falling:
            t = (a2 - a1) / (b1 - b2)
            if t < ta:
                t = ta
            elif t > tb:
                t = tb
            v = a1 + b1 * t
            w = a2 + b2 * t
            if w > v:
                v = w
            if v > best:
                best = v
    return best if best < 0.0 else 0.0


def capsule_box_gap(p0, p1, r, box_min, box_max):
    """Signed gap between the capsule ``p0 -> p1`` (radius ``r``) and an axis-aligned box.

    Exact (analytic, :func:`segment_box_distance`) while the capsule's axis is outside the box:
    ``distance(segment, box) - r``, including shallow penetration of the round surface. When the
    axis enters the box the value is ``-(depth of the deepest axis point + r)``, a lower bound
    on the penetration depth (see the module docstring); the sign is always exact.
    """
    d, t = segment_box_distance(p0, p1, box_min, box_max)
    if d > _TOUCH:
        return d - r
    return _segment_box_depth(p0, p1, box_min, box_max) - r


def capsule_box_gap_golden(p0, p1, r, box_min, box_max, iters=20):
    """Reference/comparison only: :func:`capsule_box_gap` by golden-section search.

    Minimises the (convex) point-box distance over ``t`` with ``iters`` golden-section steps
    (interval ``0.618**iters`` of the segment), so it overestimates the gap slightly; it does not
    compute penetration depths (returns ``-r`` when the axis enters the box). Slower and less
    accurate than the analytic method; kept to document the trade-off in the benchmark.
    """
    ax, ay, az = p0
    dx = p1[0] - ax
    dy = p1[1] - ay
    dz = p1[2] - az
    lx, ly, lz = box_min
    hx, hy, hz = box_max

    def f(t):
        x = ax + dx * t
        y = ay + dy * t
        z = az + dz * t
        ex = lx - x if x < lx else (x - hx if x > hx else 0.0)
        ey = ly - y if y < ly else (y - hy if y > hy else 0.0)
        ez = lz - z if z < lz else (z - hz if z > hz else 0.0)
        return ex * ex + ey * ey + ez * ez

    g = 0.6180339887498949
    lo, hi = 0.0, 1.0
    c, d = hi - g, g
    fc, fd = f(c), f(d)
    for _ in range(iters):
        if fc < fd:
            hi, d, fd = d, c, fc
            c = hi - g * (hi - lo)
            fc = f(c)
        else:
            lo, c, fc = c, d, fd
            d = lo + g * (hi - lo)
            fd = f(d)
    best = min(fc, fd, f(0.0), f(1.0))
    return _sqrt(best) - r


# --------------------------------------------------------------------------- capsule-cylinder


def capsule_vertical_cylinder(p0, p1, r, cx, cy, z0, z1, rc):
    """Conservative signed gap between a capsule and an upright cylinder, and the contact point.

    The cylinder has its axis at ``(cx, cy)`` from ``z = z0`` to ``z1`` (``z0 < z1``) and radius
    ``rc``; the capsule is ``p0 -> p1`` with radius ``r``. Returns ``(gap, point)``, ``point``
    (an ``(x, y, z)`` tuple) being the point of the capsule's axis closest to the cylinder's axis
    segment: the contacting part of the arm, used to push the object.

    ``gap = max(d_capsule, d_slab) - r`` with ``d_capsule`` the signed distance from the segment
    to the cylinder's bounding capsule (segment-segment distance to the axis minus ``rc``) and
    ``d_slab`` the signed distance from the segment to the slab ``z0 <= z <= z1``. Exact when the
    contact is on the side wall, conservative (never too large) near a flat end's rim, where it
    errs by at most ``rc``; see the module docstring. (``d_slab`` is only consulted when the
    closest axis point is at a flat end; elsewhere ``d_capsule`` is already exact.) For a
    vertical capsule beside the object every point of the height overlap is closest and one of
    them is returned.
    """
    px, py, pz = p0
    ux = p1[0] - px
    uy = p1[1] - py
    uz = p1[2] - pz
    # Segment-segment with the vertical axis q0 = (cx, cy, z0), v = (0, 0, hz): the terms of
    # segment_segment_distance with vx = vy = 0.
    hz = z1 - z0
    wx = px - cx
    wy = py - cy
    wz = pz - z0
    a = ux * ux + uy * uy + uz * uz
    e = hz * hz
    f = hz * wz
    if a <= _POINT_EPS:
        s = 0.0
        t = f / e
        t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
    else:
        c = ux * wx + uy * wy + uz * wz
        b = uz * hz
        denom = a * e - b * b
        if denom > _PARALLEL_EPS * a * e:
            s = (b * f - c * e) / denom
            s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
            t = (b * s + f) / e
            if t < 0.0:
                t = 0.0
                s = -c / a
                s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
            elif t > 1.0:
                t = 1.0
                s = (b - c) / a
                s = 0.0 if s < 0.0 else (1.0 if s > 1.0 else s)
        else:  # a vertical arm segment
            _, s, t = _parallel(wx, wy, wz, ux, uy, uz, 0.0, 0.0, hz, a, b, c, e, f)
    x = px + s * ux
    y = py + s * uy
    z = pz + s * uz
    ddx = x - cx
    ddy = y - cy
    ddz = z - z0 - t * hz
    gap = _sqrt(ddx * ddx + ddy * ddy + ddz * ddz) - rc
    if t == 0.0 or t == 1.0:
        # Closest axis point at a flat end: the slab bound may be tighter there.
        zm = 0.5 * (z0 + z1)
        qa = pz - zm
        qb = p1[2] - zm
        if qa * qb > 0.0:
            qa = abs(qa)
            qb = abs(qb)
            slab = qa if qa < qb else qb
            slab -= 0.5 * hz
            if slab > gap:
                gap = slab
    return gap - r, (x, y, z)


def point_cylinder_signed_distance(p, cx, cy, z0, z1, rc):
    """Exact signed distance from point ``p`` to the upright cylinder (negative inside)."""
    dr = _sqrt((p[0] - cx) ** 2 + (p[1] - cy) ** 2) - rc
    dz = abs(p[2] - 0.5 * (z0 + z1)) - 0.5 * (z1 - z0)
    if dr > 0.0 and dz > 0.0:
        return _sqrt(dr * dr + dz * dz)
    return max(dr, dz)


def capsule_vertical_cylinder_exact(p0, p1, r, cx, cy, z0, z1, rc, iters=60):
    """Reference only (slow): ``min over the axis of the cylinder's signed distance - r``.

    The signed distance of a convex solid is convex, so a golden-section search over the
    segment parameter converges to the global minimum (``iters = 60`` leaves an interval of
    3e-13 of the segment). Returns ``(gap, t)``. Used by the tests to measure the error of
    :func:`capsule_vertical_cylinder`; same penetration convention as :func:`capsule_box_gap`.
    """
    ax, ay, az = p0
    dx, dy, dz = p1[0] - ax, p1[1] - ay, p1[2] - az

    def f(t):
        return point_cylinder_signed_distance(
            (ax + dx * t, ay + dy * t, az + dz * t), cx, cy, z0, z1, rc
        )

    g = 0.6180339887498949
    lo, hi = 0.0, 1.0
    c, d = hi - g, g
    fc, fd = f(c), f(d)
    for _ in range(iters):
        if fc < fd:
            hi, d, fd = d, c, fc
            c = hi - g * (hi - lo)
            fc = f(c)
        else:
            lo, c, fc = c, d, fd
            d = lo + g * (hi - lo)
            fd = f(d)
    best, bt = min((fc, c), (fd, d), (f(0.0), 0.0), (f(1.0), 1.0))
    return best - r, bt


# --------------------------------------------------------------------------- broad phase


def quat_z_to(u):
    """Unit quaternion (x, y, z, w) rotating +z onto the direction ``u``: places a pybullet or
    fcl capsule, whose axis is its local z, along a segment (tests and benchmarks)."""
    n = math.sqrt(sum(v * v for v in u))
    ux, uy, uz = (v / n for v in u)
    if uz < -1.0 + 1e-12:
        return (1.0, 0.0, 0.0, 0.0)
    q = (-uy, ux, 0.0, 1.0 + uz)
    m = math.sqrt(sum(v * v for v in q))
    return tuple(v / m for v in q)


def segment_aabb(p0, p1, r):
    """Axis-aligned bounds of the capsule ``p0 -> p1``, radius ``r``: (minx, miny, minz, maxx,
    maxy, maxz)."""
    x0, y0, z0 = p0
    x1, y1, z1 = p1
    if x0 > x1:
        x0, x1 = x1, x0
    if y0 > y1:
        y0, y1 = y1, y0
    if z0 > z1:
        z0, z1 = z1, z0
    return (x0 - r, y0 - r, z0 - r, x1 + r, y1 + r, z1 + r)


def aabb_overlap(a, b):
    """True when two (minx, miny, minz, maxx, maxy, maxz) boxes overlap or touch."""
    return (
        a[0] <= b[3]
        and b[0] <= a[3]
        and a[1] <= b[4]
        and b[1] <= a[4]
        and a[2] <= b[5]
        and b[2] <= a[5]
    )


def box_aabb(box_min, box_max):
    """The 6-tuple bounds of a box given by its min and max corners."""
    return (box_min[0], box_min[1], box_min[2], box_max[0], box_max[1], box_max[2])


def vertical_cylinder_aabb(cx, cy, z0, z1, rc):
    """The 6-tuple bounds of an upright cylinder."""
    return (cx - rc, cy - rc, z0, cx + rc, cy + rc, z1)


# --------------------------------------------------------------------------- numpy batches


def _as_batch(p):
    return np.asarray(p, dtype=float).reshape(-1, 3)


def segment_segment_distance_batch(p0, p1, q0, q1):
    """Batched :func:`segment_segment_distance`: arrays broadcastable to ``(B, 3)``.

    Returns ``(distance, s, t)`` arrays of shape ``(B,)``.
    """
    p0, p1, q0, q1 = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (p0, p1, q0, q1)))
    p0, p1, q0, q1 = (v.reshape(-1, 3) for v in (p0, p1, q0, q1))
    u = p1 - p0
    v = q1 - q0
    w = p0 - q0
    a = np.einsum("ij,ij->i", u, u)
    e = np.einsum("ij,ij->i", v, v)
    b = np.einsum("ij,ij->i", u, v)
    c = np.einsum("ij,ij->i", u, w)
    f = np.einsum("ij,ij->i", v, w)
    pa = a <= _POINT_EPS
    pe = e <= _POINT_EPS
    sa = np.where(pa, 1.0, a)
    se = np.where(pe, 1.0, e)
    denom = a * e - b * b
    general = denom > _PARALLEL_EPS * a * e
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(general, (b * f - c * e) / np.where(general, denom, 1.0), 0.0)
    s = np.clip(s, 0.0, 1.0)
    t = (b * s + f) / se
    s_lo = np.clip(-c / sa, 0.0, 1.0)
    s_hi = np.clip((b - c) / sa, 0.0, 1.0)
    s = np.where(t < 0.0, s_lo, np.where(t > 1.0, s_hi, s))
    t = np.clip(t, 0.0, 1.0)
    # (Near-)parallel segments: the best of each end of one against the other, as _parallel.
    par = ~general & ~pa & ~pe
    if par.any():
        cands = [
            (np.zeros_like(a), f / se),
            (np.ones_like(a), (b + f) / se),
            (-c / sa, np.zeros_like(a)),
            ((b - c) / sa, np.ones_like(a)),
        ]
        best = np.full(len(a), np.inf)
        for cs, ct in cands:
            cs, ct = np.clip(cs, 0.0, 1.0), np.clip(ct, 0.0, 1.0)
            dd = w + cs[:, None] * u - ct[:, None] * v
            d2 = np.einsum("ij,ij->i", dd, dd)
            better = par & (d2 < best)
            best = np.where(better, d2, best)
            s, t = np.where(better, cs, s), np.where(better, ct, t)
    # Degenerate cases.
    t = np.where(pa, np.where(pe, 0.0, np.clip(f / se, 0.0, 1.0)), np.where(pe, 0.0, t))
    s = np.where(pa, 0.0, np.where(pe, s_lo, s))
    d = w + s[:, None] * u - t[:, None] * v
    return np.sqrt(np.einsum("ij,ij->i", d, d)), s, t


def capsule_capsule_batch(p0, p1, r1, q0, q1, r2):
    """Batched :func:`capsule_capsule` (radii scalars or ``(B,)``)."""
    return segment_segment_distance_batch(p0, p1, q0, q1)[0] - r1 - r2


def capsule_box_gap_batch(p0, p1, r, box_min, box_max):
    """Batched :func:`capsule_box_gap` for ``(B, 3)`` segments against one box; ``(B,)`` gaps.

    Same (exact) quantities. The derivative ``g(t) = sum_i e_i(t) d_i`` of half the squared
    distance is evaluated at the sorted slab crossings; it is non-decreasing and linear between
    them, so the minimum is at ``t = 0`` or at the root interpolated on the first piece where
    ``g`` turns non-negative. Rows whose axis meets the box get the deepest-point depth by the
    same 1-D linear program as the scalar version.
    """
    p0 = _as_batch(p0)
    p1 = _as_batch(p1)
    p0, p1 = np.broadcast_arrays(p0, p1)
    lo = np.asarray(box_min, dtype=float)
    hi = np.asarray(box_max, dtype=float)
    d = p1 - p0
    nb = p0.shape[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = np.concatenate(((lo - p0) / d, (hi - p0) / d), axis=1)  # (B, 6)
    cross = np.where(np.isfinite(cross), np.clip(cross, 0.0, 1.0), 0.0)
    ts = np.sort(np.concatenate((np.zeros((nb, 1)), cross, np.ones((nb, 1))), axis=1), axis=1)
    pts = p0[:, None, :] + ts[..., None] * d[:, None, :]  # (B, 8, 3)
    g = np.einsum("bkj,bj->bk", pts - np.clip(pts, lo, hi), d)  # (B, 8), non-decreasing
    up = g >= 0.0
    k = np.where(up.any(axis=1), up.argmax(axis=1), 7)
    rows = np.arange(nb)
    km = np.maximum(k - 1, 0)
    ga, gb = g[rows, km], g[rows, k]
    ta, tb = ts[rows, km], ts[rows, k]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ta + (tb - ta) * np.clip(-ga / (gb - ga), 0.0, 1.0)
    t = np.where((k == 0) | ~np.isfinite(t), ts[rows, k], t)
    pt = p0 + t[:, None] * d
    ex = pt - np.clip(pt, lo, hi)
    dist = np.sqrt(np.einsum("bj,bj->b", ex, ex))
    gap = dist - r
    inside = dist <= _TOUCH
    if inside.any():
        gap = np.array(gap, dtype=float)
        gap[inside] = _segment_box_depth_batch(p0[inside], p1[inside], lo, hi) - (
            r if np.ndim(r) == 0 else np.asarray(r)[inside]
        )
    return gap


def _segment_box_depth_batch(p0, p1, lo, hi):
    """Batched :func:`_segment_box_depth` (same Helly pairs of rising/falling face lines)."""
    d = p1 - p0
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - p0) / d, (hi - p0) / d
    moving = d != 0.0
    ta = np.maximum(np.where(moving, np.minimum(t1, t2), -np.inf).max(axis=1), 0.0)
    tb = np.minimum(np.where(moving, np.maximum(t1, t2), np.inf).min(axis=1), 1.0)
    mid = np.clip(0.5 * (ta + tb), 0.0, 1.0)
    swap = ta > tb
    ta, tb = np.where(swap, mid, ta), np.where(swap, mid, tb)
    low, high = lo - p0, p0 - hi  # the face lines are low - d t and high + d t
    const = np.maximum(low, high)
    pos = d > 0.0
    ra = np.where(moving, np.where(pos, high, low), const)  # rising lines (B, 3)
    rb = np.abs(d)
    fa = np.where(moving, np.where(pos, low, high), const)  # falling lines
    fb = -rb
    a1, b1 = ra[:, :, None], rb[:, :, None]
    a2, b2 = fa[:, None, :], fb[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        tc = (a2 - a1) / (b1 - b2)
    tc = np.where(np.isfinite(tc), tc, ta[:, None, None])
    tc = np.clip(tc, ta[:, None, None], tb[:, None, None])
    val = np.maximum(a1 + b1 * tc, a2 + b2 * tc).reshape(len(ta), -1)
    return np.minimum(val.max(axis=1), 0.0)


def capsule_vertical_cylinder_batch(p0, p1, r, cx, cy, z0, z1, rc):
    """Batched :func:`capsule_vertical_cylinder`: ``(gap (B,), point (B, 3))``.

    ``cx, cy`` may be scalars or ``(B,)`` (e.g. one object position per particle).
    """
    p0 = _as_batch(p0)
    p1 = _as_batch(p1)
    p0, p1 = np.broadcast_arrays(p0, p1)
    cx = np.broadcast_to(np.asarray(cx, dtype=float), (p0.shape[0],))
    cy = np.broadcast_to(np.asarray(cy, dtype=float), (p0.shape[0],))
    q0 = np.stack((cx, cy, np.full_like(cx, z0)), axis=1)
    q1 = np.stack((cx, cy, np.full_like(cx, z1)), axis=1)
    dist, s, t = segment_segment_distance_batch(p0, p1, q0, q1)
    gap = dist - rc
    zm, h = 0.5 * (z0 + z1), 0.5 * (z1 - z0)
    qa, qb = p0[:, 2] - zm, p1[:, 2] - zm
    slab = np.where(qa * qb > 0.0, np.minimum(np.abs(qa), np.abs(qb)) - h, -np.inf)
    at_end = (t == 0.0) | (t == 1.0)
    gap = np.where(at_end, np.maximum(gap, slab), gap)
    return gap - r, p0 + s[:, None] * (p1 - p0)


__all__ = [
    "TABLE_TOP",
    "TABLE_BOX_MIN",
    "TABLE_BOX_MAX",
    "OBJECT_RADIUS",
    "OBJECT_HEIGHT",
    "segment_segment_distance",
    "capsule_capsule",
    "segment_box_distance",
    "capsule_box_gap",
    "capsule_box_gap_golden",
    "capsule_vertical_cylinder",
    "capsule_vertical_cylinder_exact",
    "point_cylinder_signed_distance",
    "segment_aabb",
    "aabb_overlap",
    "box_aabb",
    "vertical_cylinder_aabb",
    "segment_segment_distance_batch",
    "capsule_capsule_batch",
    "capsule_box_gap_batch",
    "capsule_vertical_cylinder_batch",
]
