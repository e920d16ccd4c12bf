"""`detach`: detach an object from the robot in the collision world."""

from __future__ import annotations

from manipctl.runtime import RunContext, StepOutcome
from manipctl.spec.steps.detach import Detach


def run(step: Detach, ctx: RunContext, label: str) -> StepOutcome:
    """Detach the object; the collision world takes its simulated pose."""
    ctx.detach(step.object)
    ctx.sync_world()
    return StepOutcome(f"'{step.object}' detached")
