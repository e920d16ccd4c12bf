"""Grasp candidates: sampled from an object's shape (`candidates.py`) or detected (`manipctl.perception`)."""
