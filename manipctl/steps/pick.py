"""`pick`: grasp an object, trying ranked candidates until one works."""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

from pydantic import Field, model_validator

from manipctl.spec.base import Name, NonNegFloat, PosFloat, PosInt, Unit
from manipctl.steps.base import MotionOptions, StepOutcome

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


class Pick(MotionOptions):
    """Approach, descend, grasp and lift, trying grasp candidates (planned or detected) in order."""

    object: Name | None = Field(default=None, description="The object to pick.")
    candidates: Literal["planner", "detected"] = Field(
        default="planner", description="`planner`: sampled from the object's shape; `detected`: from detect_grasps."
    )
    detections: Name = Field(default="grasps", description="With `detected`: the name detections were stored under.")
    max_candidates: PosInt = Field(default=16, description="Try at most this many candidates.")
    score_threshold: Unit = Field(default=0.0, description="Skip candidates scoring below this.")
    angle_step: PosFloat = Field(default=0.3927, description="Planner: angle between sampled grasps [rad].")
    pre_grasp: PosFloat = Field(default=0.1, description="Pre-grasp distance along the approach axis [m].")
    lift: PosFloat = Field(default=0.1, description="Lift after grasping, along world z [m].")
    force: PosFloat | None = Field(default=None, description="Grasp by target contact force [N].")
    width: NonNegFloat | None = Field(default=None, description="Grasp to this jaw gap [m].")

    @model_validator(mode="after")
    def _source(self) -> Pick:
        if self.candidates == "planner" and self.object is None:
            raise ValueError("candidates: planner needs an 'object'")
        return self


SLIP_TOLERANCE = 0.005
"""Largest move of the object in the hand during the lift that still counts as a firm grasp [m]."""
DISTURBED_TOLERANCE = 0.01
"""A failed attempt that moved the object farther than this [m] ends the pick: the candidates are stale."""


def run(step: Pick, ctx: RunContext, label: str) -> StepOutcome:
    """Rank the candidates, then try them in order until approach, descend, grasp and lift all succeed.

    Every attempt starts from wherever the previous one left the robot. A failed attempt that got past the
    pre-grasp is undone before the next: the gripper reopens, a held object is let go and the TCP goes straight
    back to the pre-grasp. When that retreat fails, or the failed attempt moved the object more than
    DISTURBED_TOLERANCE, the pick stops: the remaining candidates were computed for the old object pose.
    The step message lists every rejected candidate with its reason.
    """
    from manipctl.grasping.execute import pick_object

    return pick_object(step, ctx, label)
