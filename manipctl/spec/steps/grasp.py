"""`grasp`: close the gripper on an object."""

from __future__ import annotations

from pydantic import Field, model_validator

from manipctl.spec.base import Name, NonNegFloat, PosFloat
from manipctl.spec.steps.base import StepModel


class Grasp(StepModel):
    """Close the gripper (to a width, a named state, or a target contact force) and hold the object."""

    object: Name | None = Field(default=None, description="The object to hold (verified between the fingers).")
    width: NonNegFloat | None = Field(default=None, description="Target jaw gap [m].")
    state: Name | None = Field(default=None, description="Named gripper state (default: the closed state).")
    force: PosFloat | None = Field(default=None, description="Close until the finger contact force reaches this [N].")
    max_effort: PosFloat | None = Field(default=None, description="Gripper force limit [N].")
    settle: NonNegFloat = Field(default=0.3, description="Time to let the grasp settle [s].")

    @model_validator(mode="after")
    def _one_target(self) -> Grasp:
        given = [k for k in ("width", "state", "force") if getattr(self, k) is not None]
        if len(given) > 1:
            raise ValueError(f"give at most one of width, state, force (got {', '.join(given)})")
        return self
