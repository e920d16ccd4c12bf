"""Typed results shared by the planners (`FailureReason` lives below planning/, in `manipctl.failures`;
importable from here too)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from manipctl.failures import FailureReason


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


@dataclass(frozen=True)
class PlanFailure:
    """A planning query that failed, with a reason a user can act on."""

    reason: FailureReason
    message: str
    planning_time: float = 0.0


PlanResult = PlanSuccess | PlanFailure

__all__ = ["FailureReason", "JointPath", "PlanFailure", "PlanResult", "PlanSuccess", "Trajectory"]
