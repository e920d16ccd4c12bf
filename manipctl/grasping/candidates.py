"""Grasp candidates sampled from an object's shape (seed 000's GraspPlanner, MTC's GenerateGraspPose).

Pure geometry (numpy only): every face or side of a box, cylinder, sphere or mesh (through its bounding box)
that can be approached from above or from the side gives grasps at closing-axis angles `angle_step` apart.
A grasp puts the TCP `grasp_depth` past the face along the approach direction (at most to the object's
center) and keeps only closing directions across which the object fits between the open jaws. Scoring by
reachability and collisions needs the robot: `manipctl.grasping.planner`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from manipctl.grasps import GraspCandidate

_UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class GripperGeometry:
    """What the sampler needs to know of the gripper and TCP (from robot.yaml)."""

    approach_axis: tuple[float, float, float]
    """TCP axis pointing from the hand towards the object (robot.yaml `tcp.approach_axis`)."""
    closing_axis: tuple[float, float, float]
    """TCP axis along which the jaws close (robot.yaml `tcp.closing_axis`)."""
    max_width: float
    """Widest jaw gap [m] (robot.yaml `gripper.width` table)."""
    min_width: float = 0.0
    """Narrowest jaw gap [m]."""
    fixed_jaw: bool = False
    """robot.yaml `gripper.jaw_center: fixed_jaw`: the TCP lies on one jaw, not between the jaws."""


@dataclass(frozen=True)
class SamplingOptions:
    """How densely and where grasps are sampled."""

    angle_step: float = math.pi / 8
    """Angle between neighbouring closing directions / side azimuths [rad]."""
    grasp_depth: float = 0.025
    """How far past the approached face the TCP goes [m] (clamped to the object's center)."""
    pre_grasp: float = 0.1
    """Pre-grasp distance back along the approach axis [m]."""
    width_margin: float = 0.01
    """Free jaw travel the open gripper needs beyond the object's width [m] (both sides together)."""
    top: bool = True
    """Sample grasps approaching from above."""
    side: bool = True
    """Sample grasps approaching horizontally."""
    max_upward: float = 0.3
    """Skip approach directions with a world +z component above this (no grasps from below)."""


@dataclass(frozen=True)
class BoxShape:
    """A box [m]: full extents along the object's axes, center offset from the object's origin."""

    size: tuple[float, float, float]
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class CylinderShape:
    """A cylinder along the object's z axis [m]."""

    radius: float
    length: float


@dataclass(frozen=True)
class SphereShape:
    radius: float


Shape = BoxShape | CylinderShape | SphereShape


def tcp_rotation(approach_world: np.ndarray, closing_world: np.ndarray, gripper: GripperGeometry) -> np.ndarray:
    """R_world_tcp that maps the TCP's approach axis onto `approach_world` and its closing axis onto `closing_world`."""
    a = np.asarray(gripper.approach_axis, dtype=float)
    c = np.asarray(gripper.closing_axis, dtype=float)
    d = approach_world / np.linalg.norm(approach_world)
    k = closing_world - d * float(d @ closing_world)
    k = k / np.linalg.norm(k)
    tcp_axes = np.column_stack([a, c, np.cross(a, c)])
    world_axes = np.column_stack([d, k, np.cross(d, k)])
    return np.asarray(world_axes @ tcp_axes.T, dtype=float)


def _angles(step: float) -> list[float]:
    n = max(1, round(2 * math.pi / step))
    return [2 * math.pi * i / n for i in range(n)]


def _box_extent(half: np.ndarray, direction_obj: np.ndarray) -> float:
    """Full extent of a box (half extents `half`) along a unit direction in its frame [m]."""
    return float(2.0 * np.sum(np.abs(direction_obj) * half))


def sample_grasps(
    shape: Shape,
    T_world_object: np.ndarray,
    gripper: GripperGeometry,
    options: SamplingOptions | None = None,
) -> list[GraspCandidate]:
    """Geometric grasp candidates of one object (unscored: `score` holds the top-down preference in [0, 1]).

    T_world_object: 4x4 pose of the object's origin [m]. Labels name the approached face (`top`, `side`, `+x`, ...)
    and the closing angle / azimuth [rad]; the order is deterministic.
    """
    opts = options or SamplingOptions()
    T = np.asarray(T_world_object, dtype=float)
    R_obj, p_obj = T[:3, :3], T[:3, 3]
    out: list[GraspCandidate] = []

    def add(normal_obj: np.ndarray, closing_obj: np.ndarray, width: float, p_center_obj: np.ndarray, reach: float,
            label: str) -> None:
        """A grasp approaching the face with outward normal `normal_obj`; `reach`: center to that face [m]."""
        if width + opts.width_margin > gripper.max_width or width < gripper.min_width:
            return
        d = -(R_obj @ normal_obj)
        if float(d @ _UP) > opts.max_upward:
            return
        is_top = float(d @ _UP) < -0.9
        if (is_top and not opts.top) or (not is_top and not opts.side):
            return
        R = tcp_rotation(d, R_obj @ closing_obj, gripper)
        p = p_obj + R_obj @ p_center_obj - d * max(reach - opts.grasp_depth, 0.0)
        if gripper.fixed_jaw:
            p = p - R @ (np.asarray(gripper.closing_axis, dtype=float) * 0.5 * width)
        Tg = np.eye(4)
        Tg[:3, :3], Tg[:3, 3] = R, p
        # top-down preference: 1 straight down, 0.5 horizontal
        prior = 0.5 * (1.0 - float(d @ _UP))
        out.append(GraspCandidate(Tg, width, min(1.0, max(0.0, prior)), "planner", label, opts.pre_grasp))

    if isinstance(shape, BoxShape):
        half = 0.5 * np.asarray(shape.size, dtype=float)
        center = np.asarray(shape.center, dtype=float)
        names = "xyz"
        for axis in (2, 0, 1):
            for sign in (1.0, -1.0):
                n = np.zeros(3)
                n[axis] = sign
                e1, e2 = np.eye(3)[(axis + 1) % 3], np.eye(3)[(axis + 2) % 3]
                for th in _angles(opts.angle_step):
                    c = math.cos(th) * e1 + math.sin(th) * e2
                    face = f"{'+' if sign > 0 else '-'}{names[axis]}"
                    add(n, c, _box_extent(half, c), center, float(half[axis]), f"{face} angle={th:.2f}")
    elif isinstance(shape, CylinderShape):
        r, h = shape.radius, 0.5 * shape.length
        for sign in (1.0, -1.0):
            for th in _angles(opts.angle_step):
                c = np.array([math.cos(th), math.sin(th), 0.0])
                add(np.array([0.0, 0.0, sign]), c, 2 * r, np.zeros(3), h,
                    f"{'top' if sign > 0 else 'bottom'} angle={th:.2f}")
        for az in _angles(opts.angle_step):
            n = np.array([math.cos(az), math.sin(az), 0.0])
            tangent = np.array([-math.sin(az), math.cos(az), 0.0])
            add(n, tangent, 2 * r, np.zeros(3), r, f"side az={az:.2f}")
            add(n, -tangent, 2 * r, np.zeros(3), r, f"side az={az:.2f} flipped")
            add(n, np.array([0.0, 0.0, 1.0]), shape.length, np.zeros(3), r, f"side az={az:.2f} along axis")
    else:
        r = shape.radius
        for th in _angles(opts.angle_step):
            c = np.array([math.cos(th), math.sin(th), 0.0])
            add(np.array([0.0, 0.0, 1.0]), c, 2 * r, np.zeros(3), r, f"top angle={th:.2f}")
        for az in _angles(opts.angle_step):
            n = np.array([math.cos(az), math.sin(az), 0.0])
            tangent = np.array([-math.sin(az), math.cos(az), 0.0])
            add(n, tangent, 2 * r, np.zeros(3), r, f"side az={az:.2f}")
    return out


def pre_grasp_pose(candidate: GraspCandidate, approach_axis: Sequence[float]) -> np.ndarray:
    """4x4 TCP pose `candidate.pre_grasp` [m] back along the approach axis from the grasp."""
    T = np.array(candidate.T_world_tcp, dtype=float)
    d = T[:3, :3] @ np.asarray(approach_axis, dtype=float)
    T[:3, 3] = T[:3, 3] - candidate.pre_grasp * d
    return T


__all__ = [
    "BoxShape",
    "CylinderShape",
    "GripperGeometry",
    "SamplingOptions",
    "Shape",
    "SphereShape",
    "pre_grasp_pose",
    "sample_grasps",
    "tcp_rotation",
]
