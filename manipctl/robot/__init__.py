"""Robots: descriptions read from robot.yaml + URDF + SRDF, and (in model.py) the pinocchio model."""
