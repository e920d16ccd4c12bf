"""`move`: go to a named pose, joint values or a TCP pose."""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field, model_validator

from manipctl.spec.base import Bool, Float, Name
from manipctl.spec.poses import Pose
from manipctl.spec.steps.base import MotionOptions


class Move(MotionOptions):
    """Move the arm to a named pose, joint values, or a TCP pose (solved by IK to a joint goal, then planned)."""

    shorthand: ClassVar[str | None] = "named"

    named: Name | None = Field(default=None, description="A named state (SRDF group_state or robot.yaml).")
    joints: dict[Name, Float] | list[Float] | None = Field(
        default=None, description="Joint values [rad or m]: a mapping by joint name, or a list in group order."
    )
    pose: Pose | None = Field(default=None, description="A TCP pose to reach (orientation default: top_down).")
    tcp: Name | None = Field(default=None, description="Frame brought to `pose` (default: the robot's TCP).")
    ik_seed: Name | None = Field(
        default=None, description="Named state that seeds IK (default: the current state, then the home state)."
    )
    position_only: Bool | None = Field(default=None, description="Reach the position only, ignore orientation.")

    @model_validator(mode="after")
    def _one_goal(self) -> Move:
        given = [k for k in ("named", "joints", "pose") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                "give exactly one of named, joints, pose" + (f" (got {', '.join(given)})" if given else "")
            )
        return self
