"""`cartesian`: a straight-line path through TCP waypoints."""

from __future__ import annotations

from manipctl.runtime import RunContext, StepOutcome
from manipctl.spec.steps.base import fmt_xyz
from manipctl.spec.steps.cartesian import Cartesian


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
