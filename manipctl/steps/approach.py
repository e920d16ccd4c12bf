"""`approach`: go to the pre-grasp pose above an object."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from pydantic import Field, model_validator

from manipctl.spec.base import Name, PosFloat
from manipctl.spec.poses import Pose
from manipctl.steps.base import GraspGeometry, MotionOptions, StepOutcome, fmt_xyz

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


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


def run(step: Approach, ctx: RunContext, label: str) -> StepOutcome:
    """Plan the sequence that starts here (grasp yaws of the object's symmetry, IK solutions), then move to
    the chosen pre-grasp; the message names the chosen yaw and why the others were rejected."""
    group = ctx.group(step.group)
    ctx.sync_world()
    if step.object is not None:
        ctx.allow_fingers(step.object)
    choice = ctx.plan_here()
    assert choice.target is not None
    T_pre = ctx.along_approach(choice.target, -step.distance)
    if choice.q_goal is not None:
        result = ctx.move_joints(label, choice.q_goal, group, step)
    else:
        result = ctx.move_pose(label, T_pre, group, step)
    outcome = result.outcome(f"pre-grasp at {fmt_xyz(T_pre.translation)}")
    why = choice.describe()
    return replace(outcome, message=f"{outcome.message}; {why}") if why else outcome
