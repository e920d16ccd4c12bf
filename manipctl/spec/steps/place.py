"""`place`: set the held object down on the surface under a target (MoveIt Task Constructor's place)."""

from __future__ import annotations

from typing import Any

from pydantic import Field, model_validator

from manipctl.spec.base import Float, Name, NonNegFloat, PosFloat, Position
from manipctl.spec.steps.base import CartesianOptions, MotionOptions

_GRASP_KEYS = ("height", "grasp_offset")


class Place(MotionOptions, CartesianOptions):
    """Set the held object down on the surface under a point or a region: from `approach` above, a straight descent."""

    at: Position | None = Field(
        default=None,
        description="The object's position (in `frame`) [m]: it is set down at this x, y, resting on the highest "
        "surface (a table, a shelf board, another object; the ground z = 0 if none) whose top is at most 5 mm above z. "
        "It is released with its lowest point `clearance` above that surface (so an upright box's center ends "
        "half its height plus `clearance` above it).",
    )
    region: Name | None = Field(
        default=None,
        description="Set the object down at this region's center x, y, on the highest surface whose top is at most "
        "5 mm above the region's top; the region's z center and size are only the tolerance of `in_region`.",
    )
    tcp: Position | None = Field(
        default=None,
        description="The TCP position at release instead (in `frame`) [m]: no surface is looked for; the orientation "
        "still sets the object down as it was picked.",
    )
    frame: Name = Field(
        default="world",
        description="Frame of `at` and `tcp` (`world`, a task frame, an object or a link), evaluated when the step "
        "plans; the surface is then looked for in the world. A region has its own frame.",
    )
    object: Name | None = Field(default=None, description="The held object (default: whatever is held).")
    approach: PosFloat = Field(
        default=0.05, description="Height above the release pose where the straight descent starts [m]."
    )
    yaw: Float | None = Field(
        default=None,
        description="Turn the object about world z by this much from its orientation when picked [rad]; default: "
        "the first reachable of its symmetric turns (0 first; boxes 90 deg, cylinders and spheres 45 deg).",
    )
    clearance: NonNegFloat = Field(
        default=0.002, description="Gap between the object's lowest point and the surface at release [m]."
    )

    @model_validator(mode="before")
    @classmethod
    def _no_grasp_geometry(cls, data: Any) -> Any:
        if isinstance(data, dict):
            given = [k for k in _GRASP_KEYS if k in data]
            if given:
                raise ValueError(
                    f"place takes no {' or '.join(given)}: the TCP follows from the grasp actually held; give the "
                    "object's position in `at` (or the TCP's in `tcp`)"
                )
        return data

    @model_validator(mode="after")
    def _target(self) -> Place:
        given = [k for k in ("at", "region", "tcp") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of at, region, tcp (got {', '.join(given) or 'none'})")
        return self
