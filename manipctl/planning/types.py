"""Typed results shared by the planners (their failure reasons and paths: `manipctl.failures`,
`manipctl.trajectory`, below planning/)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from manipctl.failures import FailureReason
from manipctl.trajectory import JointPath

if TYPE_CHECKING:
    from manipctl.planning.bounds import JointClamp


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

__all__ = ["PlanFailure", "PlanResult", "PlanSuccess"]
