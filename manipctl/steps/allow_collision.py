"""`allow_collision`: edit the allowed-collision matrix."""

from __future__ import annotations

from manipctl.runtime import RunContext, StepError, StepOutcome
from manipctl.spec.steps.allow_collision import AllowCollision


def run(step: AllowCollision, ctx: RunContext, label: str) -> StepOutcome:
    """Change the allowed-collision matrix of the collision world."""
    for other in step.with_:
        try:
            ctx.world.allow(step.object, other, step.allowed)
        except KeyError as exc:
            raise StepError(f"cannot change contacts of '{step.object}' and '{other}': {exc.args[0]}") from None
    verb = "allowed" if step.allowed else "forbidden"
    return StepOutcome(f"contact {verb}: {step.object} with {', '.join(step.with_)}")
