"""`remove_object`: remove an object from the world."""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field

from manipctl.spec.base import Name
from manipctl.spec.steps.base import StepModel


class RemoveObject(StepModel):
    """Remove an object from the world."""

    shorthand: ClassVar[str | None] = "object"

    object: Name = Field(description="The object.")
