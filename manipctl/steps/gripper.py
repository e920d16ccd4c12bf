"""`gripper`: command the gripper."""

from __future__ import annotations

from manipctl.runtime import RunContext, StepError, StepOutcome
from manipctl.spec.steps.gripper import Gripper


def run(step: Gripper, ctx: RunContext, label: str) -> StepOutcome:
    """Drive the gripper to a named state or a width."""
    if ctx.resolved.robot.config.gripper is None:
        raise StepError("the robot has no gripper")
    if step.state is not None:
        result = ctx.sim.gripper_to_state(step.state, step.max_effort)
    else:
        assert step.width is not None
        result = ctx.sim.move_gripper(step.width, step.max_effort)
    width = ctx.sim.gripper_width() or 0.0
    return StepOutcome(f"width {width * 1e3:.1f} mm", 0.0, result.duration)
