"""`cartesian`: a straight-line path through TCP waypoints."""

from __future__ import annotations

from typing import TYPE_CHECKING

from pydantic import Field

from manipctl.spec.base import Bool
from manipctl.spec.poses import Pose
from manipctl.steps.base import CartesianOptions, MotionOptions, StepOutcome, fmt_xyz

if TYPE_CHECKING:
    from manipctl.runtime import RunContext


class Cartesian(MotionOptions, CartesianOptions):
    """Follow TCP waypoints in straight lines (MoveIt's compute_cartesian_path), failing below `min_fraction`."""

    waypoints: list[Pose] = Field(min_length=1, description="TCP waypoints (orientation default: keep the current).")
    relative: Bool = Field(
        default=False, description="Waypoints are offsets from the start TCP pose (in `pose.frame` axes)."
    )
    avoid_collisions: Bool = Field(default=True, description="Stop the path at the first colliding state.")


def run(step: Cartesian, ctx: RunContext, label: str) -> StepOutcome:
    """Waypoints (absolute, or offsets from the start TCP pose) joined by straight lines."""
    group = ctx.group(step.group)
    T_start = ctx.tcp_world()
    if step.relative:
        waypoints = [
            ctx.offset_tcp(wp.xyz, wp.rpy or (0.0, 0.0, 0.0), wp.frame, T_start)
            for wp in step.waypoints
        ]
    else:
        waypoints = [ctx.pose_target(wp, default=T_start.rotation) for wp in step.waypoints]
    result = ctx.move_line(label, waypoints, group, step, step, avoid_collisions=step.avoid_collisions)
    return result.outcome(f"{len(waypoints)} waypoints, TCP at {fmt_xyz(waypoints[-1].translation)}")
