"""How wide an object is along a direction: what a parallel gripper closes across."""

from __future__ import annotations

import math

import numpy as np

from manipctl.spec.scene import BoxObject, CylinderObject, SceneObject, SphereObject


def extent_along(obj: SceneObject, R_world_object: np.ndarray, axis_world: np.ndarray) -> float:
    """Width [m] of `obj` along the unit vector `axis_world` (0 for meshes, whose width is unknown here)."""
    local = np.asarray(R_world_object, dtype=float).T @ np.asarray(axis_world, dtype=float)
    if isinstance(obj, BoxObject):
        return float(np.sum(np.abs(local) * np.asarray(obj.size)))
    if isinstance(obj, CylinderObject):
        radial = math.hypot(float(local[0]), float(local[1]))
        return float(2 * obj.radius * radial + obj.length * abs(float(local[2])))
    if isinstance(obj, SphereObject):
        return 2 * obj.radius
    return 0.0
