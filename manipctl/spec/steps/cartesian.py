"""`cartesian`: a straight-line path through TCP waypoints."""

from __future__ import annotations

from pydantic import Field

from manipctl.spec.base import Bool
from manipctl.spec.poses import Pose
from manipctl.spec.steps.base import CartesianOptions, MotionOptions


class Cartesian(MotionOptions, CartesianOptions):
    """Follow TCP waypoints in straight lines (MoveIt's compute_cartesian_path), failing below `min_fraction`."""

    waypoints: list[Pose] = Field(min_length=1, description="TCP waypoints (orientation default: keep the current).")
    relative: Bool = Field(
        default=False, description="Waypoints are offsets from the start TCP pose (in `pose.frame` axes)."
    )
    avoid_collisions: Bool = Field(default=True, description="Stop the path at the first colliding state.")
