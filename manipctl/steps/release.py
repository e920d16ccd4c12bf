"""`release`: open the gripper and let go."""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

from pydantic import Field, model_validator

from manipctl.spec.base import Name, NonNegFloat
from manipctl.steps.base import StepError, StepModel, StepOutcome

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


class Release(StepModel):
    """Open the gripper (to a named state or width) and detach the held object."""

    shorthand: ClassVar[str | None] = "object"

    object: Name | None = Field(default=None, description="The object to let go of (default: whatever is held).")
    state: Name | None = Field(default=None, description="Named gripper state (default: the open state).")
    width: NonNegFloat | None = Field(default=None, description="Jaw gap to open to [m].")
    settle: NonNegFloat = Field(default=0.3, description="Time to let the object settle [s].")

    @model_validator(mode="after")
    def _one_target(self) -> Release:
        if self.state is not None and self.width is not None:
            raise ValueError("give at most one of state, width")
        return self


def run(step: Release, ctx: RunContext, label: str) -> StepOutcome:
    """Open the gripper, let the object settle, and detach it in the collision world."""
    cfg = ctx.resolved.robot.config.gripper
    if cfg is None:
        raise StepError("the robot has no gripper")
    name = step.object or ctx.state.held
    if step.width is not None:
        result = ctx.sim.move_gripper(step.width)
    else:
        result = ctx.sim.gripper_to_state(step.state or cfg.open_state)
    ctx.sim.step(step.settle)
    if name is not None:
        ctx.detach(name)
        ctx.state.released = name
        ctx.sync_world()
    width = ctx.sim.gripper_width() or 0.0
    what = f"released '{name}'" if name is not None else "opened"
    return StepOutcome(f"{what}, width {width * 1e3:.1f} mm", 0.0, result.duration + step.settle)
