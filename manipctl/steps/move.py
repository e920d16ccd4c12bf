"""`move`: go to a named pose, joint values or a TCP pose."""

from __future__ import annotations

from manipctl.runtime import RunContext, StepError, StepOutcome
from manipctl.spec.steps.base import fmt_xyz
from manipctl.spec.steps.move import Move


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
