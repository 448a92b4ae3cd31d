"""The MOVO two-arm model: generated URDF, forward kinematics, and the spec's configurations."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pyoppt_movo import robot
from pyoppt_movo.robot import geometry as geo
from pyoppt_movo.robot import kinematics as kin
from pyoppt_movo.robot import make_urdf

# The Kinova files the generator reads, shipped in the checkout beside it (not package data).
KINOVA_DIR = Path(__file__).resolve().parents[1] / "pyoppt_movo" / "robot" / "source"

TABLE_TOP = 0.74
HOME = (1.5, 0.2, 2.0, -2.0, 1.2354, 1.1)
WALL = (-1.923, -0.390, -0.339, 2.972, -0.056, -2.620)
RIGHT_START = (-0.130, -1.555, -1.093, 0.113, 1.511, -1.513)
SEGMENT_RADII = [geo.LINK_RADIUS[n] for n in kin.FRAME_NAMES[:7]]  # frame k -> k + 1


@pytest.fixture(scope="module")
def right() -> kin.ArmKinematics:
    return kin.arm("right")


@pytest.fixture(scope="module")
def left() -> kin.ArmKinematics:
    return kin.arm("left")


def hand_points(frames, rot) -> list[tuple[np.ndarray, float]]:
    """(point, radius) samples of the palm axis and the finger boxes (corners, radius 0)."""
    w3 = np.array(frames[kin.WRIST_3])
    rot = np.array(rot)
    ax, ay, az = rot[:, 0], rot[:, 1], rot[:, 2]  # approach, closing, ee z (= -x of wrist_3)
    out = [(w3 + t * geo.PALM_LENGTH * ax, geo.LINK_RADIUS["palm"]) for t in np.linspace(0, 1, 5)]
    sx, sy, sz = geo.FINGER_SIZE  # in the wrist_3 frame: x = -az, y = -ay, -z = ax
    for side in (-1, 1):
        c = w3 + side * geo.FINGER_OFFSET_Y * (-ay) + (-geo.FINGER_CENTER_Z) * ax
        for dx in (-sx / 2, sx / 2):
            for dy in (-sy / 2, sy / 2):
                for dz in (-sz / 2, sz / 2):
                    out.append((c + dx * (-az) + dy * (-ay) + dz * (-ax), 0.0))
    return out


def lowest_point(frames, rot) -> float:
    """Lowest z of the arm cylinders (from the arm base on) and the hand."""
    z = [min(frames[k][2], frames[k + 1][2]) - r for k, r in enumerate(SEGMENT_RADII)]
    z += [p[2] - r for p, r in hand_points(frames, rot)]
    return min(z)


# --------------------------------------------------------------------------- the URDF


def test_generator_reproduces_checked_in_urdf():
    assert make_urdf.generate(KINOVA_DIR) == robot.urdf_text()


def test_generator_script_defaults_to_the_shipped_source_and_finds_the_urdf_up_to_date():
    script = KINOVA_DIR.parent / "make_urdf.py"
    r = subprocess.run([sys.executable, str(script), "--check"], capture_output=True, text=True)
    assert r.returncode == 0 and "up to date" in r.stdout, r.stdout + r.stderr
    for name in ("LICENSE.kinova-movo", "LICENSE.kinova-ros", "PROVENANCE.md"):
        assert (KINOVA_DIR / name).is_file()
    assert (KINOVA_DIR / "LICENSE.kinova-movo").read_text() == robot.license_text()


def test_generator_reads_the_expected_kinova_numbers():
    data = make_urdf.read_kinova(KINOVA_DIR)
    torso_z = 0.0762 + 0.3938763 + 0.20  # wheel radius + linear_joint origin + extension
    assert data.torso.pos == pytest.approx((0.0771402, 0.0, torso_z), abs=1e-12)
    j = {x.name: x for x in data.arms["right_"]}
    assert j["right_wrist_spherical_1_joint"].xyz == (0.0, 0.2073, -0.0114)
    assert j["right_arm_half_joint"].rpy == pytest.approx((-3.14159265 / 2, 0, 0), abs=1e-15)
    assert j["right_ee_fixed_joint"].xyz == (0.0, 0.0, -0.16)
    assert data.mounts["left_"].xyz == (0.0261046, 0.13335, 0.2799937)
    assert "jaco_7dof.urdf.xacro" not in data.reader.skipped_includes


def test_xacro_expression_subset():
    scope = {"M_PI": "3.14159265", "prefix": "right_", "r": "-${M_PI/2} 0 0"}
    assert make_urdf.eval_expr("-M_PI/2", scope) == pytest.approx(-1.570796325)
    assert make_urdf.eval_expr("2*(1+0.5)**2", scope) == 4.5
    assert make_urdf.substitute("-${M_PI/2} 0 ${-2.78}", scope, {}) == "-1.570796325 0 -2.78"
    assert make_urdf.substitute("${prefix}ee_link", scope, {}) == "right_ee_link"
    assert (
        make_urdf.substitute("$(optenv A false) $(optenv B x y)", scope, {"A": "true"})
        == "true x y"
    )
    for bad in ("__import__('os')", "M_PI.real", "[1]", "NOPE"):
        with pytest.raises(make_urdf.XacroError):
            make_urdf.eval_expr(bad, scope)


def test_urdf_header_carries_the_kinova_license():
    text = robot.urdf_text()
    assert text.startswith('<?xml version="1.0"?>\n<!--')
    header = text[: text.index("-->")]
    assert "Copyright (c) 2017, Kinova Robotics inc." in header
    assert "Redistribution and use in source and binary forms" in header
    assert "THIS SOFTWARE IS PROVIDED BY THE COPYRIGHT HOLDERS" in header
    assert "Copyright (c) 2017, Kinova Robotics inc." in robot.license_text()
    assert robot.urdf_path().is_file()


def test_urdf_joint_names_and_limits(right, left):
    joints = kin.read_joints(robot.urdf_text())
    names = {j.name for j in joints.values()}
    for arm in (right, left):
        assert arm.joint_names == tuple(arm.prefix + n for n in kin.JOINT_NAMES)
        assert set(arm.joint_names) <= names
        assert arm.frame_names[-1] in joints and arm.frame_names[-1].endswith("_ee_link")
        pi = 3.14159265  # the source's M_PI
        assert arm.lower6 == pytest.approx((-pi, -2.238, -2.809, -pi, -2.78, -pi))
        assert arm.upper6 == tuple(-v for v in arm.lower6)
        assert arm.lower[kin.FROZEN_JOINT] == -3.14159265
    for q in (HOME, WALL, RIGHT_START):
        assert all(lo <= v <= hi for v, lo, hi in zip(q, right.lower6, right.upper6))
    assert right.clip6((9, -9, 0, 0, 9, 0)) == (3.14159265, -2.238, 0, 0, 2.78, 0)


# --------------------------------------------------------------------------- FK


def test_arm_bases(right, left):
    assert right.fk6((0,) * 6)[0][0] == pytest.approx((0.1032, -0.1334, 0.95), abs=1e-4)
    assert left.fk6((0,) * 6)[0][0] == pytest.approx((0.1032, 0.1334, 0.95), abs=1e-4)


def test_straight_arm_points_forward(right, left):
    for arm, y in ((right, -0.13335), (left, 0.13335)):
        frames, rot = arm.fk((0.0,) * 7)
        base, ee = np.array(frames[0]), np.array(frames[kin.EE])
        d = ee - base
        # 0.0625 + 0.11875 + 2 * 0.205 + 0.2073 + 2 * 0.10375 + 0.16 = 1.16605 along +x (forward),
        # plus the forearm's 0.0114 m offset, which ends up along +z.
        assert d == pytest.approx((1.16605, 0.0, 0.0114), abs=1e-6)
        assert np.linalg.norm(d) == pytest.approx(1.166, abs=1e-3)
        assert base[1] == pytest.approx(y)
        assert kin.approach(rot) == pytest.approx((1, 0, 0), abs=1e-6)


def random_q7(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo, hi = np.array(kin.arm("right").lower), np.array(kin.arm("right").upper)
    return rng.uniform(lo, hi, size=(n, 7))


def test_python_fk_matches_batch_fk(right, left):
    q = random_q7(200, 1)
    for arm in (right, left):
        pos, rot = arm.fk_batch(q)
        assert pos.shape == (200, 9, 3) and rot.shape == (200, 3, 3)
        for b in range(len(q)):
            frames, r = arm.fk(q[b])
            assert np.abs(np.array(frames) - pos[b]).max() < 1e-9
            assert np.abs(np.array(r) - rot[b]).max() < 1e-9
        q6 = np.delete(q, kin.FROZEN_JOINT, axis=1)
        q7 = q.copy()
        q7[:, kin.FROZEN_JOINT] = 0.0
        p6, r6 = arm.fk6_batch(q6)
        p7, r7 = arm.fk_batch(q7)
        assert np.abs(p6 - p7).max() < 1e-12 and np.abs(r6 - r7).max() < 1e-12
        for b in range(0, len(q), 20):
            frames, r = arm.fk6(q6[b])
            assert np.abs(np.array(frames) - p7[b]).max() < 1e-9
            assert np.abs(np.array(r) - r7[b]).max() < 1e-9
            assert arm.q7(q6[b]) == pytest.approx(q7[b])


def test_snapped_fk_stays_within_1e8_of_exact(right):
    fast = kin.ArmKinematics("right", snap_tol=1e-8)
    assert fast.source.count("*") < right.source.count("*")
    for q in random_q7(100, 2):
        a, ra = fast.fk(q)
        b, rb = right.fk(q)
        assert np.abs(np.array(a) - np.array(b)).max() < 1e-7
        assert np.abs(np.array(ra) - np.array(rb)).max() < 1e-7


def test_python_fk_matches_pybullet(right, left):
    pybullet = pytest.importorskip("pybullet")
    cid = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(robot.urdf_path()), useFixedBase=True, physicsClientId=cid)
        joint_index, link_index = {}, {}
        for i in range(pybullet.getNumJoints(body, physicsClientId=cid)):
            info = pybullet.getJointInfo(body, i, physicsClientId=cid)
            joint_index[info[1].decode()] = i
            link_index[info[12].decode()] = i
        qs = random_q7(25, 3)
        for b in range(len(qs)):
            for arm, q in ((right, qs[b]), (left, qs[-1 - b])):
                for name, v in zip(arm.joint_names, q):
                    pybullet.resetJointState(body, joint_index[name], v, physicsClientId=cid)
            for arm, q in ((right, qs[b]), (left, qs[-1 - b])):
                frames, rot = arm.fk(q)
                for name, p in zip(arm.frame_names, frames):
                    state = pybullet.getLinkState(
                        body, link_index[name], computeForwardKinematics=1, physicsClientId=cid
                    )
                    assert np.abs(np.array(state[4]) - p).max() < 1e-6, name
                state = pybullet.getLinkState(
                    body,
                    link_index[arm.frame_names[-1]],
                    computeForwardKinematics=1,
                    physicsClientId=cid,
                )
                r_pb = np.array(pybullet.getMatrixFromQuaternion(state[5])).reshape(3, 3)
                assert np.abs(r_pb - np.array(rot)).max() < 1e-6
    finally:
        pybullet.disconnect(cid)


# --------------------------------------------------------------------------- spec configurations


def test_left_wall_configuration_lies_along_the_table_edge(left):
    frames, rot = left.fk6(WALL)
    f = {n: np.array(p) for n, p in zip(kin.FRAME_NAMES, frames)}
    # Measured: forearm origin (0.664, 0.187, 0.804), wrist_spherical_1 (0.871, 0.180, 0.790),
    # wrist_spherical_2 (0.974, 0.182, 0.785), wrist_3 (1.078, 0.181, 0.785),
    # ee_link (1.238, 0.179, 0.785); approach along +x (yaw -0.6 deg), ee z straight down.
    assert f["forearm_link"][0] == pytest.approx(0.66, abs=0.01)
    assert f["ee_link"][0] == pytest.approx(1.24, abs=0.01)
    for n in kin.FRAME_NAMES[4:]:
        assert f[n][1] == pytest.approx(0.18, abs=0.01), n
        assert f[n][2] == pytest.approx(0.785, abs=0.02), n
    for n in kin.FRAME_NAMES[5:]:  # from the wrist on, level to 5 mm
        assert f[n][2] == pytest.approx(0.785, abs=0.005), n
    assert kin.approach(rot) == pytest.approx((1, 0, 0), abs=0.02)
    low = lowest_point(frames, rot)
    assert TABLE_TOP < low < TABLE_TOP + 0.01  # just above the table (palm bottom, 4.5 mm)


def test_left_home_configuration_is_clear_of_the_table(left):
    frames, rot = left.fk6(HOME)
    # Measured lowest point: the elbow cylinder, 0.869 - 0.045 = 0.824 m (8.4 cm above the table).
    assert lowest_point(frames, rot) > TABLE_TOP + 0.05


def test_right_start_configuration(right):
    (frames, rot) = right.fk6(RIGHT_START)
    ee = np.array(frames[kin.EE])
    # Measured: (0.7001, -0.4497, 0.8903).
    assert ee == pytest.approx((0.70, -0.45, 0.89), abs=0.005)
    a = kin.approach(rot)
    assert abs(a[2]) < math.sin(math.radians(0.5))  # horizontal (measured 0.002 deg)
    assert math.degrees(math.atan2(a[1], a[0])) == pytest.approx(60.0, abs=1.0)  # measured 60.3
    z = (rot[0][2], rot[1][2], rot[2][2])
    assert z == pytest.approx((0, 0, -1), abs=1e-3)  # level: ee z straight down
    c = kin.closing(rot)
    assert abs(c[2]) < 1e-3  # closing direction horizontal too
    assert lowest_point(frames, rot) > TABLE_TOP + 0.05
