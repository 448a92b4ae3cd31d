# Kinematic data: Copyright (c) 2017, 2018 Kinova Robotics inc., BSD 3-clause (LICENSE.kinova).
"""Forward kinematics of one arm of the simplified two-arm MOVO (``movo_2arm.urdf``).

The numbers are read from the packaged URDF (generated from Kinova's xacro files by
:mod:`pyoppt_movo.robot.make_urdf`), so this module, pybullet and the URDF always agree.

Frames, in chain order (:data:`FRAME_NAMES`, each with the side prefix ``right_``/``left_`` in the
URDF): ``base_link`` (arm base, fixed), ``shoulder_link``, ``arm_half_1_link``, ``arm_half_2_link``,
``forearm_link``, ``wrist_spherical_1_link``, ``wrist_spherical_2_link``, ``wrist_3_link``,
``ee_link``. Link ``k``'s cylinder runs between frame origins ``k`` and ``k + 1`` for ``k`` = 0..6;
the palm runs from the ``wrist_3_link`` origin ``geometry.PALM_LENGTH`` along the approach axis.

``ee_link`` is the grasp point, 0.16 m along the hand axis from ``wrist_3_link``. Its rotation
``R`` (world from ee) is returned as rows: ``R[i][j]``; column ``j`` is the ee axis ``j`` in world
coordinates, so the approach direction (ee x) is ``(R[0][0], R[1][0], R[2][0])``, the finger closing
direction (ee y) is ``(R[0][1], R[1][1], R[2][1])``, and ee z is the third column. ``finger1``
sits at ``-geometry.FINGER_OFFSET_Y`` along ee y, ``finger2`` at ``+``.

Joint vectors: the full chain takes 7 angles in URDF order (:data:`JOINT_NAMES`). The problem
freezes ``arm_half_joint`` (the 3rd) at 0 and uses the 6 actuated joints in the spec's order
shoulder_pan, shoulder_lift, elbow, wrist_spherical_1, wrist_spherical_2, wrist_3
(:data:`ACTUATED_JOINT_NAMES`); the ``*6`` functions take those.

Joint limits (from the MOVO ``jaco_7dof.urdf.xacro``; ``movo_7dof_joint_limits.yaml`` only sets
velocities/accelerations): shoulder_pan, arm_half, wrist_spherical_1 and wrist_3 are ``revolute``
with +-3.14159265 (the source's M_PI), shoulder_lift +-2.238, elbow +-2.809, wrist_spherical_2
+-2.78. (The real Jaco2 7-DOF has joints 1, 3, 5, 7 continuous, as in kinova-ros ``j2s7s300``; the
MOVO description limits them to +-pi and so does this model. No joint is continuous here.)

Speed: :meth:`ArmKinematics.fk` / :meth:`ArmKinematics.fk6` are plain Python functions (no numpy)
generated at construction from the fixed joint transforms, which are precomputed as tuples: the
fixed base transform is folded in, exact zeros are dropped and only ``math.cos``/``math.sin`` and
float arithmetic remain (about 3.5 us per call on the development machine; ``.source`` shows the
code). Optionally, ``snap_tol > 0`` (e.g. 1e-8) snaps fixed-matrix entries within ``snap_tol`` of 0
or +-1: every fixed rotation of the Jaco2 is a signed permutation up to the source's rounding of
pi (M_PI = 3.14159265, 3.6e-9 rad off), so that removes most multiplications (about 2 us per call)
at a cost of about 1e-8 m. The batched numpy :meth:`ArmKinematics.fk_batch` always uses the exact
matrices.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache

import numpy as np

SIDES = ("right", "left")
JOINT_NAMES = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "arm_half_joint",
    "elbow_joint",
    "wrist_spherical_1_joint",
    "wrist_spherical_2_joint",
    "wrist_3_joint",
)
FROZEN_JOINT = 2  # arm_half_joint, frozen at 0 for the problem
ACTUATED = (0, 1, 3, 4, 5, 6)  # indices into JOINT_NAMES of the spec's 6 joints, in its order
ACTUATED_JOINT_NAMES = tuple(JOINT_NAMES[i] for i in ACTUATED)
FRAME_NAMES = (
    "base_link",
    "shoulder_link",
    "arm_half_1_link",
    "arm_half_2_link",
    "forearm_link",
    "wrist_spherical_1_link",
    "wrist_spherical_2_link",
    "wrist_3_link",
    "ee_link",
)
EE = len(FRAME_NAMES) - 1  # index of ee_link in the positions
WRIST_3 = EE - 1

Vec = tuple[float, float, float]
Mat = tuple[Vec, Vec, Vec]
FkResult = tuple[tuple[Vec, ...], Mat]


# --------------------------------------------------------------------------- URDF reading


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    type: str
    parent: str
    child: str
    xyz: Vec
    rpy: Vec
    axis: Vec
    lower: float
    upper: float


def _floats(text: str | None, default: str) -> Vec:
    return tuple(float(v) for v in (text or default).split())


def read_joints(urdf: str) -> dict[str, UrdfJoint]:
    """All joints of a URDF text, keyed by child link."""
    out = {}
    for j in ET.fromstring(urdf).iter("joint"):
        origin, axis, limit = j.find("origin"), j.find("axis"), j.find("limit")
        out[j.find("child").get("link")] = UrdfJoint(
            name=j.get("name"),
            type=j.get("type"),
            parent=j.find("parent").get("link"),
            child=j.find("child").get("link"),
            xyz=_floats(None if origin is None else origin.get("xyz"), "0 0 0"),
            rpy=_floats(None if origin is None else origin.get("rpy"), "0 0 0"),
            axis=_floats(None if axis is None else axis.get("xyz"), "1 0 0"),
            lower=-math.inf if limit is None else float(limit.get("lower", "-inf")),
            upper=math.inf if limit is None else float(limit.get("upper", "inf")),
        )
    return out


def rpy_matrix(r: float, p: float, y: float) -> Mat:
    """URDF convention R = Rz(y) Ry(p) Rx(r), as rows."""
    cr, sr = math.cos(r), math.sin(r)
    cp, sp = math.cos(p), math.sin(p)
    cy, sy = math.cos(y), math.sin(y)
    return (
        (cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        (sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        (-sp, cp * sr, cp * cr),
    )


def _compose(a: tuple[Mat, Vec], b: tuple[Mat, Vec]) -> tuple[Mat, Vec]:
    ra, pa = a
    rb, pb = b
    rot = tuple(
        tuple(sum(ra[i][k] * rb[k][j] for k in range(3)) for j in range(3)) for i in range(3)
    )
    pos = tuple(pa[i] + sum(ra[i][k] * pb[k] for k in range(3)) for i in range(3))
    return rot, pos


_IDENTITY: tuple[Mat, Vec] = (((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), (0.0, 0.0, 0.0))


# --------------------------------------------------------------------------- code generation
# An expression is a linear combination {term: coefficient}; a term is "" (the constant 1), a
# variable name, or a product string "c3*r12" (always assigned to a fresh variable at once).


def _lc_add(*parts: tuple[float, dict[str, float]]) -> dict[str, float]:
    out: dict[str, float] = {}
    for k, lc in parts:
        if k == 0.0:
            continue
        for term, c in lc.items():
            out[term] = out.get(term, 0.0) + k * c
    return {t: c for t, c in out.items() if c != 0.0}


def _lc_times(factor: str, lc: dict[str, float]) -> dict[str, float]:
    """factor * lc, factor a variable name."""
    return {(f"{factor}*{t}" if t else factor): c for t, c in lc.items()}


def _lc_str(lc: dict[str, float]) -> str:
    if not lc:
        return "0.0"
    parts = []
    for term, c in sorted(lc.items(), key=lambda tc: (tc[0] == "", tc[0])):
        if term == "":
            body, sign = repr(abs(c)), "-" if c < 0 else "+"
        elif abs(c) == 1.0:
            body, sign = term, "-" if c < 0 else "+"
        else:
            body, sign = f"{abs(c)!r}*{term}", "-" if c < 0 else "+"
        parts.append((sign, body))
    text = ("-" if parts[0][0] == "-" else "") + parts[0][1]
    for sign, body in parts[1:]:
        text += f" {sign} {body}"
    return text


class _Gen:
    def __init__(self) -> None:
        self.lines: list[str] = []
        self.n = 0

    def settle(self, lc: dict[str, float], prefix: str) -> dict[str, float]:
        """Keep constants and +-1 * variable as they are; assign anything else to a variable."""
        if len(lc) <= 1 and all(t == "" or ("*" not in t and abs(c) == 1.0) for t, c in lc.items()):
            return lc
        if all(t == "" for t in lc):
            return lc
        self.n += 1
        name = f"{prefix}{self.n}"
        self.lines.append(f"    {name} = {_lc_str(lc)}")
        return {name: 1.0}


def _snap(x: float, tol: float) -> float:
    if abs(x) <= tol:
        return 0.0
    if abs(x - 1.0) <= tol:
        return 1.0
    if abs(x + 1.0) <= tol:
        return -1.0
    return x


def generate_fk_source(
    base: tuple[Mat, Vec],
    fixed: Sequence[tuple[Mat, Vec]],
    frozen: dict[int, float],
    snap_tol: float,
    name: str = "fk",
) -> str:
    """Python source of ``name(q)`` for a chain of z-axis revolute joints.

    ``base`` is world -> first frame; ``fixed[k]`` (k < n) is the origin of joint k in its parent
    frame and ``fixed[n]`` the last fixed transform (ee). Joints in ``frozen`` are constants; the
    others read ``q`` in increasing index order.
    """
    n = len(fixed) - 1
    g = _Gen()
    free = [k for k in range(n) if k not in frozen]
    snap = (lambda x: _snap(x, snap_tol)) if snap_tol > 0 else (lambda x: x)
    const = lambda x: {"": x} if x != 0.0 else {}  # noqa: E731
    rot = [[const(snap(base[0][i][j])) for j in range(3)] for i in range(3)]
    pos = [const(snap(base[1][i])) for i in range(3)]
    frames = [list(pos)]
    for k in range(n + 1):
        f_rot, f_pos = fixed[k]
        t = [snap(v) for v in f_pos]
        pos = [
            g.settle(_lc_add((1.0, pos[i]), *((t[m], rot[i][m]) for m in range(3))), "p")
            for i in range(3)
        ]
        frames.append(pos)
        fr = [[snap(f_rot[a][b]) for b in range(3)] for a in range(3)]
        rot = [
            [g.settle(_lc_add(*((fr[m][j], rot[i][m]) for m in range(3))), "r") for j in range(3)]
            for i in range(3)
        ]
        if k == n:
            break
        if k in frozen:
            c, s = math.cos(frozen[k]), math.sin(frozen[k])
            col0 = [_lc_add((c, rot[i][0]), (s, rot[i][1])) for i in range(3)]
            col1 = [_lc_add((-s, rot[i][0]), (c, rot[i][1])) for i in range(3)]
        else:
            ck, sk = f"c{k}", f"s{k}"
            col0 = [
                _lc_add((1.0, _lc_times(ck, rot[i][0])), (1.0, _lc_times(sk, rot[i][1])))
                for i in range(3)
            ]
            col1 = [
                _lc_add((-1.0, _lc_times(sk, rot[i][0])), (1.0, _lc_times(ck, rot[i][1])))
                for i in range(3)
            ]
        for i in range(3):
            rot[i][0] = g.settle(col0[i], "r")
            rot[i][1] = g.settle(col1[i], "r")
    head = [
        f"def {name}(q, cos=cos, sin=sin):",
        f"    {', '.join(f'q{k}' for k in free)}{',' if len(free) == 1 else ''} = q",
    ]
    for k in free:
        head.append(f"    c{k} = cos(q{k}); s{k} = sin(q{k})")
    pos_txt = ", ".join("(" + ", ".join(_lc_str(v) for v in fr) + ")" for fr in frames)
    rot_txt = ", ".join("(" + ", ".join(_lc_str(v) for v in row) + ")" for row in rot)
    return "\n".join(head + g.lines + [f"    return ({pos_txt}), ({rot_txt})", ""])


# --------------------------------------------------------------------------- the arm


class ArmKinematics:
    """FK of the ``right`` or ``left`` arm, world frame = MOVO ``base_link``."""

    def __init__(self, side: str, urdf: str | None = None, snap_tol: float = 0.0) -> None:
        if side not in SIDES:
            raise ValueError(f"side must be one of {SIDES}, not {side!r}")
        if urdf is None:
            from . import urdf_text

            urdf = urdf_text()
        self.side = side
        self.prefix = f"{side}_"
        joints = read_joints(urdf)
        chain: list[UrdfJoint] = []
        link = self.prefix + "ee_link"
        while link in joints:
            chain.append(joints[link])
            link = joints[link].parent
        chain.reverse()
        names = [j.name for j in chain]
        first = names.index(self.prefix + JOINT_NAMES[0])
        expected = [self.prefix + n for n in JOINT_NAMES]
        if names[first : first + 7] != expected or len(names) != first + 8:
            raise ValueError(f"unexpected chain to {self.prefix}ee_link: {names}")
        base = _IDENTITY
        for j in chain[:first]:
            if j.type != "fixed":
                raise ValueError(f"{j.name} before the arm is not fixed")
            base = _compose(base, (rpy_matrix(*j.rpy), j.xyz))
        arm = chain[first : first + 7]
        for j in arm:
            if j.type != "revolute" or j.axis != (0.0, 0.0, 1.0):
                raise ValueError(
                    f"{j.name}: expected a revolute joint about z, got {j.type} {j.axis}"
                )
        ee = chain[first + 7]
        self.joint_names = tuple(j.name for j in arm)
        self.frame_names = tuple(self.prefix + f for f in FRAME_NAMES)
        self.base = base
        self.fixed = tuple((rpy_matrix(*j.rpy), j.xyz) for j in arm + [ee])
        self.lower = tuple(j.lower for j in arm)
        self.upper = tuple(j.upper for j in arm)
        self.lower6 = tuple(self.lower[i] for i in ACTUATED)
        self.upper6 = tuple(self.upper[i] for i in ACTUATED)
        self.snap_tol = snap_tol
        self.source = generate_fk_source(base, self.fixed, {}, snap_tol, "fk")
        self.source6 = generate_fk_source(base, self.fixed, {FROZEN_JOINT: 0.0}, snap_tol, "fk6")
        env = {"cos": math.cos, "sin": math.sin}
        exec(compile(self.source, f"<{side} arm fk>", "exec"), env)
        exec(compile(self.source6, f"<{side} arm fk6>", "exec"), env)
        self.fk: Callable[[Sequence[float]], FkResult] = env["fk"]
        self.fk6: Callable[[Sequence[float]], FkResult] = env["fk6"]
        self._base_rot = np.array(base[0])
        self._base_pos = np.array(base[1])
        self._fixed_np = [(np.array(r), np.array(t)) for r, t in self.fixed]

    # The generated functions (documented here for help()):
    #   fk(q7)  -> (positions, R): positions = 9 (x, y, z) tuples, one per FRAME_NAMES entry;
    #              R = ee_link rotation as 3 row tuples.
    #   fk6(q6) -> the same with arm_half_joint = 0 and q6 in the spec's order.

    @staticmethod
    def q7(q6: Sequence[float]) -> tuple[float, ...]:
        """Full 7-joint vector from the 6 actuated joints (arm_half_joint = 0)."""
        a, b, c, d, e, f = q6
        return (a, b, 0.0, c, d, e, f)

    def ee_pose(self, q6: Sequence[float]) -> tuple[Vec, Mat]:
        """(ee position, ee rotation rows) for the 6 actuated joints."""
        frames, rot = self.fk6(q6)
        return frames[EE], rot

    def fk_batch(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Batched exact FK: ``q`` (B, 7) -> positions (B, 9, 3), ee rotation (B, 3, 3)."""
        q = np.asarray(q, dtype=float)
        if q.ndim != 2 or q.shape[1] != 7:
            raise ValueError(f"q must be (B, 7), got {q.shape}")
        b = q.shape[0]
        rot = np.broadcast_to(self._base_rot, (b, 3, 3))
        pos = np.broadcast_to(self._base_pos, (b, 3))
        out = np.empty((b, len(FRAME_NAMES), 3))
        out[:, 0] = pos
        cos, sin = np.cos(q), np.sin(q)
        for k, (f_rot, f_pos) in enumerate(self._fixed_np):
            pos = pos + rot @ f_pos
            out[:, k + 1] = pos
            rot = rot @ f_rot
            if k == 7:
                break
            c, s = cos[:, k, None], sin[:, k, None]
            x, y = rot[:, :, 0], rot[:, :, 1]
            rot = np.stack((c * x + s * y, c * y - s * x, rot[:, :, 2]), axis=2)
        return out, rot

    def fk6_batch(self, q6: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Batched FK for the 6 actuated joints: ``q6`` (B, 6), arm_half_joint = 0."""
        q6 = np.asarray(q6, dtype=float)
        if q6.ndim != 2 or q6.shape[1] != 6:
            raise ValueError(f"q6 must be (B, 6), got {q6.shape}")
        return self.fk_batch(np.insert(q6, FROZEN_JOINT, 0.0, axis=1))

    def clip6(self, q6: Sequence[float]) -> tuple[float, ...]:
        """Clip 6 actuated joint angles to their limits."""
        return tuple(min(max(v, lo), hi) for v, lo, hi in zip(q6, self.lower6, self.upper6))


@cache
def arm(side: str) -> ArmKinematics:
    """The shared :class:`ArmKinematics` of one side, built from the packaged URDF."""
    return ArmKinematics(side)


def approach(rot: Mat) -> Vec:
    """ee x axis (approach direction) from the ee rotation rows."""
    return (rot[0][0], rot[1][0], rot[2][0])


def closing(rot: Mat) -> Vec:
    """ee y axis (finger closing direction)."""
    return (rot[0][1], rot[1][1], rot[2][1])


__all__ = [
    "SIDES",
    "JOINT_NAMES",
    "ACTUATED",
    "ACTUATED_JOINT_NAMES",
    "FROZEN_JOINT",
    "FRAME_NAMES",
    "EE",
    "WRIST_3",
    "ArmKinematics",
    "arm",
    "approach",
    "closing",
    "read_joints",
    "generate_fk_source",
    "rpy_matrix",
]
