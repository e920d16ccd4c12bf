"""`remove_object`: remove an object from the world."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

from pydantic import Field

from manipctl.spec.base import Name
from manipctl.steps.base import StepModel, StepOutcome

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


class RemoveObject(StepModel):
    """Remove an object from the world."""

    shorthand: ClassVar[str | None] = "object"

    object: Name = Field(description="The object.")


def run(step: RemoveObject, ctx: RunContext, label: str) -> StepOutcome:
    """Remove the object from the collision world and the simulation."""
    ctx.remove_object(step.object)
    return StepOutcome(f"removed '{step.object}'")
