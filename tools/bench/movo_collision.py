"""Per-query cost of the MOVO capsule collision checks: plain Python vs python-fcl vs pybullet.

    python tools/bench/movo_collision.py [--n 2000] [--seed 0] [--repeat 3]

Three query types of the MOVO wall problem's transition (``plugins/movo/pyoppt_movo/collision.py``):

- capsule-capsule: a right-arm link capsule against a left-arm capsule in the WALL configuration;
- capsule-box: a right-arm link capsule against the table box;
- capsule-cylinder: a right-arm link capsule against the object (an upright cylinder at a random
  place in the working area, so the object moves too).

The right-arm capsules have the real link lengths and radii (FK at the spec's start
configuration); ``--n`` random poses (fixed seed) put them around the target so that the set mixes
contacts and near misses. Each backend gets its fair use:

1. ``collision.py``: the plain-Python function on tuples, as the planner calls it (B = 1);
2. python-fcl: one ``CollisionObject`` per capsule shape, the table and the left arm built once;
   per query ``setTransform`` (a ``fcl.Transform`` from a precomputed quaternion and translation,
   and for the cylinder the object's too) and ``fcl.distance`` with a fresh ``DistanceResult``;
3. pybullet (DIRECT): one body per capsule shape, the table and the object (collision margin 0,
   else Bullet rounds their edges with its 4 cm margin) and the left arm built once; per query
   ``resetBasePositionAndOrientation`` and ``getClosestPoints`` (threshold 10 m, so it always
   reports).

Converting a segment to a pose (quaternion) for fcl/pybullet is precomputed and not timed. Each
timing is the best of ``--repeat`` passes over all queries. Extra rows: the golden-section
variant of the capsule-box gap (speed vs accuracy of the analytic method), the numpy batch over
all ``n`` queries at once (per query), and the broad phase. ``max |dgap|`` is the largest
difference from the plain-Python gap over the queries whose capsule axis stays outside the solid
(deeper penetrations are a depth lower bound by design, see the module docstring); for the
cylinder it is the error of the conservative approximation.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _imports():
    for p in (ROOT, ROOT / "plugins"):
        if str(p) not in sys.path:
            sys.path.insert(0, str(p))
    from pyoppt_movo import collision as col
    from pyoppt_movo import scene

    return col, scene


def make_queries(rng, shapes, kind, n, col, left):
    """Random poses of the right-arm shapes: list of dicts with segment and pose."""
    import numpy as np

    out = []
    for _ in range(n):
        k = int(rng.integers(len(shapes)))
        length, r = shapes[k]
        if kind == "capsule":
            j = int(rng.integers(len(left)))
            a, b, _ = left[j]
            s = rng.uniform()
            c = np.add(a, s * np.subtract(b, a)) + rng.normal(0.0, 0.08, 3)
            extra = {"j": j}
        elif kind == "box":
            c = rng.uniform((0.40, -0.75, 0.70), (1.45, 0.35, 0.98))
            extra = {}
        else:
            o = rng.uniform((0.70, -0.30), (1.10, 0.10))
            c = np.array((o[0], o[1], 0.0)) + rng.uniform((-0.15, -0.15, 0.76), (0.15, 0.15, 1.05))
            extra = {"cx": float(o[0]), "cy": float(o[1])}
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        p0 = tuple(float(v) for v in c - 0.5 * length * u)
        p1 = tuple(float(v) for v in c + 0.5 * length * u)
        quat = col.quat_z_to(u)
        out.append(
            dict(
                k=k,
                r=r,
                p0=p0,
                p1=p1,
                pos=tuple(float(v) for v in c),
                quat=quat,
                quat_wxyz=np.array((quat[3], quat[0], quat[1], quat[2])),
                **extra,
            )
        )
    return out


def _version(dist):
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return "?"


def best_time(fn, repeat):
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=2000, help="random queries per type")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=3, help="timing passes (best is kept)")
    args = ap.parse_args(argv)

    import fcl
    import numpy as np
    import pybullet as pb

    col, scene = _imports()
    # the hot path's own capsules: links, palm and fingers of the right arm at its start, the
    # left arm lowered as the wall
    from pyoppt_movo.robot.kinematics import arm

    right = scene.arm_capsules(*arm("right").fk6(scene.RIGHT_START))
    left = scene.left_arm_capsules(scene.WALL_CONFIG)
    shapes = [(math.dist(a, b), r) for a, b, r in right]
    tmin, tmax = col.TABLE_BOX_MIN, col.TABLE_BOX_MAX
    z0, z1, rc = col.TABLE_TOP, col.TABLE_TOP + col.OBJECT_HEIGHT, col.OBJECT_RADIUS
    rng = np.random.default_rng(args.seed)
    queries = {
        kind: make_queries(rng, shapes, kind, args.n, col, left)
        for kind in ("capsule", "box", "cylinder")
    }

    # ---- fcl: objects built once
    f_caps = [fcl.CollisionObject(fcl.Capsule(r, length), fcl.Transform()) for length, r in shapes]
    f_left = []
    for a, b, r in left:
        mid = np.add(a, b) / 2
        qx, qy, qz, qw = col.quat_z_to(np.subtract(b, a))
        f_left.append(
            fcl.CollisionObject(
                fcl.Capsule(r, math.dist(a, b)), fcl.Transform(np.array((qw, qx, qy, qz)), mid)
            )
        )
    half = np.subtract(tmax, tmin) / 2
    f_table = fcl.CollisionObject(
        fcl.Box(*(2 * half)), fcl.Transform(np.eye(3), np.add(tmin, half))
    )
    f_obj = fcl.CollisionObject(fcl.Cylinder(rc, z1 - z0), fcl.Transform())
    f_req = fcl.DistanceRequest(enable_signed_distance=True)

    # ---- pybullet: bodies built once
    cid = pb.connect(pb.DIRECT)
    b_caps = []
    for length, r in shapes:
        shape = pb.createCollisionShape(
            pb.GEOM_CAPSULE, radius=r, height=length, physicsClientId=cid
        )
        b_caps.append(pb.createMultiBody(0, shape, physicsClientId=cid))
    b_left = []
    for a, b, r in left:
        shape = pb.createCollisionShape(
            pb.GEOM_CAPSULE, radius=r, height=math.dist(a, b), physicsClientId=cid
        )
        b_left.append(
            pb.createMultiBody(
                0,
                shape,
                basePosition=list(np.add(a, b) / 2),
                baseOrientation=col.quat_z_to(np.subtract(b, a)),
                physicsClientId=cid,
            )
        )
    b_table = pb.createMultiBody(
        0,
        pb.createCollisionShape(pb.GEOM_BOX, halfExtents=list(half), physicsClientId=cid),
        basePosition=list(np.add(tmin, half)),
        physicsClientId=cid,
    )
    pb.changeDynamics(b_table, -1, collisionMargin=0.0, physicsClientId=cid)
    b_obj = pb.createMultiBody(
        0,
        pb.createCollisionShape(pb.GEOM_CYLINDER, radius=rc, height=z1 - z0, physicsClientId=cid),
        physicsClientId=cid,
    )
    pb.changeDynamics(b_obj, -1, collisionMargin=0.0, physicsClientId=cid)
    zc = 0.5 * (z0 + z1)
    ident = (0.0, 0.0, 0.0, 1.0)

    # ---- the query loops (each returns the list of gaps, so all are computed the same way)
    # Plain-Python arguments are prebuilt tuples, as the planner would hold them after the FK.
    def py_args(kind, qs):
        if kind == "capsule":
            return [(q["p0"], q["p1"], q["r"]) + left[q["j"]] for q in qs]
        if kind == "box":
            return [(q["p0"], q["p1"], q["r"], tmin, tmax) for q in qs]
        return [(q["p0"], q["p1"], q["r"], q["cx"], q["cy"], z0, z1, rc) for q in qs]

    def py_capsule(args):
        f = col.capsule_capsule
        return [f(*a) for a in args]

    def py_box(args):
        f = col.capsule_box_gap
        return [f(*a) for a in args]

    def py_box_golden(args):
        f = col.capsule_box_gap_golden
        return [f(*a) for a in args]

    def py_cyl(args):
        f = col.capsule_vertical_cylinder
        return [f(*a)[0] for a in args]

    def py_cyl_exact(args):
        f = col.capsule_vertical_cylinder_exact
        return [f(*a)[0] for a in args]

    def fcl_run(qs, other):
        out = []
        dist, Transform, Result = fcl.distance, fcl.Transform, fcl.DistanceResult
        for q in qs:
            o = f_caps[q["k"]]
            o.setTransform(Transform(q["quat_wxyz"], q["pos"]))
            if other is None:
                f_obj.setTransform(Transform(np.array((q["cx"], q["cy"], zc))))
                target = f_obj
            else:
                target = other if not isinstance(other, list) else other[q["j"]]
            out.append(dist(o, target, f_req, Result()))
        return out

    def pb_run(qs, other):
        out = []
        reset, closest = pb.resetBasePositionAndOrientation, pb.getClosestPoints
        for q in qs:
            body = b_caps[q["k"]]
            reset(body, q["pos"], q["quat"], physicsClientId=cid)
            if other is None:
                reset(b_obj, (q["cx"], q["cy"], zc), ident, physicsClientId=cid)
                target = b_obj
            else:
                target = other if not isinstance(other, list) else other[q["j"]]
            pts = closest(body, target, 10.0, physicsClientId=cid)
            out.append(min(c[8] for c in pts))
        return out

    def batch_arrays(qs):
        return (
            np.array([q["p0"] for q in qs]),
            np.array([q["p1"] for q in qs]),
            np.array([q["r"] for q in qs]),
        )

    def np_capsule(qs):
        p0, p1, r = batch_arrays(qs)
        j = [q["j"] for q in qs]
        a = np.array([left[i][0] for i in j])
        b = np.array([left[i][1] for i in j])
        r2 = np.array([left[i][2] for i in j])
        return lambda: col.capsule_capsule_batch(p0, p1, r, a, b, r2)

    def np_box(qs):
        p0, p1, r = batch_arrays(qs)
        return lambda: col.capsule_box_gap_batch(p0, p1, r, tmin, tmax)

    def np_cyl(qs):
        p0, p1, r = batch_arrays(qs)
        cx = np.array([q["cx"] for q in qs])
        cy = np.array([q["cy"] for q in qs])
        return lambda: col.capsule_vertical_cylinder_batch(p0, p1, r, cx, cy, z0, z1, rc)[0]

    def axis_outside(kind, q):
        if kind == "capsule":
            return True
        if kind == "box":
            return col.segment_box_distance(q["p0"], q["p1"], tmin, tmax)[0] > 1e-9
        return (
            col.capsule_vertical_cylinder_exact(
                q["p0"], q["p1"], 0.0, q["cx"], q["cy"], z0, z1, rc
            )[0]
            > 1e-9
        )

    cases = {
        "capsule": (
            "capsule-capsule",
            py_capsule,
            [
                ("python-fcl", lambda qs: fcl_run(qs, f_left)),
                ("pybullet", lambda qs: pb_run(qs, b_left)),
            ],
            np_capsule,
        ),
        "box": (
            "capsule-box",
            py_box,
            [
                ("python golden 20 it.", py_box_golden),
                ("python-fcl", lambda qs: fcl_run(qs, f_table)),
                ("pybullet", lambda qs: pb_run(qs, b_table)),
            ],
            np_box,
        ),
        "cylinder": (
            "capsule-cylinder",
            py_cyl,
            [
                ("python exact (golden 60 it.)", py_cyl_exact),
                ("python-fcl", lambda qs: fcl_run(qs, None)),
                ("pybullet", lambda qs: pb_run(qs, None)),
            ],
            np_cyl,
        ),
    }

    n = args.n
    lines = []
    head = f"{'query':17s} {'backend':28s} {'us/query':>9s} {'x python':>9s} {'max |dgap| m':>13s}"
    lines += [
        f"MOVO collision queries: n = {n} per type, seed {args.seed}, best of "
        f"{args.repeat}; python-fcl {_version('python-fcl')}, "
        f"pybullet {_version('pybullet')}, numpy {np.__version__}",
        head,
        "-" * len(head),
    ]
    python_rows = {py_box_golden, py_cyl_exact}
    for kind, (label, base_fn, others, np_fn) in cases.items():
        qs = queries[kind]
        args_ = py_args(kind, qs)
        base = base_fn(args_)
        t_base = best_time(lambda fn=base_fn, a=args_: fn(a), args.repeat) / n * 1e6
        keep = [i for i, q in enumerate(qs) if axis_outside(kind, q)]
        n_hit = sum(g < 0 for g in base)
        lines.append(
            f"{label:17s} {'python (collision.py)':28s} {t_base:9.2f} {1.0:9.2f} "
            f"{'-':>13s}   ({n_hit} of {n} in contact)"
        )
        vals_by = {}
        for name, fn in others:
            inp = args_ if fn in python_rows else qs
            vals = vals_by[name] = fn(inp)
            t = best_time(lambda fn=fn, inp=inp: fn(inp), args.repeat) / n * 1e6
            err = max(abs(vals[i] - base[i]) for i in keep)
            lines.append(f"{'':17s} {name:28s} {t:9.2f} {t / t_base:9.2f} {err:13.1e}")
        batch = np_fn(qs)
        vals = batch()
        t = best_time(batch, args.repeat) / n * 1e6
        err = max(abs(vals[i] - base[i]) for i in range(n))
        lines.append(
            f"{'':17s} {f'numpy batch (B = {n})':28s} {t:9.2f} {t / t_base:9.2f} {err:13.1e}"
        )
        if kind == "cylinder":
            ex = vals_by["python exact (golden 60 it.)"]
            err = [ex[i] - base[i] for i in keep]
            lines.append(
                f"{'':17s} conservative bound vs exact: max {max(err):.4f} m, mean "
                f"{sum(err) / len(err):.4f} m, exact (< 1e-9) in "
                f"{sum(e < 1e-9 for e in err) / len(err):.0%}; vs exact: python-fcl max "
                f"{max(abs(vals_by['python-fcl'][i] - ex[i]) for i in keep):.1e} m, "
                f"pybullet max "
                f"{max(abs(vals_by['pybullet'][i] - ex[i]) for i in keep):.1e} m"
            )
    # broad phase
    qs = queries["box"]
    table_box = col.box_aabb(tmin, tmax)

    def broad():
        f, ov = col.segment_aabb, col.aabb_overlap
        return [ov(f(q["p0"], q["p1"], q["r"]), table_box) for q in qs]

    t = best_time(broad, args.repeat) / n * 1e6
    lines.append(f"{'broad phase':17s} {'segment_aabb + aabb_overlap':28s} {t:9.2f}")
    lines.append("")
    lines.append(
        "hot path: the plain-Python functions of collision.py (B = 1, tuples from "
        "the FK): no conversion to library poses per call and the fastest per query "
        "(see 'x python'); the numpy batches are for belief updates over many "
        "particles."
    )
    pb.disconnect(cid)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
