"""`pick`: grasp an object, trying ranked candidates until one works."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from manipctl.spec.base import Name, NonNegFloat, PosFloat, PosInt, Unit
from manipctl.spec.steps.base import MotionOptions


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
