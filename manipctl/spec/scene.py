"""Scene content shared by worlds and tasks: objects, regions, frames, cameras, lights."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BeforeValidator, Field, WithJsonSchema, model_validator

from manipctl.spec.base import Bool, Float, Int, Model, Name, PosFloat, Position, PosVec3, Str, Unit, Vec3
from manipctl.spec.poses import Pose, Transform

Friction = Annotated[
    PosVec3 | PosFloat,
    Field(description="Sliding friction, or [sliding, torsional, rolling] as MuJoCo takes it."),
]


Rgba = Annotated[
    tuple[Unit, Unit, Unit, Unit],
    BeforeValidator(lambda v: _rgba_length(v)),
    WithJsonSchema({"type": "array", "items": {"type": "number", "minimum": 0, "maximum": 1},
                    "minItems": 4, "maxItems": 4}),
]
"""A color [r, g, b, a], each in [0, 1]."""


def _rgba_length(value: object) -> object:
    if isinstance(value, list | tuple) and len(value) != 4:
        raise ValueError(f"expected 4 numbers [r, g, b, a], got {len(value)}")
    return value


class _ObjectBase(Model):
    pose: Pose = Field(description="Pose of the object's center [m, rad] (in `pose.frame`).")
    mass: PosFloat | None = Field(
        default=None, description="Mass [kg]. Objects with a mass are free bodies; without, static obstacles."
    )
    static: Bool = Field(
        default=False, description="A fixed obstacle (a table, a wall) that never moves even if it has a mass."
    )
    friction: Friction | None = Field(default=None)
    color: Rgba | None = Field(default=None, description="RGBA color, each in [0, 1].")

    @property
    def movable(self) -> bool:
        return self.mass is not None and not self.static


class BoxObject(_ObjectBase):
    """A box."""

    shape: Literal["box"]
    size: PosVec3 = Field(description="Full extents along x, y, z [m].")


class CylinderObject(_ObjectBase):
    """A cylinder along its local z axis."""

    shape: Literal["cylinder"]
    radius: PosFloat = Field(description="Radius [m].")
    length: PosFloat = Field(description="Full length along z [m].")


class SphereObject(_ObjectBase):
    """A sphere."""

    shape: Literal["sphere"]
    radius: PosFloat = Field(description="Radius [m].")


class MeshObject(_ObjectBase):
    """A triangle mesh from an STL/OBJ file (relative to the file that names it)."""

    shape: Literal["mesh"]
    file: Str = Field(min_length=1, description="Mesh file path, relative to the YAML file.")
    scale: PosVec3 = Field(default=(1.0, 1.0, 1.0), description="Scale per axis.")


SceneObject = Annotated[
    BoxObject | CylinderObject | SphereObject | MeshObject,
    Field(discriminator="shape"),
]


class Region(Model):
    """A box such as a drop zone, aligned with the axes of its frame (the world's by default)."""

    center: Position = Field(description="Center [m], in `frame`.")
    size: PosVec3 = Field(description="Full extents [m] along the axes of `frame`.")
    frame: Name = Field(
        default="world",
        description="Frame of `center` and of the box's axes: `world`, a task frame, an object or a robot link "
        "(a rotated frame makes an oriented box; a moving one is evaluated when the region is used).",
    )


class FrameSpec(Model):
    """A static transform from `parent` to this frame (a camera extrinsic from hand-eye calibration, say)."""

    parent: Name = Field(
        default="world", description="Parent frame: `world`, a robot link, an object or another frame."
    )
    transform: Transform = Field(description="Pose of this frame in the parent frame.")


MAX_CAMERA_PIXELS = 4096
"""Largest camera image side [px]: the offscreen framebuffer (sized to cover every camera) must fit the GPU."""


class Camera(Model):
    """A pinhole camera (depth and color), fixed in the world or mounted on a frame."""

    frame: Name = Field(default="world", description="Frame the camera is attached to.")
    pose: Transform = Field(description="Pose of the camera's optical frame in `frame` (z forward, x right, y down).")
    width: Annotated[Int, Field(gt=0, le=MAX_CAMERA_PIXELS)] = Field(default=640, description="Image width [px].")
    height: Annotated[Int, Field(gt=0, le=MAX_CAMERA_PIXELS)] = Field(default=480, description="Image height [px].")
    fovy: Annotated[Float, Field(gt=0, lt=180)] = Field(default=58.0, description="Vertical field of view [deg].")
    near: PosFloat = Field(default=0.05, description="Near clipping plane [m].")
    far: PosFloat = Field(default=3.0, description="Far clipping plane [m].")
    depth_noise: Annotated[Float, Field(ge=0)] = Field(default=0.0, description="Depth noise std-dev [m].")

    @model_validator(mode="after")
    def _planes(self) -> Camera:
        if self.far <= self.near:
            raise ValueError("far must be larger than near")
        return self


class Light(Model):
    """A light source."""

    pos: Vec3 = Field(description="Position [m].")
    dir: Vec3 = Field(default=(0.0, 0.0, -1.0), description="Direction.")
    directional: Bool = Field(default=False, description="A directional (sun-like) light.")
    diffuse: Vec3 = Field(default=(0.7, 0.7, 0.7), description="Diffuse RGB.")


class MoveItScene(Model):
    """A MoveIt PlanningScene YAML file, imported as static obstacles."""

    moveit_scene: Str = Field(min_length=1, description="Path of the PlanningScene YAML, relative to this file.")


class RobotPlacement(Model):
    """Where the robot's base stands in the world."""

    xyz: Vec3 = Field(default=(0.0, 0.0, 0.0), description="Base position [m], in `frame`.")
    rpy: Vec3 = Field(default=(0.0, 0.0, 0.0), description="Base orientation [rad], in `frame`.")
    frame: Name = Field(
        default="world",
        description="Frame the base is given in: `world` or a chain of frames on it (not links or objects).",
    )


class World(Model):
    """A world: the tables, obstacles, cameras and lights around the robot."""

    name: Name | None = Field(default=None, description="World name (defaults to the file name).")
    description: Str | None = Field(default=None, description="One line about the world.")
    robot_base: RobotPlacement = Field(default_factory=RobotPlacement, description="Robot base placement.")
    floor: Bool = Field(default=True, description="Add a ground plane at z = 0.")
    objects: dict[Name, SceneObject] = Field(default_factory=dict, description="Objects by name.")
    regions: dict[Name, Region] = Field(default_factory=dict, description="Named regions.")
    frames: dict[Name, FrameSpec] = Field(default_factory=dict, description="Static frames by name.")
    cameras: dict[Name, Camera] = Field(default_factory=dict, description="Cameras by name.")
    lights: list[Light] = Field(default_factory=list, description="Lights (a default one when empty).")
    moveit_scene: Str | None = Field(
        default=None, description="Also import the obstacles of this MoveIt PlanningScene YAML (relative path)."
    )


__all__ = [
    "BoxObject",
    "Camera",
    "CylinderObject",
    "FrameSpec",
    "Light",
    "MeshObject",
    "MoveItScene",
    "Region",
    "RobotPlacement",
    "SceneObject",
    "SphereObject",
    "World",
]
