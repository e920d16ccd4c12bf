"""`gripper`: command the gripper."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

from pydantic import Field, model_validator

from manipctl.spec.base import Name, NonNegFloat, PosFloat
from manipctl.steps.base import StepError, StepModel, StepOutcome

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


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


def run(step: Gripper, ctx: RunContext, label: str) -> StepOutcome:
    """Drive the gripper to a named state or a width."""
    if ctx.resolved.robot.config.gripper is None:
        raise StepError("the robot has no gripper")
    if step.state is not None:
        result = ctx.sim.gripper_to_state(step.state, step.max_effort)
    else:
        assert step.width is not None
        result = ctx.sim.move_gripper(step.width, step.max_effort)
    width = ctx.sim.gripper_width() or 0.0
    return StepOutcome(f"width {width * 1e3:.1f} mm", 0.0, result.duration)
