"""`attach`: attach an object to a robot link in the collision world."""

from __future__ import annotations

from manipctl.runtime import RunContext, StepOutcome
from manipctl.spec.steps.attach import Attach


def run(step: Attach, ctx: RunContext, label: str) -> StepOutcome:
    """Attach the object to the link in the collision world (the simulation holds it by contact only)."""
    link = step.link or ctx.resolved.robot.config.tcp.link
    touch = step.touch_links if step.touch_links is not None else list(ctx.gripper_links)
    ctx.world.attach(step.object, link, ctx.q(), touch_links=touch)
    return StepOutcome(f"'{step.object}' attached to {link}")
