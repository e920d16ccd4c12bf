"""`check`: assert a condition on the world in the middle of a task."""

from __future__ import annotations

from typing import TYPE_CHECKING

from manipctl.spec.conditions import Condition
from manipctl.steps.base import StepError, StepModel, StepOutcome

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


class Check(StepModel, Condition):
    """Assert a condition on the simulated world now; the run fails here if it does not hold."""


def run(step: Check, ctx: RunContext, label: str) -> StepOutcome:
    """Evaluate the condition on the simulated world; fail the run here if it does not hold."""
    passed, detail = ctx.evaluate(step)
    if not passed:
        raise StepError(f"check failed: {step.describe()} ({detail})")
    return StepOutcome(f"{step.describe()} ({detail})")
