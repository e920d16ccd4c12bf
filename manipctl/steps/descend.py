"""`descend`: a straight line down to the grasp (or any) pose."""

from __future__ import annotations

from typing import TYPE_CHECKING

from pydantic import Field, model_validator

from manipctl.spec.base import Name, PosFloat, Position
from manipctl.steps.base import CartesianOptions, GraspGeometry, MotionOptions, StepOutcome, fmt_xyz

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


class Descend(MotionOptions, CartesianOptions, GraspGeometry):
    """Move the TCP in a straight line to an object's grasp pose, to a point, or down by a distance."""

    object: Name | None = Field(default=None, description="Descend to this object's grasp pose.")
    to: Position | None = Field(
        default=None, description="Descend to this TCP position (in `frame`) [m], keeping orientation."
    )
    frame: Name = Field(default="world", description="Frame of `to`: `world`, a task frame, an object or a link.")
    distance: PosFloat | None = Field(default=None, description="Descend by this much along the approach axis [m].")

    @model_validator(mode="after")
    def _target(self) -> Descend:
        given = [k for k in ("object", "to", "distance") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "give exactly one of object, to, distance" + (f" (got {', '.join(given)})" if given else "")
            )
        return self


def run(step: Descend, ctx: RunContext, label: str) -> StepOutcome:
    """A straight line to the object's grasp pose (the one closest to the current TCP), a point, or down."""
    group = ctx.group(step.group)
    ctx.sync_world()
    T_now = ctx.tcp_world()
    if step.object is not None:
        ctx.allow_fingers(step.object)
        # the grasp the look-ahead chose (planned again when the object moved since)
        choice = ctx.plan_here()
        assert choice.target is not None
        T_goal = choice.target
    elif step.to is not None:
        T_goal = ctx.with_position(T_now, ctx.point_world(step.to, step.frame))
    else:
        assert step.distance is not None
        T_goal = ctx.along_approach(T_now, step.distance)
    result = ctx.move_line(label, [T_goal], group, step, step)
    return result.outcome(f"TCP at {fmt_xyz(T_goal.translation)}")
