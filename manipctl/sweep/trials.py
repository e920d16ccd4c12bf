"""From a sweep file to trials: the cells of its matrix, the draws of trial i, and the task a trial runs.

A trial is (task, cell, index). Its draw depends on (sweep seed, index) only, through
`numpy.random.SeedSequence(seed, spawn_key=(index,))`, so every cell and every task of trial i get the same
object offsets, sizes, masses and run seed, whatever the engine, the number of workers or the order of runs.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from manipctl.errors import UserError
from manipctl.geometry import quat_matrix, rpy_matrix
from manipctl.spec.diagnostics import DiagnosticError
from manipctl.spec.loader import LoadedYaml, load_file
from manipctl.spec.scene import World
from manipctl.spec.sweep import TASK_PARAMETERS, Sweep
from manipctl.spec.validate import world_path
from manipctl.spec.validation import validate_model

PENETRATION_TOLERANCE = 1e-3
"""How far [m] a drawn object may sink into another object or the floor before the draw is infeasible."""

ParamValue = float | str
Cell = tuple[tuple[str, ParamValue], ...]
"""One matrix cell: (parameter, value) pairs in TASK_PARAMETERS order (empty without a matrix)."""


def cell_name(cell: Cell) -> str:
    return ",".join(f"{k}={v}" for k, v in cell) or "default"


def matrix_cells(sweep: Sweep) -> list[Cell]:
    """The cross product of the matrix's alternatives, in TASK_PARAMETERS order (one empty cell without one)."""
    axes = [(key, getattr(sweep.matrix, key)) for key in TASK_PARAMETERS if getattr(sweep.matrix, key) is not None]
    names = [k for k, _ in axes]
    return [tuple(zip(names, values, strict=True)) for values in itertools.product(*[v for _, v in axes])]


@dataclass(frozen=True)
class Draw:
    """What trial `index` drew: a run seed, per-object values and task settings."""

    index: int
    run_seed: int
    objects: dict[str, dict[str, float]] = field(default_factory=dict)
    task: dict[str, ParamValue] = field(default_factory=dict)

    def params(self) -> dict[str, ParamValue]:
        """Flat parameter names (`cube.x`, `planner`) to values, for the results table."""
        out: dict[str, ParamValue] = {
            f"{obj}.{k}": v for obj, values in self.objects.items() for k, v in values.items()
        }
        out.update(self.task)
        return out


_OBJECT_KEYS = ("x", "y", "z", "yaw", "size_scale", "mass", "friction")


def draw(sweep: Sweep, index: int) -> Draw:
    """Trial `index`'s draw. Every value is drawn in a fixed order (objects in file order, keys in
    _OBJECT_KEYS order, then TASK_PARAMETERS), from a generator of its own."""
    rng = np.random.default_rng(np.random.SeedSequence(sweep.seed, spawn_key=(index,)))
    run_seed = int(rng.integers(0, 2**31 - 1))
    objects: dict[str, dict[str, float]] = {}
    for name, spec in sweep.randomize.objects.items():
        values: dict[str, float] = {}
        for key in _OBJECT_KEYS:
            bounds = getattr(spec, key)
            if bounds is not None:
                values[key] = float(rng.uniform(bounds[0], bounds[1]))
        objects[name] = values
    task: dict[str, ParamValue] = {}
    for key in TASK_PARAMETERS:
        spec_value = getattr(sweep.randomize.task, key)
        if spec_value is None:
            continue
        if key in ("planner", "ik_solver"):
            task[key] = str(spec_value[int(rng.integers(0, len(spec_value)))])
        else:
            task[key] = float(rng.uniform(spec_value[0], spec_value[1]))
    return Draw(index, run_seed, objects, task)


# --- applying a draw to a task ----------------------------------------------------------------------------------


def _turned(pose: dict[str, Any], dyaw: float) -> None:
    """Turn a pose by dyaw [rad] about the z axis of its frame, keeping the way it states its orientation."""
    if "quat_xyzw" in pose:
        x, y, z, w = (float(v) for v in pose["quat_xyzw"])
        c, s = math.cos(dyaw / 2), math.sin(dyaw / 2)
        pose["quat_xyzw"] = [c * x - s * y, c * y + s * x, c * z + s * w, c * w - s * z]
    elif "orientation" in pose:
        pose["yaw"] = float(pose.get("yaw", 0.0)) + dyaw
    else:
        # R = Rz(yaw) Ry(pitch) Rx(roll): adding to yaw turns about the frame's z axis
        r, p, y = (float(v) for v in pose.get("rpy", (0.0, 0.0, 0.0)))
        pose["rpy"] = [r, p, y + dyaw]


def _half_height(obj: Mapping[str, Any]) -> float:
    shape = obj.get("shape")
    if shape == "box":
        return float(obj["size"][2]) / 2
    if shape == "cylinder":
        return float(obj["length"]) / 2
    if shape == "sphere":
        return float(obj["radius"])
    return 0.0


def _scaled(obj: dict[str, Any], s: float) -> None:
    """Scale an object's sizes by s, its bottom kept where it was (an object resting on a table stays on it)."""
    lift = (s - 1.0) * _half_height(obj)
    shape = obj.get("shape")
    if shape == "box":
        obj["size"] = [float(v) * s for v in obj["size"]]
    elif shape == "cylinder":
        obj["radius"], obj["length"] = float(obj["radius"]) * s, float(obj["length"]) * s
    elif shape == "sphere":
        obj["radius"] = float(obj["radius"]) * s
    elif shape == "mesh":
        obj["scale"] = [float(v) * s for v in obj.get("scale", (1.0, 1.0, 1.0))]
    pose = obj["pose"]
    pose["xyz"] = [float(pose["xyz"][0]), float(pose["xyz"][1]), float(pose["xyz"][2]) + lift]


def _object_applied(obj: dict[str, Any], values: Mapping[str, float]) -> None:
    pose = obj.setdefault("pose", {"xyz": [0.0, 0.0, 0.0]})
    xyz = [float(v) for v in pose.get("xyz", (0.0, 0.0, 0.0))]
    pose["xyz"] = [xyz[0] + values.get("x", 0.0), xyz[1] + values.get("y", 0.0), xyz[2] + values.get("z", 0.0)]
    if "yaw" in values:
        _turned(pose, values["yaw"])
    if "size_scale" in values:
        _scaled(obj, values["size_scale"])
    if "mass" in values:
        obj["mass"] = values["mass"]
    if "friction" in values:
        old = obj.get("friction")
        obj["friction"] = [values["friction"], *old[1:]] if isinstance(old, list) else values["friction"]


def _task_applied(data: dict[str, Any], settings: Mapping[str, ParamValue], arm_group: str) -> None:
    planning = data.setdefault("planning", {})
    params = planning.setdefault("plan_request_params", {})
    for key, value in settings.items():
        if key == "planner":
            params["planner_id"] = value
        elif key == "ik_solver":
            kinematics = planning.setdefault("kinematics", {})
            kinematics.setdefault(arm_group, {})["kinematics_solver"] = value
        else:
            params[key] = value


def trial_task(data: Mapping[str, Any], d: Draw, cell: Cell, arm_group: str) -> dict[str, Any]:
    """The task data of a trial: `data` (a task file's plain data, references made absolute) with the draw and
    the cell applied. The result still has to be validated: the caller runs it as a task file."""
    out = copy.deepcopy(dict(data))
    objects = out.get("objects") or {}
    for name, values in d.objects.items():
        _object_applied(objects[name], values)
    _task_applied(out, {**d.task, **dict(cell)}, arm_group)
    return out


# --- a physically impossible draw -------------------------------------------------------------------------------


def _rotation(pose: Mapping[str, Any]) -> np.ndarray | None:
    if "quat_xyzw" in pose:
        return quat_matrix([float(v) for v in pose["quat_xyzw"]])
    if "orientation" in pose:
        return None  # named orientations need the robot: not checked here
    r, p, y = (float(v) for v in pose.get("rpy", (0.0, 0.0, 0.0)))
    return rpy_matrix(r, p, y)


def _bounds(obj: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray] | None:
    """World-frame axis-aligned bounds of a box, cylinder or sphere posed in the world (None for others)."""
    pose = obj.get("pose") or {}
    if pose.get("frame", "world") != "world" or obj.get("shape") not in ("box", "cylinder", "sphere"):
        return None
    rot = _rotation(pose)
    if rot is None:
        return None
    center = np.asarray(pose["xyz"], dtype=float)
    shape = obj["shape"]
    if shape == "box":
        half = np.abs(rot) @ (np.asarray(obj["size"], dtype=float) / 2)
    elif shape == "cylinder":
        axis = np.abs(rot[:, 2])
        r, h = float(obj["radius"]), float(obj["length"]) / 2
        half = axis * h + r * np.sqrt(np.clip(1.0 - axis**2, 0.0, 1.0))
    else:
        half = np.full(3, float(obj["radius"]))
    return center - half, center + half


def _world_data(data: Mapping[str, Any], base_dir: Path) -> tuple[dict[str, Any], bool]:
    """The world's objects (plain data) and whether it has a floor at z = 0."""
    world = data.get("world", "empty")
    loaded: Any = None
    if isinstance(world, str):
        path = world_path(world, base_dir)
        if path is None:
            return {}, True
        loaded = load_file(path).data
    elif isinstance(world, dict) and "moveit_scene" not in world:
        loaded = world
    if not isinstance(loaded, dict):
        return {}, True
    w = World.model_validate(loaded)
    return {k: v.model_dump(mode="json", exclude_none=True) for k, v in w.objects.items()}, w.floor


def infeasibility(data: Mapping[str, Any], moved: Sequence[str], base_dir: Path) -> str | None:
    """Why the drawn scene cannot exist, or None: a moved object sinking more than PENETRATION_TOLERANCE into
    another object or below the floor, judged on axis-aligned bounds (objects posed in the world frame)."""
    world_objects, floor = _world_data(data, base_dir)
    task_objects = dict(data.get("objects") or {})
    every = {**world_objects, **task_objects}
    for name in moved:
        box = _bounds(task_objects[name])
        if box is None:
            continue
        lo, hi = box
        if floor and lo[2] < -PENETRATION_TOLERANCE:
            return f"object '{name}' is {1000 * -lo[2]:.1f} mm below the floor"
        for other, obj in every.items():
            if other == name:
                continue
            ob = _bounds(obj)
            if ob is None:
                continue
            depth = float(np.min(np.minimum(hi, ob[1]) - np.maximum(lo, ob[0])))
            if depth > PENETRATION_TOLERANCE:
                return f"object '{name}' sinks {1000 * depth:.1f} mm into '{other}'"
    return None


# --- the sweep as a list of trials -----------------------------------------------------------------------------


def _absolute(ref: Any, base: Path) -> Any:
    """A file reference made absolute (names such as `panda` or `tabletop` stay names)."""
    if isinstance(ref, str) and ("/" in ref or ref.endswith((".yaml", ".yml"))) and not ref.startswith("package://"):
        return str((base / ref).resolve())
    return ref


def _absolute_objects(objects: Any, base: Path) -> Any:
    if not isinstance(objects, dict):
        return objects
    return {
        n: ({**o, "file": str((base / o["file"]).resolve())} if isinstance(o, dict) and "file" in o else o)
        for n, o in objects.items()
    }


def absolutized(data: Mapping[str, Any], base: Path) -> dict[str, Any]:
    """Task data whose references to other files (robot, world, meshes, MoveIt scene) are absolute paths, so
    that it runs from any directory."""
    out = dict(data)
    for key in ("robot", "world"):
        if key in out:
            out[key] = _absolute(out[key], base)
    world = out.get("world")
    if isinstance(world, dict):
        world = dict(world)
        if "moveit_scene" in world:
            world["moveit_scene"] = _absolute(world["moveit_scene"], base)
        world["objects"] = _absolute_objects(world.get("objects"), base)
        out["world"] = world
    if "objects" in out:
        out["objects"] = _absolute_objects(out["objects"], base)
    return out


@dataclass(frozen=True)
class TrialJob:
    """Everything a worker needs to run one trial (plain, picklable data: it travels to worker processes and
    through Ray's object store)."""

    id: str
    task_index: int
    task_name: str
    cell_index: int
    cell: Cell
    index: int
    run_seed: int
    params: dict[str, ParamValue]
    task_yaml: str
    """The trial's task file, references absolute."""
    file_name: str
    """Where the worker writes it, under its trial directory: the same name for the same trial everywhere, so
    the same trial gives the same log bytes."""
    infeasible: str | None
    """Why the draw is physically impossible (then the trial is recorded without running)."""


@dataclass(frozen=True)
class SweepPlan:
    """A validated sweep file, its tasks and every trial."""

    path: Path
    sweep: Sweep
    name: str
    digest: str
    """sha256 of the sweep file and its task files: what `--resume` checks."""
    task_names: tuple[str, ...]
    cells: tuple[Cell, ...]

    def jobs(self, tasks: Sequence[tuple[dict[str, Any], Path, str]]) -> Iterator[TrialJob]:
        """Every trial, task by task, cell by cell, index by index. `tasks`: (data, base dir, arm group)."""
        draws = [draw(self.sweep, i) for i in range(self.sweep.trials)]
        moved = list(self.sweep.randomize.objects)
        for t, (data, base, group) in enumerate(tasks):
            for c, cell in enumerate(self.cells):
                for d in draws:
                    task = trial_task(data, d, cell, group)
                    params = {**d.params(), **dict(cell)}
                    ident = f"{t}-{c}-{d.index:06d}"
                    yield TrialJob(
                        id=ident, task_index=t, task_name=self.task_names[t], cell_index=c, cell=cell,
                        index=d.index, run_seed=d.run_seed, params=params,
                        task_yaml=yaml.safe_dump(task, sort_keys=False),
                        file_name=f"{self.digest[:16]}/{ident}.yaml", infeasible=infeasibility(task, moved, base),
                    )


def load_sweep(path: Path) -> tuple[SweepPlan, list[tuple[dict[str, Any], Path, str]]]:
    """Read and check a sweep file (and its tasks) as `manipctl validate` does; DiagnosticError when invalid.

    Returns the plan and, per task, its data with absolute references, its directory and its arm group.
    """
    from manipctl.spec.description import load_description
    from manipctl.spec.validate import check_file

    diagnostics = check_file(path)
    if diagnostics:
        raise DiagnosticError(diagnostics)
    loaded: LoadedYaml = load_file(path)
    sweep = validate_model(Sweep, loaded)
    digest = hashlib.sha256(path.read_bytes())
    tasks: list[tuple[dict[str, Any], Path, str]] = []
    names: list[str] = []
    for ref in sweep.task_files:
        task_path = (path.parent / ref).resolve()
        task_loaded = load_file(task_path)
        digest.update(task_path.read_bytes())
        base = task_path.parent
        data = absolutized(task_loaded.data, base)
        try:
            group = load_description(str(task_loaded.data["robot"]), relative_to=base).config.arm_group
        except Exception as exc:  # check_file already accepted the robot: this is not the user's input
            raise UserError(f"{task_path}: cannot load robot '{task_loaded.data['robot']}': {exc}") from exc
        tasks.append((data, base, group))
        names.append(str(task_loaded.data.get("name", task_path.stem)))
    plan = SweepPlan(
        path=path, sweep=sweep, name=sweep.name or path.stem, digest=digest.hexdigest(),
        task_names=tuple(names), cells=tuple(matrix_cells(sweep)),
    )
    return plan, tasks


def job_digest(job: TrialJob) -> str:
    """A short fingerprint of what a trial runs (its task text and seed), stored with its result."""
    return hashlib.sha256(json.dumps([job.task_yaml, job.run_seed]).encode("utf-8")).hexdigest()[:16]


__all__ = [
    "Cell",
    "Draw",
    "SweepPlan",
    "TrialJob",
    "absolutized",
    "cell_name",
    "draw",
    "infeasibility",
    "job_digest",
    "load_sweep",
    "matrix_cells",
    "trial_task",
]
