"""Why a query failed: one reason type for inverse kinematics, planning and timing alike, so that a step can
report an IK failure and a planning failure in the same words. Below robot/ and planning/, which both
report with it."""

from __future__ import annotations

from enum import StrEnum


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


__all__ = ["FailureReason"]
