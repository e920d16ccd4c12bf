"""`move`: go to a named pose, joint values or a TCP pose."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

from pydantic import Field, model_validator

from manipctl.spec.base import Bool, Float, Name
from manipctl.spec.poses import Pose
from manipctl.steps.base import MotionOptions, StepError, StepOutcome, fmt_xyz

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


class Move(MotionOptions):
    """Move the arm to a named pose, joint values, or a TCP pose (solved by IK to a joint goal, then planned)."""

    shorthand: ClassVar[str | None] = "named"

    named: Name | None = Field(default=None, description="A named state (SRDF group_state or robot.yaml).")
    joints: dict[Name, Float] | list[Float] | None = Field(
        default=None, description="Joint values [rad or m]: a mapping by joint name, or a list in group order."
    )
    pose: Pose | None = Field(default=None, description="A TCP pose to reach (orientation default: top_down).")
    tcp: Name | None = Field(default=None, description="Frame brought to `pose` (default: the robot's TCP).")
    ik_seed: Name | None = Field(
        default=None, description="Named state that seeds IK (default: the current state, then the home state)."
    )
    position_only: Bool | None = Field(default=None, description="Reach the position only, ignore orientation.")

    @model_validator(mode="after")
    def _one_goal(self) -> Move:
        given = [k for k in ("named", "joints", "pose") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "give exactly one of named, joints, pose" + (f" (got {', '.join(given)})" if given else "")
            )
        return self


def run(step: Move, ctx: RunContext, label: str) -> StepOutcome:
    """Named state / joint values -> a joint goal; pose -> IK (seeded as the SO-101 tutorial advises) -> joint goal."""
    group = ctx.group(step.group)
    q_now = ctx.q()
    if step.named is not None:
        q_goal = ctx.robot.named_configuration(step.named, q_now)
        what = f"at '{step.named}'"
    elif step.joints is not None:
        values = (
            step.joints if isinstance(step.joints, dict) else dict(zip(group.joint_names, step.joints, strict=True))
        )
        q_goal = ctx.robot.configuration(values, q_now)
        what = "at the joint goal"
    else:
        assert step.pose is not None
        T = ctx.pose_target(step.pose)
        if step.tcp is not None:
            raise StepError("moving a frame other than the TCP to a pose is not supported yet: drop `tcp`")
        result = ctx.move_pose(label, T, group, step, seed=step.ik_seed, position_only=step.position_only)
        return result.outcome(f"TCP at {fmt_xyz(T.translation)}")
    if not group.within_limits(q_goal[group.q_indices]):
        raise StepError("the joint goal is outside the joint limits")
    return ctx.move_joints(label, q_goal, group, step).outcome(what)
