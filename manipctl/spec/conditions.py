"""Conditions on the world: a task's `success` list and the `check` step."""

from __future__ import annotations

from pydantic import Field, model_validator

from manipctl.spec.base import Bool, Model, Name, PosFloat, Position, Str

PREDICATES = ("in_region", "lifted", "held", "near", "unmoved", "robot_at", "upright")


class Condition(Model):
    """One assertion on the simulated world, e.g. `{object: cube, in_region: drop_zone}`."""

    object: Name | None = Field(default=None, description="The object the condition is about.")
    in_region: Name | None = Field(default=None, description="The object's center lies in this region.")
    lifted: PosFloat | None = Field(default=None, description="The object is at least this much above its start [m].")
    held: Bool | None = Field(default=None, description="The object is (true) / is not (false) held by the gripper.")
    near: Position | None = Field(
        default=None, description="The object's center is within `tolerance` of this point [m]."
    )
    unmoved: Bool | None = Field(default=None, description="The object is within `tolerance` of its start position.")
    upright: Bool | None = Field(
        default=None, description="The object's z axis is within `angle_tolerance` of world z."
    )
    robot_at: Name | None = Field(
        default=None, description="The arm is at this named state (within `angle_tolerance`)."
    )
    frame: Name = Field(default="world", description="Frame of the `near` point (evaluated when checked).")
    tolerance: PosFloat = Field(default=0.01, description="Position tolerance [m].")
    angle_tolerance: PosFloat = Field(default=0.05, description="Angle tolerance [rad].")
    description: Str | None = Field(default=None, description="Text shown in reports instead of the generated one.")

    @model_validator(mode="after")
    def _one_predicate(self) -> Condition:
        given = [p for p in PREDICATES if getattr(self, p) is not None]
        if len(given) != 1:
            raise ValueError(
                f"give exactly one of {', '.join(PREDICATES)}" + (f" (got {', '.join(given)})" if given else "")
            )
        if given[0] != "robot_at" and self.object is None:
            raise ValueError(f"'{given[0]}' needs an 'object'")
        return self

    @property
    def predicate(self) -> str:
        return next(p for p in PREDICATES if getattr(self, p) is not None)

    def describe(self) -> str:
        if self.description:
            return self.description
        p = self.predicate
        value = getattr(self, p)
        if p == "in_region":
            return f"{self.object} in {value}"
        if p == "lifted":
            return f"{self.object} lifted by >= {value} m"
        if p == "held":
            return f"{self.object} {'held' if value else 'not held'}"
        if p == "near":
            return f"{self.object} within {self.tolerance} m of {list(value)}"
        if p == "unmoved":
            return f"{self.object} {'unmoved' if value else 'moved'}"
        if p == "upright":
            return f"{self.object} {'upright' if value else 'not upright'}"
        return f"arm at '{value}'"
