"""`manipctl bench grasp`: a task repeated with its object's pose randomized; success rate and failure reasons.

Trial i moves the object by up to +-`position` [m] in x and y and turns it by up to +-`yaw` [rad] about z, drawn
from `numpy.random.default_rng([seed, i])`, and runs the task with run seed `seed + i`; so a trial's outcome
depends on (seed, i) only, never on the number of worker processes. Each trial runs a copy of the task written
to a temporary directory, with the references it makes to other files (robot, world, meshes, MoveIt scene)
turned into absolute paths.
"""

from __future__ import annotations

import math
import os
import re
import tempfile
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from manipctl.errors import UserError

_GRASP_STEPS = ("pick", "approach", "descend", "grasp")


@dataclass(frozen=True)
class TrialResult:
    index: int
    succeeded: bool
    reason: str
    """Failure reason ("" on success)."""


def _load(path: Path) -> dict[str, Any]:
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    if not isinstance(data, dict):
        raise UserError(f"{path}: not a task file")
    return data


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


def _absolute(ref: Any, base: Path) -> Any:
    """A file reference made absolute (names such as `panda` or `tabletop` stay names)."""
    if isinstance(ref, str) and ("/" in ref or ref.endswith((".yaml", ".yml"))) and not ref.startswith("package://"):
        return str((base / ref).resolve())
    return ref


def _absolutize(data: dict[str, Any], base: Path) -> dict[str, Any]:
    out = dict(data)
    for key in ("robot", "world"):
        out[key] = _absolute(out.get(key), base)
    world = out.get("world")
    if isinstance(world, dict):
        world = dict(world)
        if "moveit_scene" in world:
            world["moveit_scene"] = _absolute(world["moveit_scene"], base)
        world["objects"] = _absolutize_objects(world.get("objects"), base)
        out["world"] = world
    out["objects"] = _absolutize_objects(out.get("objects"), base)
    return out


def _absolutize_objects(objects: Any, base: Path) -> Any:
    if not isinstance(objects, dict):
        return objects
    return {
        n: ({**o, "file": str((base / o["file"]).resolve())} if isinstance(o, dict) and "file" in o else o)
        for n, o in objects.items()
    }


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


def _reason(report: Any) -> str:
    """A failure reason that groups alike failures (numbers replaced by N)."""
    failed = next((s for s in report.steps if s.status == "failed"), None)
    if failed is not None:
        head = re.split(r"[:(;]", failed.message, maxsplit=1)[0].strip()
        return re.sub(r"\d+(\.\d+)?", "N", f"{failed.type}: {head}")
    bad = [c.description for c in report.checks if not c.passed]
    return "check failed: " + (bad[0] if bad else "unknown")


def _trial(args: tuple[str, str, int, int, float, float]) -> TrialResult:
    task_path, obj, seed, index, position, yaw = args
    from manipctl.interpreter import RunOptions, run_task

    path = Path(task_path)
    rng = np.random.default_rng([seed, index])
    dx, dy = (float(v) for v in rng.uniform(-position, position, size=2))
    dyaw = float(rng.uniform(-yaw, yaw))
    data = _absolutize(randomized(_load(path), obj, dx, dy, dyaw), path.resolve().parent)
    with tempfile.TemporaryDirectory(prefix="manipctl-bench-grasp-") as tmp:
        trial_path = Path(tmp) / path.name
        trial_path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
        try:
            report, _ = run_task(trial_path, RunOptions(seed=seed + index))
        except Exception as exc:  # a crashing trial counts as a failure with its exception type
            return TrialResult(index, False, f"error: {type(exc).__name__}")
    if report.status == "succeeded":
        return TrialResult(index, True, "")
    return TrialResult(index, False, _reason(report))


def run_grasp_bench(
    task: Path,
    trials: int,
    seed: int,
    *,
    workers: int | None = None,
    obj: str | None = None,
    position: float = 0.05,
    yaw: float = math.pi / 4,
) -> dict[str, Any]:
    """Run `trials` randomized copies of `task` in `workers` processes (default: one per core).

    Returns {"task", "trials", "successes", "success_rate", "failures": {reason: count}} plus "object",
    "seed", "workers" and "failed_trials" (index and reason of each failure).
    """
    if not task.is_file():
        raise UserError(f"task file not found: {task}")
    from manipctl.resolve import resolve_task

    resolved = resolve_task(task)  # invalid tasks fail here once, with their diagnostics
    name = obj or target_object(_load(task))
    if name not in resolved.task.objects:
        raise UserError(f"'{name}' is not an object of the task (only task objects can be moved)")
    n_workers = max(1, min(trials, workers or os.cpu_count() or 1))
    jobs = [(str(task.resolve()), name, seed, i, position, yaw) for i in range(trials)]
    if n_workers == 1:
        results = [_trial(j) for j in jobs]
    else:
        import multiprocessing

        with ProcessPoolExecutor(n_workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            results = list(pool.map(_trial, jobs))
    successes = sum(r.succeeded for r in results)
    failures = Counter(r.reason for r in results if not r.succeeded)
    return {
        "task": resolved.task.name,
        "trials": trials,
        "successes": successes,
        "success_rate": successes / trials if trials else 0.0,
        "failures": dict(sorted(failures.items(), key=lambda kv: (-kv[1], kv[0]))),
        "object": name,
        "seed": seed,
        "workers": n_workers,
        "failed_trials": [{"trial": r.index, "reason": r.reason} for r in results if not r.succeeded],
    }


def format_grasp_bench(result: dict[str, Any]) -> str:
    lines = [
        f"task {result['task']}: {result['successes']}/{result['trials']} succeeded "
        f"({100.0 * result['success_rate']:.1f} %), object '{result['object']}' randomized, seed {result['seed']}"
    ]
    for reason, count in result["failures"].items():
        lines.append(f"  {count} x {reason}")
    return "\n".join(lines)


__all__ = ["TrialResult", "format_grasp_bench", "randomized", "run_grasp_bench", "target_object"]
