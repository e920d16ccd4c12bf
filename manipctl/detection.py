"""The records of a grasp detection: a depth frame (`DepthImage`, its pinhole `Intrinsics`) and what one
detection kept (`Detection`), shared by the camera, the detection pipeline, the run's recorder hooks and the log.

Kept free of heavy imports (numpy only) so the run can name them without importing the renderer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from manipctl.grasps import GraspCandidate


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics [px]; pixel (u, v) covers [u, u + 1) x [v, v + 1), so its center is at u + 0.5."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @staticmethod
    def from_fovy(width: int, height: int, fovy_deg: float) -> Intrinsics:
        """MuJoCo's camera model: square pixels, vertical field of view `fovy_deg` [deg], centered principal point."""
        f = 0.5 * height / math.tan(math.radians(fovy_deg) / 2.0)
        return Intrinsics(width, height, f, f, 0.5 * width, 0.5 * height)


@dataclass(frozen=True)
class DepthImage:
    """One depth frame with what is needed to turn it into points."""

    camera: str
    depth: np.ndarray
    """(height, width) depth along the optical z axis [m], NaN: no return."""
    intrinsics: Intrinsics
    T_world_camera: np.ndarray
    """4x4 pose of the optical frame in the world when the frame was rendered."""

    def point_cloud(self) -> np.ndarray:
        """(N, 3) points [m] in the optical frame, one per valid pixel (row-major order)."""
        return depth_to_points(self.depth, self.intrinsics)


def depth_to_points(depth: np.ndarray, k: Intrinsics) -> np.ndarray:
    """Back-project a depth image (NaN = invalid) to (N, 3) optical-frame points [m]."""
    v, u = np.nonzero(np.isfinite(depth))
    z = depth[v, u].astype(float)
    x = (u + 0.5 - k.cx) / k.fx * z
    y = (v + 0.5 - k.cy) / k.fy * z
    return np.stack([x, y, z], axis=1)


@dataclass(frozen=True)
class Detection:
    """The outcome of one detection, with what the camera saw (for the log)."""

    candidates: list[GraspCandidate]
    """Kept grasps (score >= threshold, at most max_grasps), best first, TCP poses in the world."""
    n_points: int
    """Points of the cloud the detector saw."""
    n_detected: int
    """Grasps the detector returned before the score threshold."""
    T_world_camera: np.ndarray
    """4x4 optical-frame pose at the frame, from the frame tree."""
    seconds: float
    """Wall time of rendering plus detection [s]."""
    camera: str
    image: DepthImage
    """The depth frame the cloud came from."""
    points: np.ndarray
    """(N, 3) the cloud the detector saw (after the region), optical frame [m]."""
    detected: list[GraspCandidate]
    """Every grasp the detector returned, best first, TCP poses in the world (`candidates` is a prefix of it)."""
    score_threshold: float
    max_grasps: int
    color: np.ndarray | None = None
    """(height, width, 3) uint8 color image of the same view, when the run asked for one."""

    @property
    def n_above(self) -> int:
        """Grasps scoring at least the threshold (before the max_grasps cut)."""
        return sum(1 for g in self.detected if g.score >= self.score_threshold)


__all__ = ["DepthImage", "Detection", "Intrinsics", "depth_to_points"]
