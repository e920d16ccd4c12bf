"""The pose math at the bottom: the same rotations as pinocchio (to the last bit for quaternions, so poses
converted here and by pinocchio agree exactly), the file format's rpy convention, round trips."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from manipctl.geometry import (
    RigidPose,
    homogeneous,
    matrix_quat,
    quat_matrix,
    rot_z,
    rpy_matrix,
    transform_matrix,
)
from manipctl.robot.se3 import rigid, se3, se3_from_transform


def test_quaternions_convert_with_pinocchios_bits() -> None:
    rng = np.random.default_rng(4)
    for q in rng.normal(size=(2000, 4)):
        x, y, z, w = q
        R = np.asarray(pin.Quaternion(w, x, y, z).normalized().toRotationMatrix())
        assert np.array_equal(quat_matrix(q), R)
        p = pin.Quaternion(R)
        assert np.array_equal(matrix_quat(R), np.array([p.x, p.y, p.z, p.w]))
    # the branches without a positive trace: rotations by pi about each axis
    for axis in np.eye(3):
        R = np.asarray(pin.exp3(math.pi * axis))
        p = pin.Quaternion(R)
        assert np.array_equal(matrix_quat(R), np.array([p.x, p.y, p.z, p.w]))


def test_rpy_is_rz_ry_rx() -> None:
    rng = np.random.default_rng(5)
    for r, p, y in rng.uniform(-math.pi, math.pi, size=(200, 3)):
        expected = rot_z(y) @ np.asarray(pin.exp3(np.array([0.0, p, 0.0]))) @ np.asarray(pin.exp3(np.array([r, 0, 0])))
        np.testing.assert_allclose(rpy_matrix(r, p, y), expected, atol=1e-14)
        np.testing.assert_allclose(rpy_matrix(r, p, y), pin.rpy.rpyToMatrix(r, p, y), atol=1e-14)
    assert np.array_equal(rpy_matrix(0.0, 0.0, 0.0), np.eye(3))


def test_poses_round_trip() -> None:
    rng = np.random.default_rng(6)
    for _ in range(200):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        pose = RigidPose(rng.normal(size=3), q)
        T = pose.matrix()
        back = RigidPose.from_matrix(T)
        assert np.allclose(back.xyz, pose.xyz)
        assert np.allclose(back.quat_xyzw, q) or np.allclose(back.quat_xyzw, -q)
        np.testing.assert_allclose(se3(pose).homogeneous, T, atol=1e-15)
        assert np.array_equal(rigid(se3(pose)).quat_xyzw, back.quat_xyzw)
    M = transform_matrix([0.1, 0.2, 0.3], rpy=[0.0, 0.0, math.pi / 2])
    np.testing.assert_allclose(M @ [1.0, 0.0, 0.0, 1.0], [0.1, 1.2, 0.3, 1.0], atol=1e-15)
    assert np.array_equal(transform_matrix([1.0, 2.0, 3.0]), homogeneous(np.eye(3), [1.0, 2.0, 3.0]))
    S = se3_from_transform((0.1, 0.2, 0.3), (0.0, 0.0, 0.0, 2.0), None)
    assert np.array_equal(S.rotation, np.eye(3)) and np.array_equal(S.translation, [0.1, 0.2, 0.3])
