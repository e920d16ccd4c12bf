"""`detach`: detach an object from the robot in the collision world."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

from pydantic import Field

from manipctl.spec.base import Name
from manipctl.steps.base import StepModel, StepOutcome

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


class Detach(StepModel):
    """Detach an attached object; it becomes a world object where it is."""

    shorthand: ClassVar[str | None] = "object"

    object: Name = Field(description="The object.")


def run(step: Detach, ctx: RunContext, label: str) -> StepOutcome:
    """Detach the object; the collision world takes its simulated pose."""
    ctx.detach(step.object)
    ctx.sync_world()
    return StepOutcome(f"'{step.object}' detached")
