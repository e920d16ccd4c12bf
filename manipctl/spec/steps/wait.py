"""`wait`: let the simulation run."""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field

from manipctl.spec.base import NonNegFloat
from manipctl.spec.steps.base import StepModel


class Wait(StepModel):
    """Hold the current commands and let simulated time pass."""

    shorthand: ClassVar[str | None] = "duration"

    duration: NonNegFloat = Field(description="Simulated time [s].")
