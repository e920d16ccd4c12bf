"""Topics and JSON schemas of a manipctl run log.

Every channel is JSON-encoded with a JSON Schema (MCAP `jsonschema`). Where Foxglove has a well-known schema
(`foxglove.JointStates`, `foxglove.FrameTransforms`, `foxglove.PoseInFrame`, `foxglove.SceneUpdate`,
`foxglove.Log`, and for detections `foxglove.RawImage`, `foxglove.CameraCalibration`, `foxglove.PointCloud`), the
channel uses its name and field names, so the log opens in Foxglove's 3D, image, plot and log panels; the others
are `manipctl.*` schemas written here. Binary fields are base64 strings, as Foxglove's JSON schemas say.
Timestamps are simulated time, as Foxglove's `{"sec", "nsec"}` objects (and as the MCAP log time in nanoseconds).

This module imports nothing heavy: the reader and `manipctl replay` use it without MuJoCo.
"""

from __future__ import annotations

import json
import math
from typing import Any, Final

FORMAT_VERSION: Final = "1"
"""Version of the log layout (topics, schemas, metadata keys); bumped on incompatible changes."""
PROFILE: Final = "manipctl"
"""The MCAP header profile of a manipctl log (how the reader tells a manipctl log from other MCAP files)."""
METADATA_RUN: Final = "manipctl.run"
"""Name of the metadata record written at the start of a run (versions, command line, seed, task)."""
METADATA_RESULT: Final = "manipctl.result"
"""Name of the metadata record written when the log is finished (status, failing step)."""

# --- topics ---------------------------------------------------------------------------------------------------
TOPIC_STEPS: Final = "/manipctl/steps"
TOPIC_TRAJECTORY: Final = "/manipctl/trajectory"
TOPIC_COMMANDS: Final = "/manipctl/commands"
TOPIC_RESULT: Final = "/manipctl/result"
TOPIC_JOINT_STATES: Final = "/joint_states"
TOPIC_TF: Final = "/tf"
TOPIC_TCP: Final = "/tcp_pose"
TOPIC_OBJECTS: Final = "/manipctl/objects"
TOPIC_GRIPPER: Final = "/manipctl/gripper"
TOPIC_CONTACTS: Final = "/manipctl/contacts"
TOPIC_SCENE: Final = "/scene"
TOPIC_LOG: Final = "/log"
TOPIC_CAMERA_DEPTH: Final = "/camera/depth"
TOPIC_CAMERA_COLOR: Final = "/camera/color"
TOPIC_CAMERA_CALIBRATION: Final = "/camera/calibration"
TOPIC_CAMERA_POINTS: Final = "/camera/points"
TOPIC_GRASPS_DETECTED: Final = "/grasps/detected"
TOPIC_GRASPS_PICK: Final = "/grasps/pick"
TOPIC_DETECTIONS: Final = "/manipctl/detections"
TOPIC_PICK: Final = "/manipctl/pick"
PERCEPTION_TOPICS: Final = (TOPIC_CAMERA_DEPTH, TOPIC_CAMERA_COLOR, TOPIC_CAMERA_CALIBRATION, TOPIC_CAMERA_POINTS,
                            TOPIC_GRASPS_DETECTED, TOPIC_GRASPS_PICK, TOPIC_DETECTIONS, TOPIC_PICK)
"""Topics written only by runs that detect grasps or pick (and only with `--log-perception` clouds or all)."""

WORLD_FRAME: Final = "world"

# --- attachments ----------------------------------------------------------------------------------------------
ATTACH_TASK: Final = "task.yaml"
ATTACH_RESOLVED: Final = "resolved_task.json"
ATTACH_WORLD: Final = "world.yaml"
ATTACH_ROBOT_YAML: Final = "robot/robot.yaml"
ATTACH_URDF: Final = "robot/robot.urdf"
ATTACH_SRDF: Final = "robot/robot.srdf"
ATTACH_MESH_PREFIX: Final = "meshes/"


# --- building blocks ------------------------------------------------------------------------------------------
def _num(description: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {"type": "number"}
    if description:
        out["description"] = description
    return out


def _obj(title: str, description: str, properties: dict[str, Any], required: list[str] | None = None) -> dict[str, Any]:
    out: dict[str, Any] = {"title": title, "description": description, "type": "object", "properties": properties}
    if required:
        out["required"] = required
    return out


TIME: Final = {
    "type": "object",
    "title": "time",
    "description": "Simulated time since the start of the run",
    "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0,
                                                                      "maximum": 999_999_999}},
}
DURATION: Final = {
    "type": "object",
    "title": "duration",
    "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}},
}
VECTOR3: Final = _obj("foxglove.Vector3", "A vector in 3D space", {"x": _num(), "y": _num(), "z": _num()},
                      ["x", "y", "z"])
QUATERNION: Final = _obj("foxglove.Quaternion", "A quaternion (x, y, z, w)",
                         {"x": _num(), "y": _num(), "z": _num(), "w": _num()}, ["x", "y", "z", "w"])
POSE: Final = _obj("foxglove.Pose", "A position and orientation in 3D space",
                   {"position": VECTOR3, "orientation": QUATERNION}, ["position", "orientation"])
COLOR: Final = _obj("foxglove.Color", "A color in RGBA format (0-1)",
                    {"r": _num(), "g": _num(), "b": _num(), "a": _num()}, ["r", "g", "b", "a"])
NULLABLE_NUMBER: Final = {"type": ["number", "null"]}


# --- Foxglove well-known schemas --------------------------------------------------------------------------------
JOINT_STATES: Final = _obj(
    "foxglove.JointStates",
    "The state of a set of joints at a given time",
    {
        "timestamp": TIME,
        "joints": {
            "type": "array",
            "items": _obj(
                "foxglove.JointState",
                "The state of a single joint (revolute or prismatic)",
                {
                    "name": {"type": "string"},
                    "position": _num("[rad] or [m]"),
                    "velocity": _num("[rad/s] or [m/s]"),
                    "acceleration": _num("[rad/s^2] or [m/s^2]"),
                    "effort": _num("[N m] or [N]"),
                },
                ["name"],
            ),
        },
    },
    ["timestamp", "joints"],
)

FRAME_TRANSFORM: Final = _obj(
    "foxglove.FrameTransform",
    "A transform between two reference frames in 3D space",
    {
        "timestamp": TIME,
        "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"},
        "translation": VECTOR3,
        "rotation": QUATERNION,
    },
    ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"],
)
FRAME_TRANSFORMS: Final = _obj(
    "foxglove.FrameTransforms", "An array of FrameTransform messages",
    {"transforms": {"type": "array", "items": FRAME_TRANSFORM}}, ["transforms"],
)
POSE_IN_FRAME: Final = _obj(
    "foxglove.PoseInFrame", "A timestamped pose for an object or reference frame in 3D space",
    {"timestamp": TIME, "frame_id": {"type": "string"}, "pose": POSE}, ["timestamp", "frame_id", "pose"],
)
LOG: Final = _obj(
    "foxglove.Log",
    "A log message",
    {
        "timestamp": TIME,
        "level": {"title": "foxglove.LogLevel", "description": "Log level",
                  "oneOf": [{"title": t, "const": i} for i, t in
                            enumerate(("UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL"))]},
        "message": {"type": "string"},
        "name": {"type": "string", "description": "Process or node name"},
        "file": {"type": "string"},
        "line": {"type": "integer", "minimum": 0},
    },
    ["timestamp", "level", "message", "name", "file", "line"],
)
LOG_INFO, LOG_WARNING, LOG_ERROR = 2, 3, 4

_PRIMITIVE_BASE: Final = {"pose": POSE, "color": COLOR}
CUBE: Final = _obj("foxglove.CubePrimitive", "A primitive representing a cube or rectangular prism",
                   {**_PRIMITIVE_BASE, "size": VECTOR3}, ["pose", "size", "color"])
SPHERE: Final = _obj("foxglove.SpherePrimitive", "A primitive representing a sphere or ellipsoid",
                     {**_PRIMITIVE_BASE, "size": VECTOR3}, ["pose", "size", "color"])
CYLINDER: Final = _obj(
    "foxglove.CylinderPrimitive", "A primitive representing a cylinder, elliptic cylinder, or truncated cone",
    {**_PRIMITIVE_BASE, "size": VECTOR3, "bottom_scale": _num(), "top_scale": _num()},
    ["pose", "size", "bottom_scale", "top_scale", "color"],
)
MODEL: Final = _obj(
    "foxglove.ModelPrimitive", "A primitive representing a 3D model file loaded from an external URL or embedded data",
    {
        **_PRIMITIVE_BASE,
        "scale": VECTOR3,
        "override_color": {"type": "boolean"},
        "url": {"type": "string"},
        "media_type": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64", "description": "Embedded model (binary STL here)"},
    },
    ["pose", "scale", "color", "override_color", "url", "media_type", "data"],
)
ARROW: Final = _obj(
    "foxglove.ArrowPrimitive", "A primitive representing an arrow (identity orientation: along +x from the tail)",
    {"pose": POSE, "shaft_length": _num(), "shaft_diameter": _num(), "head_length": _num(), "head_diameter": _num(),
     "color": COLOR},
    ["pose", "shaft_length", "shaft_diameter", "head_length", "head_diameter", "color"],
)
_POINT3: Final = _obj("foxglove.Point3", "A point representing a position in 3D space",
                      {"x": _num(), "y": _num(), "z": _num()}, ["x", "y", "z"])
LINE: Final = _obj(
    "foxglove.LinePrimitive", "A primitive representing a series of points connected by lines",
    {"type": {"title": "foxglove.LineType", "description": "Drawing primitive to use for lines",
              "oneOf": [{"title": t, "const": i} for i, t in enumerate(("LINE_STRIP", "LINE_LOOP", "LINE_LIST"))]},
     "pose": POSE, "thickness": _num(), "scale_invariant": {"type": "boolean"},
     "points": {"type": "array", "items": _POINT3}, "color": COLOR,
     "colors": {"type": "array", "items": COLOR},
     "indices": {"type": "array", "items": {"type": "integer", "minimum": 0}}},
    ["type", "pose", "thickness", "scale_invariant", "points", "color", "colors", "indices"],
)
TEXT: Final = _obj(
    "foxglove.TextPrimitive", "A primitive representing a text label",
    {"pose": POSE, "billboard": {"type": "boolean"}, "font_size": _num(), "scale_invariant": {"type": "boolean"},
     "color": COLOR, "text": {"type": "string"}},
    ["pose", "billboard", "font_size", "scale_invariant", "color", "text"],
)
_EMPTY_ARRAY: Final = {"type": "array", "items": {"type": "object"}}
SCENE_ENTITY: Final = _obj(
    "foxglove.SceneEntity",
    "A visual element in a 3D scene. An entity may be composed of multiple primitives which all share the same "
    "frame of reference.",
    {
        "timestamp": TIME,
        "frame_id": {"type": "string"},
        "id": {"type": "string"},
        "lifetime": DURATION,
        "frame_locked": {"type": "boolean"},
        "metadata": {"type": "array", "items": _obj("foxglove.KeyValuePair", "A key with its associated value",
                                                    {"key": {"type": "string"}, "value": {"type": "string"}})},
        "arrows": {"type": "array", "items": ARROW},
        "cubes": {"type": "array", "items": CUBE},
        "spheres": {"type": "array", "items": SPHERE},
        "cylinders": {"type": "array", "items": CYLINDER},
        "lines": {"type": "array", "items": LINE},
        "triangles": _EMPTY_ARRAY,
        "texts": {"type": "array", "items": TEXT},
        "models": {"type": "array", "items": MODEL},
    },
    ["timestamp", "frame_id", "id", "lifetime", "frame_locked", "metadata", "arrows", "cubes", "spheres",
     "cylinders", "lines", "triangles", "texts", "models"],
)
SCENE_UPDATE: Final = _obj(
    "foxglove.SceneUpdate", "An update to the entities displayed in a 3D scene",
    {"deletions": {"type": "array", "items": {"type": "object"}}, "entities": {"type": "array", "items": SCENE_ENTITY}},
    ["deletions", "entities"],
)

_BASE64: Final = {"type": "string", "contentEncoding": "base64"}
RAW_IMAGE: Final = _obj(
    "foxglove.RawImage",
    "A raw image: depth as `16UC1` in millimetres (0: no return, as ROS depth cameras), color as `rgb8`",
    {"timestamp": TIME, "frame_id": {"type": "string", "description": "The camera's optical frame (in /tf)"},
     "width": {"type": "integer", "minimum": 0}, "height": {"type": "integer", "minimum": 0},
     "encoding": {"type": "string"}, "step": {"type": "integer", "minimum": 0, "description": "Bytes per row"},
     "data": {**_BASE64, "description": "Pixels, row 0 at the top"}},
    ["timestamp", "frame_id", "width", "height", "encoding", "step", "data"],
)
_NUMBERS: Final = {"type": "array", "items": {"type": "number"}}
CAMERA_CALIBRATION: Final = _obj(
    "foxglove.CameraCalibration",
    "Pinhole intrinsics of the camera (pixel centers at integer coordinates, as OpenCV and ROS)",
    {"timestamp": TIME, "frame_id": {"type": "string"}, "width": {"type": "integer", "minimum": 0},
     "height": {"type": "integer", "minimum": 0}, "distortion_model": {"type": "string"}, "D": _NUMBERS,
     "K": {**_NUMBERS, "minItems": 9, "maxItems": 9, "description": "3x3 row-major intrinsic matrix"},
     "R": {**_NUMBERS, "minItems": 9, "maxItems": 9}, "P": {**_NUMBERS, "minItems": 12, "maxItems": 12}},
    ["timestamp", "frame_id", "width", "height", "distortion_model", "D", "K", "R", "P"],
)
PACKED_FIELD: Final = _obj(
    "foxglove.PackedElementField", "A field present within each element in a byte array of packed elements",
    {"name": {"type": "string"}, "offset": {"type": "integer", "minimum": 0},
     "type": {"title": "foxglove.NumericType", "description": "Type of data in the field (7: FLOAT32)",
              "oneOf": [{"title": t, "const": i} for i, t in enumerate(
                  ("UNKNOWN", "UINT8", "INT8", "UINT16", "INT16", "UINT32", "INT32", "FLOAT32", "FLOAT64"))]}},
    ["name", "offset", "type"],
)
POINT_CLOUD: Final = _obj(
    "foxglove.PointCloud", "The point cloud a detection used (after cropping, downsampled), in the camera frame",
    {"timestamp": TIME, "frame_id": {"type": "string"}, "pose": POSE,
     "point_stride": {"type": "integer", "minimum": 0}, "fields": {"type": "array", "items": PACKED_FIELD},
     "data": {**_BASE64, "description": "Little-endian float32 x, y, z per point [m]"}},
    ["timestamp", "frame_id", "pose", "point_stride", "fields", "data"],
)

# --- manipctl schemas --------------------------------------------------------------------------------------------
STEP_EVENT: Final = _obj(
    "manipctl.StepEvent",
    "The start or the end of a step of the task",
    {
        "timestamp": TIME,
        "index": {"type": "integer", "minimum": 0, "description": "Position of the step in the task"},
        "name": {"type": "string", "description": "Step label (its name, or type#index)"},
        "type": {"type": "string", "description": "Step type (move, grasp, ...)"},
        "event": {"enum": ["start", "end"]},
        "status": {"enum": ["running", "succeeded", "failed", "interrupted", "error"]},
        "message": {"type": "string", "description": "What the step did, or why it failed"},
        "exec_s": _num("Simulated time the step took [s] (0 at the start)"),
        "planning_s": {**NULLABLE_NUMBER,
                       "description": "Wall time spent planning [s]; null unless the run logged wall-clock times"},
    },
    ["timestamp", "index", "name", "type", "event", "status", "message", "exec_s", "planning_s"],
)
_MATRIX: Final = {"type": "array", "items": {"type": "array", "items": {"type": "number"}}}
TRAJECTORY: Final = _obj(
    "manipctl.Trajectory",
    "A planned, time-parameterized joint trajectory, logged when its execution starts",
    {
        "timestamp": TIME,
        "index": {"type": "integer", "minimum": 0, "description": "Trajectory number in the run"},
        "step": {"type": "string", "description": "Label of the step that planned it"},
        "planner": {"type": "string"},
        "fraction": _num("Feasible fraction of a Cartesian path (1 otherwise)"),
        "duration": _num("[s]"),
        "planning_s": {**NULLABLE_NUMBER, "description": "Wall time [s]; null unless wall-clock times are logged"},
        "joint_names": {"type": "array", "items": {"type": "string"}},
        "t": {"type": "array", "items": {"type": "number"}, "description": "Sample times from the start [s]"},
        "q": {**_MATRIX, "description": "Positions per sample, joint_names order [rad or m]"},
        "qd": {**_MATRIX, "description": "Velocities [rad/s or m/s]"},
        "qdd": {**_MATRIX, "description": "Accelerations [rad/s^2 or m/s^2]"},
    },
    ["timestamp", "index", "step", "planner", "fraction", "duration", "planning_s", "joint_names", "t", "q", "qd",
     "qdd"],
)
COMMAND: Final = _obj(
    "manipctl.SimCommand",
    "A call that changed the simulation, with its arguments: what `manipctl replay --verify` re-executes",
    {
        "timestamp": TIME,
        "seq": {"type": "integer", "minimum": 0},
        "step": {"type": ["string", "null"], "description": "Label of the running step (null before the first)"},
        "op": {"enum": ["initial", "execute", "move_gripper", "gripper_to_state", "step", "reset",
                        "set_object_pose", "set_configuration", "rebuild"]},
        "args": {"type": "object", "description": "Arguments of the call; execute names its trajectory by index"},
    },
    ["timestamp", "seq", "step", "op", "args"],
)
OBJECT_POSES: Final = _obj(
    "manipctl.ObjectPoses", "Poses of the movable objects in the world frame",
    {"timestamp": TIME, "objects": {"type": "array", "items": _obj(
        "manipctl.ObjectPose", "", {"name": {"type": "string"}, "pose": POSE}, ["name", "pose"])}},
    ["timestamp", "objects"],
)
GRIPPER: Final = _obj(
    "manipctl.GripperState", "Jaw gap and grip force",
    {"timestamp": TIME, "width": {**NULLABLE_NUMBER, "description": "Jaw gap [m]"},
     "force": {**NULLABLE_NUMBER, "description": "Sum of finger normal forces on non-robot geoms [N]"}},
    ["timestamp", "width", "force"],
)
CONTACTS: Final = _obj(
    "manipctl.Contacts", "Every contact of the simulation",
    {"timestamp": TIME, "contacts": {"type": "array", "items": _obj(
        "manipctl.Contact", "",
        {"body1": {"type": "string"}, "body2": {"type": "string"}, "force": _num("Normal force [N]"),
         "position": VECTOR3, "distance": _num("Signed distance [m] (negative: penetration)")},
        ["body1", "body2", "force", "position", "distance"])}},
    ["timestamp", "contacts"],
)
RESULT: Final = _obj(
    "manipctl.RunResult",
    "How the run ended: the `manipctl run --format json` report (planning times null unless wall-clock times are "
    "logged), written last",
    {"timestamp": TIME, "status": {"enum": ["succeeded", "failed", "interrupted", "error"]},
     "report": {"type": "object"}, "message": {"type": "string"}},
    ["timestamp", "status", "report", "message"],
)

_GRASP: Final = _obj(
    "manipctl.Grasp", "A grasp as the TCP pose in the world",
    {"rank": {"type": "integer", "minimum": 0}, "score": _num("Quality in [0, 1]"),
     "width": _num("Object extent between the jaws [m]"), "pose": POSE,
     "label": {"type": "string"}, "approach": {**VECTOR3, "description": "Approach direction (unit, world)"},
     "closing": {**VECTOR3, "description": "Closing direction of the jaws (unit, world)"}},
    ["rank", "score", "width", "pose", "label", "approach", "closing"],
)
DETECTION: Final = _obj(
    "manipctl.Detection",
    "One detect_grasps: what the camera saw and the grasps found, best first (the chosen one is kept[0])",
    {"timestamp": TIME, "step": {"type": "string"}, "camera": {"type": "string"},
     "frame_id": {"type": "string", "description": "The camera's optical frame (in /tf at this time)"},
     "camera_pose": {**POSE, "description": "The optical frame in the world"},
     "width": {"type": "integer", "minimum": 0}, "height": {"type": "integer", "minimum": 0},
     "points": {"type": "integer", "minimum": 0, "description": "Points the detector saw (after the region)"},
     "logged_points": {"type": "integer", "minimum": 0, "description": "Points on /camera/points (downsampled)"},
     "detected": {"type": "integer", "minimum": 0, "description": "Grasps found before the score threshold"},
     "above_threshold": {"type": "integer", "minimum": 0},
     "score_threshold": _num(), "max_grasps": {"type": "integer", "minimum": 1},
     "kept": {"type": "array", "items": _GRASP, "description": "The grasps stored for pick, best first"},
     "others": {"type": "array", "items": _GRASP,
                "description": "Best of the grasps not kept (below the threshold, or beyond max_grasps)"}},
    ["timestamp", "step", "camera", "frame_id", "camera_pose", "width", "height", "points", "logged_points",
     "detected", "above_threshold", "score_threshold", "max_grasps", "kept", "others"],
)
PICK: Final = _obj(
    "manipctl.PickCandidates",
    "The grasp candidates of a pick: logged once ranked (feasible / rejected / unchecked) and once finished "
    "(executed / failed / untried)",
    {"timestamp": TIME, "step": {"type": "string"}, "object": {"type": ["string", "null"]},
     "source": {"enum": ["planner", "detected"]}, "origin": {"type": "string"}, "finished": {"type": "boolean"},
     "executed": {"type": ["integer", "null"], "description": "Index of the executed candidate"},
     "candidates": {"type": "array", "items": _obj(
         "manipctl.PickCandidate", "",
         {**_GRASP["properties"],
          "status": {"enum": ["feasible", "rejected", "unchecked", "executed", "failed", "untried"]},
          "reason": {"type": "string"}},
         [*_GRASP["required"], "status", "reason"])}},
    ["timestamp", "step", "object", "source", "origin", "finished", "executed", "candidates"],
)

CHANNELS: Final[tuple[tuple[str, dict[str, Any]], ...]] = (
    (TOPIC_STEPS, STEP_EVENT),
    (TOPIC_TRAJECTORY, TRAJECTORY),
    (TOPIC_COMMANDS, COMMAND),
    (TOPIC_JOINT_STATES, JOINT_STATES),
    (TOPIC_TF, FRAME_TRANSFORMS),
    (TOPIC_TCP, POSE_IN_FRAME),
    (TOPIC_OBJECTS, OBJECT_POSES),
    (TOPIC_GRIPPER, GRIPPER),
    (TOPIC_CONTACTS, CONTACTS),
    (TOPIC_SCENE, SCENE_UPDATE),
    (TOPIC_LOG, LOG),
    (TOPIC_RESULT, RESULT),
    (TOPIC_CAMERA_DEPTH, RAW_IMAGE),
    (TOPIC_CAMERA_COLOR, RAW_IMAGE),
    (TOPIC_CAMERA_CALIBRATION, CAMERA_CALIBRATION),
    (TOPIC_CAMERA_POINTS, POINT_CLOUD),
    (TOPIC_GRASPS_DETECTED, SCENE_UPDATE),
    (TOPIC_GRASPS_PICK, SCENE_UPDATE),
    (TOPIC_DETECTIONS, DETECTION),
    (TOPIC_PICK, PICK),
)
"""(topic, schema) of every channel, in registration order."""


# --- message helpers --------------------------------------------------------------------------------------------
def time_ns(t: float) -> int:
    """Simulated time [s] as integer nanoseconds (the MCAP log time)."""
    return max(0, round(t * 1e9))


def stamp(ns: int) -> dict[str, int]:
    """Foxglove's time object."""
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def finite(x: float | None) -> float | None:
    """JSON has no NaN / infinity: non-finite values are logged as null."""
    if x is None:
        return None
    v = float(x)
    return v if math.isfinite(v) else None


def vec3(v: Any) -> dict[str, float | None]:
    return {"x": finite(v[0]), "y": finite(v[1]), "z": finite(v[2])}


def quat(q_xyzw: Any) -> dict[str, float | None]:
    return {"x": finite(q_xyzw[0]), "y": finite(q_xyzw[1]), "z": finite(q_xyzw[2]), "w": finite(q_xyzw[3])}


def pose(xyz: Any, q_xyzw: Any) -> dict[str, Any]:
    return {"position": vec3(xyz), "orientation": quat(q_xyzw)}


def _sanitize(obj: object) -> object:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _sanitize(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_sanitize(v) for v in obj]
    return obj


def encode(obj: object) -> bytes:
    """Compact, deterministic JSON (floats as Python's shortest round-trip repr, so they read back exactly);
    non-finite numbers become null."""
    try:
        text = json.dumps(obj, separators=(",", ":"), allow_nan=False)
    except ValueError:
        text = json.dumps(_sanitize(obj), separators=(",", ":"), allow_nan=False)
    return text.encode("utf-8")


def schema_bytes(schema: dict[str, Any]) -> bytes:
    return json.dumps(schema, separators=(",", ":"), sort_keys=True).encode("utf-8")


__all__ = [
    "CHANNELS",
    "FORMAT_VERSION",
    "METADATA_RESULT",
    "METADATA_RUN",
    "PERCEPTION_TOPICS",
    "PROFILE",
    "encode",
    "finite",
    "pose",
    "quat",
    "stamp",
    "time_ns",
    "vec3",
]
