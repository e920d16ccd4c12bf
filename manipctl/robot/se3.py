"""Poses as pinocchio SE3s: from the file format's transforms and from `RigidPose`s, and back. The pose math
itself is `manipctl.geometry`'s; this is its pinocchio face for the robot, planning and run layers."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from manipctl.geometry import RigidPose, matrix_quat, quat_matrix, transform_rotation


def se3_from_transform(xyz: Sequence[float], quat_xyzw: Sequence[float] | None,
                       rpy: Sequence[float] | None) -> pin.SE3:
    """An SE3 from a translation [m] and an optional quaternion [x, y, z, w] or rpy [rad]."""
    return pin.SE3(transform_rotation(quat_xyzw, rpy), np.asarray(xyz, dtype=float))


def se3(pose: RigidPose) -> pin.SE3:
    """The SE3 of a pose (its quaternion normalized)."""
    return pin.SE3(quat_matrix(pose.quat_xyzw), np.asarray(pose.xyz, dtype=float))


def rigid(T: pin.SE3) -> RigidPose:
    """The pose of an SE3."""
    return RigidPose(xyz=np.array(T.translation, dtype=float), quat_xyzw=matrix_quat(T.rotation))


__all__ = ["rigid", "se3", "se3_from_transform"]
