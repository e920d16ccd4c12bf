"""`approach`: go to the pre-grasp pose above an object."""

from __future__ import annotations

from typing import TYPE_CHECKING

from pydantic import Field, model_validator

from manipctl.spec.base import Name, PosFloat
from manipctl.spec.poses import Pose
from manipctl.steps.base import GraspGeometry, MotionOptions, StepError, StepOutcome, fmt_xyz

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
    """Pre-grasp pose `distance` back along the approach axis; grasp yaws of the object's symmetry tried in turn."""
    group = ctx.group(step.group)
    ctx.sync_world()
    if step.object is not None:
        ctx.allow_fingers(step.object)
        candidates = ctx.grasp_candidates(step.object, step)
    else:
        assert step.pose is not None
        candidates = [ctx.pose_target(step.pose)]
    errors: list[str] = []
    for T_grasp in candidates:
        T_pre = ctx.along_approach(T_grasp, -step.distance)
        try:
            result = ctx.move_pose(label, T_pre, group, step)
        except StepError as exc:
            errors.append(str(exc))
            continue
        return result.outcome(f"pre-grasp at {fmt_xyz(T_pre.translation)}")
    tried = f" ({len(candidates)} grasp orientations tried)" if len(candidates) > 1 else ""
    raise StepError(f"{errors[0]}{tried}")
