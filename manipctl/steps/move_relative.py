"""`move_relative`: shift the TCP by an offset."""

from __future__ import annotations

from manipctl.runtime import RunContext, StepOutcome
from manipctl.spec.steps.base import fmt_xyz
from manipctl.spec.steps.move_relative import MoveRelative


def run(step: MoveRelative, ctx: RunContext, label: str) -> StepOutcome:
    """Offset the current TCP pose (world or TCP axes), then a straight line (or a free motion) there."""
    group = ctx.group(step.group)
    T_goal = ctx.offset_tcp(step.translation, step.rotation, step.frame)
    if step.cartesian:
        result = ctx.move_line(label, [T_goal], group, step, step)
    else:
        result = ctx.move_pose(label, T_goal, group, step)
    return result.outcome(f"TCP at {fmt_xyz(T_goal.translation)}")
