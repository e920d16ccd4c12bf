"""`gripper`: command the gripper."""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field, model_validator

from manipctl.spec.base import Name, NonNegFloat, PosFloat
from manipctl.spec.steps.base import StepModel


class Gripper(StepModel):
    """Move the gripper to a named state (`gripper: open`) or a jaw width."""

    shorthand: ClassVar[str | None] = "state"

    state: Name | None = Field(default=None, description="Named gripper state, e.g. open / close.")
    width: NonNegFloat | None = Field(default=None, description="Jaw gap [m].")
    max_effort: PosFloat | None = Field(default=None, description="Force limit [N].")

    @model_validator(mode="after")
    def _one_target(self) -> Gripper:
        if (self.state is None) == (self.width is None):
            raise ValueError("give exactly one of state, width")
        return self
