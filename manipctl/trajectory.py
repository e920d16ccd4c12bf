"""Joint motions as data: a geometric path and a time-parameterized trajectory. The planners produce them,
the simulator executes them and the log records them, so they live below planning/ and sim/ (numpy only)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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


__all__ = ["JointPath", "Trajectory"]
