"""`move_relative`: shift the TCP by an offset."""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

from pydantic import Field, model_validator

from manipctl.spec.base import Bool, Position, Vec3
from manipctl.steps.base import CartesianOptions, MotionOptions, StepOutcome, fmt_xyz

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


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


def run(step: MoveRelative, ctx: RunContext, label: str) -> StepOutcome:
    """Offset the current TCP pose (world or TCP axes), then a straight line (or a free motion) there."""
    group = ctx.group(step.group)
    T_goal = ctx.offset_tcp(step.translation, step.rotation, step.frame)
    if step.cartesian:
        result = ctx.move_line(label, [T_goal], group, step, step)
    else:
        result = ctx.move_pose(label, T_goal, group, step)
    return result.outcome(f"TCP at {fmt_xyz(T_goal.translation)}")
