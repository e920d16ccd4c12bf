"""The grasp candidate records shared by the grasp planner, the grasp detector, the `pick` step, the run and its log.

Kept free of heavy imports (numpy only), at the bottom of the layers, so that the run, perception, grasping and the
recorder can all depend on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

GraspSource = Literal["planner", "detected"]


@dataclass(frozen=True)
class GraspCandidate:
    """One grasp: where the TCP goes, how wide the jaws must open, and how good it is.

    `T_world_tcp` is a 4x4 homogeneous transform [m] of the TCP at the grasp (jaws around the object, not yet
    closed); the pre-grasp is `pre_grasp` [m] back along the TCP's approach axis (robot.yaml `tcp.approach_axis`).
    """

    T_world_tcp: np.ndarray
    """4x4 pose of the TCP at the grasp, world frame [m]."""
    width: float
    """Object extent between the jaws at this grasp [m] (the jaws must open wider than this)."""
    score: float
    """Quality in [0, 1], higher is better."""
    source: GraspSource
    """`planner` (sampled from the object's shape) or `detected` (from a depth camera)."""
    label: str = ""
    """Short description for messages, e.g. `top yaw=0.79` or `side az=1.57`."""
    pre_grasp: float = 0.1
    """Pre-grasp distance along the approach axis [m]."""

    def __post_init__(self) -> None:
        T = np.asarray(self.T_world_tcp, dtype=float)
        if T.shape != (4, 4):
            raise ValueError(f"T_world_tcp must be 4x4, got shape {T.shape}")
        object.__setattr__(self, "T_world_tcp", T)
        if not 0.0 <= self.score <= 1.0:
            raise ValueError(f"score must be in [0, 1], got {self.score}")
        if self.width < 0.0:
            raise ValueError(f"width must be >= 0, got {self.width}")

    @property
    def position(self) -> np.ndarray:
        """TCP position at the grasp, world frame [m]."""
        return np.asarray(self.T_world_tcp[:3, 3], dtype=float)

    @property
    def rotation(self) -> np.ndarray:
        """TCP orientation at the grasp, world frame."""
        return np.asarray(self.T_world_tcp[:3, :3], dtype=float)


CandidateStatus = Literal["feasible", "rejected", "unchecked", "executed", "failed", "untried"]
"""What became of a pick's candidate: ranked `feasible` or `rejected` (with why), or sampled but `unchecked`
(enough feasible ones were found first); then `executed`, `failed` (an attempt that did not work, with why) or
`untried` (the pick ended before it)."""


@dataclass(frozen=True)
class CandidateState:
    """One candidate of a pick and what became of it."""

    candidate: GraspCandidate
    status: CandidateStatus
    reason: str = ""
    """Why it was rejected or failed (empty otherwise)."""


@dataclass(frozen=True)
class PickCandidates:
    """The candidates of a `pick` step, for the log: once ranked, once the pick is finished."""

    object: str | None
    """The object to pick (None: detected grasps on whichever object is nearest)."""
    source: GraspSource
    origin: str
    """Where they came from, e.g. `16 sampled` or `10 detected`."""
    candidates: tuple[CandidateState, ...]
    """Feasible ones first (in the order they are tried), then the rejected ones, then the unchecked ones."""
    finished: bool

    @property
    def executed(self) -> int | None:
        """Index of the executed candidate, if one was."""
        return next((i for i, c in enumerate(self.candidates) if c.status == "executed"), None)


__all__ = ["CandidateState", "CandidateStatus", "GraspCandidate", "GraspSource", "PickCandidates"]
