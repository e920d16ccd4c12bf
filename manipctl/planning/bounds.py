"""MoveIt's CheckStartStateBounds: a start state a little outside the joint limits is clamped onto them.

After a motion, a simulated (or real) arm can stop a hair outside a limit. MoveIt's request adapter clamps a start
state that is at most `start_state_max_bounds_error` (default 0.05 rad) outside and plans from there; further out
the request fails. Every planner that takes a start state (joint space, compiled, Pilz PTP and LIN, Cartesian)
applies `check_start_bounds` first.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

DEFAULT_START_STATE_MAX_BOUNDS_ERROR = 0.05
"""MoveIt's default `start_state_max_bounds_error` [rad]."""


@dataclass(frozen=True)
class JointClamp:
    """A start position outside a joint limit: the position given, and the limit it was beyond."""

    joint: str
    value: float
    """[rad] (or [m] for a prismatic joint)."""
    limit: float

    @property
    def excess(self) -> float:
        """How far outside the limit [rad]."""
        return abs(self.value - self.limit)

    def describe(self) -> str:
        return f"{self.joint} {self.value:.4f} -> {self.limit:.4f} ({self.excess:.4f} rad outside)"


@dataclass(frozen=True)
class StartClamped:
    """The start state within tolerance: `q` clamped onto the limits, and what was moved (empty: nothing)."""

    q: np.ndarray
    clamps: tuple[JointClamp, ...]

    def describe(self) -> str:
        return "start state clamped onto the joint limits: " + ", ".join(c.describe() for c in self.clamps)


@dataclass(frozen=True)
class StartOutOfBounds:
    """The start state is farther outside a limit than the tolerance allows."""

    violations: tuple[JointClamp, ...]
    tolerance: float
    """[rad]"""

    def describe(self) -> str:
        parts = [f"joint {v.joint} at {v.value:.4f} rad, limit {v.limit:.4f} ({v.excess:+.4f} outside, beyond the "
                 f"{self.tolerance:g} rad tolerance)" for v in self.violations]
        return "start state violates joint limits: " + "; ".join(parts)


REPORTED_EXCESS = 5e-5
"""Clamps smaller than this [rad or m] are applied but not reported (the report prints 4 decimals)."""


def check_start_bounds(q: np.ndarray, joint_names: Sequence[str], lower: np.ndarray, upper: np.ndarray,
                       tolerance: float = DEFAULT_START_STATE_MAX_BOUNDS_ERROR) -> StartClamped | StartOutOfBounds:
    """Clamp `q` (the group's joints, in `joint_names` order) onto [lower, upper] when no joint is more than
    `tolerance` [rad] outside; else the joints that are."""
    q = np.asarray(q, dtype=float)
    lo = np.asarray(lower, dtype=float)
    hi = np.asarray(upper, dtype=float)
    clamps: list[JointClamp] = []
    bad: list[JointClamp] = []
    # on Python floats (the same doubles): numpy's scalar indexing took 5 us of a 0.3 ms plan for seven joints
    for name, x, low, high in zip(joint_names, q.tolist(), lo.tolist(), hi.tolist(), strict=False):
        if x < low:
            entry = JointClamp(name, x, low)
        elif x > high:
            entry = JointClamp(name, x, high)
        else:
            continue
        if entry.excess < REPORTED_EXCESS:
            continue  # a numerical hair, not worth a report (np.clip below still moves it)
        (bad if entry.excess > tolerance else clamps).append(entry)
    if bad:
        return StartOutOfBounds(tuple(bad), float(tolerance))
    return StartClamped(np.clip(q, lo, hi), tuple(clamps))


__all__ = [
    "DEFAULT_START_STATE_MAX_BOUNDS_ERROR",
    "JointClamp",
    "StartClamped",
    "StartOutOfBounds",
    "check_start_bounds",
]
