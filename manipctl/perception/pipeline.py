"""Detection in a run: render a camera of the simulation, detect grasps, express them as world TCP poses.

The camera-frame grasps go to the world through the frame tree (`T_world_camera` = the camera's `frame`,
which may be a task frame on a robot link given as a hand-eye extrinsic, composed with its optical `pose`), and
so to the robot base: `T_base_tcp = T_world_base^-1 T_world_camera T_camera_grasp R_grasp_tcp`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from manipctl.detection import Detection
from manipctl.grasps import GraspCandidate
from manipctl.perception.camera import DepthCamera, PerceptionError
from manipctl.perception.detector import AntipodalDetector, DetectedGrasp, GripperGeometry, to_tcp
from manipctl.sim.scene import transform_matrix

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


def camera_in_world(ctx: RunContext, name: str) -> np.ndarray:
    """`T_world_camera` (optical frame) of camera `name` through the frame tree, at the current state."""
    if name not in ctx.resolved.cameras:
        raise PerceptionError(f"unknown camera '{name}'; cameras: {', '.join(ctx.resolved.cameras) or '(none)'}")
    cam = ctx.resolved.cameras[name]
    T_world_frame = ctx.frame_pose(cam.frame).homogeneous
    return np.asarray(T_world_frame @ transform_matrix(cam.pose), dtype=float)


def candidates_in_world(
    grasps: Sequence[DetectedGrasp],
    T_world_camera: np.ndarray,
    approach_axis: Sequence[float],
    closing_axis: Sequence[float],
    pre_grasp: float,
) -> list[GraspCandidate]:
    """Camera-frame grasps as world TCP poses (`T_world_tcp = T_world_camera T_camera_grasp R_grasp_tcp`).

    approach_axis / closing_axis: robot.yaml `tcp` axes, in the TCP frame; pre_grasp [m] is kept on each candidate.
    """
    a = np.asarray(approach_axis, dtype=float)
    c = np.asarray(closing_axis, dtype=float)
    out = []
    for g in grasps:
        T_world_tcp = np.asarray(T_world_camera, dtype=float) @ to_tcp(g.T_camera_grasp, a, c)
        p = T_world_tcp[:3, 3]
        label = f"detected ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) score {g.score:.2f}"
        out.append(GraspCandidate(T_world_tcp, g.width, g.score, "detected", label, pre_grasp))
    return out


def region_mask(points_world: np.ndarray, center: np.ndarray, size: np.ndarray) -> np.ndarray:
    """Which points [m] lie in the axis-aligned box (center, full size) [m]."""
    return np.asarray(np.all(np.abs(points_world - center) <= 0.5 * size, axis=1), dtype=bool)


def detect(
    ctx: RunContext,
    camera: str,
    *,
    score_threshold: float,
    max_grasps: int,
    region: str | None = None,
    pre_grasp: float = 0.12,
) -> Detection:
    """Render `camera` now, detect grasps and return the best ones above `score_threshold` as world TCP poses."""
    cfg = ctx.resolved.robot.config
    if cfg.gripper is None:
        raise PerceptionError("the robot has no gripper to detect grasps for")
    if camera not in ctx.scene.cameras:
        raise PerceptionError(f"unknown camera '{camera}'; cameras: {', '.join(ctx.scene.cameras) or '(none)'}")
    start = time.perf_counter()
    rng = np.random.default_rng(ctx.next_seed())
    with DepthCamera(ctx.scene, camera) as cam:
        image = cam.render(ctx.sim.data, rng)
        color = cam.render_color(ctx.sim.data) if ctx.events.color_images else None
    points = image.point_cloud()
    T_world_camera = camera_in_world(ctx, camera)
    if region is not None:
        if region not in ctx.resolved.regions:
            raise PerceptionError(f"unknown region '{region}'; regions: {', '.join(ctx.resolved.regions) or '(none)'}")
        r = ctx.resolved.regions[region]
        world = points @ T_world_camera[:3, :3].T + T_world_camera[:3, 3]
        # in the region's own axes (its frame may be turned)
        T_world_region = ctx.region_pose(region)
        local = (world - T_world_region.translation) @ T_world_region.rotation
        points = points[region_mask(local, np.zeros(3), np.asarray(r.size, dtype=float))]
    gripper = GripperGeometry.from_width_table([list(row) for row in cfg.gripper.width.table])
    detector = AntipodalDetector(gripper=gripper, pre_grasp=pre_grasp)
    grasps = detector.detect(points, rng)
    detected = candidates_in_world(grasps, T_world_camera, cfg.tcp.approach_axis, cfg.tcp.closing_axis, pre_grasp)
    # the detector ranks best first: the kept grasps are the best ones at or above the threshold
    candidates = [c for c in detected if c.score >= score_threshold][:max_grasps]
    return Detection(candidates, len(points), len(grasps), T_world_camera, time.perf_counter() - start, camera,
                     image, points, detected, score_threshold, max_grasps, color)


__all__ = ["camera_in_world", "candidates_in_world", "detect", "region_mask"]
