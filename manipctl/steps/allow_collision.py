"""`allow_collision`: edit the allowed-collision matrix."""

from __future__ import annotations

from typing import TYPE_CHECKING

from pydantic import Field

from manipctl.spec.base import Bool, Name
from manipctl.steps.base import StepError, StepModel, StepOutcome

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


class AllowCollision(StepModel):
    """Allow (or forbid again) contact between an object or link and other objects or links."""

    object: Name = Field(description="An object or robot link.")
    with_: list[Name] = Field(alias="with", min_length=1, description="Objects or links it may touch.")
    allowed: Bool = Field(default=True, description="true allows the contact, false forbids it again.")


def run(step: AllowCollision, ctx: RunContext, label: str) -> StepOutcome:
    """Change the allowed-collision matrix of the collision world."""
    for other in step.with_:
        try:
            ctx.world.allow(step.object, other, step.allowed)
        except KeyError as exc:
            raise StepError(f"cannot change contacts of '{step.object}' and '{other}': {exc.args[0]}") from None
    verb = "allowed" if step.allowed else "forbidden"
    return StepOutcome(f"contact {verb}: {step.object} with {', '.join(step.with_)}")
