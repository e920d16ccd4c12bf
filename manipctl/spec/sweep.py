"""The sweep file: a task run many times with randomized objects and planning settings, over a matrix of cells.

Every value a trial draws is physically sensible by construction: ranges are closed intervals `[low, high]`
with `low <= high`, and sizes, masses, frictions, times and scaling factors have positive bounds.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from manipctl.spec.base import Float, Model, Name, PosFloat, PosInt, Str
from manipctl.spec.planning import KINEMATICS_SOLVERS

RangeValue = Annotated[list[Float], Field(min_length=2, max_length=2)]
PosRangeValue = Annotated[list[PosFloat], Field(min_length=2, max_length=2)]
ScaleRangeValue = Annotated[list[Annotated[Float, Field(gt=0, le=1)]], Field(min_length=2, max_length=2)]
SolverName = Literal[
    "kdl_kinematics_plugin/KDLKinematicsPlugin",
    "trac_ik_kinematics_plugin/TRAC_IKKinematicsPlugin",
    "manipctl/DLS",
    "manipctl/TracIK",
    "manipctl/CompiledTracIK",
]
assert set(SolverName.__args__) == set(KINEMATICS_SOLVERS)  # type: ignore[attr-defined]

TASK_PARAMETERS: tuple[str, ...] = (
    "planner",
    "planning_time",
    "max_velocity_scaling_factor",
    "max_acceleration_scaling_factor",
    "ik_solver",
)
"""The task-level settings a sweep can randomize or put in its matrix (same names in both)."""


def _ordered(low_high: list[float] | None) -> list[float] | None:
    if low_high is not None and low_high[0] > low_high[1]:
        raise ValueError(f"the low bound {low_high[0]:g} is above the high bound {low_high[1]:g}: give [low, high]")
    return low_high


class ObjectRandomization(Model):
    """How a trial changes one object of the task: offsets of its pose, a size scale, its mass and friction."""

    x: RangeValue | None = Field(default=None, description="Offset along x of the pose's frame [m]: [low, high].")
    y: RangeValue | None = Field(default=None, description="Offset along y of the pose's frame [m]: [low, high].")
    z: RangeValue | None = Field(default=None, description="Offset along z of the pose's frame [m]: [low, high].")
    yaw: RangeValue | None = Field(
        default=None, description="Turn about z of the pose's frame [rad]: [low, high]."
    )
    size_scale: PosRangeValue | None = Field(
        default=None, description="Factor on every size (extents, radius, length, mesh scale): [low, high] > 0."
    )
    mass: PosRangeValue | None = Field(default=None, description="Mass [kg]: [low, high] > 0 (free objects only).")
    friction: PosRangeValue | None = Field(default=None, description="Sliding friction: [low, high] > 0.")

    _ranges = field_validator("x", "y", "z", "yaw", "size_scale", "mass", "friction")(_ordered)


class TaskRandomization(Model):
    """How a trial changes the task's planning settings (its `planning.plan_request_params` and IK solver)."""

    planner: Annotated[list[Name], Field(min_length=1)] | None = Field(
        default=None, description="Planner ids to choose from (planner configs, OMPL types, PTP, LIN)."
    )
    planning_time: PosRangeValue | None = Field(default=None, description="Planning time per attempt [s].")
    max_velocity_scaling_factor: ScaleRangeValue | None = Field(default=None, description="In (0, 1].")
    max_acceleration_scaling_factor: ScaleRangeValue | None = Field(default=None, description="In (0, 1].")
    ik_solver: Annotated[list[SolverName], Field(min_length=1)] | None = Field(
        default=None, description="Kinematics solver plugins of the arm group to choose from."
    )

    _ranges = field_validator("planning_time", "max_velocity_scaling_factor", "max_acceleration_scaling_factor")(
        _ordered
    )


class Randomize(Model):
    """What each trial draws."""

    objects: dict[Name, ObjectRandomization] = Field(
        default_factory=dict, description="Per object of the task (by name)."
    )
    task: TaskRandomization = Field(default_factory=TaskRandomization, description="Planning settings.")


class Matrix(Model):
    """Named alternatives; every combination is a cell, and every cell runs the same randomized draws."""

    planner: Annotated[list[Name], Field(min_length=1)] | None = None
    planning_time: Annotated[list[PosFloat], Field(min_length=1)] | None = None
    max_velocity_scaling_factor: Annotated[list[Annotated[Float, Field(gt=0, le=1)]], Field(min_length=1)] | None = (
        None
    )
    max_acceleration_scaling_factor: (
        Annotated[list[Annotated[Float, Field(gt=0, le=1)]], Field(min_length=1)] | None
    ) = None
    ik_solver: Annotated[list[SolverName], Field(min_length=1)] | None = None


class Sweep(Model):
    """A sweep: `trials` randomized runs of a task (or several), in every cell of a matrix."""

    name: Name | None = Field(default=None, description="Sweep name (default: the file name).")
    description: Str | None = Field(default=None, description="What the sweep measures.")
    task: Str | None = Field(default=None, min_length=1, description="The task file (relative to this file).")
    tasks: Annotated[list[Annotated[Str, Field(min_length=1)]], Field(min_length=1)] | None = Field(
        default=None, description="Several task files (relative to this file); each runs every trial."
    )
    trials: PosInt = Field(description="Randomized trials per task and cell.")
    seed: Annotated[int, Field(ge=0, strict=True)] = Field(
        default=0, description="Master seed: trial i draws from (seed, i) alone."
    )
    randomize: Randomize = Field(default_factory=Randomize, description="What each trial draws.")
    matrix: Matrix = Field(default_factory=Matrix, description="Cells: the cross product of these alternatives.")

    @model_validator(mode="after")
    def _one_task_key(self) -> Sweep:
        if (self.task is None) == (self.tasks is None):
            raise ValueError("give either `task:` (one task file) or `tasks:` (a list of task files)")
        for key in TASK_PARAMETERS:
            if getattr(self.matrix, key) is not None and getattr(self.randomize.task, key) is not None:
                raise ValueError(f"'{key}' is both randomized and in the matrix: keep one of them")
        return self

    @property
    def task_files(self) -> tuple[str, ...]:
        return (self.task,) if self.task is not None else tuple(self.tasks or ())


__all__ = ["TASK_PARAMETERS", "Matrix", "ObjectRandomization", "Randomize", "Sweep", "TaskRandomization"]
