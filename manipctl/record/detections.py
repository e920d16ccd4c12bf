"""The detections and picks of a log, read back for `manipctl replay` (summaries, overlays). No heavy imports.

Reads the `manipctl.Detection` and `manipctl.PickCandidates` records and the `foxglove.PointCloud` of each
detection (see `manipctl.record.perception` for what they hold). Malformed records are skipped, never raised.
"""

from __future__ import annotations

import base64
import binascii
from dataclasses import dataclass
from typing import Any

import numpy as np

from manipctl.record import schemas as S
from manipctl.record.reader import RunLog


def _xyz(p: dict[str, Any]) -> list[float]:
    return [float(p["x"]), float(p["y"]), float(p["z"])]


def _xyzw(q: dict[str, Any]) -> list[float]:
    return [float(q["x"]), float(q["y"]), float(q["z"]), float(q["w"])]


@dataclass(frozen=True)
class DetectionSummary:
    """One detect_grasps as the log saw it."""

    step: str
    camera: str
    time: float
    """Simulated time [s]."""
    points: int
    """Points the detector saw."""
    logged_points: int
    detected: int
    above_threshold: int
    score_threshold: float
    kept: int
    chosen: dict[str, Any] | None
    """The best kept grasp: score, width [m], TCP pose in the world (xyz, quat_xyzw); None when none was kept."""

    def to_json(self) -> dict[str, Any]:
        return {"step": self.step, "camera": self.camera, "time": round(self.time, 6), "points": self.points,
                "logged_points": self.logged_points, "detected": self.detected,
                "above_threshold": self.above_threshold, "score_threshold": self.score_threshold,
                "kept": self.kept, "chosen": self.chosen}

    def line(self) -> str:
        head = (f"detection {self.step} (camera {self.camera}, t {self.time:.2f} s): {self.points} points "
                f"({self.logged_points} logged), {self.detected} grasps, {self.above_threshold} at or above "
                f"{self.score_threshold:.2f}, {self.kept} kept")
        if self.chosen is None:
            return head + ", none chosen"
        xyz = ", ".join(f"{v:.3f}" for v in self.chosen["xyz"])
        quat = ", ".join(f"{v:.3f}" for v in self.chosen["quat_xyzw"])
        return head + f"; chosen score {self.chosen['score']:.3f} at xyz ({xyz}), quat_xyzw ({quat})"


@dataclass(frozen=True)
class PickSummary:
    """The candidates of one pick step (its last record: the finished one, unless the log was cut)."""

    step: str
    origin: str
    feasible: int
    rejected: int
    unchecked: int
    failed: int
    executed: dict[str, Any] | None
    """The executed candidate: label, score, TCP pose in the world (xyz, quat_xyzw)."""

    def to_json(self) -> dict[str, Any]:
        return {"step": self.step, "origin": self.origin, "feasible": self.feasible, "rejected": self.rejected,
                "unchecked": self.unchecked, "failed": self.failed, "executed": self.executed}

    def line(self) -> str:
        head = (f"pick {self.step} ({self.origin}): {self.feasible} feasible, {self.rejected} rejected, "
                f"{self.unchecked} unchecked, {self.failed} failed")
        if self.executed is None:
            return head + ", none executed"
        xyz = ", ".join(f"{v:.3f}" for v in self.executed["xyz"])
        return head + f"; executed {self.executed['label']} (score {self.executed['score']:.3f}) at xyz ({xyz})"


def _grasp(g: dict[str, Any]) -> dict[str, Any]:
    return {"label": str(g.get("label", "")), "score": float(g["score"]), "width": float(g["width"]),
            "xyz": _xyz(g["pose"]["position"]), "quat_xyzw": _xyzw(g["pose"]["orientation"])}


def detection_summaries(log: RunLog) -> list[DetectionSummary]:
    out = []
    for m in log.topic(S.TOPIC_DETECTIONS):
        d = m.data
        try:
            kept = d["kept"]
            out.append(DetectionSummary(
                str(d["step"]), str(d["camera"]), m.log_time * 1e-9, int(d["points"]), int(d["logged_points"]),
                int(d["detected"]), int(d["above_threshold"]), float(d["score_threshold"]), len(kept),
                _grasp(kept[0]) if kept else None))
        except (KeyError, TypeError, ValueError, IndexError):
            continue
    return out


def pick_summaries(log: RunLog) -> list[PickSummary]:
    last: dict[str, dict[str, Any]] = {}
    for m in log.topic(S.TOPIC_PICK):
        if isinstance(m.data.get("step"), str):
            last[m.data["step"]] = m.data
    out = []
    for step, d in last.items():
        try:
            statuses = [c["status"] for c in d["candidates"]]
            executed = next((c for c in d["candidates"] if c["status"] == "executed"), None)
            out.append(PickSummary(step, str(d["origin"]), sum(s not in ("rejected", "unchecked") for s in statuses),
                                   statuses.count("rejected"), statuses.count("unchecked"), statuses.count("failed"),
                                   _grasp(executed) if executed is not None else None))
        except (KeyError, TypeError, ValueError):
            continue
    return out


def decode_cloud(data: dict[str, Any]) -> np.ndarray:
    """(N, 3) float points of a `foxglove.PointCloud` message with float32 x, y, z fields; (0, 3) if unreadable."""
    try:
        fields = {f["name"]: (int(f["offset"]), int(f["type"])) for f in data["fields"]}
        stride = int(data["point_stride"])
        raw = base64.b64decode(data["data"], validate=True)
        if stride <= 0 or any(fields.get(a, (0, 0))[1] != 7 for a in "xyz") or len(raw) % stride:
            return np.zeros((0, 3))
        rows = np.frombuffer(raw, dtype=np.uint8).reshape(-1, stride)
        cols = [rows[:, fields[a][0]:fields[a][0] + 4].copy().view("<f4")[:, 0] for a in "xyz"]
        return np.stack(cols, axis=1).astype(float)
    except (KeyError, TypeError, ValueError, binascii.Error):
        return np.zeros((0, 3))


__all__ = ["DetectionSummary", "PickSummary", "decode_cloud", "detection_summaries", "pick_summaries"]
