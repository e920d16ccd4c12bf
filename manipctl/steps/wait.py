"""`wait`: let the simulation run."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

from pydantic import Field

from manipctl.spec.base import NonNegFloat
from manipctl.steps.base import StepModel, StepOutcome

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


class Wait(StepModel):
    """Hold the current commands and let simulated time pass."""

    shorthand: ClassVar[str | None] = "duration"

    duration: NonNegFloat = Field(description="Simulated time [s].")


def run(step: Wait, ctx: RunContext, label: str) -> StepOutcome:
    """Let simulated time pass with the current commands held."""
    ctx.check_sim_time(step.duration, "the wait", "shorten it or raise --max-sim-time")
    ctx.sim.step(step.duration)
    return StepOutcome(f"waited {step.duration:.2f} s", 0.0, step.duration)
