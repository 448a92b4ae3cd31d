"""Collision/visual primitives of the simplified MOVO two-arm model (no Kinova numbers here).

These are the project's own simplifications, shared by the URDF generator
(:mod:`pyoppt_movo.robot.make_urdf`) and by code that builds collision primitives from the
forward kinematics (:mod:`pyoppt_movo.robot.kinematics`). The kinematic numbers (joint origins,
axes, limits, mount) are *not* here: they come from the Kinova xacro files.

Every arm link is a cylinder running from its own frame origin to the origin of its child joint,
so in world coordinates the cylinders are the segments between consecutive link-frame origins
returned by the FK (``base -> shoulder -> arm_half_1 -> arm_half_2 -> forearm -> wrist_spherical_1
-> wrist_spherical_2 -> wrist_3``). The hand is a palm cylinder plus two finger boxes, rigidly
fixed in the open pose, all expressed in the ``wrist_3_link`` frame, whose -z axis is the hand
(approach) axis; the ``ee_link`` (grasp point) is 0.16 m along it.
"""

from __future__ import annotations

# Cylinder radii (spec "Frames and scene": 0.045 m upper arm, 0.040 m forearm, wrist and palm).
# "Upper arm" here is everything from the arm base to the elbow.
LINK_RADIUS: dict[str, float] = {
    "base_link": 0.045,
    "shoulder_link": 0.045,
    "arm_half_1_link": 0.045,
    "arm_half_2_link": 0.045,
    "forearm_link": 0.040,
    "wrist_spherical_1_link": 0.040,
    "wrist_spherical_2_link": 0.040,
    "palm": 0.040,
}

# Palm: cylinder of radius LINK_RADIUS["palm"] along the hand axis from the wrist_3_link origin to
# PALM_LENGTH. 0.1148 m is where the KG-2 finger knuckles sit below wrist_3_link
# (kg2_gripper.urdf.xacro, gripper_finger{1,2}_joint origin z = -0.114816, with the gripper base
# mounted so that it coincides with wrist_3_link); rounded to 0.115.
PALM_LENGTH = 0.115

# A thin bar across the palm end that carries the two fingers (gripper_base_link, 2nd collision).
KNUCKLE_BAR_SIZE = (0.022, 0.136, 0.010)  # (x, y, z) in the wrist_3_link frame
KNUCKLE_BAR_CENTER_Z = -0.110

# Fingers (open): boxes of FINGER_SIZE (x, y, z in the wrist_3_link frame) centred at
# (0, +-FINGER_OFFSET_Y, FINGER_CENTER_Z). The KG-2 knuckles are at y = +-0.0318523; the boxes are
# spread to +-0.062 so that the grasp window of the spec (object axis within +-0.015 m sideways,
# radius 0.0375 m) fits between the inner faces (|y| = 0.056 m). finger1 is at +y of wrist_3_link
# (as in the KG-2 xacro), which is -y of ee_link.
FINGER_SIZE = (0.022, 0.012, 0.090)
FINGER_OFFSET_Y = 0.062
FINGER_CENTER_Z = -(PALM_LENGTH + FINGER_SIZE[2] / 2.0)  # fingers span z = -0.115 .. -0.205

# Trimmed torso (the moving part of the MOVO column, linear_actuator_link): a box given here by its
# centre in the *world* (base_link) frame, axis-aligned; the generator converts it into the
# linear_actuator_link frame. It spans x -0.19..0.09, y -0.18..0.18, z 0.50..1.10, so its front
# face stays 1.3 cm behind the arm mounting plates (x = 0.1032).
TORSO_BOX_SIZE = (0.28, 0.36, 0.60)
TORSO_BOX_CENTER_WORLD = (-0.05, 0.0, 0.80)

# Linear torso joint (MOVO ``linear_joint``) is frozen at this extension for the problem.
LINEAR_JOINT_POSITION = 0.20
