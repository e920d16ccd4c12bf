"""`descend`: a straight line down to the grasp (or any) pose."""

from __future__ import annotations

from pydantic import Field, model_validator

from manipctl.spec.base import Name, PosFloat, Position
from manipctl.spec.steps.base import CartesianOptions, GraspGeometry, MotionOptions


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
