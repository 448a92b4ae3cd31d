"""MOVO's hand-written capsule model (``pyoppt_movo.collision``, the planner's hot path) against
the world's exact fcl queries on the same scene: the MOVO URDF (``movo_2arm.urdf``), the table
box and the object cylinder of ``problems/movo_2arm.toml``'s ``[world]`` table.

300 cases from fixed seeds: right-arm configurations (half uniform within the joint limits,
half around the start configuration, near the table), the left arm at HOME or at the WALL
configuration, the object anywhere in the working area or within 12 cm of the grasp point.
For each of MOVO's nine right-arm primitives (six link capsules, the palm capsule, two finger
capsules) the test takes MOVO's gap to the table, to the object and to each of the left arm's
ten primitives (those MOVO puts within 0.3 m), and the world's distance between the matching
URDF geometry.

Where the geometry is the same the two must agree. A link capsule and the link's URDF cylinder
share their axis, their radius and so their side wall: when MOVO's closest point lies inside
the capsule's axis (not on a round end), on the object's side wall, and the two are apart, both
answer the distance between the same two points. They agree there to :data:`TOL` (400 such
cases; largest difference 1.6e-7 m. fcl's GJK alone stops up to 8.4e-4 m long between a
cylinder and the box; the world finishes it, see ``pyoppt.world.collision``).

Where the two differ by design, the test holds them to the difference the design allows:

- **capsule vs cylinder** (arm links): a capsule is its cylinder plus two round ends of its
  radius ``r``, so it holds the cylinder. The world never finds a link closer than MOVO does,
  never a collision MOVO misses, and is farther by at most ``r`` (each round end sticks out
  ``r``), ``r1 + r2`` between two links.
- **MOVO's object test** (``capsule_vertical_cylinder``) is conservative by up to the object's
  radius near the rim of a flat end: up to ``rc`` more, never less.
- **MOVO's depths**: against the table, a capsule whose axis enters the box gets minus (deepest
  axis point + r), a lower bound on the depth; fcl's EPA gives the depth. Penetration values are
  only held to their sign.
- **palm and fingers**: MOVO's palm capsule ends, rounded, at the palm face, where the URDF palm
  cylinder has its rim (0.0166 m beyond the capsule), and starts a round end behind the wrist
  (0.040 m, inside the wrist link's capsule); MOVO's finger capsules (radius 0.009) stand for
  the URDF's 22 x 12 x 90 mm finger boxes (corners 0.0035 m beyond them, round ends 0.009 m
  beyond the boxes). Distances differ by at most these (Hausdorff) distances.
- **the knuckle bar** across the palm face (``gripper_base_link``'s second collision box) is
  not in MOVO's model at all: it sticks out up to 0.0152 m beyond MOVO's hand. The per-primitive
  comparisons leave it out (palm capsule against the palm cylinder alone); the whole-arm
  decisions below keep it.

Whole-arm decisions, as the transition takes them (the right arm hits the table, the left arm,
the object: any primitive below zero; the world: any link of the right arm in collision): they
agree in most cases, and every case where they differ is one the design explains: MOVO alone
sees a collision only when the world's distance is under the largest round end
(0.045 m, plus the object's rim error 0.0375 m for the object); the world alone only when MOVO's
gap is under the largest protrusion of the URDF's hand (0.0166 m). Measured on these 300 cases
(``pytest -s`` prints them): table 297 agree (1 collision MOVO only, 2 the world only), left arm
300 agree, object 297 agree (2 MOVO only, 1 the world only); over the 10805 primitive
comparisons the largest difference between two distances that are both apart is 0.075 m
(round ends of two capsules; 0.09 m allowed).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fcl")

from pyoppt.problem.config import load_problem  # noqa: E402
from pyoppt.world import Scene, closest  # noqa: E402
from pyoppt_movo import collision as col  # noqa: E402
from pyoppt_movo.robot import geometry  # noqa: E402
from pyoppt_movo.robot.kinematics import ACTUATED_JOINT_NAMES, EE, FRAME_NAMES, arm  # noqa: E402
from pyoppt_movo.scene import (  # noqa: E402
    FINGER_RADIUS,
    HOME,
    PALM_RADIUS,
    RIGHT_START,
    WALL_CONFIG,
    arm_capsules,
    left_arm_capsules,
)

ROOT = Path(__file__).resolve().parents[3]
MOVO = ROOT / "problems" / "movo_2arm.toml"
CASES = 300
SEED = 20240611
#: the world refines fcl's GJK distance (alone off by up to 8.4e-4 m here) to about 1e-7 m
TOL = 1e-5
#: MOVO primitives, in arm_capsules order: (URDF link without the side prefix, collision index
#: or None for all, kind)
LINKS = (
    "shoulder_link",
    "arm_half_1_link",
    "arm_half_2_link",
    "forearm_link",
    "wrist_spherical_1_link",
    "wrist_spherical_2_link",
)
HAND = (
    ("gripper_base_link", 0, "palm"),
    ("gripper_finger1_link", None, "finger"),
    ("gripper_finger2_link", None, "finger"),
)
RIGHT = tuple((name, None, "link") for name in LINKS) + HAND
LEFT = (("base_link", None, "link"),) + RIGHT  # MOVO checks the left arm's fixed base too
#: How far MOVO's primitive sticks out of the URDF geometry or the URDF geometry out of MOVO's
#: primitive, whichever is more (the Hausdorff distance), by kind (links: their radius).
PALM_RIM = PALM_RADIUS * (math.sqrt(2.0) - 1.0)  # the palm cylinder's rim beyond the capsule
FINGER_HALF = (0.5 * geometry.FINGER_SIZE[0], 0.5 * geometry.FINGER_SIZE[1])
FINGER_CORNER = math.hypot(*FINGER_HALF) - FINGER_RADIUS  # box corners beyond the capsule
HAUSDORFF = {"palm": max(PALM_RADIUS, PALM_RIM), "finger": max(FINGER_RADIUS, FINGER_CORNER)}
#: How far the URDF's hand sticks out of MOVO's primitives at most (palm rim; the knuckle bar
#: 0.0152 m and the finger corners are less)
URDF_BEYOND_MOVO = PALM_RIM


def joint_map(side: str, q) -> dict[str, float]:
    return {f"{side}_{n}": float(v) for n, v in zip(ACTUATED_JOINT_NAMES, q)}


@pytest.fixture(scope="module")
def scene():
    loaded = load_problem(MOVO)
    return Scene(loaded.world, MOVO.parent)


@pytest.fixture(scope="module")
def geometry_of(scene):
    """The table box and the object cylinder, from the [world] table, in MOVO's terms."""
    table = scene.bodies["table"]
    (shape,) = table.model.links["table"].collisions
    half = np.array(shape.geometry.half_extents)
    centre = table.pose[:3, 3]
    obj = scene.bodies["object"]
    (oshape,) = obj.model.links["object"].collisions
    rc, height = oshape.geometry.size
    oz = float(obj.pose[2, 3])
    return dict(
        tmin=tuple((centre - half).tolist()),
        tmax=tuple((centre + half).tolist()),
        rc=rc,
        z0=oz - height / 2,
        z1=oz + height / 2,
        oz=oz,
    )


def draw_cases():
    rng = np.random.default_rng(SEED)
    right = arm("right")
    lo, hi = np.array(right.lower6), np.array(right.upper6)
    out = []
    for i in range(CASES):
        if i % 2 == 0:
            qr = rng.uniform(lo, hi)
        else:
            qr = np.clip(np.array(RIGHT_START) + rng.normal(0.0, 0.5, 6), lo, hi)
        ql = WALL_CONFIG if i % 3 == 0 else HOME
        if i % 4 in (1, 2):
            ee = right.fk6(tuple(qr.tolist()))[0][EE]
            oxy = np.array(ee[:2]) + rng.uniform(-0.12, 0.12, 2)
        else:
            oxy = np.array([rng.uniform(0.70, 1.10), rng.uniform(-0.30, 0.10)])
        out.append((tuple(qr.tolist()), tuple(ql), tuple(oxy.tolist())))
    return out


def interior(*params: float) -> bool:
    return all(1e-9 < p < 1.0 - 1e-9 for p in params)


@pytest.fixture(scope="module")
def results(scene, geometry_of):
    """Every comparison: (target, kind, same_geometry, movo_gap, world_distance, allowed),
    and per case the whole-arm minima of both."""
    g = geometry_of
    right, tmin, tmax = arm("right"), g["tmin"], g["tmax"]
    table = scene.shapes("table")
    rows, decisions = [], []
    for qr, ql, (ox, oy) in draw_cases():
        caps = arm_capsules(*right.fk6(qr))
        lcaps = left_arm_capsules(ql)
        joints = {**joint_map("right", qr), **joint_map("left", ql)}
        placed = scene.shapes("robot", joints=joints)
        by_link: dict[str, list] = {}
        for s in placed:
            by_link.setdefault(s.link, []).append(s)

        def urdf(side, link, index, by_link=by_link):
            return [s for s in by_link[f"{side}_{link}"] if index is None or s.index == index]

        obj = scene.shapes("object", pose=((ox, oy, g["oz"]), (0.0, 0.0, 0.0)))
        for (link, index, kind), (p0, p1, r) in zip(RIGHT, caps):
            mine = urdf("right", link, index)
            h = r if kind == "link" else HAUSDORFF[kind]
            # the table
            gap = col.capsule_box_gap(p0, p1, r, tmin, tmax)
            _, t = col.segment_box_distance(p0, p1, tmin, tmax)
            rows.append(
                (
                    "table",
                    kind,
                    kind == "link" and gap > 0 and interior(t),
                    gap,
                    closest(mine, table).distance,
                    h,
                )
            )
            # the object
            gap = col.capsule_vertical_cylinder(p0, p1, r, ox, oy, g["z0"], g["z1"], g["rc"])[0]
            _, s, t = col.segment_segment_distance(p0, p1, (ox, oy, g["z0"]), (ox, oy, g["z1"]))
            rows.append(
                (
                    "object",
                    kind,
                    kind == "link" and gap > 0 and interior(s, t),
                    gap,
                    closest(mine, obj).distance,
                    h + g["rc"],
                )
            )
            # the left arm
            for (llink, lindex, lkind), (q0, q1, rq) in zip(LEFT, lcaps):
                gap = col.capsule_capsule(p0, p1, r, q0, q1, rq)
                if gap > 0.3:
                    continue
                _, s, t = col.segment_segment_distance(p0, p1, q0, q1)
                lh = rq if lkind == "link" else HAUSDORFF[lkind]
                rows.append(
                    (
                        "left",
                        f"{kind}-{lkind}",
                        kind == lkind == "link" and gap > 0 and interior(s, t),
                        gap,
                        closest(mine, urdf("left", llink, lindex)).distance,
                        h + lh,
                    )
                )
        # whole-arm decisions: every right-arm link with geometry but the fixed base (MOVO's
        # transition never checks it), the knuckle bar included
        arm_shapes = [
            s for s in placed if s.link.startswith("right_") and s.link != "right_base_link"
        ]
        left_shapes = [s for s in placed if s.link.startswith("left_")]
        movo = {
            "table": min(col.capsule_box_gap(p0, p1, r, tmin, tmax) for p0, p1, r in caps),
            "object": min(
                col.capsule_vertical_cylinder(p0, p1, r, ox, oy, g["z0"], g["z1"], g["rc"])[0]
                for p0, p1, r in caps
            ),
            "left": min(
                col.capsule_capsule(p0, p1, r, q0, q1, rq)
                for p0, p1, r in caps
                for q0, q1, rq in lcaps
            ),
        }
        world = {
            "table": closest(arm_shapes, table).distance,
            "object": closest(arm_shapes, obj).distance,
            "left": closest(arm_shapes, left_shapes).distance,
        }
        decisions.append((movo, world))
    return rows, decisions


def test_forward_kinematics_agree(scene):
    """The world's numpy FK of the URDF and MOVO's generated FK give the same frames."""
    rng = np.random.default_rng(SEED)
    for side in ("right", "left"):
        kin = arm(side)
        for _ in range(50):
            q = rng.uniform(kin.lower6, kin.upper6)
            frames, rot = kin.fk6(tuple(q.tolist()))
            ts = scene.link_transforms("robot", joint_map(side, q))
            for k, name in enumerate(FRAME_NAMES):
                assert ts[f"{side}_{name}"][:3, 3] == pytest.approx(frames[k], abs=1e-12)
            assert ts[f"{side}_ee_link"][:3, :3] == pytest.approx(np.array(rot), abs=1e-12)


def test_the_scene_is_the_one_movo_models(geometry_of):
    g = geometry_of
    assert g["tmin"] == pytest.approx(col.TABLE_BOX_MIN) and g["tmax"] == pytest.approx(
        col.TABLE_BOX_MAX
    )
    assert (g["rc"], g["z1"] - g["z0"], g["z0"]) == pytest.approx(
        (col.OBJECT_RADIUS, col.OBJECT_HEIGHT, col.TABLE_TOP)
    )


def test_where_the_geometry_is_the_same_the_distances_agree(results):
    rows, _ = results
    same = [(target, abs(world - movo)) for target, _, exact, movo, world, _ in rows if exact]
    for target in ("table", "object", "left"):
        assert sum(1 for t, _ in same if t == target) >= 20, f"too few exact {target} cases"
    worst = max(d for _, d in same)
    assert worst < TOL, f"largest difference where the geometry is the same: {worst:.2e} m"


def test_a_capsule_holds_its_link_cylinder(results):
    """Arm links: the world never finds a link nearer than MOVO's capsule, never a collision
    MOVO misses, and is farther by at most the round ends."""
    rows, _ = results
    for target, kind, _, movo, world, allowed in rows:
        if kind not in ("link", "link-link"):
            continue
        if world < -TOL:
            assert movo < 0, (target, kind, movo, world)
        if movo >= 0:
            assert movo - TOL <= world <= movo + allowed + TOL, (target, kind, movo, world)
        elif world >= 0:  # only MOVO's round ends (and its object rim error) reach
            assert world <= allowed + TOL, (target, kind, movo, world)


def test_palm_and_fingers_differ_by_at_most_their_hausdorff_distance(results):
    rows, _ = results
    checked = 0
    for target, kind, _, movo, world, allowed in rows:
        if kind in ("link", "link-link"):
            continue
        if movo >= 0 and world >= 0:
            assert abs(world - movo) <= allowed + TOL, (target, kind, movo, world, allowed)
            checked += 1
        elif world < -allowed - TOL:  # deep in the world: MOVO's primitive is in too
            assert movo < 0, (target, kind, movo, world)
    assert checked > 500


def test_whole_arm_collision_decisions_agree_or_the_design_explains_why(results):
    _, decisions = results
    largest_end = max(geometry.LINK_RADIUS.values())
    summary = {}
    for target in ("table", "left", "object"):
        agree = movo_only = world_only = 0
        for movo, world in decisions:
            m, w = movo[target] < 0, world[target] < 0
            if m == w:
                agree += 1
            elif m:
                movo_only += 1
                allowed = largest_end + (col.OBJECT_RADIUS if target == "object" else 0.0)
                assert world[target] <= allowed + TOL, (target, movo[target], world[target])
            else:
                world_only += 1
                assert movo[target] <= URDF_BEYOND_MOVO + TOL, (target, movo[target], world[target])
        summary[target] = (agree, movo_only, world_only)
        assert agree >= 0.9 * len(decisions), (target, agree, movo_only, world_only)
    print(
        "\nwhole-arm decisions over",
        len(decisions),
        "cases (agree, MOVO only, world only):",
        summary,
    )


def test_agreement_figures(results):
    """The figures quoted in the module docstring (printed with -s)."""
    rows, _ = results
    diffs = np.array([world - movo for *_, movo, world, _ in rows if movo >= 0 and world >= 0])
    exact = [abs(world - movo) for _, _, e, movo, world, _ in rows if e]
    print(
        f"\n{len(rows)} primitive comparisons over {CASES} cases; {len(exact)} with the same "
        f"geometry, largest difference there {max(exact):.2e} m; largest difference where "
        f"both are apart {np.abs(diffs).max():.4f} m"
    )
    assert np.abs(diffs).max() < 0.09
