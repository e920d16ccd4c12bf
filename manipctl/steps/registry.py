"""The handler of every step type: `HANDLERS` maps each name of `manipctl.spec.steps.registry.STEPS` to the
function that carries the step out on the run context."""

from __future__ import annotations

from typing import Any, Protocol

from manipctl.runtime import RunContext, StepOutcome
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


class StepHandler(Protocol):
    """Carry out one step on the run context; raise StepError when it cannot be done."""

    def __call__(self, step: Any, ctx: RunContext, label: str, /) -> StepOutcome: ...


HANDLERS: dict[str, StepHandler] = {
    "move": move.run,
    "move_relative": move_relative.run,
    "cartesian": cartesian.run,
    "approach": approach.run,
    "descend": descend.run,
    "grasp": grasp.run,
    "retreat": retreat.run,
    "place": place.run,
    "release": release.run,
    "gripper": gripper.run,
    "attach": attach.run,
    "detach": detach.run,
    "allow_collision": allow_collision.run,
    "add_object": add_object.run,
    "remove_object": remove_object.run,
    "wait": wait.run,
    "check": check.run,
    "detect_grasps": detect_grasps.run,
    "pick": pick.run,
}


__all__ = ["HANDLERS", "StepHandler"]
