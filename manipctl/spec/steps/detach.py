"""`detach`: detach an object from the robot in the collision world."""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field

from manipctl.spec.base import Name
from manipctl.spec.steps.base import StepModel


class Detach(StepModel):
    """Detach an attached object; it becomes a world object where it is."""

    shorthand: ClassVar[str | None] = "object"

    object: Name = Field(description="The object.")
