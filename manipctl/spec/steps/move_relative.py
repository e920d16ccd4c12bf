"""`move_relative`: shift the TCP by an offset."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from manipctl.spec.base import Bool, Position, Vec3
from manipctl.spec.steps.base import CartesianOptions, MotionOptions


class MoveRelative(MotionOptions, CartesianOptions):
    """Move the TCP by a translation / rotation, in the world or the TCP frame, in a straight line."""

    translation: Position = Field(default=(0.0, 0.0, 0.0), description="Offset [m].")
    rotation: Vec3 = Field(default=(0.0, 0.0, 0.0), description="Rotation as roll, pitch, yaw [rad].")
    frame: Literal["world", "tcp"] = Field(default="world", description="Frame the offset is expressed in.")
    cartesian: Bool = Field(default=True, description="Straight line (true) or a free joint-space motion (false).")

    @model_validator(mode="after")
    def _nonzero(self) -> MoveRelative:
        if not any(self.translation) and not any(self.rotation):
            raise ValueError("translation and rotation are both zero: nothing to move")
        return self
