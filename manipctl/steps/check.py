"""`check`: assert a condition on the world in the middle of a task."""

from __future__ import annotations

from manipctl.runtime import RunContext, StepError, StepOutcome
from manipctl.spec.steps.check import Check


def run(step: Check, ctx: RunContext, label: str) -> StepOutcome:
    """Evaluate the condition on the simulated world; fail the run here if it does not hold."""
    passed, detail = ctx.evaluate(step)
    if not passed:
        raise StepError(f"check failed: {step.describe()} ({detail})")
    return StepOutcome(f"{step.describe()} ({detail})")
