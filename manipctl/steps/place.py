"""`place`: set the held object down on the surface under a target (MoveIt Task Constructor's place)."""

from __future__ import annotations

import math

from manipctl.runtime import RunContext, StepOutcome
from manipctl.spec.steps.base import fmt_xyz
from manipctl.spec.steps.place import Place


def run(step: Place, ctx: RunContext, label: str) -> StepOutcome:
    """Move above the place and descend in two lines (the last `TOUCH_ZONE` with the object allowed to touch its
    support). The look-ahead's choice (IK goal above, yaw) is executed while it holds; otherwise, the first
    yaw whose pose above, descent and release are feasible from here."""
    group = ctx.group(step.group)
    planned = ctx.planned_place(step, group)
    plan, why = planned if planned is not None else (ctx.place_plan(step, group), "")
    above = ctx.move_joints(label, plan.q_above, group, step)
    down = ctx.place_descent(label, plan, group, step)
    T_obj = plan.target.T_world_object
    on = f" on '{plan.support.name}' (top z {plan.support.z:.3f})" if plan.support is not None else ""
    turned = f", turned {math.degrees(plan.target.yaw):+.0f} deg" if abs(plan.target.yaw) > 1e-9 else ""
    tried = f" ({plan.tried} yaws tried: {'; '.join(plan.rejected)})" if plan.rejected else ""
    notes = "".join(f"; {n}" for n in (*above.notes, *(n for m in down for n in m.notes)))
    chosen = f"; {why}" if why else ""
    return StepOutcome(
        f"set '{plan.held}' down at {fmt_xyz(T_obj.translation)}{on}{turned}{tried} "
        f"(TCP {fmt_xyz(plan.target.T_world_tcp.translation)}){notes}{chosen}",
        plan.planning_s + above.planning_s + sum(m.planning_s for m in down),
        above.execution.duration + sum(m.execution.duration for m in down),
    )
