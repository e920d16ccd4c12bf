"""`release`: open the gripper and let go."""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field, model_validator

from manipctl.spec.base import Name, NonNegFloat
from manipctl.spec.steps.base import StepModel


class Release(StepModel):
    """Open the gripper (to a named state or width) and detach the held object."""

    shorthand: ClassVar[str | None] = "object"

    object: Name | None = Field(default=None, description="The object to let go of (default: whatever is held).")
    state: Name | None = Field(default=None, description="Named gripper state (default: the open state).")
    width: NonNegFloat | None = Field(default=None, description="Jaw gap to open to [m].")
    settle: NonNegFloat = Field(default=0.3, description="Time to let the object settle [s].")

    @model_validator(mode="after")
    def _one_target(self) -> Release:
        if self.state is not None and self.width is not None:
            raise ValueError("give at most one of state, width")
        return self
