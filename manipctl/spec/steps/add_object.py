"""`add_object`: add an object to the world."""

from __future__ import annotations

from pydantic import Field

from manipctl.spec.base import Name
from manipctl.spec.scene import SceneObject
from manipctl.spec.steps.base import StepModel


class AddObject(StepModel):
    """Add an object to the world (simulation and collision world) during the task."""

    name: Name = Field(description="Name of the new object.")
    object: SceneObject = Field(description="The object (same form as the task's `objects`).")
