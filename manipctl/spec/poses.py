"""Poses: a position plus one way of giving an orientation."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from manipctl.spec.base import Float, Model, Name, Position, Quat, Vec3

NamedOrientation = Literal["top_down", "identity"]
"""`top_down`: the tool's approach axis points straight down (world -z); `identity`: the frame's axes."""

NAMED_ORIENTATIONS: tuple[str, ...] = ("top_down", "identity")


class Pose(Model):
    """A pose: `xyz` plus at most one of `rpy`, `quat_xyzw`, `orientation`, in `frame`."""

    xyz: Position = Field(description="Position [m].")
    rpy: Vec3 | None = Field(
        default=None, description="Roll, pitch, yaw [rad] about the fixed x, y, z axes (R = Rz Ry Rx)."
    )
    quat_xyzw: Quat | None = Field(default=None, description="Unit quaternion [x, y, z, w].")
    orientation: NamedOrientation | None = Field(
        default=None,
        description="A named orientation: `top_down` (approach axis along world -z, as the robot defines it) "
        "or `identity`.",
    )
    yaw: Float | None = Field(default=None, description="With `orientation`: extra rotation about world z [rad].")
    frame: Name = Field(
        default="world", description="Frame the pose is given in: `world`, a robot link, a task frame or an object."
    )

    @model_validator(mode="after")
    def _one_orientation(self) -> Pose:
        given = [k for k in ("rpy", "quat_xyzw", "orientation") if getattr(self, k) is not None]
        if len(given) > 1:
            raise ValueError(f"give at most one of rpy, quat_xyzw, orientation (got {', '.join(given)})")
        if self.yaw is not None and self.orientation is None:
            raise ValueError("yaw goes with a named orientation")
        return self

    @property
    def has_orientation(self) -> bool:
        return self.rpy is not None or self.quat_xyzw is not None or self.orientation is not None


class Transform(Model):
    """A rigid transform given as translation plus quaternion, like a hand-eye calibration result."""

    xyz: Position = Field(description="Translation [m].")
    quat_xyzw: Quat | None = Field(default=None, description="Unit quaternion [x, y, z, w].")
    rpy: Vec3 | None = Field(default=None, description="Roll, pitch, yaw [rad].")

    @model_validator(mode="after")
    def _one_rotation(self) -> Transform:
        if self.quat_xyzw is not None and self.rpy is not None:
            raise ValueError("give at most one of rpy, quat_xyzw")
        return self
