"""`attach`: attach an object to a robot link in the collision world."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

from pydantic import Field

from manipctl.spec.base import Name
from manipctl.steps.base import StepModel, StepOutcome

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


class Attach(StepModel):
    """Attach an object to a link for planning (it moves with the link and may touch `touch_links`)."""

    shorthand: ClassVar[str | None] = "object"

    object: Name = Field(description="The object.")
    link: Name | None = Field(default=None, description="The link (default: the TCP link).")
    touch_links: list[Name] | None = Field(
        default=None, description="Links allowed to touch the object (default: the gripper's finger links)."
    )


def run(step: Attach, ctx: RunContext, label: str) -> StepOutcome:
    """Attach the object to the link in the collision world (the simulation holds it by contact only)."""
    link = step.link or ctx.resolved.robot.config.tcp.link
    touch = step.touch_links if step.touch_links is not None else list(ctx.gripper_links)
    ctx.world.attach(step.object, link, ctx.q(), touch_links=touch)
    return StepOutcome(f"'{step.object}' attached to {link}")
