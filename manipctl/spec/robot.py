"""`robots/<name>/robot.yaml`: what a robot is, mirroring a MoveIt config package."""

from __future__ import annotations

import itertools
import math
from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from manipctl.spec.base import Bool, Float, Model, Name, NonNegFloat, PosFloat, Str, Vec3
from manipctl.spec.poses import Transform
from manipctl.spec.scene import Friction


class Tcp(Model):
    """The tool center point: a link plus an offset."""

    link: Name = Field(description="Link the TCP is fixed to.")
    offset: Transform = Field(
        default_factory=lambda: Transform(xyz=(0.0, 0.0, 0.0)), description="TCP pose in `link` [m, rad]."
    )
    approach_axis: Vec3 = Field(
        default=(0.0, 0.0, 1.0), description="Direction the tool approaches along, in the TCP frame."
    )
    closing_axis: Vec3 = Field(default=(0.0, 1.0, 0.0), description="Direction the jaws close along, in the TCP frame.")
    top_down: Transform | None = Field(
        default=None,
        description="TCP orientation (in the robot base frame) that `orientation: top_down` names; default: "
        "the approach axis along world -z.",
    )

    @model_validator(mode="after")
    def _axes(self) -> Tcp:
        """Both axes are directions: normalized here (a length would scale every approach distance); a zero
        axis, or jaws that close within 5 degrees of the approach direction, are errors."""
        unit: dict[str, Vec3] = {}
        for key in ("approach_axis", "closing_axis"):
            v = getattr(self, key)
            norm = math.sqrt(sum(c * c for c in v))
            if norm < 1e-9:
                raise ValueError(f"{key} is the zero vector: give a direction in the TCP frame, e.g. [0, 0, 1]")
            unit[key] = (v[0] / norm, v[1] / norm, v[2] / norm)
        a, c = unit["approach_axis"], unit["closing_axis"]
        if abs(sum(x * y for x, y in zip(a, c, strict=True))) > math.sin(math.radians(5.0)):
            raise ValueError("closing_axis must be perpendicular to approach_axis (the jaws close across the approach)")
        object.__setattr__(self, "approach_axis", a)
        object.__setattr__(self, "closing_axis", c)
        return self


class WidthMap(Model):
    """Jaw gap as a function of the gripper joint: a piecewise-linear table of (joint [rad or m], width [m])."""

    joint: Name = Field(description="The gripper joint that sets the width.")
    table: list[Annotated[list[Float], Field(min_length=2, max_length=2)]] = Field(
        min_length=2, description="[[joint_value, width_m], ...], joint values increasing."
    )

    @model_validator(mode="after")
    def _monotonic(self) -> WidthMap:
        qs = [row[0] for row in self.table]
        ws = [row[1] for row in self.table]
        if any(b <= a for a, b in itertools.pairwise(qs)):
            raise ValueError("table joint values must be strictly increasing")
        if not (all(b > a for a, b in itertools.pairwise(ws)) or all(b < a for a, b in itertools.pairwise(ws))):
            raise ValueError("table widths must be strictly monotonic")
        if min(ws) < 0.0:
            raise ValueError(f"table widths are jaw gaps and cannot be negative (got {min(ws)})")
        return self


class Gripper(Model):
    """The gripper: its group, named states, width mapping and effort limit."""

    jaw_center: Literal["tcp", "fixed_jaw"] = Field(
        default="tcp",
        description="`tcp`: the TCP is midway between the jaws; `fixed_jaw`: the TCP lies on the fixed jaw's inner "
        "face, so a grasp shifts it by half the object's width along the TCP's `closing_axis`.",
    )
    group: Name = Field(description="SRDF group of the gripper joints.")
    joints: list[Name] = Field(min_length=1, description="Actuated gripper joints (mimic joints follow).")
    width: WidthMap = Field(description="Joint value <-> jaw gap.")
    open_state: Name = Field(default="open", description="Named state that opens the gripper.")
    closed_state: Name = Field(default="close", description="Named state that closes the gripper.")
    max_effort: PosFloat = Field(description="Maximum closing force [N] (or torque [N m] for revolute jaws).")
    finger_links: list[Name] = Field(default_factory=list, description="Links that touch a grasped object.")


class JointLimit(Model):
    """A joint_limits.yaml entry."""

    has_position_limits: Bool | None = Field(default=None, description="Accepted; the URDF's limits apply.")
    min_position: Float | None = Field(default=None, description="Accepted; the URDF's limits apply [rad or m].")
    max_position: Float | None = Field(default=None, description="Accepted; the URDF's limits apply [rad or m].")
    has_velocity_limits: Bool | None = None
    max_velocity: PosFloat | None = Field(default=None, description="[rad/s] or [m/s].")
    has_acceleration_limits: Bool | None = None
    max_acceleration: PosFloat | None = Field(default=None, description="[rad/s^2] or [m/s^2].")
    has_jerk_limits: Bool | None = None
    max_jerk: PosFloat | None = Field(default=None, description="[rad/s^3] or [m/s^3].")
    has_effort_limits: Bool | None = None
    max_effort: PosFloat | None = Field(default=None, description="[N m] or [N].")


class CartesianLimits(Model):
    """pilz_cartesian_limits.yaml: the Pilz planner's Cartesian limits (accepted; LIN is timed in joint space)."""

    max_trans_vel: PosFloat | None = Field(default=None, description="[m/s].")
    max_trans_acc: PosFloat | None = Field(default=None, description="[m/s^2].")
    max_trans_dec: Float | None = Field(default=None, description="[m/s^2], negative.")
    max_rot_vel: PosFloat | None = Field(default=None, description="[rad/s].")


class NamedState(Model):
    """A named joint configuration of a group, like an SRDF group_state."""

    group: Name = Field(description="Group the state belongs to.")
    joints: dict[Name, Float] = Field(min_length=1, description="Joint values [rad or m].")


class Actuator(Model):
    """A position actuator in simulation."""

    kp: PosFloat = Field(description="Position gain [N m/rad].")
    kv: NonNegFloat = Field(default=0.0, description="Velocity gain [N m s/rad].")
    force_limit: PosFloat = Field(description="Force/torque limit [N m] or [N].")
    armature: NonNegFloat = Field(default=0.0, description="Reflected rotor inertia [kg m^2].")
    damping: NonNegFloat = Field(default=0.0, description="Joint damping [N m s/rad].")


class Simulation(Model):
    """MuJoCo settings."""

    timestep: PosFloat = Field(default=0.002, description="Physics time step [s].")
    actuators: dict[Name, Actuator] = Field(default_factory=dict, description="Actuators by joint.")
    gravity_compensation: Bool = Field(default=True, description="Compensate gravity on the robot's bodies.")
    impratio: PosFloat = Field(default=10.0, description="Friction-to-normal impedance ratio (grasp stability).")
    cone: Literal["pyramidal", "elliptic"] = Field(default="elliptic", description="Friction cone.")
    finger_friction: Friction | None = Field(default=None, description="Friction of the finger geoms.")


class PrimitiveGeometry(Model):
    """A collision primitive fixed to a link (replaces its mesh)."""

    shape: Literal["box", "cylinder", "sphere", "capsule"]
    size: list[PosFloat] = Field(
        min_length=1,
        max_length=3,
        description="box: [x, y, z] full extents; cylinder/capsule: [radius, length]; sphere: [radius] [m].",
    )
    pose: Transform = Field(description="Pose in the link frame.")

    @model_validator(mode="after")
    def _size(self) -> PrimitiveGeometry:
        need = {"box": 3, "cylinder": 2, "capsule": 2, "sphere": 1}[self.shape]
        if len(self.size) != need:
            raise ValueError(f"{self.shape} takes {need} size value(s), got {len(self.size)}")
        return self


class CollisionOverride(Model):
    """Change a link's collision geometry: drop meshes, add primitives, keep meshes off free objects."""

    drop: Literal["all"] | list[Str] = Field(
        default_factory=list, description="Collision meshes of the link to drop (file names), or `all`."
    )
    primitives: list[PrimitiveGeometry] = Field(default_factory=list, description="Primitives to add to the link.")
    no_object_contact: list[Str] = Field(
        default_factory=list,
        description="Meshes (file names) that keep colliding with the robot and static obstacles but never with "
        "movable objects: a convex hull that fills the gap between the jaws, say, with primitives standing in.",
    )

    @model_validator(mode="after")
    def _something(self) -> CollisionOverride:
        if not self.drop and not self.primitives and not self.no_object_contact:
            raise ValueError("give at least one of drop, primitives, no_object_contact")
        return self


class RobotConfig(Model):
    """A robot: URDF + SRDF plus what MoveIt's config package would say about it."""

    name: Name = Field(description="Robot name.")
    description: Str | None = Field(default=None, description="One line about the robot.")
    urdf: Str = Field(description="URDF: `package://example-robot-data/...` or a path relative to robot.yaml.")
    srdf: Str = Field(description="SRDF: `package://...` or a path relative to robot.yaml.")
    base_link: Name = Field(description="The root link, placed at the world's robot base.")
    arm_group: Name = Field(description="The default planning group.")
    tcp: Tcp
    gripper: Gripper | None = None
    named_states: dict[Name, NamedState] = Field(
        default_factory=dict, description="Named states beyond the SRDF's group_states."
    )
    home: Name = Field(default="home", description="Named state used as the IK seed and the start state.")
    group_aliases: dict[Name, Name] = Field(
        default_factory=dict,
        description="MoveIt's names of the groups (`panda_arm: arm`): every per-group key (step `group`, "
        "`kinematics`, the per-group blocks of ompl_planning.yaml, named states) accepts them.",
    )
    package_paths: list[Str] = Field(
        default_factory=list,
        description="Where `package://NAME/...` URIs are looked up first: directories that are a package, hold "
        "packages, or hold `share/NAME` (relative to robot.yaml).",
    )
    initial_positions: dict[Name, Float] = Field(
        default_factory=dict,
        description="initial_positions.yaml: joint values; the named state `initial_positions` of the smallest "
        "group holding them all.",
    )
    joint_limits: dict[Name, JointLimit] = Field(default_factory=dict, description="joint_limits.yaml entries.")
    default_velocity_scaling_factor: Annotated[Float, Field(gt=0, le=1)] | None = Field(
        default=None, description="joint_limits.yaml's default velocity scaling (when no request gives one)."
    )
    default_acceleration_scaling_factor: Annotated[Float, Field(gt=0, le=1)] | None = Field(
        default=None, description="joint_limits.yaml's default acceleration scaling (when no request gives one)."
    )
    cartesian_limits: CartesianLimits | None = Field(default=None, description="pilz_cartesian_limits.yaml.")
    planning: dict[str, Any] = Field(
        default_factory=dict, description="Default planning config (same keys as a task's `planning`)."
    )
    simulation: Simulation = Field(default_factory=Simulation)
    collision_overrides: dict[Name, CollisionOverride] = Field(
        default_factory=dict, description="Collision geometry overrides by link."
    )
    collision_padding: NonNegFloat = Field(
        default=0.0, description="Security margin added around robot geometry in collision checks [m]."
    )


__all__ = [
    "Actuator",
    "CartesianLimits",
    "CollisionOverride",
    "Gripper",
    "JointLimit",
    "NamedState",
    "PrimitiveGeometry",
    "RobotConfig",
    "Simulation",
    "Tcp",
    "WidthMap",
]
