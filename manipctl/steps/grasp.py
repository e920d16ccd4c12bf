"""`grasp`: close the gripper on an object."""

from __future__ import annotations

from manipctl.runtime import RunContext, StepError, StepOutcome
from manipctl.spec.steps.grasp import Grasp


def run(step: Grasp, ctx: RunContext, label: str) -> StepOutcome:
    """Close (to a width, a state, or a contact force), let it settle, check the object is held, attach it."""
    cfg = ctx.resolved.robot.config.gripper
    if cfg is None:
        raise StepError("the robot has no gripper")
    effort = step.max_effort or cfg.max_effort
    if step.force is not None:
        return _force_grasp(step, step.force, effort, ctx)
    if step.width is not None:
        result = ctx.sim.move_gripper(step.width, effort)
    else:
        result = ctx.sim.gripper_to_state(step.state or cfg.closed_state, effort)
    ctx.sim.step(step.settle)
    width = ctx.sim.gripper_width() or 0.0
    if step.object is not None:
        held = ctx.sim.held_objects()
        if step.object not in held:
            closed = "gripper fully closed: object missed or too small" if result.reached else "jaws stopped"
            raise StepError(f"'{step.object}' is not between the fingers ({closed}, width {width * 1e3:.1f} mm)")
        ctx.attach(step.object)
        force = ctx.sim.gripper_force(step.object) or 0.0
        msg = f"holding '{step.object}': width {width * 1e3:.1f} mm, grip force {force:.1f} N"
    else:
        msg = f"closed to {width * 1e3:.1f} mm"
    return StepOutcome(msg, 0.0, result.duration + step.settle)


def _force_grasp(step: Grasp, target: float, effort: float, ctx: RunContext) -> StepOutcome:
    """Close until the measured finger contact force reaches `target` [N] (effort limit `effort`), then hold."""
    from manipctl.grasping.hold import FULLY_CLOSED, close_to_force

    result = close_to_force(ctx, step.object, target, effort)
    ctx.sim.step(step.settle)
    width = ctx.sim.gripper_width() or 0.0
    force = ctx.sim.gripper_force(step.object) or 0.0
    measured = f"width {width * 1e3:.1f} mm, contact force {force:.2f} N (target {target:.2f} N)"
    if step.object is not None:
        if step.object not in ctx.sim.held_objects():
            why = FULLY_CLOSED if result.fully_closed else "jaws stopped"
            raise StepError(f"'{step.object}' is not between the fingers ({why}, {measured})")
        ctx.attach(step.object)
        return StepOutcome(f"holding '{step.object}' by force: {measured}", 0.0, result.duration + step.settle)
    warning = f"; warning: {FULLY_CLOSED}" if result.fully_closed else ""
    return StepOutcome(f"closed by force: {measured}{warning}", 0.0, result.duration + step.settle)
