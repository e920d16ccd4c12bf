"""What every step model shares, and the formatting of the positions step messages name."""

from __future__ import annotations

from typing import Annotated, Any, ClassVar

from pydantic import Field, model_validator

from manipctl.spec.base import Float, Model, Name, PosFloat, Str, Unit, Vec3


def fmt_xyz(v: Any) -> str:
    """`(0.210, 0.000, 0.013)` for a 3-vector [m]."""
    return "(" + ", ".join(f"{float(x):.3f}" for x in v) + ")"


class StepModel(Model):
    """Base of step models. `shorthand` names the field a bare scalar fills (`gripper: open`)."""

    shorthand: ClassVar[str | None] = None

    @model_validator(mode="before")
    @classmethod
    def _expand_shorthand(cls, data: Any) -> Any:
        if cls.shorthand is not None and not isinstance(data, dict | list) and data is not None:
            return {cls.shorthand: data}
        return data

    @classmethod
    def __get_pydantic_json_schema__(cls, core_schema: Any, handler: Any) -> dict[str, Any]:
        schema: dict[str, Any] = handler(core_schema)
        if cls.shorthand is None:
            return schema
        target = handler.resolve_ref_schema(schema)
        prop = dict(target.get("properties", {}).get(cls.shorthand, {}))
        prop.pop("default", None)
        prop.pop("title", None)
        return {"anyOf": [schema, prop]} if prop else schema


class MotionOptions(StepModel):
    """Planning overrides any motion step may carry."""

    group: Name | None = Field(default=None, description="Planning group (default: the robot's arm group).")
    planner: Str | None = Field(
        default=None,
        description="Planner: a `planner_configs` name, an OMPL type (`geometric::RRTstar`), or Pilz `PTP` / `LIN`.",
    )
    planning_time: PosFloat | None = Field(default=None, description="Planning time budget [s].")
    max_velocity_scaling_factor: Annotated[Float, Field(gt=0, le=1)] | None = Field(
        default=None, description="Fraction of the joint velocity limits."
    )
    max_acceleration_scaling_factor: Annotated[Float, Field(gt=0, le=1)] | None = Field(
        default=None, description="Fraction of the joint acceleration limits."
    )


MIN_EEF_STEP = 1e-4
"""Finest Cartesian resolution [m] (0.1 mm): finer steps cost minutes of IK and add nothing to a 1 mm line."""


class CartesianOptions(StepModel):
    """Settings of a straight-line (Cartesian) motion."""

    eef_step: Annotated[Float, Field(ge=MIN_EEF_STEP, le=1.0)] = Field(
        default=0.005, description="Max TCP travel between IK samples [m], 0.0001 to 1."
    )
    jump_threshold: Annotated[Float, Field(ge=0)] = Field(
        default=0.0, description="Joint-space jump detection (MoveIt semantics; 0 disables)."
    )
    min_fraction: Unit = Field(default=1.0, description="Fail unless at least this fraction of the path is feasible.")


class GraspGeometry(StepModel):
    """How a grasp pose is derived from an object's pose."""

    yaw: Float | None = Field(
        default=None, description="Grasp rotation about world z [rad]; default: aligned with the object's yaw."
    )
    height: Float = Field(default=0.0, description="TCP height above the object's center at the grasp [m].")
    grasp_offset: Vec3 = Field(
        default=(0.0, 0.0, 0.0),
        description="Correction from the TCP to the jaw center, in the TCP frame [m] (seed 002's GRASP_OFFSET).",
    )


__all__ = [
    "MIN_EEF_STEP",
    "CartesianOptions",
    "GraspGeometry",
    "MotionOptions",
    "StepModel",
    "fmt_xyz",
]
