"""`descend`: a straight line down to the grasp (or any) pose."""

from __future__ import annotations

from manipctl.runtime import RunContext, StepOutcome
from manipctl.spec.steps.base import fmt_xyz
from manipctl.spec.steps.descend import Descend


def run(step: Descend, ctx: RunContext, label: str) -> StepOutcome:
    """A straight line to the object's grasp pose (the one closest to the current TCP), a point, or down."""
    group = ctx.group(step.group)
    ctx.sync_world()
    T_now = ctx.tcp_world()
    if step.object is not None:
        ctx.allow_fingers(step.object)
        # the grasp the look-ahead chose (planned again when the object moved since)
        choice = ctx.plan_here()
        assert choice.target is not None
        T_goal = choice.target
    elif step.to is not None:
        T_goal = ctx.with_position(T_now, ctx.point_world(step.to, step.frame))
    else:
        assert step.distance is not None
        T_goal = ctx.along_approach(T_now, step.distance)
    result = ctx.move_line(label, [T_goal], group, step, step)
    return result.outcome(f"TCP at {fmt_xyz(T_goal.translation)}")
