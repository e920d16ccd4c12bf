"""`check`: assert a condition on the world in the middle of a task."""

from __future__ import annotations

from manipctl.spec.conditions import Condition
from manipctl.spec.steps.base import StepModel


class Check(StepModel, Condition):
    """Assert a condition on the simulated world now; the run fails here if it does not hold."""
