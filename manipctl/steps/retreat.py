"""`retreat`: move away from what the gripper just touched."""

from __future__ import annotations

from manipctl.runtime import RunContext, StepOutcome
from manipctl.spec.steps.base import fmt_xyz
from manipctl.spec.steps.retreat import Retreat


def run(step: Retreat, ctx: RunContext, label: str) -> StepOutcome:
    """A straight line up (world +z) or back along the approach axis."""
    group = ctx.group(step.group)
    T_now = ctx.tcp_world()
    if step.direction == "up":
        T_goal = ctx.offset_tcp((0.0, 0.0, step.distance), (0.0, 0.0, 0.0), "world", T_now)
    else:
        T_goal = ctx.along_approach(T_now, -step.distance)
    result = ctx.move_line(label, [T_goal], group, step, step)
    return result.outcome(f"TCP at {fmt_xyz(T_goal.translation)}")
