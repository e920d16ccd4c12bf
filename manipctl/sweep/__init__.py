"""`manipctl sweep`: a task run many times with randomized objects and settings, on local cores or on Ray."""

from manipctl.sweep.engine import SweepOptions, SweepOutcome, run_sweep
from manipctl.sweep.trials import SweepPlan, TrialJob, draw, load_sweep, matrix_cells

__all__ = ["SweepOptions", "SweepOutcome", "SweepPlan", "TrialJob", "draw", "load_sweep", "matrix_cells", "run_sweep"]
