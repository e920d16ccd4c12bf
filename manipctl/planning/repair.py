"""Timed trajectories that stay collision-free: time a checked path, re-check what will be executed, repair.

The timed path blends the corners of the waypoint polyline (within `path_tolerance`, 1e-3 rad, see
`manipctl.planning.timing`), so it is not the path the planner checked. Where a blend cuts a corner into an
obstacle, the corner is pinned: two waypoints are added on its segments, a quarter of the blend's half-length
from it, which shrinks that blend (and how far it leaves the polyline) eightfold; the path is then re-timed and
re-checked, a bounded number of times. The straight parts are the polyline itself, so a collision there is the
planner's, not the timing's, and is reported as such.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from manipctl.failures import FailureReason
from manipctl.planning.collision import CollisionWorld, interpolate_path
from manipctl.planning.timing import (
    DEFAULT_PATH_TOLERANCE,
    BlendedPolyline,
    TimingFailure,
    drop_duplicates,
    polyline_distance,
    time_parameterize,
)
from manipctl.robot.model import Group
from manipctl.trajectory import JointPath, Trajectory

DEFAULT_MAX_REPAIRS = 6
"""Rounds of corner pinning before giving up (each shrinks the offending blends eightfold)."""
TIMED_PLAN_ATTEMPTS = 3
"""Plans tried for one joint-space query whose timed trajectory still collides after repair."""
CHECK_STEP = 0.01
"""Resolution [rad] at which the timed samples are checked (as the planner's response check)."""
_ON_PATH = 1e-9
"""States closer than this [rad] to a checked path are on it."""

SampleCheck = Callable[[np.ndarray], "SampleCollisions | None"]
"""Checks timed samples (shape (n, dof), the group's joints): the collisions found, or None."""


@dataclass(frozen=True)
class SampleCollisions:
    """Where timed samples collide: the sample intervals (i: between sample i and i + 1) and what touches."""

    intervals: np.ndarray
    message: str


@dataclass(frozen=True)
class RepairedTrajectory:
    """A timed trajectory whose samples were checked collision-free, and how many repair rounds it took."""

    trajectory: Trajectory
    repairs: int
    pinned: int
    """Corners pinned in all."""


def sample_checker(
    world: CollisionWorld,
    group: Group,
    q_base: np.ndarray,
    step: float = CHECK_STEP,
    *,
    checked: np.ndarray | None = None,
) -> SampleCheck:
    """A SampleCheck on `world`, the joints outside the group held at `q_base`, states at most `step` apart.

    `checked`: the waypoints (group joints) of a path already checked at `step`; only the states that leave it
    (the corner blends) are checked again."""
    base = np.asarray(q_base, dtype=float)
    polyline = None if checked is None else drop_duplicates(np.asarray(checked, dtype=float))

    def check(q: np.ndarray) -> SampleCollisions | None:
        states_q, segment_of = interpolate_path(np.asarray(q, dtype=float), step)
        keep = np.arange(len(states_q))
        if polyline is not None and len(polyline) >= 2:
            segments = np.tile(np.arange(len(polyline) - 1), (len(states_q), 1))
            keep = np.flatnonzero(polyline_distance(states_q, polyline, segments) > _ON_PATH)
            if len(keep) == 0:
                return None
        states = np.repeat(base[None, :], len(keep), axis=0)
        states[:, group.q_indices] = states_q[keep]
        segment_of = segment_of[keep]
        bad = world.in_collision_batch(states)
        if not bad.any():
            return None
        first = int(np.argmax(bad))
        return SampleCollisions(np.unique(segment_of[bad]), world.check(states[first]).describe())

    return check


def pin_corners(waypoints: np.ndarray, points: np.ndarray, path_tolerance: float) -> tuple[np.ndarray, int]:
    """Waypoints with the blended corners nearest to `points` (shape (m, dof)) pinned; how many were pinned.

    A point is attributed to the nearest corner that has a blend, if it lies within that blend's reach."""
    if len(waypoints) < 3:
        return waypoints, 0
    blended = BlendedPolyline(waypoints, path_tolerance)
    half = blended.blend_half_lengths
    corners = np.flatnonzero(half > 0.0)
    if len(corners) == 0:
        return waypoints, 0
    chosen: set[int] = set()
    for p in points:
        distance = np.linalg.norm(waypoints[corners] - p, axis=1)
        k = int(np.argmin(distance))
        # a sample on a blend is within its half-length of the corner (the blend's ends are that far)
        if distance[k] <= 1.5 * half[corners[k]]:
            chosen.add(int(corners[k]))
    if not chosen:
        return waypoints, 0
    out: list[np.ndarray] = []
    for i, w in enumerate(waypoints):
        if i in chosen:
            a = 0.25 * half[i]
            before = waypoints[i - 1] - w
            after = waypoints[i + 1] - w
            out.append(w + a * before / np.linalg.norm(before))
            out.append(w)
            out.append(w + a * after / np.linalg.norm(after))
        else:
            out.append(w)
    return np.array(out), len(chosen)


def time_collision_free(
    path: JointPath,
    group: Group,
    velocity_scaling: float,
    acceleration_scaling: float,
    check: SampleCheck,
    *,
    max_repairs: int = DEFAULT_MAX_REPAIRS,
    path_tolerance: float = DEFAULT_PATH_TOLERANCE,
) -> RepairedTrajectory | TimingFailure:
    """Time `path` (`time_parameterize`) and check the samples with `check`; pin the corners whose blends
    collide and re-time, at most `max_repairs` times. TimingFailure (INVALID_PATH) when it still collides."""
    waypoints = drop_duplicates(np.asarray(path.waypoints, dtype=float))
    pinned = 0
    repairs = 0
    while True:
        timed = time_parameterize(JointPath(path.joint_names, waypoints), group, velocity_scaling,
                                  acceleration_scaling, path_tolerance=path_tolerance)
        if isinstance(timed, TimingFailure):
            return timed
        found = check(timed.q)
        if found is None:
            return RepairedTrajectory(timed, repairs, pinned)
        if repairs == max_repairs:
            return TimingFailure(
                FailureReason.INVALID_PATH,
                f"timed trajectory collides after {repairs} repairs ({pinned} corners pinned): {found.message}",
            )
        # both ends of each colliding interval: the corner it runs around is the nearest one
        ends = np.unique(np.concatenate([found.intervals, np.minimum(found.intervals + 1, len(timed.q) - 1)]))
        waypoints, n = pin_corners(waypoints, timed.q[ends], path_tolerance)
        if n == 0:
            return TimingFailure(
                FailureReason.INVALID_PATH,
                "timed trajectory collides away from the corner blends, where it follows the planned path "
                f"(which collides between the states the planner checked): {found.message}",
            )
        pinned += n
        repairs += 1


__all__ = [
    "CHECK_STEP",
    "DEFAULT_MAX_REPAIRS",
    "TIMED_PLAN_ATTEMPTS",
    "RepairedTrajectory",
    "SampleCheck",
    "SampleCollisions",
    "pin_corners",
    "sample_checker",
    "time_collision_free",
]
