"""Robots: the pinocchio model built from a robot description (read by `manipctl.spec.description`), its
kinematic chains, IK, collision hulls and self-collision."""
