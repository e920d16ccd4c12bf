"""Typed results shared by the planners."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from manipctl.planning.bounds import JointClamp


class FailureReason(StrEnum):
    """Why a planning query failed."""

    OUT_OF_REACH = "out_of_reach"
    JOINT_LIMITS = "joint_limits"
    COLLISION = "collision"
    TIMEOUT = "timeout"
    START_IN_COLLISION = "start_in_collision"
    START_OUT_OF_BOUNDS = "start_out_of_bounds"
    GOAL_IN_COLLISION = "goal_in_collision"
    GOAL_OUT_OF_BOUNDS = "goal_out_of_bounds"
    NO_SOLUTION = "no_solution"
    INVALID_PATH = "invalid_path"
    CARTESIAN_FRACTION = "cartesian_fraction"


@dataclass(frozen=True)
class JointPath:
    """A geometric path: waypoints of the group's joints, no timing. `waypoints` has shape (n, dof)."""

    joint_names: tuple[str, ...]
    waypoints: np.ndarray

    def __post_init__(self) -> None:
        if self.waypoints.ndim != 2 or self.waypoints.shape[1] != len(self.joint_names):
            raise ValueError("waypoints must have shape (n, len(joint_names))")

    @property
    def start(self) -> np.ndarray:
        return np.asarray(self.waypoints[0])

    @property
    def goal(self) -> np.ndarray:
        return np.asarray(self.waypoints[-1])

    def length(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1)))


@dataclass(frozen=True)
class Trajectory:
    """A time-parameterized joint trajectory sampled at times `t` (shape (n,)); q/qd/qdd have shape (n, dof)."""

    joint_names: tuple[str, ...]
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    def to_json(self) -> dict[str, object]:
        return {
            "joint_names": list(self.joint_names),
            "points": [
                {"t": float(t), "q": q.tolist(), "qd": qd.tolist(), "qdd": qdd.tolist()}
                for t, q, qd, qdd in zip(self.t, self.q, self.qd, self.qdd, strict=True)
            ],
        }


@dataclass(frozen=True)
class PlanSuccess:
    """A planning query that succeeded."""

    path: JointPath
    planner: str
    planning_time: float
    """Wall time spent planning [s]."""
    details: dict[str, float] = field(default_factory=dict)
    start_clamp: tuple[JointClamp, ...] = ()
    """Start joints that were a little outside their limits and clamped onto them (MoveIt's CheckStartStateBounds)."""


@dataclass(frozen=True)
class PlanFailure:
    """A planning query that failed, with a reason a user can act on."""

    reason: FailureReason
    message: str
    planning_time: float = 0.0


PlanResult = PlanSuccess | PlanFailure

__all__ = ["FailureReason", "JointPath", "PlanFailure", "PlanResult", "PlanSuccess", "Trajectory"]
