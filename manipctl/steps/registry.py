"""The one list of step types. Validation, the JSON Schema, `manipctl steps` and the docs derive from it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from manipctl.steps import (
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
from manipctl.steps.base import MotionOptions, StepModel, StepOutcome

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


class StepHandler(Protocol):
    """Carry out one step on the run context; raise StepError when it cannot be done."""

    def __call__(self, step: Any, ctx: RunContext, label: str, /) -> StepOutcome: ...


@dataclass(frozen=True)
class StepSpec:
    """A registered step type: its model, its handler (None: validated, not executable yet) and what kind of
    step it is, which the interpreter reads instead of knowing step types by name."""

    name: str
    model: type[StepModel]
    handler: StepHandler | None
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


def _spec(name: str, model: type[StepModel], handler: StepHandler | None, *, moves_arm: bool = False,
          keeps_released: bool = False) -> tuple[str, StepSpec]:
    return name, StepSpec(name, model, handler, moves_arm, keeps_released)


STEPS: dict[str, StepSpec] = dict(
    [
        _spec("move", move.Move, move.run, moves_arm=True),
        _spec("move_relative", move_relative.MoveRelative, move_relative.run, moves_arm=True, keeps_released=True),
        _spec("cartesian", cartesian.Cartesian, cartesian.run, moves_arm=True),
        _spec("approach", approach.Approach, approach.run, moves_arm=True),
        _spec("descend", descend.Descend, descend.run, moves_arm=True),
        _spec("grasp", grasp.Grasp, grasp.run),
        _spec("retreat", retreat.Retreat, retreat.run, moves_arm=True, keeps_released=True),
        _spec("place", place.Place, place.run, moves_arm=True),
        _spec("release", release.Release, release.run),
        _spec("gripper", gripper.Gripper, gripper.run, keeps_released=True),
        _spec("attach", attach.Attach, attach.run),
        _spec("detach", detach.Detach, detach.run),
        _spec("allow_collision", allow_collision.AllowCollision, allow_collision.run),
        _spec("add_object", add_object.AddObject, add_object.run),
        _spec("remove_object", remove_object.RemoveObject, remove_object.run),
        _spec("wait", wait.Wait, wait.run, keeps_released=True),
        _spec("check", check.Check, check.run, keeps_released=True),
        _spec("detect_grasps", detect_grasps.DetectGrasps, detect_grasps.run),
        _spec("pick", pick.Pick, pick.run),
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
