"""Pose math in one place, numpy only, at the bottom of the package (spec, robot, planning, sim and the run
all use it): rotations from roll-pitch-yaw and quaternions, quaternions from rotations, homogeneous
transforms.

Conventions: quaternions are [x, y, z, w] (the file format's order) unless a name says wxyz; rpy is
[roll, pitch, yaw] [rad] with R = Rz(yaw) Ry(pitch) Rx(roll) (URDF's convention); a transform is a 4x4
matrix `T_a_b` that maps coordinates in frame b to frame a.

The quaternion conversions do the arithmetic of Eigen's (and so pinocchio's `pin.Quaternion`) in the same
order, so a pose converted here has the same bits as one converted by pinocchio.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

Array = np.ndarray


def rpy_matrix(roll: float, pitch: float, yaw: float) -> Array:
    """R = Rz(yaw) Ry(pitch) Rx(roll) [rad], in closed form."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def rot_z(yaw: float) -> Array:
    """The rotation by `yaw` [rad] about z."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def quat_matrix(quat_xyzw: Sequence[float] | Array | None) -> Array:
    """The rotation of a quaternion [x, y, z, w], normalized here (identity for None)."""
    if quat_xyzw is None:
        return np.eye(3)
    x, y, z, w = (float(v) for v in quat_xyzw)
    # Eigen's squared norm sums the pairs (x, y) and (z, w) lane by lane
    n = math.sqrt((x * x + z * z) + (y * y + w * w))
    x, y, z, w = x / n, y / n, z / n, w / n
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    return np.array(
        [
            [1.0 - (tyy + tzz), txy - twz, txz + twy],
            [txy + twz, 1.0 - (txx + tzz), tyz - twx],
            [txz - twy, tyz + twx, 1.0 - (txx + tyy)],
        ]
    )


def matrix_quat(rotation: Array) -> Array:
    """The unit quaternion [x, y, z, w] of a rotation matrix (Shepperd's method, as Eigen)."""
    m = np.asarray(rotation, dtype=float)
    q = [0.0, 0.0, 0.0, 0.0]  # x, y, z, w
    t = float(m[0, 0] + (m[1, 1] + m[2, 2]))  # Eigen's order of the trace's sum
    if t > 0.0:
        t = math.sqrt(t + 1.0)
        q[3] = 0.5 * t
        t = 0.5 / t
        q[0] = float(m[2, 1] - m[1, 2]) * t
        q[1] = float(m[0, 2] - m[2, 0]) * t
        q[2] = float(m[1, 0] - m[0, 1]) * t
    else:
        i = 0
        if m[1, 1] > m[0, 0]:
            i = 1
        if m[2, 2] > m[i, i]:
            i = 2
        j = (i + 1) % 3
        k = (j + 1) % 3
        t = math.sqrt(float(m[i, i] - m[j, j] - m[k, k]) + 1.0)
        q[i] = 0.5 * t
        t = 0.5 / t
        q[3] = float(m[k, j] - m[j, k]) * t
        q[j] = float(m[j, i] + m[i, j]) * t
        q[k] = float(m[k, i] + m[i, k]) * t
    return np.array(q)


def homogeneous(rotation: Array, translation: Sequence[float] | Array) -> Array:
    """A 4x4 homogeneous transform."""
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = np.asarray(translation, dtype=float)
    return out


def transform_rotation(quat_xyzw: Sequence[float] | None, rpy: Sequence[float] | None) -> Array:
    """The rotation of a file-format transform: its quaternion, else its rpy, else the identity."""
    if quat_xyzw is not None:
        return quat_matrix(quat_xyzw)
    if rpy is not None:
        return rpy_matrix(float(rpy[0]), float(rpy[1]), float(rpy[2]))
    return np.eye(3)


def transform_matrix(xyz: Sequence[float], quat_xyzw: Sequence[float] | None = None,
                     rpy: Sequence[float] | None = None) -> Array:
    """The 4x4 matrix of a translation [m] with an optional quaternion or rpy (the file format's transform)."""
    return homogeneous(transform_rotation(quat_xyzw, rpy), xyz)


@dataclass(frozen=True)
class RigidPose:
    """A pose: position [m] and unit quaternion [x, y, z, w] (the file format's order)."""

    xyz: Array
    quat_xyzw: Array

    @staticmethod
    def from_matrix(T: Array) -> RigidPose:
        return RigidPose(np.array(T[:3, 3], dtype=float), matrix_quat(T[:3, :3]))

    @staticmethod
    def from_mujoco(xpos: Array, xquat_wxyz: Array) -> RigidPose:
        """From MuJoCo arrays (copied; MuJoCo arrays are views into live data)."""
        q = np.array(xquat_wxyz, dtype=float)
        return RigidPose(np.array(xpos, dtype=float), np.array([q[1], q[2], q[3], q[0]]))

    @property
    def rotation(self) -> Array:
        return quat_matrix(self.quat_xyzw)

    def matrix(self) -> Array:
        return homogeneous(self.rotation, self.xyz)

    def to_json(self) -> dict[str, list[float]]:
        return {"xyz": [float(v) for v in self.xyz], "quat_xyzw": [float(v) for v in self.quat_xyzw]}


__all__ = [
    "RigidPose",
    "homogeneous",
    "matrix_quat",
    "quat_matrix",
    "rot_z",
    "rpy_matrix",
    "transform_matrix",
    "transform_rotation",
]
