"""`approach`: go to the pre-grasp pose above an object."""

from __future__ import annotations

from pydantic import Field, model_validator

from manipctl.spec.base import Name, PosFloat
from manipctl.spec.poses import Pose
from manipctl.spec.steps.base import GraspGeometry, MotionOptions


class Approach(MotionOptions, GraspGeometry):
    """Move to the pre-grasp pose: `distance` back along the approach axis from the grasp pose of an object."""

    object: Name | None = Field(default=None, description="The object to grasp (top-down grasp at its center).")
    pose: Pose | None = Field(default=None, description="An explicit grasp pose instead of an object.")
    distance: PosFloat = Field(default=0.05, description="Pre-grasp offset along the approach axis [m].")

    @model_validator(mode="after")
    def _target(self) -> Approach:
        if (self.object is None) == (self.pose is None):
            raise ValueError("give exactly one of object, pose")
        return self
