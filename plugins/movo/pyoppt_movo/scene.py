"""The MOVO wall scene: state layout, actions, and the geometry shared by the components.

State (spec "State"): object pose (x, y, z, roll, pitch, yaw), right-arm joints (6, the spec's
order), left-arm joints (6), wall flag (0 HOME, 1 WALL), gripper flag (0 open, 1 closed), grasp
flag (0/1). The spec calls this 20-dimensional but lists 21 numbers; all 21 are kept, since the
grasp flag is what the terminal and the reward read. Actions (68): 64 right-arm sign patterns
(bit j of the index set: joint j moves +delta, else -delta), then OPEN, CLOSE, WALL-DOWN,
WALL-UP.

Geometry numbers are defaults; the components that use them take them as options
(:class:`SceneOptions`), so an ablation can change them in TOML.
"""

from __future__ import annotations

from pydantic import Field

from pyoppt.contracts.components import Options
from pyoppt.contracts.spaces import ActionSpace, Dimension, Space

from .robot import geometry
from .robot.kinematics import EE, arm

# State indices.
OX, OY, OZ, OROLL, OPITCH, OYAW = range(6)
QR = slice(6, 12)
QL = slice(12, 18)
WALL, GRIPPER, GRASP = 18, 19, 20
STATE_SIZE = 21

N_ARM_ACTIONS = 64
OPEN, CLOSE, WALL_DOWN, WALL_UP = 64, 65, 66, 67

HOME = (1.5, 0.2, 2.0, -2.0, 1.2354, 1.1)
WALL_CONFIG = (-1.923, -0.390, -0.339, 2.972, -0.056, -2.620)
RIGHT_START = (-0.130, -1.555, -1.093, 0.113, 1.511, -1.513)

JOINT_SHORT = ("pan", "lift", "elbow", "wrist1", "wrist2", "wrist3")


def action_names(wall_actions: bool = True) -> tuple[str, ...]:
    arm_names = tuple(
        "arm_" + "".join("+" if (i >> j) & 1 else "-" for j in range(6))
        for i in range(N_ARM_ACTIONS)
    )
    extra = ("open", "close") + (("wall_down", "wall_up") if wall_actions else ())
    return arm_names + extra


def action_space(wall_actions: bool = True) -> ActionSpace:
    return ActionSpace(action_names(wall_actions))


def arm_deltas(delta: float) -> tuple[tuple[float, ...], ...]:
    """The 64 joint increments, indexed like the actions."""
    return tuple(
        tuple(delta if (i >> j) & 1 else -delta for j in range(6)) for i in range(N_ARM_ACTIONS)
    )


def state_space() -> Space:
    right, left = arm("right"), arm("left")
    dims = [
        Dimension("object_x"),
        Dimension("object_y"),
        Dimension("object_z"),
        Dimension("object_roll"),
        Dimension("object_pitch"),
        Dimension("object_yaw"),
    ]
    dims += [
        Dimension(f"right_{n}", lo, hi)
        for n, lo, hi in zip(JOINT_SHORT, right.lower6, right.upper6)
    ]
    dims += [
        Dimension(f"left_{n}", lo, hi) for n, lo, hi in zip(JOINT_SHORT, left.lower6, left.upper6)
    ]
    dims += [Dimension("wall", 0, 1), Dimension("gripper", 0, 1), Dimension("grasp", 0, 1)]
    return Space(tuple(dims))


class SceneOptions(Options):
    """Geometry of the table, the object, the working area and the wall (spec "Frames and
    scene"); metres."""

    table_top: float = Field(0.74, description="height of the table top")
    table_x: tuple[float, float] = Field((0.55, 1.35), description="table extent along x")
    table_y: tuple[float, float] = Field((-0.60, 0.20), description="table extent along y")
    object_radius: float = Field(0.0375, gt=0, description="radius of the upright cylinder")
    object_height: float = Field(0.23, gt=0, description="height of the object")
    area_x: tuple[float, float] = Field((0.70, 1.10), description="working area along x")
    area_y: tuple[float, float] = Field(
        (-0.30, 0.10), description="working area along y; the +y side is the edge"
    )
    wall_y_limit: float = Field(
        0.1025,
        description="largest object y with the wall down (0.18 - wall radius - object radius)",
    )


class WindowOptions(SceneOptions):
    """The grasp window (spec "Transition"), shared by the transition that tests it and the
    heuristic that steers towards it; set them once in ``[model]``."""

    window_behind: float = Field(
        0.0075,
        ge=0,
        description="grasp window: object axis at most this far short of the grasp point",
    )
    window_ahead: float = Field(0.03, ge=0, description="... and at most this far beyond it")
    window_side: float = Field(0.015, ge=0, description="... and within this sideways")
    window_height: tuple[float, float] = Field(
        (0.05, 0.18), description="grasp point height above the table for a grasp"
    )
    window_tilt_deg: float = Field(
        15.0, ge=0, description="approach and closing directions within this of horizontal"
    )


# Arm capsules -------------------------------------------------------------------------------
# Link k of the FK frames runs from frame k to frame k + 1; link 0 (arm base to shoulder) never
# moves, so it is left out of the right arm's checks.
_RADII = (
    geometry.LINK_RADIUS["shoulder_link"],
    geometry.LINK_RADIUS["arm_half_1_link"],
    geometry.LINK_RADIUS["arm_half_2_link"],
    geometry.LINK_RADIUS["forearm_link"],
    geometry.LINK_RADIUS["wrist_spherical_1_link"],
    geometry.LINK_RADIUS["wrist_spherical_2_link"],
)
PALM_RADIUS = geometry.LINK_RADIUS["palm"]
FINGER_RADIUS = 0.5 * min(geometry.FINGER_SIZE[0], geometry.FINGER_SIZE[1]) + 0.003
# Finger segments in the ee frame: along the approach axis (ee x) around the grasp point, at
# +-FINGER_OFFSET_Y along the closing axis (ee y). wrist_3 -> ee is 0.16 m.
_EE_FROM_WRIST = 0.16
FINGER_X = (
    geometry.PALM_LENGTH - _EE_FROM_WRIST,
    geometry.PALM_LENGTH + geometry.FINGER_SIZE[2] - _EE_FROM_WRIST,
)


def arm_capsules(frames, rot, include_fixed: bool = False) -> list[tuple[tuple, tuple, float]]:
    """(p0, p1, radius) of each link, the palm and both fingers, from an FK result."""
    caps = []
    start = 0 if include_fixed else 1
    for k in range(start, 7):
        r = geometry.LINK_RADIUS["base_link"] if k == 0 else _RADII[k - 1]
        caps.append((frames[k], frames[k + 1], r))
    ax = (rot[0][0], rot[1][0], rot[2][0])
    cl = (rot[0][1], rot[1][1], rot[2][1])
    w = frames[7]
    # The capsule's rounded cap must end at the palm face, not a radius beyond it, or an object
    # in the grasp window would count as touching the palm.
    reach = geometry.PALM_LENGTH - PALM_RADIUS
    palm_end = (w[0] + reach * ax[0], w[1] + reach * ax[1], w[2] + reach * ax[2])
    caps.append((w, palm_end, PALM_RADIUS))
    e = frames[EE]
    for side in (-1.0, 1.0):
        o = side * geometry.FINGER_OFFSET_Y
        base = (e[0] + o * cl[0], e[1] + o * cl[1], e[2] + o * cl[2])
        caps.append(
            (
                tuple(base[i] + FINGER_X[0] * ax[i] for i in range(3)),
                tuple(base[i] + FINGER_X[1] * ax[i] for i in range(3)),
                FINGER_RADIUS,
            )
        )
    return caps


def arm_capsules_batch(frames, rot) -> list[tuple]:
    """Batched :func:`arm_capsules`: ``frames (B, 9, 3)``, ``rot (B, 3, 3)`` from ``fk6_batch``;
    a list of ``(p0 (B, 3), p1 (B, 3), radius)`` in the same order."""
    caps = [(frames[:, k], frames[:, k + 1], _RADII[k - 1]) for k in range(1, 7)]
    ax, cl = rot[:, :, 0], rot[:, :, 1]
    w = frames[:, 7]
    caps.append((w, w + (geometry.PALM_LENGTH - PALM_RADIUS) * ax, PALM_RADIUS))
    e = frames[:, EE]
    for side in (-1.0, 1.0):
        base = e + side * geometry.FINGER_OFFSET_Y * cl
        caps.append((base + FINGER_X[0] * ax, base + FINGER_X[1] * ax, FINGER_RADIUS))
    return caps


def left_arm_capsules(config) -> list[tuple[tuple, tuple, float]]:
    frames, rot = arm("left").fk6(config)
    return arm_capsules(frames, rot, include_fixed=True)
