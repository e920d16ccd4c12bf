"""`attach`: attach an object to a robot link in the collision world."""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field

from manipctl.spec.base import Name
from manipctl.spec.steps.base import StepModel


class Attach(StepModel):
    """Attach an object to a link for planning (it moves with the link and may touch `touch_links`)."""

    shorthand: ClassVar[str | None] = "object"

    object: Name = Field(description="The object.")
    link: Name | None = Field(default=None, description="The link (default: the TCP link).")
    touch_links: list[Name] | None = Field(
        default=None, description="Links allowed to touch the object (default: the gripper's finger links)."
    )
