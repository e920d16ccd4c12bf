"""`manipctl bench grasp`: which object a task grasps, moving it, and the report's text.

The trials themselves run on the sweep engine (manipctl/sweep/grasp.py): trial i moves the object by up to
+-`position` [m] in x and y and turns it by up to +-`yaw` [rad] about z, drawn from (seed, i) alone, so its
outcome never depends on the number of worker processes.
"""

from __future__ import annotations

import math
from typing import Any

from manipctl.errors import UserError

_GRASP_STEPS = ("pick", "approach", "descend", "grasp")


def target_object(data: dict[str, Any]) -> str:
    """The object the task grasps: that of its first pick/approach/descend/grasp step, else its first free one."""
    for step in data.get("steps") or []:
        if isinstance(step, dict):
            for kind in _GRASP_STEPS:
                body = step.get(kind)
                if isinstance(body, dict) and isinstance(body.get("object"), str):
                    return str(body["object"])
    for name, obj in (data.get("objects") or {}).items():
        if isinstance(obj, dict) and not obj.get("static", False):
            return str(name)
    raise UserError("the task has no object to randomize: give --object")


def randomized(data: dict[str, Any], obj: str, dx: float, dy: float, dyaw: float) -> dict[str, Any]:
    """The task with object `obj` moved by (dx, dy) [m] and turned by dyaw [rad] about z of its pose frame."""
    objects = dict(data.get("objects") or {})
    if obj not in objects:
        raise UserError(f"'{obj}' is not an object of the task")
    o = dict(objects[obj])
    pose = dict(o.get("pose") or {})
    xyz = [float(v) for v in pose.get("xyz", (0.0, 0.0, 0.0))]
    pose["xyz"] = [xyz[0] + dx, xyz[1] + dy, xyz[2]]
    if "quat_xyzw" in pose:
        x, y, z, w = (float(v) for v in pose["quat_xyzw"])
        c, s = math.cos(dyaw / 2), math.sin(dyaw / 2)
        # q_z(dyaw) * q: a turn about the frame's z axis
        pose["quat_xyzw"] = [c * x - s * y, c * y + s * x, c * z + s * w, c * w - s * z]
    else:
        # rpy is R = Rz(yaw) Ry(pitch) Rx(roll): adding to yaw turns about the frame's z axis
        rpy = [float(v) for v in pose.get("rpy", (0.0, 0.0, 0.0))]
        pose["rpy"] = [rpy[0], rpy[1], rpy[2] + dyaw]
        pose.pop("orientation", None)
        pose.pop("yaw", None)
    o["pose"] = pose
    objects[obj] = o
    return {**data, "objects": objects}


def format_grasp_bench(result: dict[str, Any]) -> str:
    lines = [
        f"task {result['task']}: {result['successes']}/{result['trials']} succeeded "
        f"({100.0 * result['success_rate']:.1f} %), object '{result['object']}' randomized, seed {result['seed']}"
    ]
    for reason, count in result["failures"].items():
        lines.append(f"  {count} x {reason}")
    return "\n".join(lines)


__all__ = ["format_grasp_bench", "randomized", "target_object"]
