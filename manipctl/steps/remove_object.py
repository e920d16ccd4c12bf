"""`remove_object`: remove an object from the world."""

from __future__ import annotations

from manipctl.runtime import RunContext, StepOutcome
from manipctl.spec.steps.remove_object import RemoveObject


def run(step: RemoveObject, ctx: RunContext, label: str) -> StepOutcome:
    """Remove the object from the collision world and the simulation."""
    ctx.remove_object(step.object)
    return StepOutcome(f"removed '{step.object}'")
