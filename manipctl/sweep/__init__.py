"""`manipctl sweep`: a task run many times with randomized objects and settings, on local cores or on Ray
(`engine.run_sweep`; the sweep file and its trials: `trials`)."""
