"""What a grasp detection and a pick put in the log: camera images, calibration, the cloud and the ranked grasps.

Messages are Foxglove's well-known schemas as JSON (binary fields base64, as Foxglove's JSON schemas say):
`foxglove.RawImage` (depth as `16UC1` millimetres, 0 where the camera saw nothing, like a ROS depth camera;
color as `rgb8`), `foxglove.CameraCalibration` (pixel centers at integer coordinates, as OpenCV and ROS: the
principal point is half a pixel less than MuJoCo's), `foxglove.PointCloud` (float32 x, y, z in the camera's
optical frame, downsampled on a voxel grid) and `foxglove.SceneUpdate` (grasps as arrows along the approach
axis, in the world). `manipctl.Detection` and `manipctl.PickCandidates` hold the same grasps as plain records for
`manipctl replay` (summaries, overlays).

The camera's optical frame is `camera/<name>` in `/tf`, published once per detection at the pose the frame was
rendered from: the cloud stays where it was seen while the robot moves on.
"""

from __future__ import annotations

import base64
from typing import Any, Final

import numpy as np

from manipctl.geometry import RigidPose
from manipctl.grasps import CandidateState, GraspCandidate, PickCandidates
from manipctl.record import schemas as S

MAX_CLOUD_POINTS: Final = 6000
"""A logged cloud keeps at most this many points (one per voxel of the coarsest grid needed)."""
VOXEL_START: Final = 0.002
"""Finest voxel edge tried [m]; it grows by VOXEL_GROWTH until the cloud fits MAX_CLOUD_POINTS."""
VOXEL_GROWTH: Final = 1.25
MAX_OTHERS: Final = 30
"""Grasps not kept that are still drawn (faded) and listed."""
MAX_REJECTED_DRAWN: Final = 40
"""Rejected pick candidates drawn (all are listed in the record)."""
ARROW_LENGTH: Final = 0.08
"""Length of a grasp arrow [m]: its head touches the grasp point, its tail is this far back along the approach."""
CHOSEN_ARROW_LENGTH: Final = 0.12
"""The chosen (or executed) grasp's arrow is longer, so that it stands out of a cluster of similar grasps [m]."""
CHOSEN_COLOR: Final = {"r": 0.1, "g": 0.85, "b": 0.2, "a": 1.0}
FAILED_COLOR: Final = {"r": 0.9, "g": 0.1, "b": 0.1, "a": 0.9}


def camera_frame(camera: str) -> str:
    """The `/tf` frame of a camera's optical frame (x right, y down, z forward)."""
    return f"camera/{camera}"


def score_color(score: float, alpha: float = 1.0) -> dict[str, float]:
    """Low scores red, high ones yellow (green is kept for the chosen grasp)."""
    s = min(1.0, max(0.0, float(score)))
    return {"r": 1.0, "g": round(0.15 + 0.75 * s, 4), "b": 0.05, "a": alpha}


def downsample(points: np.ndarray, max_points: int = MAX_CLOUD_POINTS) -> np.ndarray:
    """Indices (ascending) of one point per voxel, on the finest grid (VOXEL_START, growing) that keeps at most
    `max_points`. The kept points are points of the cloud, not averages, so each still lies on its pixel's ray."""
    n = len(points)
    if n <= max_points:
        return np.arange(n)
    lo = points.min(axis=0)
    size = VOXEL_START
    while True:
        cells = np.floor((points - lo) / size).astype(np.int64)
        dims = cells.max(axis=0) + 1
        keys = (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]
        _, first = np.unique(keys, return_index=True)
        if len(first) <= max_points:
            return np.sort(first)
        size *= VOXEL_GROWTH


def _b64(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


def depth_message(depth: np.ndarray, frame_id: str, ns: int) -> dict[str, Any]:
    """`foxglove.RawImage` `16UC1`: depth [mm] rounded, 0 where NaN (no return)."""
    h, w = depth.shape
    mm = np.where(np.isfinite(depth), np.clip(np.rint(np.nan_to_num(depth) * 1000.0), 0, 65535), 0)
    return {"timestamp": S.stamp(ns), "frame_id": frame_id, "width": int(w), "height": int(h), "encoding": "16UC1",
            "step": 2 * int(w), "data": _b64(mm.astype("<u2").tobytes())}


def color_message(rgb: np.ndarray, frame_id: str, ns: int) -> dict[str, Any]:
    """`foxglove.RawImage` `rgb8`."""
    h, w, _ = rgb.shape
    return {"timestamp": S.stamp(ns), "frame_id": frame_id, "width": int(w), "height": int(h), "encoding": "rgb8",
            "step": 3 * int(w), "data": _b64(np.ascontiguousarray(rgb, dtype=np.uint8).tobytes())}


def calibration_message(width: int, height: int, fx: float, fy: float, cx: float, cy: float, frame_id: str,
                        ns: int) -> dict[str, Any]:
    """`foxglove.CameraCalibration` of a pinhole camera whose pixel (u, v) is centered at (u + 0.5, v + 0.5)
    (MuJoCo's): K uses the integer-centered convention of ROS, so its principal point is (cx - 0.5, cy - 0.5)."""
    px, py = cx - 0.5, cy - 0.5
    return {"timestamp": S.stamp(ns), "frame_id": frame_id, "width": int(width), "height": int(height),
            "distortion_model": "plumb_bob", "D": [0.0] * 5,
            "K": [fx, 0.0, px, 0.0, fy, py, 0.0, 0.0, 1.0], "R": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            "P": [fx, 0.0, px, 0.0, 0.0, fy, py, 0.0, 0.0, 0.0, 1.0, 0.0]}


def cloud_message(points: np.ndarray, frame_id: str, ns: int) -> dict[str, Any]:
    """`foxglove.PointCloud`: float32 x, y, z [m] per point in `frame_id`."""
    fields = [{"name": axis, "offset": 4 * i, "type": 7} for i, axis in enumerate("xyz")]
    data = np.ascontiguousarray(points, dtype="<f4").tobytes()
    return {"timestamp": S.stamp(ns), "frame_id": frame_id, "pose": S.pose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
            "point_stride": 12, "fields": fields, "data": _b64(data)}


def camera_transform(T_world_camera: np.ndarray, frame_id: str, ns: int) -> dict[str, Any]:
    """A `foxglove.FrameTransforms` with the camera's optical frame in the world."""
    p = RigidPose.from_matrix(T_world_camera)
    return {"transforms": [{"timestamp": S.stamp(ns), "parent_frame_id": S.WORLD_FRAME, "child_frame_id": frame_id,
                            "translation": S.vec3(p.xyz), "rotation": S.quat(p.quat_xyzw)}]}


def grasp_json(rank: int, c: GraspCandidate, approach: np.ndarray, closing: np.ndarray) -> dict[str, Any]:
    """A grasp record: its TCP pose in the world, and its approach and closing directions there (unit)."""
    p = RigidPose.from_matrix(c.T_world_tcp)
    R = c.rotation
    return {"rank": rank, "score": float(c.score), "width": float(c.width), "pose": S.pose(p.xyz, p.quat_xyzw),
            "label": c.label, "approach": S.vec3(R @ approach), "closing": S.vec3(R @ closing)}


def _vec(d: dict[str, Any]) -> np.ndarray:
    return np.array([d["x"], d["y"], d["z"]], dtype=float)


def _arrow(g: dict[str, Any], color: dict[str, float], bold: bool = False) -> dict[str, Any]:
    """An arrow whose head touches the grasp point, pointing along the approach."""
    a = _vec(g["approach"])
    a /= np.linalg.norm(a)
    length = CHOSEN_ARROW_LENGTH if bold else ARROW_LENGTH
    tail = _vec(g["pose"]["position"]) - length * a
    # a rotation taking +x (Foxglove's arrow axis) to the approach
    helper = np.array([0.0, 0.0, 1.0]) if abs(a[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    y = np.cross(helper, a)
    y /= np.linalg.norm(y)
    R = np.stack([a, y, np.cross(a, y)], axis=1)
    q = RigidPose.from_matrix(np.block([[R, np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]])).quat_xyzw
    head = 0.02
    return {"pose": S.pose(tail, q), "shaft_length": length - head, "shaft_diameter": 0.005 if bold else 0.003,
            "head_length": head, "head_diameter": 0.014 if bold else 0.009, "color": color}


def gripper_outline(g: dict[str, Any]) -> list[np.ndarray]:
    """Line segments (pairs of points, world) of a simple parallel gripper open around the grasp: two fingers
    from 1 cm past the grasp point to 4 cm behind it, the palm across, and the wrist behind the palm."""
    a = _vec(g["approach"])
    c = _vec(g["closing"])
    p = _vec(g["pose"]["position"])
    half = 0.5 * float(g["width"]) + 0.006
    tip, base = p + 0.01 * a, p - 0.04 * a
    out = []
    for sign in (-1.0, 1.0):
        out += [tip + sign * half * c, base + sign * half * c]
    out += [base - half * c, base + half * c, base, base - 0.04 * a]
    return out


def _label(g: dict[str, Any], text: str, color: dict[str, float]) -> dict[str, Any]:
    a = _vec(g["approach"])
    at = _vec(g["pose"]["position"]) - (CHOSEN_ARROW_LENGTH + 0.015) * a
    return {"pose": S.pose(at, (0.0, 0.0, 0.0, 1.0)), "billboard": True, "font_size": 14.0, "scale_invariant": True,
            "color": color, "text": text}


def _entity(entity_id: str, ns: int, arrows: list[dict[str, Any]], texts: list[dict[str, Any]],
            lines: list[dict[str, Any]], metadata: dict[str, str]) -> dict[str, Any]:
    return {"timestamp": S.stamp(ns), "frame_id": S.WORLD_FRAME, "id": entity_id, "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": False, "metadata": [{"key": k, "value": v} for k, v in metadata.items()],
            "arrows": arrows, "cubes": [], "spheres": [], "cylinders": [], "lines": lines, "triangles": [],
            "texts": texts, "models": []}


def _outline(g: dict[str, Any], color: dict[str, float]) -> dict[str, Any]:
    pts = gripper_outline(g)
    return {"type": 2, "pose": S.pose((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)), "thickness": 3.0,
            "scale_invariant": True, "points": [S.vec3(p) for p in pts], "color": color, "colors": [],
            "indices": []}


def detection_record(label: str, camera: str, ns: int, T_world_camera: np.ndarray, width: int, height: int,
                     n_points: int, n_logged: int, n_above: int, score_threshold: float, max_grasps: int,
                     kept: list[dict[str, Any]], others: list[dict[str, Any]], detected: int) -> dict[str, Any]:
    """The `manipctl.Detection` record."""
    p = RigidPose.from_matrix(T_world_camera)
    return {"timestamp": S.stamp(ns), "step": label, "camera": camera, "frame_id": camera_frame(camera),
            "camera_pose": S.pose(p.xyz, p.quat_xyzw), "width": width, "height": height, "points": n_points,
            "logged_points": n_logged, "detected": detected, "above_threshold": n_above,
            "score_threshold": float(score_threshold), "max_grasps": max_grasps, "kept": kept,
            "others": others[:MAX_OTHERS]}


def detection_scene(record: dict[str, Any], ns: int) -> dict[str, Any]:
    """The ranked grasps of a detection: kept ones coloured by score, the chosen (best) one green with its score
    and a gripper outline, the best of the others faded."""
    label = record["step"]
    kept, others = record["kept"], record["others"]
    arrows = [_arrow(g, CHOSEN_COLOR if i == 0 else score_color(g["score"]), bold=i == 0)
              for i, g in enumerate(kept)]
    texts, lines = [], []
    if kept:
        texts.append(_label(kept[0], f"{kept[0]['score']:.2f}", CHOSEN_COLOR))
        lines.append(_outline(kept[0], CHOSEN_COLOR))
    meta = {"camera": record["camera"], "points": str(record["points"]), "detected": str(record["detected"]),
            "above_threshold": str(record["above_threshold"]), "score_threshold": f"{record['score_threshold']:g}",
            "chosen_score": f"{kept[0]['score']:.3f}" if kept else "none"}
    faded = [_arrow(g, score_color(g["score"], alpha=0.25)) for g in others]
    return {"deletions": [], "entities": [
        _entity(f"grasps/{label}", ns, arrows, texts, lines, meta),
        _entity(f"grasps/{label}/not_kept", ns, faded, [], [],
                {"why": f"below the score threshold {record['score_threshold']:g} or beyond max_grasps"}),
    ]}


def _state_json(i: int, s: CandidateState, approach: np.ndarray, closing: np.ndarray) -> dict[str, Any]:
    return {**grasp_json(i, s.candidate, approach, closing), "status": s.status, "reason": s.reason}


def pick_record(label: str, pick: PickCandidates, ns: int, approach: np.ndarray,
                closing: np.ndarray) -> dict[str, Any]:
    """The `manipctl.PickCandidates` record."""
    return {"timestamp": S.stamp(ns), "step": label, "object": pick.object, "source": pick.source,
            "origin": pick.origin, "finished": pick.finished, "executed": pick.executed,
            "candidates": [_state_json(i, s, approach, closing) for i, s in enumerate(pick.candidates)]}


def pick_scene(record: dict[str, Any], ns: int) -> dict[str, Any]:
    """A pick's candidates: the executed one green with its score, failed ones red with the stage that failed,
    feasible (or untried) ones coloured by score, rejected ones faded (their reasons in the metadata); unchecked
    ones are only counted."""
    arrows, texts, lines = [], [], []
    meta: dict[str, str] = {"origin": record["origin"], "finished": str(record["finished"]).lower()}
    rejected = 0
    for g in record["candidates"]:
        status = g["status"]
        if status == "executed":
            arrows.append(_arrow(g, CHOSEN_COLOR, bold=True))
            texts.append(_label(g, f"executed {g['score']:.2f}", CHOSEN_COLOR))
            lines.append(_outline(g, CHOSEN_COLOR))
        elif status == "failed":
            arrows.append(_arrow(g, FAILED_COLOR))
            texts.append(_label(g, f"failed ({g['reason'].split(':')[0]})", FAILED_COLOR))
        elif status == "unchecked":
            meta["unchecked"] = str(int(meta.get("unchecked", "0")) + 1)
        elif status == "rejected":
            if rejected < MAX_REJECTED_DRAWN:
                arrows.append(_arrow(g, {"r": 0.6, "g": 0.6, "b": 0.6, "a": 0.25}))
            rejected += 1
        else:
            arrows.append(_arrow(g, score_color(g["score"], alpha=0.8)))
        if status in ("rejected", "failed"):
            meta[f"{status} #{g['rank']} {g['label']}"] = g["reason"]
    return {"deletions": [], "entities": [_entity(f"pick/{record['step']}", ns, arrows, texts, lines, meta)]}


__all__ = [
    "MAX_CLOUD_POINTS",
    "calibration_message",
    "camera_frame",
    "camera_transform",
    "cloud_message",
    "color_message",
    "depth_message",
    "detection_record",
    "detection_scene",
    "downsample",
    "grasp_json",
    "gripper_outline",
    "pick_record",
    "pick_scene",
    "score_color",
]
