"""`manipctl replay --overlay perception`: the logged cloud and grasps drawn into the rendered frames.

At a frame's time the overlay shows the cloud of the latest detection (in the world, where the camera saw it,
coloured by height) and its ranked grasps as arrows along the approach axis: the chosen one green with its
score and a gripper outline, the other kept ones red (low score) to yellow (high), the best of the others
faded. Once a pick has ranked its candidates (at or after that detection), its candidates replace the
detection's grasps: the executed one green, failed ones red, rejected ones faded. Everything is added to the
MuJoCo scene as decoration geoms, so the robot and the objects hide what lies behind them.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from manipctl.geometry import quat_matrix
from manipctl.record import schemas as S
from manipctl.record.detections import decode_cloud
from manipctl.record.perception import ARROW_LENGTH, CHOSEN_ARROW_LENGTH, gripper_outline
from manipctl.record.reader import RunLog

POINT_SIZE = 0.0018
"""Half edge of the cube drawn for a cloud point [m]."""
HEIGHT_RANGE = 0.06
"""Cloud colours span this much height above the cloud's lowest point [m]."""
VIDEO_POINTS = 2000
"""Cloud points drawn per video frame (every point costs ~0.15 ms of software rendering); a PNG draws them all."""
_RGBA = tuple[float, float, float, float]
CHOSEN: _RGBA = (0.1, 0.85, 0.2, 1.0)
FAILED: _RGBA = (0.9, 0.1, 0.1, 1.0)


def _rgba(c: dict[str, float]) -> _RGBA:
    return (float(c["r"]), float(c["g"]), float(c["b"]), float(c["a"]))


def _vec(d: dict[str, Any]) -> np.ndarray:
    return np.array([d["x"], d["y"], d["z"]], dtype=float)


@dataclass(frozen=True)
class Marker:
    """A grasp to draw: the record (pose, approach, closing, width), colour, and an optional label."""

    grasp: dict[str, Any]
    rgba: _RGBA
    bold: bool = False
    label: str = ""
    outline: bool = False


@dataclass(frozen=True)
class _Detection:
    time: float
    cloud_world: np.ndarray
    colors: np.ndarray
    markers: tuple[Marker, ...]
    focus: np.ndarray
    """Where to look: the chosen grasp, else the cloud's centroid."""


def _score_rgba(score: float, alpha: float) -> _RGBA:
    s = min(1.0, max(0.0, score))
    return (1.0, 0.15 + 0.75 * s, 0.05, alpha)


def _height_colors(z: np.ndarray) -> np.ndarray:
    """Blue (low) through cyan and yellow to red (high), as a depth-coloured cloud in RViz."""
    t = np.clip((z - (z.min() if len(z) else 0.0)) / HEIGHT_RANGE, 0.0, 1.0)
    r = np.clip(2.0 * t - 0.5, 0.0, 1.0)
    g = np.clip(1.5 - np.abs(2.0 * t - 1.0) * 1.5, 0.0, 1.0)
    b = np.clip(1.0 - 2.0 * t, 0.0, 1.0) * 0.9 + 0.1
    return np.stack([r, g, b, np.ones_like(t)], axis=1)


class PerceptionOverlay:
    """The detections and picks of a log, ready to draw at any time of the run."""

    def __init__(self, log: RunLog, max_points: int | None = None) -> None:
        """max_points: draw at most this many points of each cloud (evenly spread over it); None: all."""
        clouds = {(m.log_time, m.data.get("frame_id")): m.data for m in log.topic(S.TOPIC_CAMERA_POINTS)}
        self.detections: list[_Detection] = []
        for m in log.topic(S.TOPIC_DETECTIONS):
            d = m.data
            try:
                T = np.eye(4)
                pose = d["camera_pose"]
                T[:3, :3] = quat_matrix([pose["orientation"][k] for k in "xyzw"])
                T[:3, 3] = _vec(pose["position"])
                cloud = clouds.get((m.log_time, d["frame_id"]))
                local = decode_cloud(cloud) if cloud is not None else np.zeros((0, 3))
                if max_points is not None and len(local) > max_points:
                    local = local[np.linspace(0, len(local) - 1, max_points).astype(int)]
                world = local @ T[:3, :3].T + T[:3, 3]
                kept, others = list(d["kept"]), list(d["others"])
            except (KeyError, TypeError, ValueError):
                continue
            markers = [Marker(g, _score_rgba(float(g["score"]), 0.3)) for g in others]
            markers += [Marker(g, _score_rgba(float(g["score"]), 1.0)) for g in kept[1:]]
            if kept:
                markers.append(Marker(kept[0], CHOSEN, True, f"{float(kept[0]['score']):.2f}", True))
            focus = (_vec(kept[0]["pose"]["position"]) if kept
                     else world.mean(axis=0) if len(world) else T[:3, 3])
            self.detections.append(_Detection(m.log_time * 1e-9, world, _height_colors(world[:, 2]),
                                              tuple(markers), focus))
        self.picks: list[tuple[float, tuple[Marker, ...]]] = []
        self._pick_focus: list[tuple[float, np.ndarray]] = []
        for m in log.topic(S.TOPIC_PICK):
            try:
                candidates = m.data["candidates"]
                self.picks.append((m.log_time * 1e-9, self._pick_markers(candidates)))
                if candidates and not m.data["finished"]:
                    self._pick_focus.append((m.log_time * 1e-9, _vec(candidates[0]["pose"]["position"])))
            except (KeyError, TypeError, ValueError):
                continue
        self._detection_times = [d.time for d in self.detections]
        self._pick_times = [t for t, _ in self.picks]

    @staticmethod
    def _pick_markers(candidates: list[dict[str, Any]]) -> tuple[Marker, ...]:
        out = []
        last = []
        for g in candidates:
            status = g["status"]
            if status == "executed":
                last.append(Marker(g, CHOSEN, True, f"executed {float(g['score']):.2f}", True))
            elif status == "failed":
                last.append(Marker(g, FAILED, False, f"failed ({str(g['reason']).split(':')[0]})"))
            elif status == "rejected":
                out.append(Marker(g, (0.6, 0.6, 0.6, 0.3)))
            elif status == "unchecked":
                continue
            else:
                out.append(Marker(g, _score_rgba(float(g["score"]), 0.85)))
        return tuple(out + last)

    def __bool__(self) -> bool:
        return bool(self.detections or self.picks)

    @property
    def moment(self) -> float | None:
        """The time [s] that shows the most: the last detection, else the last pick's ranking."""
        if self.detections:
            return self.detections[-1].time
        return self._pick_focus[-1][0] if self._pick_focus else None

    @property
    def focus(self) -> np.ndarray | None:
        """A point to look at: the last detection's chosen grasp (or its cloud), else the last pick's best
        candidate."""
        if self.detections:
            return self.detections[-1].focus
        return self._pick_focus[-1][1] if self._pick_focus else None

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, tuple[Marker, ...]]:
        """(cloud points in the world, their RGBA, grasp markers) shown at time `t` [s]."""
        i = bisect.bisect_right(self._detection_times, t + 1e-12) - 1
        j = bisect.bisect_right(self._pick_times, t + 1e-12) - 1
        cloud: np.ndarray = np.zeros((0, 3))
        colors: np.ndarray = np.zeros((0, 4))
        markers: tuple[Marker, ...] = ()
        if i >= 0:
            d = self.detections[i]
            cloud, colors, markers = d.cloud_world, d.colors, d.markers
        if j >= 0 and (i < 0 or self.picks[j][0] >= self.detections[i].time):
            markers = self.picks[j][1]
        return cloud, colors, markers

    def draw(self, scn: mujoco.MjvScene, t: float) -> None:
        """Add the overlay at time `t` [s] to a scene filled by mjv_updateScene (as far as `maxgeom` allows)."""
        cloud, colors, markers = self.at(t)
        eye = np.eye(3).reshape(9)
        size = np.array([POINT_SIZE] * 3)
        for p, c in zip(cloud, colors, strict=True):
            if not _add(scn, mujoco.mjtGeom.mjGEOM_BOX, size, p, eye, c):
                return
        for mk in markers:
            self._marker(scn, mk)

    @staticmethod
    def _marker(scn: mujoco.MjvScene, mk: Marker) -> None:
        g = mk.grasp
        a = _vec(g["approach"])
        a /= np.linalg.norm(a)
        head = _vec(g["pose"]["position"])
        tail = head - (CHOSEN_ARROW_LENGTH if mk.bold else ARROW_LENGTH) * a
        rgba = np.array(mk.rgba)
        geom = _add(scn, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).reshape(9), rgba)
        if geom is None:
            return
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, 0.007 if mk.bold else 0.003, tail, head)
        if mk.outline:
            pts = gripper_outline(g)
            for k in range(0, len(pts), 2):
                seg = _add(scn, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).reshape(9), rgba)
                if seg is None:
                    return
                mujoco.mjv_connector(seg, mujoco.mjtGeom.mjGEOM_CAPSULE, 0.0015, pts[k], pts[k + 1])
        if mk.label:
            lab = _add(scn, mujoco.mjtGeom.mjGEOM_LABEL, np.zeros(3), tail - 0.012 * a, np.eye(3).reshape(9), rgba)
            if lab is not None:
                lab.label = mk.label


def _add(scn: mujoco.MjvScene, kind: int, size: np.ndarray, pos: np.ndarray, mat: np.ndarray,
         rgba: np.ndarray) -> Any:
    """Append a decoration geom to the scene; None when the scene is full."""
    if scn.ngeom >= scn.maxgeom:
        return None
    geom = scn.geoms[scn.ngeom]
    mujoco.mjv_initGeom(geom, kind, np.asarray(size, dtype=float), np.asarray(pos, dtype=float),
                        np.asarray(mat, dtype=float), np.asarray(rgba, dtype=np.float32))
    geom.category = mujoco.mjtCatBit.mjCAT_DECOR
    scn.ngeom += 1
    return geom


__all__ = ["Marker", "PerceptionOverlay"]
