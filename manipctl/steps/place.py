"""`place`: carry the held object above a target and lower it there."""

from __future__ import annotations

from typing import TYPE_CHECKING

from pydantic import Field, model_validator

from manipctl.spec.base import Name, PosFloat, Position
from manipctl.steps.base import CartesianOptions, GraspGeometry, MotionOptions, StepOutcome, fmt_xyz

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


class Place(MotionOptions, CartesianOptions, GraspGeometry):
    """Move above a place position (joint-space plan), then descend in a straight line to it."""

    at: Position | None = Field(default=None, description="TCP position at the place pose (world) [m].")
    region: Name | None = Field(default=None, description="Place at the center of this region instead.")
    object: Name | None = Field(default=None, description="The held object (default: whatever is held).")
    approach: PosFloat = Field(default=0.05, description="Height above the place pose to come from [m].")

    @model_validator(mode="after")
    def _target(self) -> Place:
        if (self.at is None) == (self.region is None):
            raise ValueError("give exactly one of at, region")
        return self


def run(step: Place, ctx: RunContext, label: str) -> StepOutcome:
    """Move above the place position (IK + joint-space plan), then lower the held object in a straight line."""
    group = ctx.group(step.group)
    if step.at is not None:
        target = step.at
    else:
        assert step.region is not None
        target = ctx.resolved.regions[step.region].center
    T_place = ctx.place_target(target, step, step.object)
    T_above = ctx.offset_tcp((0.0, 0.0, step.approach), (0.0, 0.0, 0.0), "world", T_place)
    above = ctx.move_pose(label, T_above, group, step)
    down = ctx.move_line(label, [T_place], group, step, step)
    return StepOutcome(
        f"placed at {fmt_xyz(target)} (TCP {fmt_xyz(T_place.translation)})",
        above.planning_s + down.planning_s,
        above.execution.duration + down.execution.duration,
    )
