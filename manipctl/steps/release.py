"""`release`: open the gripper and let go."""

from __future__ import annotations

from manipctl.runtime import RunContext, StepError, StepOutcome
from manipctl.spec.steps.release import Release


def run(step: Release, ctx: RunContext, label: str) -> StepOutcome:
    """Open the gripper, let the object settle, and detach it in the collision world."""
    cfg = ctx.resolved.robot.config.gripper
    if cfg is None:
        raise StepError("the robot has no gripper")
    name = step.object or ctx.state.held
    if step.width is not None:
        result = ctx.sim.move_gripper(step.width)
    else:
        result = ctx.sim.gripper_to_state(step.state or cfg.open_state)
    ctx.sim.step(step.settle)
    if name is not None:
        ctx.detach(name)
        ctx.state.released = name
        ctx.sync_world()
    width = ctx.sim.gripper_width() or 0.0
    what = f"released '{name}'" if name is not None else "opened"
    return StepOutcome(f"{what}, width {width * 1e3:.1f} mm", 0.0, result.duration + step.settle)
