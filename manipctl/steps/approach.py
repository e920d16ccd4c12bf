"""`approach`: go to the pre-grasp pose above an object."""

from __future__ import annotations

from dataclasses import replace

from manipctl.runtime import RunContext, StepOutcome
from manipctl.spec.steps.approach import Approach
from manipctl.spec.steps.base import fmt_xyz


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
