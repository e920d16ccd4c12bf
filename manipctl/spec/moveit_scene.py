"""Import MoveIt's `moveit_msgs/PlanningScene` and `moveit_msgs/MotionPlanRequest` YAML files.

A PlanningScene's `world.collision_objects` become static scene objects (BoxObject, CylinderObject,
SphereObject; one per primitive); a MotionPlanRequest gives a start joint state and joint goals. Both are
read with the strict loader, so an error names the file, line and column of the offending value.

Accepted message forms: positions as `[x, y, z]` or `{x:, y:, z:}`, orientations as `[x, y, z, w]` or
`{x:, y:, z:, w:}`, primitive types as names (`box`) or the message's integer constants (1 = box,
2 = sphere, 3 = cylinder). An object's `pose` (ROS 2 / Noetic messages) is composed with its
`primitive_poses`. Inline meshes, planes and cones are reported as unsupported rather than dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from manipctl.spec.diagnostics import Diagnostic, DiagnosticError, FieldPath
from manipctl.spec.loader import LoadedYaml, load_file
from manipctl.spec.poses import Pose
from manipctl.spec.scene import BoxObject, CylinderObject, SceneObject, SphereObject

_PRIMITIVE_TYPES = {1: "box", 2: "sphere", 3: "cylinder", 4: "cone"}
_WORLD_FRAMES = ("", "world", "/world")
Quaternion = tuple[float, float, float, float]
Vector = tuple[float, float, float]


@dataclass(frozen=True)
class PlanningSceneImport:
    """What a PlanningScene file holds that manipctl uses."""

    name: str
    objects: dict[str, SceneObject]
    """Static obstacles by object id (`id/k` for the k-th primitive of a multi-primitive object)."""
    allowed_collisions: tuple[tuple[str, str], ...] = ()
    """Pairs the scene's allowed_collision_matrix marks as allowed (names as in the file)."""
    robot_joint_state: dict[str, float] = field(default_factory=dict)
    """`robot_state.joint_state` as name -> position [rad or m]."""


@dataclass(frozen=True)
class JointGoal:
    """One `joint_constraints` entry: a joint position goal with its tolerances [rad or m]."""

    position: float
    tolerance_above: float = 0.0
    tolerance_below: float = 0.0


@dataclass(frozen=True)
class MotionPlanRequestImport:
    """A MotionPlanRequest: start state, joint goals and the request's planner settings."""

    group_name: str | None
    start: dict[str, float]
    """`start_state.joint_state` as name -> position."""
    goal: dict[str, JointGoal]
    """Joint constraints of the first goal constraint set."""
    planner_id: str | None = None
    allowed_planning_time: float | None = None
    """[s]"""
    num_planning_attempts: int | None = None
    max_velocity_scaling_factor: float | None = None
    max_acceleration_scaling_factor: float | None = None

    def goal_positions(self) -> dict[str, float]:
        return {name: g.position for name, g in self.goal.items()}


class _Reader:
    """Typed access to loaded YAML data that raises positioned diagnostics."""

    def __init__(self, loaded: LoadedYaml) -> None:
        self.loaded = loaded

    def error(self, path: FieldPath, message: str, *, prefer_key: bool = False) -> DiagnosticError:
        return DiagnosticError([self.loaded.diagnostic(path, message, prefer_key=prefer_key)])

    def get(self, path: FieldPath) -> Any:
        node: Any = self.loaded.data
        for part in path:
            if isinstance(node, dict) and isinstance(part, str):
                node = node.get(part)
            elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
                node = node[part]
            else:
                return None
        return node

    def mapping(self, path: FieldPath, *, required: bool = True) -> dict[str, Any] | None:
        value = self.get(path)
        if value is None and not required:
            return None
        if not isinstance(value, dict):
            raise self.error(path, f"expected a mapping, got {_kind(value)}")
        return value

    def sequence(self, path: FieldPath, *, required: bool = True) -> list[Any]:
        value = self.get(path)
        if value is None and not required:
            return []
        if not isinstance(value, list):
            raise self.error(path, f"expected a list, got {_kind(value)}")
        return value

    def number(self, path: FieldPath) -> float:
        value = self.get(path)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(path, f"expected a number, got {_kind(value)}")
        if not math.isfinite(value):
            raise self.error(path, "expected a finite number")
        return float(value)

    def optional_number(self, path: FieldPath) -> float | None:
        return None if self.get(path) is None else self.number(path)

    def string(self, path: FieldPath, *, required: bool = True) -> str | None:
        value = self.get(path)
        if value is None and not required:
            return None
        if not isinstance(value, str):
            raise self.error(path, f"expected a string, got {_kind(value)}")
        return value

    def vector(self, path: FieldPath, keys: tuple[str, ...]) -> tuple[float, ...]:
        """`[a, b, c]` or `{x: a, y: b, z: c}` (keys in `keys` order)."""
        value = self.get(path)
        if isinstance(value, list):
            if len(value) != len(keys):
                raise self.error(path, f"expected {len(keys)} numbers [{', '.join(keys)}], got {len(value)}")
            return tuple(self.number((*path, i)) for i in range(len(keys)))
        if isinstance(value, dict):
            unknown = [k for k in value if k not in keys]
            if unknown:
                raise self.error((*path, unknown[0]), f"unknown key '{unknown[0]}'; expected {', '.join(keys)}",
                                 prefer_key=True)
            return tuple(self.number((*path, k)) if k in value else 0.0 for k in keys)
        raise self.error(path, f"expected a list [{', '.join(keys)}] or a mapping, got {_kind(value)}")


def _kind(value: Any) -> str:
    if value is None:
        return "nothing"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int | float):
        return "a number"
    if isinstance(value, str):
        return f"the string '{value}'" if len(value) < 40 else "a string"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return type(value).__name__


def _quat_mul(a: Quaternion, b: Quaternion) -> Quaternion:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def _rotate(q: Quaternion, v: Vector) -> Vector:
    x, y, z, w = q
    vx, vy, vz = v
    # v' = v + 2 w (u x v) + 2 u x (u x v), with u the vector part
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    ccx, ccy, ccz = y * cz - z * cy, z * cx - x * cz, x * cy - y * cx
    return (vx + 2 * (w * cx + ccx), vy + 2 * (w * cy + ccy), vz + 2 * (w * cz + ccz))


def _compose(outer: tuple[Vector, Quaternion], inner: tuple[Vector, Quaternion]) -> tuple[Vector, Quaternion]:
    (p1, q1), (p2, q2) = outer, inner
    r = _rotate(q1, p2)
    return (p1[0] + r[0], p1[1] + r[1], p1[2] + r[2]), _quat_mul(q1, q2)


def _normalized(reader: _Reader, path: FieldPath, q: tuple[float, ...]) -> Quaternion:
    norm = math.sqrt(sum(c * c for c in q))
    if abs(norm - 1.0) > 1e-2:
        raise reader.error(path, f"quaternion [x, y, z, w] must have unit norm, got norm {norm:.4f}")
    x, y, z, w = (c / norm for c in q)
    return (x, y, z, w)


def _pose(reader: _Reader, path: FieldPath) -> tuple[Vector, Quaternion]:
    """A geometry_msgs/Pose: `position` and `orientation` (either may be missing: origin, identity)."""
    reader.mapping(path)
    position: Vector = (0.0, 0.0, 0.0)
    orientation: Quaternion = (0.0, 0.0, 0.0, 1.0)
    if reader.get((*path, "position")) is not None:
        px, py, pz = reader.vector((*path, "position"), ("x", "y", "z"))
        position = (px, py, pz)
    if reader.get((*path, "orientation")) is not None:
        raw = reader.vector((*path, "orientation"), ("x", "y", "z", "w"))
        orientation = _normalized(reader, (*path, "orientation"), raw)
    return position, orientation


def _primitive_type(reader: _Reader, path: FieldPath) -> str:
    value = reader.get(path)
    if isinstance(value, int) and not isinstance(value, bool):
        if value not in _PRIMITIVE_TYPES:
            raise reader.error(path, f"unknown primitive type {value}; expected 1 (box), 2 (sphere), 3 (cylinder)")
        return _PRIMITIVE_TYPES[value]
    if isinstance(value, str) and value.lower() in _PRIMITIVE_TYPES.values():
        return value.lower()
    raise reader.error(path, f"unknown primitive type {_kind(value)}; expected box, sphere or cylinder")


def _dimensions(reader: _Reader, path: FieldPath, kind: str) -> tuple[float, ...]:
    need = {"box": 3, "sphere": 1, "cylinder": 2}[kind]
    dims = reader.sequence(path)
    meaning = {"box": "[x, y, z] full extents", "sphere": "[radius]", "cylinder": "[height, radius]"}[kind]
    if len(dims) != need:
        raise reader.error(path, f"a {kind} needs {need} dimensions {meaning}, got {len(dims)}")
    values = tuple(reader.number((*path, i)) for i in range(need))
    for i, v in enumerate(values):
        if v <= 0:
            raise reader.error((*path, i), f"dimension must be positive, got {v}")
    return values


def _scene_object(kind: str, dims: tuple[float, ...], position: Vector, orientation: Quaternion,
                  frame: str) -> SceneObject:
    pose = Pose(xyz=position, quat_xyzw=orientation, frame=frame)
    if kind == "box":
        return BoxObject(shape="box", size=(dims[0], dims[1], dims[2]), pose=pose, static=True)
    if kind == "sphere":
        return SphereObject(shape="sphere", radius=dims[0], pose=pose, static=True)
    return CylinderObject(shape="cylinder", length=dims[0], radius=dims[1], pose=pose, static=True)


def _frame(reader: _Reader, path: FieldPath) -> str:
    frame = reader.string((*path, "header", "frame_id"), required=False)
    if frame is None or frame in _WORLD_FRAMES:
        return "world"
    return frame.lstrip("/")


def _collision_objects(reader: _Reader, path: FieldPath) -> dict[str, SceneObject]:
    objects: dict[str, SceneObject] = {}
    first_seen: dict[str, FieldPath] = {}
    for index, _ in enumerate(reader.sequence(path, required=False)):
        opath: FieldPath = (*path, index)
        reader.mapping(opath)
        oid = reader.string((*opath, "id"))
        assert oid is not None
        if not oid:
            raise reader.error((*opath, "id"), "collision object id is empty")
        operation = reader.get((*opath, "operation"))
        if operation not in (None, 0, "ADD", "add"):
            raise reader.error((*opath, "operation"), f"only ADD (0) objects can be imported, got {operation!r}")
        for unsupported in ("meshes", "planes"):
            if reader.sequence((*opath, unsupported), required=False):
                raise reader.error(
                    (*opath, unsupported),
                    f"collision object '{oid}': {unsupported} in a PlanningScene file are not supported; "
                    "use primitives, or a mesh object in a world file",
                )
        frame = _frame(reader, opath)
        outer: tuple[Vector, Quaternion] = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
        if reader.get((*opath, "pose")) is not None:
            outer = _pose(reader, (*opath, "pose"))
        primitives = reader.sequence((*opath, "primitives"), required=False)
        poses = reader.sequence((*opath, "primitive_poses"), required=False)
        if not primitives:
            raise reader.error(opath, f"collision object '{oid}' has no primitives")
        if len(poses) != len(primitives):
            raise reader.error(
                (*opath, "primitive_poses"),
                f"collision object '{oid}' has {len(primitives)} primitive(s) but {len(poses)} primitive pose(s)",
            )
        for k in range(len(primitives)):
            ppath: FieldPath = (*opath, "primitives", k)
            reader.mapping(ppath)
            kind = _primitive_type(reader, (*ppath, "type"))
            if kind == "cone":
                raise reader.error((*ppath, "type"), f"collision object '{oid}': cones are not supported")
            dims = _dimensions(reader, (*ppath, "dimensions"), kind)
            position, orientation = _compose(outer, _pose(reader, (*opath, "primitive_poses", k)))
            name = oid if len(primitives) == 1 else f"{oid}/{k}"
            if name in first_seen:
                line = reader.loaded.mark(first_seen[name]).line
                raise reader.error((*opath, "id"), f"duplicate collision object id '{name}' (first at line {line})")
            first_seen[name] = (*opath, "id")
            try:
                objects[name] = _scene_object(kind, dims, position, orientation, frame)
            except ValidationError as exc:
                raise reader.error(ppath, f"collision object '{oid}': {exc.errors()[0]['msg']}") from None
    return objects


def _joint_state(reader: _Reader, path: FieldPath) -> dict[str, float]:
    if reader.get(path) is None:
        return {}
    reader.mapping(path)
    names = reader.sequence((*path, "name"), required=False)
    positions = reader.sequence((*path, "position"), required=False)
    if len(names) != len(positions):
        raise reader.error((*path, "position"), f"{len(names)} joint name(s) but {len(positions)} position(s)")
    out: dict[str, float] = {}
    for i in range(len(names)):
        name = reader.string((*path, "name", i))
        assert name is not None
        if name in out:
            raise reader.error((*path, "name", i), f"joint '{name}' is listed twice")
        out[name] = reader.number((*path, "position", i))
    return out


def _acm(reader: _Reader, path: FieldPath) -> tuple[tuple[str, str], ...]:
    if reader.get(path) is None:
        return ()
    reader.mapping(path)
    names = [reader.string((*path, "entry_names", i)) for i in range(len(reader.sequence((*path, "entry_names"))))]
    rows = reader.sequence((*path, "entry_values"), required=False)
    if len(rows) != len(names):
        raise reader.error((*path, "entry_values"), f"{len(names)} entry names but {len(rows)} rows")
    pairs: list[tuple[str, str]] = []
    for i, _ in enumerate(rows):
        row_path: FieldPath = (*path, "entry_values", i)
        row = reader.sequence(row_path)
        if len(row) != len(names):
            raise reader.error(row_path, f"row has {len(row)} values, expected {len(names)}")
        for j in range(i + 1, len(names)):
            value = reader.get((*row_path, j))
            if not isinstance(value, bool):
                raise reader.error((*row_path, j), f"expected true or false, got {_kind(value)}")
            a, b = names[i], names[j]
            if value and a is not None and b is not None:
                pairs.append((a, b))
    return tuple(pairs)


def is_planning_scene(data: Any) -> bool:
    """Whether loaded YAML data looks like a PlanningScene message."""
    return isinstance(data, dict) and isinstance(data.get("world"), dict) and (
        "collision_objects" in data["world"] or "robot_model_name" in data or "robot_state" in data
    )


def is_motion_plan_request(data: Any) -> bool:
    """Whether loaded YAML data looks like a MotionPlanRequest message."""
    return isinstance(data, dict) and "goal_constraints" in data and "start_state" in data


def planning_scene_from(loaded: LoadedYaml) -> PlanningSceneImport:
    """Parse a loaded PlanningScene document. Raises DiagnosticError (with the position) on bad content."""
    reader = _Reader(loaded)
    if not is_planning_scene(loaded.data):
        raise reader.error((), "not a MoveIt PlanningScene: expected a `world` mapping with `collision_objects`")
    name = reader.string(("name",), required=False) or Path(loaded.name).stem
    objects = _collision_objects(reader, ("world", "collision_objects"))
    return PlanningSceneImport(
        name=name,
        objects=objects,
        allowed_collisions=_acm(reader, ("allowed_collision_matrix",)),
        robot_joint_state=_joint_state(reader, ("robot_state", "joint_state")),
    )


def read_planning_scene(path: Path) -> PlanningSceneImport:
    """Read a PlanningScene YAML file. Raises DiagnosticError (file:line:col) on any problem."""
    return planning_scene_from(load_file(path))


def load_planning_scene(path: Path) -> dict[str, SceneObject]:
    """The static obstacles of a PlanningScene YAML file, by object id."""
    return read_planning_scene(path).objects


def motion_plan_request_from(loaded: LoadedYaml) -> MotionPlanRequestImport:
    """Parse a loaded MotionPlanRequest document (joint goals only)."""
    reader = _Reader(loaded)
    if not is_motion_plan_request(loaded.data):
        raise reader.error((), "not a MoveIt MotionPlanRequest: expected `start_state` and `goal_constraints`")
    start = _joint_state(reader, ("start_state", "joint_state"))
    constraints = reader.sequence(("goal_constraints",))
    if not constraints:
        raise reader.error(("goal_constraints",), "no goal constraints")
    goal: dict[str, JointGoal] = {}
    base: FieldPath = ("goal_constraints", 0)
    reader.mapping(base)
    for key in ("position_constraints", "orientation_constraints", "visibility_constraints"):
        if reader.sequence((*base, key), required=False):
            raise reader.error((*base, key), f"{key} are not supported: only joint goals can be imported")
    entries = reader.sequence((*base, "joint_constraints"))
    if not entries:
        raise reader.error((*base, "joint_constraints"), "no joint constraints in the first goal")
    for i in range(len(entries)):
        cpath: FieldPath = (*base, "joint_constraints", i)
        reader.mapping(cpath)
        name = reader.string((*cpath, "joint_name"))
        assert name is not None
        if name in goal:
            raise reader.error((*cpath, "joint_name"), f"joint '{name}' has two goal constraints")
        above = reader.optional_number((*cpath, "tolerance_above")) or 0.0
        below = reader.optional_number((*cpath, "tolerance_below")) or 0.0
        goal[name] = JointGoal(reader.number((*cpath, "position")), abs(above), abs(below))
    attempts = reader.get(("num_planning_attempts",))
    if attempts is not None and (isinstance(attempts, bool) or not isinstance(attempts, int)):
        raise reader.error(("num_planning_attempts",), f"expected an integer, got {_kind(attempts)}")
    return MotionPlanRequestImport(
        group_name=reader.string(("group_name",), required=False),
        start=start,
        goal=goal,
        planner_id=reader.string(("planner_id",), required=False) or None,
        allowed_planning_time=reader.optional_number(("allowed_planning_time",)),
        num_planning_attempts=attempts,
        max_velocity_scaling_factor=reader.optional_number(("max_velocity_scaling_factor",)),
        max_acceleration_scaling_factor=reader.optional_number(("max_acceleration_scaling_factor",)),
    )


def read_motion_plan_request(path: Path) -> MotionPlanRequestImport:
    """Read a MotionPlanRequest YAML file. Raises DiagnosticError (file:line:col) on any problem."""
    return motion_plan_request_from(load_file(path))


def diagnostics_for(path: Path) -> list[Diagnostic]:
    """Every problem of a PlanningScene or MotionPlanRequest file (empty when it imports cleanly)."""
    try:
        loaded = load_file(path)
        if is_motion_plan_request(loaded.data):
            motion_plan_request_from(loaded)
        else:
            planning_scene_from(loaded)
    except DiagnosticError as exc:
        return list(exc.diagnostics)
    return []


__all__ = [
    "JointGoal",
    "MotionPlanRequestImport",
    "PlanningSceneImport",
    "diagnostics_for",
    "is_motion_plan_request",
    "is_planning_scene",
    "load_planning_scene",
    "motion_plan_request_from",
    "planning_scene_from",
    "read_motion_plan_request",
    "read_planning_scene",
]
