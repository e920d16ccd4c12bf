"""`add_object`: add an object to the world."""

from __future__ import annotations

from manipctl.runtime import RunContext, StepOutcome
from manipctl.spec.steps.add_object import AddObject


def run(step: AddObject, ctx: RunContext, label: str) -> StepOutcome:
    """Add the object to the collision world and to the simulation."""
    ctx.add_object(step.name, step.object)
    return StepOutcome(f"added '{step.name}'")
