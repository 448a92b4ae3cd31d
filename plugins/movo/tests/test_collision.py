"""Capsule collision primitives (pyoppt_movo.collision): hand-computed cases, and agreement with
pybullet (capsule-capsule, capsule-box) and python-fcl (capsule-cylinder)."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from pyoppt_movo import collision as col

R = 0.04  # forearm/wrist/palm radius
TOP = col.TABLE_TOP
TMIN, TMAX = col.TABLE_BOX_MIN, col.TABLE_BOX_MAX
# The object at the middle of the working area.
OX, OY, OZ0, OZ1, ORAD = 0.90, -0.10, TOP, TOP + col.OBJECT_HEIGHT, col.OBJECT_RADIUS


def approx(v, tol=1e-12):
    return pytest.approx(v, abs=tol)


# --------------------------------------------------------------------------- segment-segment


def test_segment_segment_crossing_skew():
    d, s, t = col.segment_segment_distance((-1, 0, 0), (1, 0, 0), (0, -1, 0.3), (0, 1, 0.3))
    assert (d, s, t) == (approx(0.3), approx(0.5), approx(0.5))


def test_segment_segment_intersecting_is_zero():
    d, s, t = col.segment_segment_distance((0, 0, 0), (2, 2, 0), (0, 2, 0), (2, 0, 0))
    assert (d, s, t) == (approx(0.0), approx(0.5), approx(0.5))


def test_segment_segment_parallel_overlapping_and_disjoint():
    d, s, t = col.segment_segment_distance((0, 0, 0), (1, 0, 0), (0.5, 0.2, 0), (1.5, 0.2, 0))
    assert d == approx(0.2)
    assert 0.5 <= s <= 1.0 and t == approx(s - 0.5)  # some pair on the overlap
    # collinear, end to end with a 0.3 gap
    d, s, t = col.segment_segment_distance((0, 0, 0), (1, 0, 0), (1.3, 0, 0), (2, 0, 0))
    assert (d, s, t) == (approx(0.3), approx(1.0), approx(0.0))
    # anti-parallel
    d, s, t = col.segment_segment_distance((0, 0, 0), (1, 0, 0), (3, 1, 0), (2, 1, 0))
    assert (d, s, t) == (approx(math.hypot(1, 1)), approx(1.0), approx(1.0))


def test_segment_segment_nearly_parallel_is_stable():
    eps = 1e-9
    d, _, _ = col.segment_segment_distance((0, 0, 0), (1, 0, 0), (0.2, 0.1, 0), (0.8, 0.1 + eps, 0))
    assert d == approx(0.1, 1e-8)


def test_segment_segment_endpoint_regions():
    # closest pair is an endpoint of one and an interior point of the other
    d, s, t = col.segment_segment_distance((0, 0, 0), (1, 0, 0), (2, -1, 1), (2, 1, 1))
    assert (d, s, t) == (approx(math.sqrt(2)), approx(1.0), approx(0.5))


def test_segment_segment_degenerate_points():
    d, s, t = col.segment_segment_distance((1, 2, 3), (1, 2, 3), (1, 2, 5), (1, 2, 5))
    assert (d, s, t) == (approx(2.0), 0.0, 0.0)
    d, s, t = col.segment_segment_distance((0, 1, 0), (0, 1, 0), (-1, 0, 0), (1, 0, 0))
    assert (d, s, t) == (approx(1.0), 0.0, approx(0.5))
    d, s, t = col.segment_segment_distance((-1, 0, 0), (3, 0, 0), (5, 1, 0), (5, 1, 0))
    assert (d, s, t) == (approx(math.hypot(2, 1)), approx(1.0), 0.0)


def test_segment_segment_matches_dense_sampling_and_is_symmetric():
    rng = np.random.default_rng(0)
    k = np.linspace(0.0, 1.0, 301)
    for _ in range(40):
        p0, p1, q0, q1 = (tuple(v) for v in rng.uniform(-0.3, 0.3, (4, 3)))
        d, s, t = col.segment_segment_distance(p0, p1, q0, q1)
        a = np.asarray(p0) + k[:, None] * np.subtract(p1, p0)
        b = np.asarray(q0) + k[:, None] * np.subtract(q1, q0)
        brute = np.sqrt(((a[:, None] - b[None]) ** 2).sum(-1)).min()
        assert d <= brute + 1e-12 and d == approx(brute, 2e-3)
        pa = np.asarray(p0) + s * np.subtract(p1, p0)
        pb = np.asarray(q0) + t * np.subtract(q1, q0)
        assert np.linalg.norm(pa - pb) == approx(d)
        assert col.segment_segment_distance(q0, q1, p0, p1)[0] == approx(d)


def test_capsule_capsule_touching_and_penetrating():
    # parallel capsules 0.08 apart with radii 0.04 + 0.04: touching
    assert col.capsule_capsule((0, 0, 0), (1, 0, 0), R, (0, 0.08, 0), (1, 0.08, 0), R) == approx(0)
    assert col.capsule_capsule(
        (0, 0, 0), (1, 0, 0), R, (0.5, 0.05, -1), (0.5, 0.05, 1), R
    ) == approx(-0.03)
    assert col.capsule_capsule((0, 0, 0), (0, 0, 0), 0.1, (0.3, 0, 0), (0.3, 0, 0), 0.1) == approx(
        0.1
    )  # two spheres


# --------------------------------------------------------------------------- capsule-box (table)


def test_capsule_resting_on_the_table_and_just_above():
    p0, p1 = (0.7, -0.3, TOP + R), (1.0, -0.1, TOP + R)
    assert col.capsule_box_gap(p0, p1, R, TMIN, TMAX) == approx(0.0)
    up = (0.0, 0.0, 0.01)
    q0, q1 = tuple(np.add(p0, up)), tuple(np.add(p1, up))
    assert col.capsule_box_gap(q0, q1, R, TMIN, TMAX) == approx(0.01)
    # tilted: the lower end decides
    assert col.capsule_box_gap(
        (0.8, 0, TOP + 0.05), (0.8, -0.2, TOP + 0.3), R, TMIN, TMAX
    ) == approx(0.01)
    # shallow penetration of the round surface (axis still above the top): exact
    assert col.capsule_box_gap(
        (0.7, -0.3, TOP + 0.03), (1.0, -0.1, TOP + 0.03), R, TMIN, TMAX
    ) == approx(-0.01)


def test_capsule_beside_and_near_the_edge_of_the_table():
    # vertical capsule in front of the front face x = 0.55, below the top
    x = 0.55 - R - 0.02
    assert col.capsule_box_gap((x, -0.2, 0.3), (x, -0.2, 0.6), R, TMIN, TMAX) == approx(0.02)
    # beside the -y side face
    assert col.capsule_box_gap((0.8, -0.65, 0.5), (1.0, -0.65, 0.6), R, TMIN, TMAX) == approx(
        0.05 - R
    )
    # diagonal from the top front edge (x = 0.55, z = 0.74), segment along y
    d = 0.03
    p0 = (0.55 - d, -0.4, TOP + d)
    p1 = (0.55 - d, 0.0, TOP + d)
    assert col.capsule_box_gap(p0, p1, R, TMIN, TMAX) == approx(math.sqrt(2) * d - R)
    # from a corner: (1.35, 0.20, 0.74) with a point capsule (sphere)
    c = (1.35 + 0.1, 0.20 + 0.2, TOP + 0.2)
    assert col.capsule_box_gap(c, c, R, TMIN, TMAX) == approx(0.3 - R)
    # a 45-degree segment passing 1 cm over the top front edge, closest point over the edge
    assert col.capsule_box_gap((0.4, -0.2, 0.60), (0.7, -0.2, 0.90), 0.0, TMIN, TMAX) == approx(
        0.01 * math.sqrt(0.5)
    )


def test_capsule_axis_inside_the_table_gives_the_deepest_point():
    # horizontal axis 4 cm under the top, far from the side faces
    g = col.capsule_box_gap((0.8, -0.3, TOP - 0.04), (1.0, -0.2, TOP - 0.04), R, TMIN, TMAX)
    assert g == approx(-0.04 - R)
    # axis dipping into the table: deepest point is the lower end, 2 cm under the top
    g = col.capsule_box_gap((0.9, -0.2, TOP + 0.2), (0.9, -0.2, TOP - 0.02), R, TMIN, TMAX)
    assert g == approx(-0.02 - R)
    # through the front face: deepest point where the top and front distances are equal
    g = col.capsule_box_gap((0.45, -0.2, 0.70), (0.65, -0.2, 0.70), 0.0, TMIN, TMAX)
    assert g == approx(-0.04)
    # touching at a single point
    g = col.capsule_box_gap((0.5, -0.2, 0.74), (0.55, -0.2, 0.74), 0.0, TMIN, TMAX)
    assert g == approx(0.0)


def test_segment_box_distance_matches_dense_sampling():
    rng = np.random.default_rng(1)
    lo, hi = np.array((-0.1, -0.15, -0.05)), np.array((0.1, 0.15, 0.05))
    k = np.linspace(0.0, 1.0, 20001)
    for _ in range(60):
        p0, p1 = rng.uniform(-0.3, 0.3, (2, 3))
        pts = p0 + k[:, None] * (p1 - p0)
        out = np.linalg.norm(pts - np.clip(pts, lo, hi), axis=1)
        sd = np.where(out > 0, out, np.maximum(lo - pts, pts - hi).max(axis=1))
        g = col.capsule_box_gap(tuple(p0), tuple(p1), 0.0, tuple(lo), tuple(hi))
        assert g <= sd.min() + 1e-12 and g == approx(sd.min(), 1e-4)
        d, t = col.segment_box_distance(tuple(p0), tuple(p1), tuple(lo), tuple(hi))
        pt = p0 + t * (p1 - p0)
        assert np.linalg.norm(pt - np.clip(pt, lo, hi)) == approx(d)


def test_golden_variant_is_close_but_not_below_the_analytic_gap():
    rng = random.Random(3)
    for _ in range(50):
        p0 = (rng.uniform(0.3, 1.5), rng.uniform(-0.8, 0.4), rng.uniform(0.78, 1.2))
        p1 = (rng.uniform(0.3, 1.5), rng.uniform(-0.8, 0.4), rng.uniform(0.78, 1.2))
        exact = col.capsule_box_gap(p0, p1, R, TMIN, TMAX)
        golden = col.capsule_box_gap_golden(p0, p1, R, TMIN, TMAX, iters=30)
        assert exact - 1e-12 <= golden <= exact + 1e-4


# --------------------------------------------------------------------------- capsule-cylinder


def test_cylinder_side_contact_is_exact_and_returns_the_contact_point():
    # horizontal capsule along y, beside the object at mid height
    x = OX + ORAD + R + 0.01
    gap, pt = col.capsule_vertical_cylinder(
        (x, OY - 0.2, 0.85), (x, OY + 0.2, 0.85), R, OX, OY, OZ0, OZ1, ORAD
    )
    assert gap == approx(0.01)
    assert pt == (approx(x), approx(OY), approx(0.85))
    # touching and penetrating from the side (the hand pushing the object)
    gap, pt = col.capsule_vertical_cylinder(
        (OX - 0.3, OY, 0.80), (OX - ORAD - R, OY, 0.80), R, OX, OY, OZ0, OZ1, ORAD
    )
    assert gap == approx(0.0) and pt == (approx(OX - ORAD - R), approx(OY), approx(0.80))
    gap, _ = col.capsule_vertical_cylinder(
        (OX - 0.3, OY, 0.80), (OX - ORAD - 0.02, OY, 0.80), R, OX, OY, OZ0, OZ1, ORAD
    )
    assert gap == approx(-0.02)


def test_cylinder_flat_top_is_handled_by_the_slab_bound():
    # straight above the axis (a bounding capsule would bulge ORAD higher)
    gap, pt = col.capsule_vertical_cylinder(
        (OX, OY, OZ1 + R + 0.02), (OX, OY, OZ1 + 0.3), R, OX, OY, OZ0, OZ1, ORAD
    )
    assert gap == approx(0.02)
    assert pt == (approx(OX), approx(OY), approx(OZ1 + R + 0.02))
    # horizontal capsule over the top, within the rim
    gap, _ = col.capsule_vertical_cylinder(
        (OX - 0.2, OY + 0.02, OZ1 + R + 0.01),
        (OX + 0.2, OY + 0.02, OZ1 + R + 0.01),
        R,
        OX,
        OY,
        OZ0,
        OZ1,
        ORAD,
    )
    assert gap == approx(0.01)


def test_cylinder_rim_is_conservative():
    # a sphere diagonally off the top rim: true gap 0.02, the bound is smaller but positive
    dd = 0.02 / math.sqrt(2)
    c = (OX + ORAD + dd, OY, OZ1 + dd)
    gap, _ = col.capsule_vertical_cylinder(c, c, 0.0, OX, OY, OZ0, OZ1, ORAD)
    exact, _ = col.capsule_vertical_cylinder_exact(c, c, 0.0, OX, OY, OZ0, OZ1, ORAD)
    assert exact == approx(0.02)
    assert 0.0 < gap < exact
    assert exact - gap < 0.3 * exact


# --------------------------------------------------------------------------- broad phase


def test_segment_aabb_and_overlap():
    box = col.segment_aabb((1.0, 0.0, 0.5), (0.0, 2.0, 0.4), 0.1)
    assert box == approx((-0.1, -0.1, 0.3, 1.1, 2.1, 0.6))
    assert col.aabb_overlap(box, (1.1, 2.1, 0.6, 3, 3, 3))  # touching counts
    assert not col.aabb_overlap(box, (1.2, 0, 0, 3, 3, 3))
    assert not col.aabb_overlap(box, (0, 0, 0.61, 3, 3, 3))
    assert col.aabb_overlap(box, (-5, -5, -5, 5, 5, 5))  # containment
    table = col.box_aabb(TMIN, TMAX)
    assert table == (0.55, -0.60, 0.0, 1.35, 0.20, TOP)
    assert col.vertical_cylinder_aabb(OX, OY, OZ0, OZ1, ORAD) == approx(
        (OX - ORAD, OY - ORAD, OZ0, OX + ORAD, OY + ORAD, OZ1)
    )


def test_broad_phase_never_rejects_a_contact():
    rng = random.Random(4)
    table = col.box_aabb(TMIN, TMAX)
    obj = col.vertical_cylinder_aabb(OX, OY, OZ0, OZ1, ORAD)
    for _ in range(300):
        p0 = (rng.uniform(0.4, 1.5), rng.uniform(-0.7, 0.3), rng.uniform(0.6, 1.1))
        p1 = tuple(v + rng.uniform(-0.2, 0.2) for v in p0)
        box = col.segment_aabb(p0, p1, R)
        if not col.aabb_overlap(box, table):
            assert col.capsule_box_gap(p0, p1, R, TMIN, TMAX) > 0.0
        if not col.aabb_overlap(box, obj):
            assert col.capsule_vertical_cylinder(p0, p1, R, OX, OY, OZ0, OZ1, ORAD)[0] > 0.0


# --------------------------------------------------------------------------- batches


def _random_segments(rng, n, lo, hi):
    return rng.uniform(lo, hi, (n, 3)), rng.uniform(lo, hi, (n, 3))


def test_batches_match_the_scalar_functions():
    rng = np.random.default_rng(5)
    p0, p1 = _random_segments(rng, 200, (0.4, -0.7, 0.55), (1.5, 0.3, 1.1))
    p1[:10] = p0[:10]  # point capsules
    p1[10:20, 2] = p0[10:20, 2]  # horizontal
    p0[40:50] = rng.uniform((0.6, -0.5, 0.6), (1.3, 0.1, 0.73), (10, 3))  # axis in the table
    p1[40:45] = p0[40:45] + (0.1, 0.05, 0.0)  # ... horizontal
    p1[45:50] = p0[45:50] + (0.0, 0.0, 0.2)  # ... vertical, leaving through the top
    q0, q1 = _random_segments(rng, 200, (0.4, -0.7, 0.55), (1.5, 0.3, 1.1))
    q1[20:30] = q0[20:30]
    q1[30:40] = q0[30:40] + 0.5 * (p1[30:40] - p0[30:40])  # parallel
    d, s, t = col.segment_segment_distance_batch(p0, p1, q0, q1)
    ref = np.array([col.segment_segment_distance(*map(tuple, v)) for v in zip(p0, p1, q0, q1)])
    np.testing.assert_allclose(d, ref[:, 0], atol=1e-12)
    np.testing.assert_allclose(
        col.capsule_capsule_batch(p0, p1, R, q0, q1, 0.045), ref[:, 0] - R - 0.045, atol=1e-12
    )
    g = col.capsule_box_gap_batch(p0, p1, R, TMIN, TMAX)
    ref = [col.capsule_box_gap(tuple(a), tuple(b), R, TMIN, TMAX) for a, b in zip(p0, p1)]
    assert (np.asarray(ref) < 0).sum() > 20  # some penetrate the table
    assert all(
        col.segment_box_distance(tuple(p0[i]), tuple(p1[i]), TMIN, TMAX)[0] == 0.0
        for i in range(40, 50)
    )
    np.testing.assert_allclose(g, ref, atol=1e-12)
    g, pt = col.capsule_vertical_cylinder_batch(p0, p1, R, OX, OY, OZ0, OZ1, ORAD)
    for i in range(len(p0)):
        rg, rp = col.capsule_vertical_cylinder(
            tuple(p0[i]), tuple(p1[i]), R, OX, OY, OZ0, OZ1, ORAD
        )
        assert g[i] == approx(rg) and tuple(pt[i]) == approx(rp)
    # one object position per row
    cx = rng.uniform(0.7, 1.1, 200)
    g, _ = col.capsule_vertical_cylinder_batch(p0, p1, R, cx, OY, OZ0, OZ1, ORAD)
    assert g[7] == approx(
        col.capsule_vertical_cylinder(tuple(p0[7]), tuple(p1[7]), R, cx[7], OY, OZ0, OZ1, ORAD)[0]
    )


# --------------------------------------------------------------------------- pybullet


quat_z_to = col.quat_z_to


@pytest.fixture(scope="module")
def bullet():
    p = pytest.importorskip("pybullet")
    cid = p.connect(p.DIRECT)
    yield p, cid
    p.disconnect(cid)


def _pb_capsule(p, cid, p0, p1, r):
    length = math.dist(p0, p1)
    shape = p.createCollisionShape(p.GEOM_CAPSULE, radius=r, height=length, physicsClientId=cid)
    mid = [(a + b) / 2 for a, b in zip(p0, p1)]
    quat = quat_z_to([b - a for a, b in zip(p0, p1)])
    return p.createMultiBody(0, shape, basePosition=mid, baseOrientation=quat, physicsClientId=cid)


def _pb_distance(p, cid, a, b):
    return min(c[8] for c in p.getClosestPoints(a, b, 10.0, physicsClientId=cid))


def test_capsule_capsule_agrees_with_pybullet(bullet):
    p, cid = bullet
    rng = random.Random(6)
    n_pen = 0
    for _ in range(120):
        pts = [tuple(rng.uniform(-0.2, 0.2) for _ in range(3)) for _ in range(4)]
        r1, r2 = rng.uniform(0.01, 0.06), rng.uniform(0.01, 0.06)
        a, b = _pb_capsule(p, cid, pts[0], pts[1], r1), _pb_capsule(p, cid, pts[2], pts[3], r2)
        gap = col.capsule_capsule(pts[0], pts[1], r1, pts[2], pts[3], r2)
        assert gap == approx(_pb_distance(p, cid, a, b), 1e-4)
        n_pen += gap < 0
        p.removeBody(a, physicsClientId=cid)
        p.removeBody(b, physicsClientId=cid)
    assert 10 < n_pen < 110


@pytest.mark.parametrize("which", ["small", "table"])
def test_capsule_box_agrees_with_pybullet(bullet, which):
    """Separated and shallow (axis outside) cases agree; deeper ones are a depth lower bound.

    The box needs ``collisionMargin=0``: Bullet's default 0.04 m margin rounds the box edges
    (errors up to ~7e-4 m near them)."""
    p, cid = bullet
    if which == "small":
        lo, hi, span = (-0.1, -0.15, -0.05), (0.1, 0.15, 0.05), ((-0.3,) * 3, (0.3,) * 3)
    else:  # around the table's top front edge, where the arm meets it
        lo, hi, span = TMIN, TMAX, ((0.35, -0.8, 0.55), (0.8, 0.4, 1.0))
    half = [(high - low) / 2 for low, high in zip(lo, hi)]
    shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
    box = p.createMultiBody(
        0, shape, basePosition=[(high + low) / 2 for low, high in zip(lo, hi)], physicsClientId=cid
    )
    p.changeDynamics(box, -1, collisionMargin=0.0, physicsClientId=cid)
    rng = random.Random(7)
    counts = {"separated": 0, "shallow": 0, "deep": 0}
    for _ in range(150):
        p0 = tuple(rng.uniform(a, b) for a, b in zip(*span))
        p1 = tuple(v + rng.uniform(-0.25, 0.25) for v in p0)
        r = rng.uniform(0.01, 0.06)
        cap = _pb_capsule(p, cid, p0, p1, r)
        ref = _pb_distance(p, cid, cap, box)
        gap = col.capsule_box_gap(p0, p1, r, lo, hi)
        axis, _ = col.segment_box_distance(p0, p1, lo, hi)
        if axis > 1e-9:
            counts["separated" if gap >= 0 else "shallow"] += 1
            assert gap == approx(ref, 1e-4)
        else:
            counts["deep"] += 1
            assert gap < 0 and ref < 0
            assert gap >= ref - 1e-4  # a lower bound on the depth
        p.removeBody(cap, physicsClientId=cid)
    p.removeBody(box, physicsClientId=cid)
    assert min(counts.values()) >= 5, counts


# --------------------------------------------------------------------------- python-fcl


def quat_wxyz_z_to(u):
    x, y, z, w = quat_z_to(u)
    return np.array((w, x, y, z))


def test_capsule_cylinder_against_fcl_documents_the_approximation():
    """The conservative bound vs python-fcl's GJK and the exact (golden-section) reference.

    Measured on these 300 seeded capsules around the object (seed 8): fcl and the exact
    reference agree to ~2e-4 m (fcl's own GJK tolerance on cylinders); the bound is never above
    either, equals the exact gap in ~40 % of the cases (contact on the side wall), and errs by at
    most ~2 cm (mean ~3 mm), at the rim of the top face.
    """
    fcl = pytest.importorskip("fcl")
    cyl = fcl.CollisionObject(
        fcl.Cylinder(ORAD, OZ1 - OZ0), fcl.Transform(np.eye(3), [OX, OY, 0.5 * (OZ0 + OZ1)])
    )
    request = fcl.DistanceRequest(enable_signed_distance=True)
    rng = np.random.default_rng(8)
    rows = []
    for _ in range(300):
        c = np.array((OX, OY, 0.855)) + rng.uniform((-0.2, -0.2, -0.1), (0.2, 0.2, 0.3))
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        length, r = rng.uniform(0.02, 0.3), rng.uniform(0.01, 0.05)
        p0, p1 = tuple(c - u * length / 2), tuple(c + u * length / 2)
        cap = fcl.CollisionObject(fcl.Capsule(r, length), fcl.Transform(quat_wxyz_z_to(u), c))
        ref = fcl.distance(cap, cyl, request, fcl.DistanceResult())
        gap, pt = col.capsule_vertical_cylinder(p0, p1, r, OX, OY, OZ0, OZ1, ORAD)
        exact, _ = col.capsule_vertical_cylinder_exact(p0, p1, r, OX, OY, OZ0, OZ1, ORAD)
        assert col.segment_segment_distance(p0, p1, pt, pt)[0] == approx(0.0, 1e-9)  # on the axis
        rows.append((gap, exact, ref))
    gap, exact, ref = np.array(rows).T
    sep = ref > 0
    assert sep.sum() > 200 and (~sep).sum() > 10
    assert np.abs(exact[sep] - ref[sep]).max() < 5e-4  # fcl's GJK vs the exact reference
    assert (gap <= exact + 1e-12).all() and (gap[sep] <= ref[sep] + 5e-4).all()  # conservative
    assert (gap[ref < 0] < 0).all()  # never misses a contact
    err = exact - gap
    assert np.mean(err < 1e-9) > 0.3  # exact on side contacts
    assert err.max() < 0.03 and err.mean() < 0.005
    print(
        f"cylinder bound: exact in {np.mean(err < 1e-9):.0%}, error max {err.max():.4f} m, "
        f"mean {err.mean():.4f} m; fcl vs exact max {np.abs(exact[sep] - ref[sep]).max():.1e} m; "
        f"false contacts {np.sum((gap < 0) & (exact > 0))} of {np.sum(gap < 0)}"
    )
