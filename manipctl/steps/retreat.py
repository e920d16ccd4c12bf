"""`retreat`: move away from what the gripper just touched."""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

from pydantic import Field

from manipctl.spec.base import PosFloat
from manipctl.steps.base import CartesianOptions, MotionOptions, StepOutcome, fmt_xyz

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


class Retreat(MotionOptions, CartesianOptions):
    """Move the TCP straight up (world +z) or back along the approach axis by `distance`."""

    distance: PosFloat = Field(default=0.05, description="Retreat distance [m].")
    direction: Literal["up", "back"] = Field(
        default="up", description="`up`: world +z; `back`: against the tool's approach axis."
    )


def run(step: Retreat, ctx: RunContext, label: str) -> StepOutcome:
    """A straight line up (world +z) or back along the approach axis."""
    group = ctx.group(step.group)
    T_now = ctx.tcp_world()
    if step.direction == "up":
        T_goal = ctx.offset_tcp((0.0, 0.0, step.distance), (0.0, 0.0, 0.0), "world", T_now)
    else:
        T_goal = ctx.along_approach(T_now, -step.distance)
    result = ctx.move_line(label, [T_goal], group, step, step)
    return result.outcome(f"TCP at {fmt_xyz(T_goal.translation)}")
