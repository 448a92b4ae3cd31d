"""Rigid transforms as 4x4 numpy arrays: building them from URDF origins, joint motions,
quaternions. Pure numpy; nothing here imports pybullet, trimesh or fcl."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

#: A pose given by a caller: a 4x4 transform, or ``(position, rpy)``, or ``(position, (3, 3)
#: rotation matrix)``.
PoseLike = np.ndarray | tuple | list


def rpy_matrix(rpy: Sequence[float] | np.ndarray) -> np.ndarray:
    """Rotation of URDF roll, pitch, yaw (fixed axes x, y, z): ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_rpy(rot: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw of a rotation matrix (the inverse of :func:`rpy_matrix`)."""
    pitch = math.asin(max(-1.0, min(1.0, -float(rot[2, 0]))))
    if abs(rot[2, 0]) < 1.0 - 1e-12:
        roll = math.atan2(rot[2, 1], rot[2, 2])
        yaw = math.atan2(rot[1, 0], rot[0, 0])
    else:  # gimbal lock: put everything in yaw
        roll = 0.0
        yaw = math.atan2(-rot[0, 1], rot[1, 1])
    return roll, pitch, yaw


def transform(
    xyz: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
    rpy: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
    rot: np.ndarray | None = None,
) -> np.ndarray:
    """The 4x4 transform of a translation and a rotation (``rpy`` or a rotation matrix)."""
    t = np.eye(4)
    t[:3, :3] = rpy_matrix(rpy) if rot is None else np.asarray(rot, dtype=float)
    t[:3, 3] = np.asarray(xyz, dtype=float)
    return t


def as_transform(pose: PoseLike) -> np.ndarray:
    """A 4x4 transform from a 4x4 array, ``(position, rpy)`` or ``(position, rotation)``."""
    if isinstance(pose, np.ndarray) and pose.shape == (4, 4):
        return np.array(pose, dtype=float)
    try:
        position, orientation = pose
    except (TypeError, ValueError):
        raise ValueError(f"a pose is a 4x4 transform or (position, rpy), not {pose!r}") from None
    orientation = np.asarray(orientation, dtype=float)
    if orientation.shape == (3, 3):
        return transform(position, rot=orientation)
    if orientation.shape != (3,):
        raise ValueError(
            f"a pose's orientation is (roll, pitch, yaw) or a 3x3 matrix, not "
            f"{orientation.tolist()!r}"
        )
    return transform(position, orientation)


def axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` about the unit vector ``axis`` (Rodrigues)."""
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    k = 1.0 - c
    return np.array(
        [
            [c + x * x * k, x * y * k - z * s, x * z * k + y * s],
            [y * x * k + z * s, c + y * y * k, y * z * k - x * s],
            [z * x * k - y * s, z * y * k + x * s, c + z * z * k],
        ]
    )


def quaternion_matrix(q: Sequence[float]) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``(x, y, z, w)`` (pybullet's order)."""
    x, y, z, w = (float(v) for v in q)
    n = x * x + y * y + z * z + w * w
    s = 2.0 / n if n > 0 else 0.0
    return np.array(
        [
            [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
            [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
            [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)],
        ]
    )


def matrix_quaternion(rot: np.ndarray) -> tuple[float, float, float, float]:
    """Unit quaternion ``(x, y, z, w)`` of a rotation matrix."""
    m = np.asarray(rot, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x = 0.25 * s, (m[2, 1] - m[1, 2]) / s
        y, z = (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x = (m[2, 1] - m[1, 2]) / s, 0.25 * s
        y, z = (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s
        y, z = 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s
        y, z = (m[1, 2] + m[2, 1]) / s, 0.25 * s
    return (x, y, z, w)


def invert(t: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform."""
    out = np.eye(4)
    rt = t[:3, :3].T
    out[:3, :3] = rt
    out[:3, 3] = -rt @ t[:3, 3]
    return out
