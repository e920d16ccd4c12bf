"""The one list of step types. Validation, the JSON Schema, `manipctl steps` and the docs derive from it."""

from __future__ import annotations

from dataclasses import dataclass

from manipctl.steps.add_object import AddObject
from manipctl.steps.allow_collision import AllowCollision
from manipctl.steps.approach import Approach
from manipctl.steps.attach import Attach
from manipctl.steps.base import MotionOptions, StepModel
from manipctl.steps.cartesian import Cartesian
from manipctl.steps.check import Check
from manipctl.steps.descend import Descend
from manipctl.steps.detach import Detach
from manipctl.steps.detect_grasps import DetectGrasps
from manipctl.steps.grasp import Grasp
from manipctl.steps.gripper import Gripper
from manipctl.steps.move import Move
from manipctl.steps.move_relative import MoveRelative
from manipctl.steps.pick import Pick
from manipctl.steps.place import Place
from manipctl.steps.release import Release
from manipctl.steps.remove_object import RemoveObject
from manipctl.steps.retreat import Retreat
from manipctl.steps.wait import Wait


@dataclass(frozen=True)
class StepSpec:
    """A registered step type."""

    name: str
    model: type[StepModel]

    @property
    def summary(self) -> str:
        doc = (self.model.__doc__ or "").strip()
        return doc.splitlines()[0] if doc else ""


def _spec(name: str, model: type[StepModel]) -> tuple[str, StepSpec]:
    return name, StepSpec(name, model)


STEPS: dict[str, StepSpec] = dict(
    [
        _spec("move", Move),
        _spec("move_relative", MoveRelative),
        _spec("cartesian", Cartesian),
        _spec("approach", Approach),
        _spec("descend", Descend),
        _spec("grasp", Grasp),
        _spec("retreat", Retreat),
        _spec("place", Place),
        _spec("release", Release),
        _spec("gripper", Gripper),
        _spec("attach", Attach),
        _spec("detach", Detach),
        _spec("allow_collision", AllowCollision),
        _spec("add_object", AddObject),
        _spec("remove_object", RemoveObject),
        _spec("wait", Wait),
        _spec("check", Check),
        _spec("detect_grasps", DetectGrasps),
        _spec("pick", Pick),
    ]
)


def markdown_table() -> str:
    """The step table of the README: type, summary, and the keys each step takes."""
    lines = ["| step | what it does | keys |", "| --- | --- | --- |"]
    for name, spec in STEPS.items():
        common = MotionOptions.model_fields if issubclass(spec.model, MotionOptions) else {}
        keys = ", ".join(f"`{f.alias or k}`" for k, f in spec.model.model_fields.items() if k not in common)
        if common:
            keys += ", + planning overrides"
        shorthand = f" (shorthand: `{name}: <{spec.model.shorthand}>`)" if spec.model.shorthand else ""
        lines.append(f"| `{name}` | {spec.summary}{shorthand} | {keys} |")
    return "\n".join(lines) + "\n"


__all__ = ["STEPS", "StepSpec", "markdown_table"]
