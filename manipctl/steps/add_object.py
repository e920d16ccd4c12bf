"""`add_object`: add an object to the world."""

from __future__ import annotations

from typing import TYPE_CHECKING

from pydantic import Field

from manipctl.spec.base import Name
from manipctl.spec.scene import SceneObject
from manipctl.steps.base import StepModel, StepOutcome

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


class AddObject(StepModel):
    """Add an object to the world (simulation and collision world) during the task."""

    name: Name = Field(description="Name of the new object.")
    object: SceneObject = Field(description="The object (same form as the task's `objects`).")


def run(step: AddObject, ctx: RunContext, label: str) -> StepOutcome:
    """Add the object to the collision world and to the simulation."""
    ctx.add_object(step.name, step.object)
    return StepOutcome(f"added '{step.name}'")
