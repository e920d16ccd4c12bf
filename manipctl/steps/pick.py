"""`pick`: grasp an object, trying ranked candidates until one works."""

from __future__ import annotations

from manipctl.grasping.execute import PickTolerances, pick_object
from manipctl.runtime import RunContext, StepOutcome
from manipctl.spec.steps.pick import Pick

SLIP_TOLERANCE = 0.005
"""Largest move of the object in the hand during the lift that still counts as a firm grasp [m]."""
DISTURBED_TOLERANCE = 0.01
"""A failed attempt that moved the object farther than this [m] ends the pick: the candidates are stale."""


def run(step: Pick, ctx: RunContext, label: str) -> StepOutcome:
    """Rank the candidates, then try them in order until approach, descend, grasp and lift all succeed.

    Every attempt starts from wherever the previous one left the robot. A failed attempt that got past the
    pre-grasp is undone before the next: the gripper reopens, a held object is let go and the TCP goes straight
    back to the pre-grasp. When that retreat fails, or the failed attempt moved the object more than
    DISTURBED_TOLERANCE, the pick stops: the remaining candidates were computed for the old object pose.
    The step message lists every rejected candidate with its reason.
    """
    return pick_object(step, ctx, label, PickTolerances(slip=SLIP_TOLERANCE, disturbed=DISTURBED_TOLERANCE))
