"""The one list of step types: name, model and what kind of step each is. The task document (`spec.task`),
the JSON Schema, `manipctl steps` and the README's step table derive from it; the handler of each type is
registered in `manipctl.steps.registry`."""

from __future__ import annotations

from dataclasses import dataclass

from manipctl.spec.steps import (
    add_object,
    allow_collision,
    approach,
    attach,
    cartesian,
    check,
    descend,
    detach,
    detect_grasps,
    grasp,
    gripper,
    move,
    move_relative,
    pick,
    place,
    release,
    remove_object,
    retreat,
    wait,
)
from manipctl.spec.steps.base import MotionOptions, StepModel


@dataclass(frozen=True)
class StepSpec:
    """A registered step type: its model and what kind of step it is, which the interpreter reads instead of
    knowing step types by name."""

    name: str
    model: type[StepModel]
    moves_arm: bool = False
    """The step plans and executes an arm motion of its own: a support left allowed for the lift after a
    grasp is forbidden again once it has run."""
    keeps_released: bool = False
    """An object released just before may still touch the opened fingers during this step (the contact stays
    allowed; any other step forbids it again first)."""

    @property
    def summary(self) -> str:
        doc = (self.model.__doc__ or "").strip()
        return doc.splitlines()[0] if doc else ""


def _spec(name: str, model: type[StepModel], *, moves_arm: bool = False,
          keeps_released: bool = False) -> tuple[str, StepSpec]:
    return name, StepSpec(name, model, moves_arm, keeps_released)


STEPS: dict[str, StepSpec] = dict(
    [
        _spec("move", move.Move, moves_arm=True),
        _spec("move_relative", move_relative.MoveRelative, moves_arm=True, keeps_released=True),
        _spec("cartesian", cartesian.Cartesian, moves_arm=True),
        _spec("approach", approach.Approach, moves_arm=True),
        _spec("descend", descend.Descend, moves_arm=True),
        _spec("grasp", grasp.Grasp),
        _spec("retreat", retreat.Retreat, moves_arm=True, keeps_released=True),
        _spec("place", place.Place, moves_arm=True),
        _spec("release", release.Release),
        _spec("gripper", gripper.Gripper, keeps_released=True),
        _spec("attach", attach.Attach),
        _spec("detach", detach.Detach),
        _spec("allow_collision", allow_collision.AllowCollision),
        _spec("add_object", add_object.AddObject),
        _spec("remove_object", remove_object.RemoveObject),
        _spec("wait", wait.Wait, keeps_released=True),
        _spec("check", check.Check, keeps_released=True),
        _spec("detect_grasps", detect_grasps.DetectGrasps),
        _spec("pick", pick.Pick),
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
