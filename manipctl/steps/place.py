"""`place`: carry the held object above a target and lower it there."""

from __future__ import annotations

from pydantic import Field, model_validator

from manipctl.spec.base import Name, PosFloat, Vec3
from manipctl.steps.base import CartesianOptions, GraspGeometry, MotionOptions


class Place(MotionOptions, CartesianOptions, GraspGeometry):
    """Move above a place position (joint-space plan), then descend in a straight line to it."""

    at: Vec3 | None = Field(default=None, description="TCP position at the place pose (world) [m].")
    region: Name | None = Field(default=None, description="Place at the center of this region instead.")
    object: Name | None = Field(default=None, description="The held object (default: whatever is held).")
    approach: PosFloat = Field(default=0.05, description="Height above the place pose to come from [m].")

    @model_validator(mode="after")
    def _target(self) -> Place:
        if (self.at is None) == (self.region is None):
            raise ValueError("give exactly one of at, region")
        return self
