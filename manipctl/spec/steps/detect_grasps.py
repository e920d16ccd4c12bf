"""`detect_grasps`: grasps from a depth camera's point cloud."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from manipctl.spec.base import Name, PosInt, Unit
from manipctl.spec.steps.base import StepModel


class DetectGrasps(StepModel):
    """Render depth from a camera, detect ranked 6-DoF grasps in the point cloud, keep those above a score."""

    camera: Name = Field(description="A camera of the world or task.")
    score_threshold: Unit = Field(default=0.5, description="Keep grasps scoring at least this (0-1).")
    max_grasps: PosInt = Field(default=10, description="Keep at most this many, best first.")
    region: Name | None = Field(default=None, description="Only points inside this region count.")
    detector: Literal["antipodal"] = Field(default="antipodal", description="Grasp detector.")
    store: Name = Field(default="grasps", description="Name the detections are stored under for `pick`.")
