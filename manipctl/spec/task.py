"""The task file: robot + world references, objects, planning overrides, steps and success conditions."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, cast

from pydantic import Field, create_model, model_validator

from manipctl.spec.base import Int, Model, Name, Str
from manipctl.spec.conditions import Condition
from manipctl.spec.planning import PlanningConfig
from manipctl.spec.scene import Camera, FrameSpec, MoveItScene, Region, SceneObject, World
from manipctl.spec.steps.base import StepModel
from manipctl.spec.steps.registry import STEPS


class StepEntryBase(Model):
    """One entry of `steps`: an optional `name` plus exactly one step type as the other key."""

    name: Name | None = Field(default=None, description="A unique name for reports and errors.")

    @model_validator(mode="after")
    def _exactly_one(self) -> StepEntryBase:
        given = [k for k in STEPS if getattr(self, k, None) is not None]
        if len(given) != 1:
            listing = ", ".join(STEPS)
            if given:
                raise ValueError(f"a step has exactly one type, got {len(given)}: {', '.join(given)}")
            raise ValueError(f"missing step type: one of {listing}")
        return self

    @property
    def kind(self) -> str:
        """The step type (a key of STEPS)."""
        return next(k for k in STEPS if getattr(self, k, None) is not None)

    @property
    def body(self) -> StepModel:
        """The validated step model."""
        return cast(StepModel, getattr(self, self.kind))

    @property
    def label(self) -> str:
        return self.name or self.kind


def _step_entry_model() -> type[StepEntryBase]:
    # Absent step types default to None, but an explicit `move: null` (`- move:` with nothing after it) is an
    # error at that key rather than "missing step type": the annotation is not Optional.
    fields: dict[str, Any] = {
        name: (spec.model, Field(default=None, description=spec.summary)) for name, spec in STEPS.items()
    }
    model = create_model("StepEntry", __base__=StepEntryBase, __doc__=StepEntryBase.__doc__, **fields)
    return model


if TYPE_CHECKING:
    StepEntry = StepEntryBase
else:
    StepEntry = _step_entry_model()


def _step_entry_schema(schema: dict[str, Any]) -> None:
    for name in STEPS:
        schema["properties"][name].pop("default", None)
    schema["oneOf"] = [{"required": [name]} for name in STEPS]


StepEntry.model_config["json_schema_extra"] = _step_entry_schema
StepEntry.model_rebuild(force=True)


class Task(Model):
    """A manipulation task."""

    name: Name = Field(description="Task name.")
    description: Str | None = Field(default=None, description="What the task does.")
    robot: Str = Field(min_length=1, description="A robot name under robots/ or a path to a robot.yaml.")
    world: Str | MoveItScene | World = Field(
        default="empty",
        description="A world name under worlds/, a path to a world YAML, `{moveit_scene: path}`, or a world inline.",
    )
    seed: Int = Field(default=0, ge=0, description="Seed of every random choice (IK restarts, planners, sampling).")
    planning: PlanningConfig | None = Field(default=None, description="Overrides of the robot's planning defaults.")
    objects: dict[Name, SceneObject] = Field(default_factory=dict, description="Task objects by name.")
    regions: dict[Name, Region] = Field(default_factory=dict, description="Named regions (drop zones, ...).")
    frames: dict[Name, FrameSpec] = Field(default_factory=dict, description="Static frames by name.")
    cameras: dict[Name, Camera] = Field(default_factory=dict, description="Cameras by name.")
    steps: list[StepEntry] = Field(min_length=1, description="The steps, run in order.")
    success: list[Condition] = Field(default_factory=list, description="Conditions checked at the end.")


__all__ = ["StepEntry", "StepEntryBase", "Task"]
