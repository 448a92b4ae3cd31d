# Copyright (c) 2017, Kinova Robotics inc. All rights reserved. (kinematic data read by this
# generator; BSD 3-clause, see LICENSE.kinova beside this file and the licenses in source/.)
"""Generate ``movo_2arm.urdf``, the simplified two-arm Kinova MOVO, from the Kinova xacro files.

Run as ``python -m pyoppt_movo.robot.make_urdf`` (with ``plugins/`` on the path) or as a script,
``python plugins/movo/pyoppt_movo/robot/make_urdf.py``. Options: ``--source DIR`` (default
``source/`` beside this file: the Kinova files it reads, their licenses and a PROVENANCE note),
``--output FILE`` (default ``movo_2arm.urdf`` beside this file) and ``--check`` (exit 1 if the
checked-in URDF differs from what would be generated).

Every kinematic number comes from the xacro files, which are read as XML and expanded by a small
xacro subset implemented here (:class:`XacroReader`): ``xacro:property`` (and the legacy bare
``property`` tag used by ``jaco_7dof.urdf.xacro``), ``xacro:include`` (resolved by file name in the
source directory; includes that are not there, such as sensors and transmissions, are skipped),
``xacro:macro`` with plain and ``*block`` parameters, ``xacro:insert_block``, ``xacro:if`` /
``xacro:unless``, ``$(optenv NAME default)`` and ``$(find pkg)``, and ``${...}`` expressions made
of numbers, property names, ``+ - * / **`` and parentheses (evaluated with a whitelisted ``ast``
walk, never ``eval``). Properties are evaluated eagerly in document order, which gives the same
values as xacro for these files. The configuration is that of a 7-DOF two-arm MOVO with KG-2
grippers (``MOVO_HAS_KINOVA_ARM``, ``MOVO_HAS_KINOVA_ARM_7DOF``,
``MOVO_HAS_{RIGHT,LEFT}_KG2_GRIPPER`` set to true, every other ``optenv`` at its default).

What is taken from the data (and written with 12 significant digits):

- ``base_link -> linear_actuator_link``: ``base_chassis_joint``, ``linear_actuator_fixed_joint``
  and the prismatic ``linear_joint`` of ``movo_base.urdf.xacro``, with ``linear_joint`` frozen at
  0.20 m (:data:`geometry.LINEAR_JOINT_POSITION`), composed into one fixed ``torso_fixed_joint``.
- ``{right,left}_kinova_joint``: the arm mounts of ``movo.urdf.xacro`` (the 7-DOF branch).
- all joints of the ``jaco_robot_7dof`` macro (``jaco_7dof.urdf.xacro``): origins, axes, limits,
  and the ``ee_fixed_joint`` (``ee_link`` 0.16 m along -z of ``wrist_3_link``); link inertials.
- ``gripper_base_joint`` (the KG-2 mount on ``ee_link`` from ``movo.urdf.xacro``, which puts
  ``gripper_base_link`` back on ``wrist_3_link``) and the KG-2 knuckle positions
  (``kg2_gripper.urdf.xacro``) for the two fixed fingers.

Simplified (the project's choices, :mod:`pyoppt_movo.robot.geometry`): meshes become cylinders
from each link origin to its child joint origin, the gripper is a palm cylinder, a knuckle bar and
two finger boxes frozen open, the torso is one box, and the mobile base, wheels, head and sensors
are left out.
"""

from __future__ import annotations

import argparse
import ast
import math
import operator
import os
import re
import sys
import xml.etree.ElementTree as ET
from collections import ChainMap
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if __package__ in (None, ""):  # run as a script: make ``pyoppt_movo`` importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    from pyoppt_movo.robot import geometry as geo
    from pyoppt_movo.robot.kinematics import FRAME_NAMES, JOINT_NAMES, Mat, rpy_matrix
else:
    from . import geometry as geo
    from .kinematics import FRAME_NAMES, JOINT_NAMES, Mat, rpy_matrix

ROBOT_DIR = Path(__file__).resolve().parent
# The Kinova files this generator reads, shipped in the checkout (source/PROVENANCE.md). They are
# not package data: the generator is a developer tool run from a checkout to regenerate the
# checked-in URDF, and the installed package needs only that URDF and its license at run time.
# An installed copy of this module points at a folder that is not there: pass --source.
DEFAULT_SOURCE = ROBOT_DIR / "source"
DEFAULT_OUTPUT = ROBOT_DIR / "movo_2arm.urdf"
URDF_NAME = "movo_2arm.urdf"

XACRO_NS = "{http://ros.org/wiki/xacro}"
TOP_FILE = "movo.urdf.xacro"
LICENSE_FILE = "LICENSE.kinova-movo"
PREFIXES = ("right_", "left_")

# ``$(optenv ...)`` values of the configuration (everything else takes the xacro default).
XACRO_ENV = {
    "MOVO_HAS_KINOVA_ARM": "true",
    "MOVO_HAS_KINOVA_ARM_7DOF": "true",
    "MOVO_HAS_RIGHT_KG2_GRIPPER": "true",
    "MOVO_HAS_LEFT_KG2_GRIPPER": "true",
}

# Names inside one arm (without the side prefix), in chain order: the kinematics' own.
ARM_JOINTS = JOINT_NAMES
ARM_LINKS = FRAME_NAMES[:-1]
FINGERS = ("gripper_finger1", "gripper_finger2")  # KG-2: finger1 at +y, finger2 at -y of the palm


class XacroError(ValueError):
    """The xacro text uses something outside the supported subset."""


# --------------------------------------------------------------------------- xacro subset

_BINOPS = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
}
_UNOPS = {ast.USub: operator.neg, ast.UAdd: operator.pos}
_EXPR_RE = re.compile(r"\$\{([^}]*)\}")
_SUBST_RE = re.compile(r"\$\(([^)]*)\)")


def _as_value(text: str) -> Any:
    """A property's text as xacro sees it in an expression: a number if it parses as one."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def eval_expr(expr: str, scope: ChainMap | dict) -> Any:
    """Evaluate one ``${...}`` body: numbers, property names, + - * / ** and parentheses."""

    def ev(node: ast.AST) -> Any:
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
            return node.value
        if isinstance(node, ast.Name):
            if node.id in scope:
                return _as_value(scope[node.id])
            if node.id == "pi":
                return math.pi
            raise XacroError(f"undefined property {node.id!r} in ${{{expr}}}")
        if isinstance(node, ast.UnaryOp) and type(node.op) in _UNOPS:
            return _UNOPS[type(node.op)](ev(node.operand))
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            return _BINOPS[type(node.op)](ev(node.left), ev(node.right))
        raise XacroError(f"unsupported expression ${{{expr}}}")

    try:
        tree = ast.parse(expr.strip(), mode="eval")
    except SyntaxError as exc:
        raise XacroError(f"cannot parse ${{{expr}}}") from exc
    return ev(tree)


def substitute(text: str, scope: ChainMap | dict, env: dict[str, str]) -> str:
    """Expand ``$(find ...)``, ``$(optenv ...)`` and ``${...}`` in an attribute value."""

    def subst_arg(match: re.Match) -> str:
        words = match.group(1).split()
        if words and words[0] == "find":
            return ""  # package root: includes are resolved by file name
        if words and words[0] == "optenv" and len(words) >= 2:
            return env.get(words[1], " ".join(words[2:]))
        raise XacroError(f"unsupported substitution $({match.group(1)})")

    text = _SUBST_RE.sub(subst_arg, text)
    return _EXPR_RE.sub(lambda m: str(eval_expr(m.group(1), scope)), text)


def _truthy(text: str) -> bool:
    value = text.strip().lower()
    if value in ("true", "1"):
        return True
    if value in ("false", "0"):
        return False
    raise XacroError(f"cannot read {text!r} as a boolean")


@dataclass
class Joint:
    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    axis: tuple[float, float, float] | None
    limit: dict[str, float] | None
    source: str  # xacro file the joint element came from


@dataclass
class Inertial:
    mass: float
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    inertia: dict[str, float]
    source: str


@dataclass
class XacroReader:
    """Expand the supported xacro subset and collect every joint and link inertial."""

    source_dir: Path
    env: dict[str, str]
    scope: dict[str, str] = field(default_factory=dict)
    macros: dict[str, tuple[ET.Element, str, str]] = field(default_factory=dict)
    joints: dict[str, Joint] = field(default_factory=dict)
    inertials: dict[str, Inertial] = field(default_factory=dict)
    skipped_includes: list[str] = field(default_factory=list)
    unknown_macros: set[str] = field(default_factory=set)
    block_files: dict[int, str] = field(default_factory=dict)  # id(block element) -> caller file

    def load(self, filename: str) -> None:
        root = ET.parse(self.source_dir / filename).getroot()
        self._walk(root, self.scope, filename, {})

    # -- helpers
    def _attr(self, elem: ET.Element, name: str, scope, default: str | None = None) -> str:
        value = elem.get(name)
        if value is None:
            if default is None:
                raise XacroError(f"<{elem.tag}> lacks attribute {name!r}")
            return default
        return substitute(value, scope, self.env)

    def _vec(self, elem: ET.Element | None, name: str, scope, default: str) -> tuple[float, ...]:
        text = default if elem is None else self._attr(elem, name, scope, default)
        values = tuple(float(v) for v in text.split())
        if len(values) != 3:
            raise XacroError(f"expected 3 numbers in {name}={text!r}")
        return values

    def _children(self, elem: ET.Element, blocks: dict[str, ET.Element]):
        """Children with ``xacro:insert_block`` replaced by the block element."""
        for child in elem:
            if child.tag == XACRO_NS + "insert_block":
                yield blocks[child.get("name")]
            else:
                yield child

    # -- the walk
    def _walk(self, elem: ET.Element, scope, file: str, blocks: dict[str, ET.Element]) -> None:
        for child in self._children(elem, blocks):
            tag = child.tag
            if not isinstance(tag, str):  # comments
                continue
            if tag in (XACRO_NS + "property", "property"):
                scope[child.get("name")] = substitute(child.get("value", ""), scope, self.env)
            elif tag == XACRO_NS + "include":
                name = os.path.basename(self._attr(child, "filename", scope))
                if (self.source_dir / name).is_file():
                    sub = ET.parse(self.source_dir / name).getroot()
                    self._walk(sub, self.scope, name, {})
                else:
                    self.skipped_includes.append(name)
            elif tag == XACRO_NS + "macro":
                self.macros[child.get("name")] = (child, child.get("params", ""), file)
            elif tag == XACRO_NS + "if":
                if _truthy(self._attr(child, "value", scope)):
                    self._walk(child, scope, file, blocks)
            elif tag == XACRO_NS + "unless":
                if not _truthy(self._attr(child, "value", scope)):
                    self._walk(child, scope, file, blocks)
            elif tag.startswith(XACRO_NS):
                self._call(child, tag[len(XACRO_NS) :], scope, file)
            elif tag == "joint":
                self._joint(child, scope, file, blocks)
            elif tag == "link":
                self._link(child, scope, file)
            # gazebo, transmission, material, ...: not needed

    def _call(self, elem: ET.Element, name: str, scope, caller_file: str) -> None:
        if name not in self.macros:
            self.unknown_macros.add(name)  # from a skipped include (sensors, transmissions)
            return
        body, params, file = self.macros[name]
        local: dict[str, str] = {}
        blocks: dict[str, ET.Element] = {}
        block_elems = [c for c in elem if isinstance(c.tag, str)]
        for param in params.split():
            if param.startswith("**"):
                raise XacroError(f"macro {name}: ** parameters are not supported")
            if param.startswith("*"):
                blocks[param[1:]] = block_elems.pop(0)
                continue
            pname, _, default = param.partition(":=")
            if elem.get(pname) is not None:
                local[pname] = substitute(elem.get(pname), scope, self.env)
            elif default:
                local[pname] = substitute(default, scope, self.env)
            else:
                raise XacroError(f"macro {name}: missing parameter {pname!r}")
        for block in blocks.values():
            self.block_files.setdefault(id(block), caller_file)
        self._walk(body, ChainMap(local, self.scope), file, blocks)

    def _joint(self, elem: ET.Element, scope, file: str, blocks) -> None:
        parts = {c.tag: c for c in self._children(elem, blocks) if isinstance(c.tag, str)}
        origin = parts.get("origin")
        axis = parts.get("axis")
        limit = parts.get("limit")
        name = self._attr(elem, "name", scope)
        self.joints[name] = Joint(
            name=name,
            type=self._attr(elem, "type", scope),
            parent=self._attr(parts["parent"], "link", scope),
            child=self._attr(parts["child"], "link", scope),
            xyz=self._vec(origin, "xyz", scope, "0 0 0"),
            rpy=self._vec(origin, "rpy", scope, "0 0 0"),
            axis=None if axis is None else self._vec(axis, "xyz", scope, "1 0 0"),
            limit=None
            if limit is None
            else {k: float(substitute(v, scope, self.env)) for k, v in limit.attrib.items()},
            source=file
            if id(origin) not in self.block_files
            else f"{file} with the origin from {self.block_files[id(origin)]}",
        )

    def _link(self, elem: ET.Element, scope, file: str) -> None:
        name = self._attr(elem, "name", scope)
        inertial = elem.find("inertial")
        if inertial is None:
            return
        origin = inertial.find("origin")
        inertia = inertial.find("inertia")
        self.inertials[name] = Inertial(
            mass=float(self._attr(inertial.find("mass"), "value", scope)),
            xyz=self._vec(origin, "xyz", scope, "0 0 0"),
            rpy=self._vec(origin, "rpy", scope, "0 0 0"),
            inertia={
                k: float(self._attr(inertia, k, scope))
                for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
            },
            source=file,
        )

    def chain(self, root: str, tip: str) -> list[Joint]:
        """The joints from link ``root`` down to link ``tip``."""
        by_child = {j.child: j for j in self.joints.values()}
        out: list[Joint] = []
        link = tip
        while link != root:
            if link not in by_child:
                raise XacroError(f"no joint leads to link {link!r} (looking for {root!r})")
            out.append(by_child[link])
            link = by_child[link].parent
        return out[::-1]


# --------------------------------------------------------------------------- small 3D helpers

# Mat and rpy_matrix are shared with the forward kinematics that reads this URDF back.


def matrix_rpy(m: Mat) -> tuple[float, float, float]:
    """Inverse of :func:`rpy_matrix` (pitch in [-pi/2, pi/2])."""
    sp = max(-1.0, min(1.0, -m[2][0]))
    p = math.asin(sp)
    if abs(sp) < 1.0 - 1e-12:
        return math.atan2(m[2][1], m[2][2]), p, math.atan2(m[1][0], m[0][0])
    return math.atan2(-m[1][2], m[1][1]), p, 0.0  # gimbal lock: put everything in roll


def matmul(a: Mat, b: Mat) -> Mat:
    return tuple(
        tuple(sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)) for i in range(3)
    )


def matvec(a: Mat, v) -> tuple[float, float, float]:
    return tuple(sum(a[i][k] * v[k] for k in range(3)) for i in range(3))


def transpose(a: Mat) -> Mat:
    return tuple(tuple(a[j][i] for j in range(3)) for i in range(3))


@dataclass(frozen=True)
class Pose:
    rot: Mat
    pos: tuple[float, float, float]

    @staticmethod
    def identity() -> Pose:
        return Pose(((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)), (0.0, 0.0, 0.0))

    @staticmethod
    def of_joint(j: Joint) -> Pose:
        return Pose(rpy_matrix(*j.rpy), j.xyz)

    def __matmul__(self, other: Pose) -> Pose:
        p = matvec(self.rot, other.pos)
        return Pose(matmul(self.rot, other.rot), tuple(a + b for a, b in zip(self.pos, p)))

    def inverse(self) -> Pose:
        rt = transpose(self.rot)
        return Pose(rt, tuple(-v for v in matvec(rt, self.pos)))


# --------------------------------------------------------------------------- the model


@dataclass
class KinovaData:
    torso: Pose  # base_link -> linear_actuator_link, linear_joint at LINEAR_JOINT_POSITION
    torso_chain: list[Joint]
    mounts: dict[str, Joint]  # prefix -> {prefix}kinova_joint
    arms: dict[str, list[Joint]]  # prefix -> 7 revolute joints + ee_fixed_joint
    grippers: dict[str, Joint]  # prefix -> {prefix}gripper_base_joint
    knuckles: dict[str, dict[str, Joint]]  # prefix -> finger -> knuckle joint
    inertials: dict[str, Inertial]
    license_text: str
    reader: XacroReader


def read_kinova(source_dir: Path) -> KinovaData:
    """Read the kinematic data of the two-arm 7-DOF MOVO with KG-2 grippers."""
    reader = XacroReader(Path(source_dir), dict(XACRO_ENV))
    reader.load(TOP_FILE)

    torso_chain = reader.chain("base_link", "linear_actuator_link")
    torso = Pose.identity()
    for j in torso_chain:
        torso = torso @ Pose.of_joint(j)
        if j.type == "prismatic":
            lo, hi = j.limit["lower"], j.limit["upper"]
            if not lo <= geo.LINEAR_JOINT_POSITION <= hi:
                raise XacroError(f"{j.name}: {geo.LINEAR_JOINT_POSITION} outside [{lo}, {hi}]")
            shift = tuple(geo.LINEAR_JOINT_POSITION * a for a in j.axis)
            torso = torso @ Pose(Pose.identity().rot, shift)
        elif j.type != "fixed":
            raise XacroError(f"unexpected {j.type} joint {j.name} in the torso chain")

    mounts, arms, grippers, knuckles = {}, {}, {}, {}
    for pre in PREFIXES:
        mounts[pre] = reader.joints[f"{pre}kinova_joint"]
        if mounts[pre].parent != "linear_actuator_link":
            raise XacroError(f"{pre}kinova_joint is mounted on {mounts[pre].parent}")
        chain = reader.chain(f"{pre}base_link", f"{pre}ee_link")
        names = [j.name for j in chain]
        expected = [pre + n for n in ARM_JOINTS] + [f"{pre}ee_fixed_joint"]
        if names != expected:
            raise XacroError(f"unexpected {pre} arm chain {names}")
        arms[pre] = chain
        grippers[pre] = reader.joints[f"{pre}gripper_base_joint"]
        if grippers[pre].parent != f"{pre}ee_link":
            raise XacroError(f"{pre}gripper is mounted on {grippers[pre].parent}")
        knuckles[pre] = {f: reader.joints[f"{pre}{f}_joint"] for f in FINGERS}
    license_text = (Path(source_dir) / LICENSE_FILE).read_text()
    return KinovaData(
        torso, torso_chain, mounts, arms, grippers, knuckles, reader.inertials, license_text, reader
    )


# --------------------------------------------------------------------------- URDF writer


def _f(v: float) -> str:
    s = f"{v:.12g}"
    return "0" if s in ("-0", "0") else s


def _v(vals) -> str:
    return " ".join(_f(v) for v in vals)


def _origin(xyz, rpy) -> str:
    return f'<origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>'


def _segment_origin(d) -> tuple[tuple[float, float, float], tuple[float, float, float], float]:
    """Origin (midpoint, rpy turning +z onto d) and length of a cylinder from 0 to d."""
    length = math.sqrt(sum(c * c for c in d))
    ux, uy, uz = (c / length for c in d)
    # R = Ry(p) Rx(r) maps z to (cos r sin p, -sin r, cos r cos p).
    roll = math.atan2(-uy, math.hypot(ux, uz))
    pitch = math.atan2(ux, uz)
    if abs(ux) < 1e-12 and abs(uy) < 1e-12:  # along +-z: no rotation (the cylinder is symmetric)
        roll = pitch = 0.0
    # a cylinder is symmetric about its midpoint: prefer |pitch| <= pi/2 (flip the axis)
    if pitch > math.pi / 2 + 1e-12:
        pitch -= math.pi
        roll = -roll
    elif pitch < -math.pi / 2 - 1e-12:
        pitch += math.pi
        roll = -roll
    return tuple(c / 2 for c in d), (roll, pitch, 0.0), length


def _shape(kind: str, geom: str, origin: str, material: str | None) -> list[str]:
    lines = [f"    <{kind}>", f"      {origin}", f"      <geometry>{geom}</geometry>"]
    if material:
        lines.append(f'      <material name="{material}"/>')
    lines.append(f"    </{kind}>")
    return lines


def _shapes(geom: str, origin: str, material: str) -> list[str]:
    return _shape("visual", geom, origin, material) + _shape("collision", geom, origin, None)


def _inertial(i: Inertial | None) -> list[str]:
    if i is None:
        return []
    inertia = " ".join(f'{k}="{_f(v)}"' for k, v in i.inertia.items())
    return [
        "    <inertial>",
        f"      {_origin(i.xyz, i.rpy)}",
        f'      <mass value="{_f(i.mass)}"/>',
        f"      <inertia {inertia}/>",
        "    </inertial>",
    ]


def _placeholder_inertial(mass: float) -> Inertial:
    inertia = {
        k: (1e-9 if mass and k in ("ixx", "iyy", "izz") else 0.0)
        for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    }
    return Inertial(mass, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), inertia, "placeholder")


def _box_inertial(mass: float, size, center) -> Inertial:
    x, y, z = size
    k = mass / 12.0
    inertia = {
        "ixx": k * (y * y + z * z),
        "ixy": 0.0,
        "ixz": 0.0,
        "iyy": k * (x * x + z * z),
        "iyz": 0.0,
        "izz": k * (x * x + y * y),
    }
    return Inertial(mass, tuple(center), (0.0, 0.0, 0.0), inertia, "geometry.py")


def _joint_xml(
    name, jtype, parent, child, xyz, rpy, axis=None, limit=None, comment=None
) -> list[str]:
    lines = []
    if comment:
        lines.append(f"  <!-- {comment} -->")
    lines += [
        f'  <joint name="{name}" type="{jtype}">',
        f'    <parent link="{parent}"/>',
        f'    <child link="{child}"/>',
        f"    {_origin(xyz, rpy)}",
    ]
    if axis is not None:
        lines.append(f'    <axis xyz="{_v(axis)}"/>')
    if limit is not None:
        attrs = " ".join(f'{k}="{_f(limit[k])}"' for k in ("lower", "upper", "effort", "velocity"))
        lines.append(f"    <limit {attrs}/>")
    lines.append("  </joint>")
    return lines


def _header(data: KinovaData) -> list[str]:
    mount = {pre: data.torso @ Pose.of_joint(data.mounts[pre]) for pre in PREFIXES}
    src = sorted(
        {
            w
            for pre in PREFIXES
            for j in data.arms[pre]
            + [data.mounts[pre], data.grippers[pre], *data.knuckles[pre].values()]
            + data.torso_chain
            for w in j.source.split()
            if w.endswith(".xacro")
        }
    )
    lic = data.license_text.rstrip("\n")
    if "--" in lic:
        raise XacroError("license text contains '--', which cannot go in an XML comment")
    right, left = mount["right_"].pos, mount["left_"].pos
    return [
        '<?xml version="1.0"?>',
        "<!--",
        "movo_2arm.urdf: a simplified two-arm Kinova MOVO (two 7-DOF Jaco2 arms, KG-2 style",
        "grippers) for the pyoppt MOVO wall-grasping problem.",
        "",
        "GENERATED by plugins/movo/pyoppt_movo/robot/make_urdf.py; do not edit, regenerate.",
        "",
        "Derived from the Kinova MOVO robot description (github.com/Kinovarobotics/kinova-movo,",
        "commit 9f515fa476f6c761829a4b5b19e769f869e1cfce, movo_common/movo_description/urdf/...):",
        f"  {', '.join(src)}.",
        "movo.urdf.xacro, movo_base.urdf.xacro:",
        "  Copyright (c) 2017, Kinova Robotics inc. All rights reserved.",
        "jaco_7dof.urdf.xacro:",
        "  Copyright (c) 2018, Kinova Robotics inc. All rights reserved.",
        "kg2_gripper.urdf.xacro (no notice of its own) is part of the same repository.",
        "Used under the BSD 3-clause license of kinova-movo (its LICENSE file), reproduced here:",
        "",
        lic,
        "",
        "What was derived: every joint origin, axis and limit of both arms (jaco_robot_7dof",
        "macro), the arm mounts {right,left}_kinova_joint, the KG-2 gripper mount and knuckle",
        "positions, and the link inertials, read from the xacro files by a small xacro",
        "evaluator (M_PI and other properties as defined there, e.g. M_PI = 3.14159265 in",
        "jaco_7dof.urdf.xacro; the linear joint and the mounts as in movo_base/movo.urdf.xacro).",
        "base_link -> linear_actuator_link composes base_chassis_joint,",
        "linear_actuator_fixed_joint and linear_joint frozen at "
        f"{_f(geo.LINEAR_JOINT_POSITION)} m into torso_fixed_joint, which puts the",
        f"arm bases at right ({_v(right)}) and left ({_v(left)}).",
        "Simplified: no meshes; each arm link is a cylinder from its frame origin to its child",
        "joint origin (radius 0.045 m up to the elbow, 0.040 m from the forearm on); the",
        "gripper is a palm cylinder, a knuckle bar and two finger boxes, fixed open (the KG-2",
        "finger joints are fixed joints here); the torso is one box; mobile base, wheels, head",
        "and sensors are omitted.",
        "ee_link is Kinova's: 0.16 m along -z of wrist_3_link (the hand axis); its x axis is the",
        "approach direction, its y axis the finger closing direction.",
        "-->",
    ]


def generate(source_dir: Path = DEFAULT_SOURCE) -> str:
    """The URDF text for the xacro data in ``source_dir``."""
    data = read_kinova(Path(source_dir))
    grey, black, white = "kinova_grey", "kinova_black", "movo_white"
    out = _header(data)
    out += [
        '<robot name="movo_2arm">',
        f'  <material name="{grey}"><color rgba="0.55 0.57 0.6 1"/></material>',
        f'  <material name="{black}"><color rgba="0.12 0.12 0.12 1"/></material>',
        f'  <material name="{white}"><color rgba="0.9 0.9 0.88 1"/></material>',
        "",
    ]
    out += ['  <link name="base_link">', "    <!-- static root: mass 0 (pybullet: fixed) -->"]
    out += _inertial(_placeholder_inertial(0.0))
    out += ["  </link>", ""]
    chain_names = ", ".join(j.name for j in data.torso_chain)
    out += _joint_xml(
        "torso_fixed_joint",
        "fixed",
        "base_link",
        "linear_actuator_link",
        data.torso.pos,
        matrix_rpy(data.torso.rot),
        comment=f"{chain_names} (linear_joint = "
        f"{_f(geo.LINEAR_JOINT_POSITION)} m), movo_base.urdf.xacro",
    )
    torso_center = matvec(
        transpose(data.torso.rot),
        tuple(c - p for c, p in zip(geo.TORSO_BOX_CENTER_WORLD, data.torso.pos)),
    )
    box = f'<box size="{_v(geo.TORSO_BOX_SIZE)}"/>'
    out += ['  <link name="linear_actuator_link">']
    out += _inertial(data.inertials.get("linear_actuator_link"))
    out += _shapes(box, _origin(torso_center, (0, 0, 0)), white)
    out += ["  </link>", ""]

    for pre in PREFIXES:
        m = data.mounts[pre]
        out += _joint_xml(
            m.name, "fixed", m.parent, m.child, m.xyz, m.rpy, comment=f"arm mount, {m.source}"
        )
        chain = data.arms[pre]
        for k, link in enumerate(ARM_LINKS):
            nxt = chain[k]  # joint leaving this link
            out += [f'  <link name="{pre}{link}">']
            out += _inertial(data.inertials.get(pre + link))
            if link != "wrist_3_link":
                mid, rpy, length = _segment_origin(nxt.xyz)
                cyl = f'<cylinder radius="{_f(geo.LINK_RADIUS[link])}" length="{_f(length)}"/>'
                out += _shapes(cyl, _origin(mid, rpy), grey)
            out += ["  </link>"]
            if nxt.type == "revolute":
                out += _joint_xml(
                    nxt.name, nxt.type, nxt.parent, nxt.child, nxt.xyz, nxt.rpy, nxt.axis, nxt.limit
                )
            else:  # ee_fixed_joint
                out += _joint_xml(
                    nxt.name,
                    "fixed",
                    nxt.parent,
                    nxt.child,
                    nxt.xyz,
                    nxt.rpy,
                    comment="grasp point, jaco_7dof.urdf.xacro",
                )
        out += [
            f'  <link name="{pre}ee_link">',
            "    <!-- frame only; negligible inertial, else pybullet assumes 1 kg -->",
        ]
        out += _inertial(_placeholder_inertial(1e-6))
        out += ["  </link>"]

        g = data.grippers[pre]
        out += _joint_xml(
            g.name,
            "fixed",
            g.parent,
            g.child,
            g.xyz,
            g.rpy,
            comment=f"KG-2 mount, {g.source}: gripper_base_link = wrist_3_link",
        )
        palm_mid, palm_rpy, palm_len = _segment_origin((0.0, 0.0, -geo.PALM_LENGTH))
        cyl = f'<cylinder radius="{_f(geo.LINK_RADIUS["palm"])}" length="{_f(palm_len)}"/>'
        bar = f'<box size="{_v(geo.KNUCKLE_BAR_SIZE)}"/>'
        bar_origin = _origin((0.0, 0.0, geo.KNUCKLE_BAR_CENTER_Z), (0, 0, 0))
        out += [f'  <link name="{g.child}">']
        out += _inertial(data.inertials.get(g.child))
        out += _shapes(cyl, _origin(palm_mid, palm_rpy), black)
        out += _shapes(bar, bar_origin, black)
        out += ["  </link>"]
        for finger, kj in data.knuckles[pre].items():
            side = 1.0 if kj.xyz[1] > 0 else -1.0
            center_in_base = (0.0, side * geo.FINGER_OFFSET_Y, geo.FINGER_CENTER_Z)
            center = tuple(c - k for c, k in zip(center_in_base, kj.xyz))
            link = f"{pre}{finger}_link"
            out += _joint_xml(
                kj.name,
                "fixed",
                kj.parent,
                link,
                kj.xyz,
                (0.0, 0.0, 0.0),
                comment=f"KG-2 knuckle position ({kj.source}), finger frozen open",
            )
            mass = sum(
                data.inertials[f"{pre}{finger}_{part}_link"].mass
                for part in ("knuckle", "finger_tip")
            )
            out += [f'  <link name="{link}">']
            out += _inertial(_box_inertial(mass, geo.FINGER_SIZE, center))
            finger_box = f'<box size="{_v(geo.FINGER_SIZE)}"/>'
            out += _shapes(finger_box, _origin(center, (0, 0, 0)), black)
            out += ["  </link>"]
        out += [""]
    out += ["</robot>", ""]
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--source", type=Path, default=DEFAULT_SOURCE, help="directory of the Kinova xacro files"
    )
    parser.add_argument("--output", type=Path, default=DEFAULT_OUTPUT)
    parser.add_argument("--check", action="store_true", help="only compare with --output")
    args = parser.parse_args(argv)
    text = generate(args.source)
    if args.check:
        same = args.output.is_file() and args.output.read_text() == text
        print(f"{args.output}: {'up to date' if same else 'DIFFERS from the generated text'}")
        return 0 if same else 1
    args.output.write_text(text)
    print(f"wrote {args.output} ({len(text.splitlines())} lines)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
