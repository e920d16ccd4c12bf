"""`wait`: let the simulation run."""

from __future__ import annotations

from manipctl.runtime import RunContext, StepOutcome
from manipctl.spec.steps.wait import Wait


def run(step: Wait, ctx: RunContext, label: str) -> StepOutcome:
    """Let simulated time pass with the current commands held."""
    ctx.check_sim_time(step.duration, "the wait", "shorten it or raise --max-sim-time")
    ctx.sim.step(step.duration)
    return StepOutcome(f"waited {step.duration:.2f} s", 0.0, step.duration)
