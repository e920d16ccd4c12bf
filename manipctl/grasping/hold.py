"""Force-controlled closing and hold verification (seed 000's ForceGrasp and its production notes).

`close_to_force` closes the jaws with an actuator effort limit and corrects that limit from the measured finger
contact force until the force is within `tolerance` of the target (a stalled position servo squeezes with its
effort limit, but friction and the finger coupling make the contact force differ from it on some grippers).
`hold_state` measures how the object sits in the hand (`manipctl.sim.hold`), a step error when it cannot.
"""

from __future__ import annotations

from dataclasses import dataclass

from manipctl.runtime import RunContext, StepError
from manipctl.sim.hold import HoldState, measure_hold

FULLY_CLOSED = "gripper fully closed: object missed or too small"
CLOSED_WIDTH = 1e-3
"""Jaw gap below which the gripper counts as fully closed [m]."""


@dataclass(frozen=True)
class ForceGraspResult:
    """How a force-controlled close ended."""

    force: float
    """Measured sum of the finger normal forces on the object (on anything, without an object) [N]."""
    width: float
    """Jaw gap [m]."""
    effort: float
    """Final actuator effort limit [N or N m]."""
    fully_closed: bool
    """The jaws closed completely: nothing (or something thinner than CLOSED_WIDTH) between them."""
    duration: float
    """Simulated time spent [s]."""


def close_to_force(
    ctx: RunContext,
    obj: str | None,
    target: float,
    max_effort: float,
    *,
    tolerance: float = 0.1,
    iterations: int = 4,
    settle: float = 0.2,
) -> ForceGraspResult:
    """Close until the finger contact force on `obj` (or on anything) is `target` [N] +- `tolerance` (fraction).

    The effort limit starts at the target and is rescaled by target / measured after each settle [s], never above
    `max_effort`. Stops early when the jaws close completely.
    """
    if target > max_effort:
        raise StepError(f"target force {target:.1f} N exceeds max_effort {max_effort:.1f} N")
    effort = target
    duration = 0.0
    force = 0.0
    for _ in range(iterations):
        result = ctx.sim.move_gripper(0.0, effort)
        ctx.sim.step(settle)
        duration += result.duration + settle
        width = ctx.sim.gripper_width() or 0.0
        force = ctx.sim.gripper_force(obj) or 0.0
        if width < CLOSED_WIDTH:
            return ForceGraspResult(force, width, effort, True, duration)
        if force > 0.0 and abs(force - target) <= tolerance * target:
            break
        new_effort = min(max_effort, effort * target / force) if force > 0.0 else min(max_effort, 2.0 * effort)
        if abs(new_effort - effort) < 1e-6:
            break
        effort = new_effort
    width = ctx.sim.gripper_width() or 0.0
    return ForceGraspResult(force, width, effort, width < CLOSED_WIDTH, duration)


def hold_state(ctx: RunContext, obj: str) -> HoldState:
    """Measure object `obj` in the hand now (`manipctl.sim.hold.measure_hold` at the current TCP pose)."""
    if ctx.sim.scene.gripper is None:
        raise StepError("the robot has no gripper")
    if obj not in ctx.sim.scene.objects:
        raise StepError(f"unknown object '{obj}'")
    return measure_hold(ctx.sim, obj, ctx.tcp_world())


__all__ = [
    "CLOSED_WIDTH",
    "FULLY_CLOSED",
    "ForceGraspResult",
    "close_to_force",
    "hold_state",
]
