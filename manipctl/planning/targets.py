"""TCP targets from the file format's terms: rotations, `top_down`, and top-down grasps of an object.

Shared by the run (`manipctl.runtime`) and the kinematic dry run (`manipctl.deep`), so that both aim at the
same poses. Pure functions of their inputs; no simulation.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin

from manipctl import geometry
from manipctl.geometry import quat_matrix, rot_z
from manipctl.robot.se3 import se3_from_transform
from manipctl.spec.frames import AnchorKind, FrameChain, frame_chain
from manipctl.spec.poses import Pose, Transform
from manipctl.spec.robot import RobotConfig
from manipctl.spec.scene import BoxObject, CylinderObject, FrameSpec, RobotPlacement, SceneObject, SphereObject


class GraspShape(Protocol):
    """How a grasp pose is derived from an object's pose: plain values (a step's `GraspGeometry` has them)."""

    @property
    def yaw(self) -> float | None:
        """Grasp rotation about world z [rad]; None: the object's symmetric yaws, nearest the current TCP first."""

    @property
    def height(self) -> float:
        """TCP height above the object's center at the grasp [m]."""

    @property
    def grasp_offset(self) -> Sequence[float]:
        """Correction from the TCP to the jaw center, in the TCP frame [m] (zeros: derived from the object)."""


@dataclass(frozen=True)
class GraspParams:
    """Plain `GraspShape` values: the object's symmetric yaws, at its center, no offset."""

    yaw: float | None = None
    height: float = 0.0
    grasp_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


def rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) from [roll, pitch, yaw] [rad] (`manipctl.geometry.rpy_matrix`)."""
    return geometry.rpy_matrix(float(rpy[0]), float(rpy[1]), float(rpy[2]))


def yaw_of(R: np.ndarray) -> float:
    """Rotation about z [rad] of a rotation matrix's x axis."""
    return math.atan2(float(R[1, 0]), float(R[0, 0]))


def wrap_angle(a: float) -> float:
    """`a` [rad] in [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def extent_along(obj: SceneObject, R_world_object: np.ndarray, axis_world: np.ndarray) -> float:
    """Width [m] of `obj` along the unit vector `axis_world` (0 for meshes, whose width is unknown here)."""
    local = np.asarray(R_world_object, dtype=float).T @ np.asarray(axis_world, dtype=float)
    if isinstance(obj, BoxObject):
        return float(np.sum(np.abs(local) * np.asarray(obj.size)))
    if isinstance(obj, CylinderObject):
        radial = math.hypot(float(local[0]), float(local[1]))
        return float(2 * obj.radius * radial + obj.length * abs(float(local[2])))
    if isinstance(obj, SphereObject):
        return 2 * obj.radius
    return 0.0


def top_down_rotation(robot: RobotConfig, R_world_base: np.ndarray, yaw: float = 0.0) -> np.ndarray:
    """The TCP orientation `orientation: top_down` names, in the world, rotated by `yaw` [rad] about world z."""
    td = robot.tcp.top_down
    if td is not None:
        R_base = rpy_matrix(td.rpy) if td.rpy is not None else quat_matrix(td.quat_xyzw)
    else:
        R_base = np.diag([1.0, -1.0, -1.0])
    return np.asarray(rot_z(yaw) @ R_world_base @ R_base, dtype=float)


def pose_target(pose: Pose, T_world_frame: pin.SE3, top_down: Callable[[float], np.ndarray],
                default: np.ndarray | None = None) -> pin.SE3:
    """`T_world_tcp` of a file-format pose given in a frame at `T_world_frame`: its rpy, quaternion or named
    orientation (`top_down(yaw)` gives the world rotation of `top_down`); without one `default`, else
    top-down. Named orientations are world rotations, the others are in the pose's frame."""
    xyz = np.asarray(pose.xyz, dtype=float)
    if pose.rpy is not None:
        R = rpy_matrix(pose.rpy)
    elif pose.quat_xyzw is not None:
        R = quat_matrix(pose.quat_xyzw)
    elif pose.orientation == "identity":
        R = np.eye(3)
    elif pose.orientation == "top_down":
        return pin.SE3(top_down(pose.yaw or 0.0), T_world_frame.act(xyz))
    else:
        return pin.SE3(default if default is not None else top_down(0.0), T_world_frame.act(xyz))
    return T_world_frame * pin.SE3(R, xyz)


def offset_pose(
    T_world_tcp: pin.SE3, translation: Sequence[float], rotation_rpy: Sequence[float], R_world_axes: np.ndarray | None
) -> pin.SE3:
    """The TCP pose moved by `translation` [m] and rotated by `rotation_rpy` [rad] about its own position, both
    in the TCP's axes (`R_world_axes` None) or in the axes of a frame at `R_world_axes` (identity: the world's)."""
    offset = pin.SE3(rpy_matrix(rotation_rpy), np.asarray(translation, dtype=float))
    if R_world_axes is None:
        return T_world_tcp * offset
    R = R_world_axes @ offset.rotation @ R_world_axes.T
    return pin.SE3(R @ T_world_tcp.rotation, T_world_tcp.translation + R_world_axes @ offset.translation)


def chain_se3(chain: FrameChain, top_down: Callable[[float], np.ndarray]) -> pin.SE3:
    """`T_anchor_frame` of a frame chain (an object's pose in it as `pose_target` reads it, identity default)."""

    def matrix_of(link: Transform | Pose) -> np.ndarray:
        if isinstance(link, Pose):
            return np.asarray(pose_target(link, pin.SE3.Identity(), top_down, np.eye(3)).homogeneous)
        return np.asarray(se3_from_transform(link.xyz, link.quat_xyzw, link.rpy).homogeneous)

    return pin.SE3(chain.matrix(matrix_of))


def base_pose(placement: RobotPlacement, frames: Mapping[str, FrameSpec]) -> pin.SE3:
    """`T_world_base` of a robot placement: its xyz / rpy in its frame, a chain of frames on the world (plain
    `validate` refuses anything else: robot links and objects depend on where the base is)."""
    chain = frame_chain(placement.frame, frames, {}, ())
    T_world_frame = chain_se3(chain, lambda yaw: np.eye(3))
    return T_world_frame * pin.SE3(rpy_matrix(placement.rpy), np.asarray(placement.xyz, dtype=float))


def frame_world(
    name: str,
    frames: Mapping[str, FrameSpec],
    objects: Mapping[str, SceneObject],
    links: Collection[str],
    anchor_pose: Callable[[str, AnchorKind], pin.SE3 | None],
    top_down: Callable[[float], np.ndarray],
    *,
    anchors: Collection[str] = (),
) -> pin.SE3 | None:
    """`T_world_frame` of a named frame: its chain (`manipctl.spec.frames`) times the pose of its anchor now.

    `anchor_pose(name, kind)` gives `T_world_anchor` of `world`, a robot link or an object of `anchors` (the free
    objects, evaluated where they are now), or None when it is not known (the dry run's moving links). Raises
    FrameError for unknown frames and cycles (plain `validate` reports those at their line).
    """
    chain = frame_chain(name, frames, objects, links, anchors=anchors)
    T_world_anchor = anchor_pose(chain.anchor, chain.kind)
    return None if T_world_anchor is None else T_world_anchor * chain_se3(chain, top_down)


def start_poses(
    objects: Mapping[str, SceneObject],
    frames: Mapping[str, FrameSpec],
    links: Collection[str],
    link_pose: Callable[[str], pin.SE3],
    top_down: Callable[[float], np.ndarray],
) -> dict[str, pin.SE3]:
    """`T_world_object` of every object where it starts: its frame resolved through the other objects' start
    poses and `link_pose(link)` (`T_world_link` at the start configuration; `tcp` for the TCP)."""

    def anchor(name: str, kind: AnchorKind) -> pin.SE3:
        return pin.SE3.Identity() if kind == "world" else link_pose(name)

    out: dict[str, pin.SE3] = {}
    for name, obj in objects.items():
        T_frame = frame_world(obj.pose.frame, frames, objects, links, anchor, top_down)
        assert T_frame is not None
        out[name] = object_world_pose(obj, T_frame, top_down)
    return out


def object_world_pose(
    obj: SceneObject, T_world_frame: pin.SE3, top_down: Callable[[float], np.ndarray]
) -> pin.SE3:
    """`T_world_object` of an object whose pose is given in a frame at `T_world_frame` (without an orientation:
    the frame's axes, so that a box on a turned tray is turned with it)."""
    return pose_target(obj.pose, T_world_frame, top_down, T_world_frame.rotation)


def in_world_frame(obj: SceneObject, T_world_object: pin.SE3) -> SceneObject:
    """A copy of `obj` with its pose given in the world frame as `T_world_object`."""
    q = pin.Quaternion(T_world_object.rotation).normalized()
    xyz = T_world_object.translation
    pose = Pose(xyz=(float(xyz[0]), float(xyz[1]), float(xyz[2])), quat_xyzw=(q.x, q.y, q.z, q.w))
    return obj.model_copy(update={"pose": pose})


def in_box(point_world: np.ndarray, T_world_box: pin.SE3, size: Sequence[float]) -> bool:
    """Whether a point lies in a box of full extents `size` [m] centered at `T_world_box`, along its axes."""
    local = T_world_box.actInv(np.asarray(point_world, dtype=float))
    return bool(np.all(np.abs(local) <= 0.5 * np.asarray(size, dtype=float) + 1e-12))


def top_down_grasps(
    robot: RobotConfig,
    R_world_base: np.ndarray,
    obj: SceneObject,
    T_world_object: pin.SE3,
    geometry: GraspShape,
    R_world_tcp_now: np.ndarray,
) -> list[pin.SE3]:
    """`T_world_tcp` of top-down grasps of `obj`: the yaws of its symmetry, the one closest to the current TCP first.

    The jaws are centered on the object: for a gripper whose TCP lies on the fixed jaw, the TCP is shifted by half
    the object's width along the closing axis, unless `geometry.grasp_offset` gives the correction explicitly.
    """
    if geometry.yaw is not None:
        yaws = [geometry.yaw]
    else:
        base = yaw_of(T_world_object.rotation)
        step = math.pi / 2 if isinstance(obj, BoxObject) else math.pi / 4
        current = yaw_of(R_world_tcp_now @ np.linalg.inv(top_down_rotation(robot, R_world_base)))
        yaws = sorted((base + k * step for k in range(-4, 5)), key=lambda y: abs(wrap_angle(y - current)))
        yaws = [y for i, y in enumerate(yaws) if all(abs(wrap_angle(y - o)) > 1e-6 for o in yaws[:i])]
        if robot.gripper is not None:
            # yaws whose closing axis spans more of the object than the jaws open go last (kept: the caller says why
            # they fail); a box 4.5 x 10 cm in an 8 cm gripper is grasped across its narrow side first
            opening = max(row[1] for row in robot.gripper.width.table)
            closing = np.asarray(robot.tcp.closing_axis, dtype=float)

            def too_wide(yaw: float) -> bool:
                R = top_down_rotation(robot, R_world_base, yaw)
                return extent_along(obj, T_world_object.rotation, R @ closing) > opening

            yaws.sort(key=too_wide)
    out = []
    for yaw in yaws:
        R = top_down_rotation(robot, R_world_base, yaw)
        offset = np.asarray(geometry.grasp_offset, dtype=float)
        if not offset.any() and robot.gripper is not None and robot.gripper.jaw_center == "fixed_jaw":
            closing = np.asarray(robot.tcp.closing_axis, dtype=float)
            offset = closing * 0.5 * extent_along(obj, T_world_object.rotation, R @ closing)
        p = T_world_object.translation + np.array([0.0, 0.0, geometry.height]) - R @ offset
        out.append(pin.SE3(R, p))
    return out


