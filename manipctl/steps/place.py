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


PLACE_TOLERANCE = 0.005
"""A place pose farther than this [m] from the planned one (the object sits differently in the hand) is
planned again."""


def run(step: Place, ctx: RunContext, label: str) -> StepOutcome:
    """Move above the place position (IK + joint-space plan), then lower the held object in a straight line.

    The IK goal above the place is the look-ahead's, unless the place pose moved since it planned."""
    group = ctx.group(step.group)
    target = ctx.place_at(step)
    T_place = ctx.place_target(target, step, step.object)
    choice = ctx.planned()
    if choice is None or choice.target is None or _moved(choice.target.translation, T_place.translation):
        choice = ctx.plan_here()
    T_above = ctx.offset_tcp((0.0, 0.0, step.approach), (0.0, 0.0, 0.0), "world", T_place)
    if choice.q_goal is not None:
        above = ctx.move_joints(label, choice.q_goal, group, step)
    else:
        above = ctx.move_pose(label, T_above, group, step)
    down = ctx.move_line(label, [T_place], group, step, step)
    why = choice.describe()
    return StepOutcome(
        f"placed at {fmt_xyz(target)} (TCP {fmt_xyz(T_place.translation)})" + (f"; {why}" if why else ""),
        above.planning_s + down.planning_s,
        above.execution.duration + down.execution.duration,
    )


def _moved(a: object, b: object) -> bool:
    import numpy as np

    return float(np.linalg.norm(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))) > PLACE_TOLERANCE
