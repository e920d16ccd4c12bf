"""`allow_collision`: edit the allowed-collision matrix."""

from __future__ import annotations

from pydantic import Field

from manipctl.spec.base import Bool, Name
from manipctl.spec.steps.base import StepModel


class AllowCollision(StepModel):
    """Allow (or forbid again) contact between an object or link and other objects or links."""

    object: Name = Field(description="An object or robot link.")
    with_: list[Name] = Field(alias="with", min_length=1, description="Objects or links it may touch.")
    allowed: Bool = Field(default=True, description="true allows the contact, false forbids it again.")
