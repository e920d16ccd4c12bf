"""`retreat`: move away from what the gripper just touched."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from manipctl.spec.base import PosFloat
from manipctl.spec.steps.base import CartesianOptions, MotionOptions


class Retreat(MotionOptions, CartesianOptions):
    """Move the TCP straight up (world +z) or back along the approach axis by `distance`."""

    distance: PosFloat = Field(default=0.05, description="Retreat distance [m].")
    direction: Literal["up", "back"] = Field(
        default="up", description="`up`: world +z; `back`: against the tool's approach axis."
    )
