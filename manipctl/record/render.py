"""Pictures of a logged run: offscreen MuJoCo frames (PNG, MP4) and joint plots against the limits.

Frames show the logged states (joint states and object poses) on the scene rebuilt from the log's
attachments. Rendering is offscreen: EGL (Mesa llvmpipe works without a GPU), else OSMesa when installed.
MP4 encoding pipes the frames to the ffmpeg binary that the `imageio-ffmpeg` wheel ships.
"""

from __future__ import annotations

import bisect
import functools
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import mujoco
import numpy as np

from manipctl.record import schemas as S
from manipctl.record.reader import RunLog
from manipctl.record.replay import ReplayError, scene_from_log
from manipctl.sim.gl import OffscreenGLError, OffscreenTarget, offscreen_target
from manipctl.sim.scene import Scene


@dataclass(frozen=True)
class RenderOptions:
    width: int = 640
    """[px]"""
    height: int = 480
    """[px]"""
    fps: float = 30.0
    """Video frames per second of simulated time."""
    camera: str | None = None
    """A camera of the world or task by name; default: a view of the robot's workspace from the front left
    (world cameras are often perception cameras close above the table)."""
    overlay: Literal["none", "perception"] = "none"
    """`perception`: draw the logged cloud and grasps (manipctl.record.overlay); the default view then looks at
    the last detection's chosen grasp from closer."""


def _target(model: mujoco.MjModel, width: int, height: int) -> OffscreenTarget:
    """An offscreen render target (see manipctl.sim.gl)."""
    try:
        return offscreen_target(model, width, height)
    except OffscreenGLError as exc:
        raise ReplayError(str(exc)) from None


class Renderer:
    """Offscreen frames of one scene."""

    def __init__(self, scene: Scene, options: RenderOptions, focus: np.ndarray | None = None) -> None:
        """focus: a world point the default view looks at from closer (the overlay's grasp)."""
        self.scene = scene
        self.options = options
        m = scene.model
        w, h = options.width, options.height
        self._target = _target(m, w, h)
        self.data = mujoco.MjData(m)
        self._scn, self._opt, self._con, self._rect = (self._target.scene, self._target.option,
                                                       self._target.context, self._target.rect)
        self._pert = mujoco.MjvPerturb()
        self._rgb = np.empty((h, w, 3), dtype=np.uint8)
        self.camera = self._camera(options.camera, focus)
        self._qpos = scene.joint_qpos

    def _camera(self, name: str | None, focus: np.ndarray | None = None) -> mujoco.MjvCamera:
        cam = mujoco.MjvCamera()
        cameras = self.scene.cameras
        if name is not None and name not in cameras:
            raise ReplayError(f"unknown camera '{name}'; cameras: {', '.join(cameras) or '(none)'}")
        chosen = name
        if chosen is not None:
            cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            cam.fixedcamid = cameras[chosen].camera_id
            return cam
        # a default view: from the front-left of the robot, looking at its workspace
        base = np.asarray(self.scene.T_world_base, dtype=float)
        forward = base[:3, 0]
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = base[:3, 3] + 0.35 * forward + np.array([0.0, 0.0, 0.25])
        cam.distance = 1.9
        cam.azimuth = float(np.degrees(np.arctan2(forward[1], forward[0]))) + 150.0
        cam.elevation = -25.0
        if focus is not None:
            cam.lookat[:] = focus
            cam.distance = 0.75
            cam.elevation = -35.0
        return cam

    def set_state(self, joints: dict[str, float], objects: _Poses) -> None:
        """Joint positions by name (mimic joints included) and object poses (xyz, quat xyzw)."""
        d = self.data
        for name, value in joints.items():
            adr = self._qpos.get(name)
            if adr is not None and value is not None:
                d.qpos[adr] = value
        for name, (xyz, q) in objects.items():
            info = self.scene.objects.get(name)
            if info is not None and info.qpos_address is not None:
                a = info.qpos_address
                d.qpos[a:a + 3] = xyz
                d.qpos[a + 3:a + 7] = [q[3], q[0], q[1], q[2]]
        mujoco.mj_forward(self.scene.model, d)

    def frame(self, decorate: Callable[[mujoco.MjvScene], None] | None = None) -> np.ndarray:
        """The current state as an RGB image (height, width, 3); `decorate` may add geoms to the scene first."""
        m = self.scene.model
        mujoco.mjv_updateScene(m, self.data, self._opt, self._pert, self.camera, mujoco.mjtCatBit.mjCAT_ALL,
                               self._scn)
        if decorate is not None:
            decorate(self._scn)
        mujoco.mjr_render(self._rect, self._scn, self._con)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._con)
        return np.flipud(self._rgb).copy()

    def close(self) -> None:
        self._target.free()


_Poses = dict[str, tuple[list[float], list[float]]]


def _states(log: RunLog) -> tuple[list[float], list[dict[str, float]], list[_Poses]]:
    times: list[float] = []
    joints: list[dict[str, float]] = []
    objects: list[_Poses] = []
    by_time = {m.log_time: m for m in log.topic(S.TOPIC_OBJECTS)}
    for m in log.topic(S.TOPIC_JOINT_STATES):
        times.append(m.log_time * 1e-9)
        joints.append({j["name"]: j.get("position") for j in m.data.get("joints", [])})
        om = by_time.get(m.log_time)
        poses: _Poses = {}
        if om is not None:
            for o in om.data.get("objects", []):
                p = o["pose"]
                poses[o["name"]] = ([p["position"][k] for k in "xyz"], [p["orientation"][k] for k in "xyzw"])
        objects.append(poses)
    if not times:
        raise ReplayError("the log has no joint states to render")
    return times, joints, objects


def frames(log: RunLog, options: RenderOptions, times: list[float] | None = None) -> Iterator[np.ndarray]:
    """Frames at `times` [s] of simulated time (default: every 1/fps over the run); each shows the last logged
    state at or before its time."""
    t_log, joints, objects = _states(log)
    if times is None:
        n = int(t_log[-1] * options.fps) + 1
        times = [k / options.fps for k in range(n)]
    overlay = None
    if options.overlay == "perception":
        from manipctl.record.overlay import VIDEO_POINTS, PerceptionOverlay

        overlay = PerceptionOverlay(log, None if len(times) == 1 else VIDEO_POINTS)
    with scene_from_log(log) as scene:
        renderer = Renderer(scene, options, overlay.focus if overlay is not None else None)
        try:
            for t in times:
                i = max(0, bisect.bisect_right(t_log, t + 1e-12) - 1)
                renderer.set_state(joints[i], objects[i])
                yield renderer.frame(functools.partial(overlay.draw, t=t) if overlay is not None else None)
        finally:
            renderer.close()


def write_png(log: RunLog, path: Path, options: RenderOptions | None = None, *, time: float | None = None) -> Path:
    """The state at `time` [s] (default: the last logged state) as a PNG."""
    from PIL import Image

    options = options or RenderOptions()
    t_end = log.topic(S.TOPIC_JOINT_STATES)[-1].log_time * 1e-9 if log.topic(S.TOPIC_JOINT_STATES) else 0.0
    image = next(frames(log, options, [t_end if time is None else time]))
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(path)
    return path


def write_video(log: RunLog, path: Path, options: RenderOptions | None = None) -> int:
    """An H.264 MP4 of the run at `options.fps` (simulated time = video time); returns the number of frames."""
    import imageio_ffmpeg  # type: ignore[import-untyped]

    options = options or RenderOptions()
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = imageio_ffmpeg.write_frames(str(path), (options.width, options.height), fps=options.fps,
                                         codec="libx264", pix_fmt_out="yuv420p", macro_block_size=2,
                                         ffmpeg_log_level="error")
    writer.send(None)
    count = 0
    try:
        for image in frames(log, options):
            writer.send(np.ascontiguousarray(image).tobytes())
            count += 1
    finally:
        writer.close()
    return count


def write_plot(log: RunLog, path: Path) -> Path:
    """Positions, velocities and accelerations of each arm joint over time, with the robot's limits.

    Lines: the planned trajectories (placed at their execution start); dots: the executed joint states
    (accelerations of the executed motion are finite differences of the logged velocities).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    limits = _limits(log)
    names = [n for n in json_list(log.info.get("joint_names", "[]")) if n in limits]
    t_log = np.array([m.log_time * 1e-9 for m in log.topic(S.TOPIC_JOINT_STATES)])
    if not names or len(t_log) == 0:
        raise ReplayError("the log has no joint states to plot")
    q = {n: [] for n in names}  # type: dict[str, list[float]]
    qd = {n: [] for n in names}  # type: dict[str, list[float]]
    for m in log.topic(S.TOPIC_JOINT_STATES):
        by_name = {j["name"]: j for j in m.data.get("joints", [])}
        for n in names:
            q[n].append(_f(by_name.get(n, {}).get("position")))
            qd[n].append(_f(by_name.get(n, {}).get("velocity")))
    fig, axes = plt.subplots(len(names), 3, figsize=(14, 1.9 * len(names) + 1), sharex=True, squeeze=False)
    titles = ("position [rad|m]", "velocity [rad/s|m/s]", "acceleration [rad/s²|m/s²]")
    for col, title in enumerate(titles):
        axes[0][col].set_title(title)
    for traj in log.topic(S.TOPIC_TRAJECTORY):
        d = traj.data
        t0 = traj.log_time * 1e-9
        t = t0 + np.asarray(d.get("t", []), dtype=float)
        for key, col in (("q", 0), ("qd", 1), ("qdd", 2)):
            values = np.asarray(d.get(key, []), dtype=float)
            for j, n in enumerate(d.get("joint_names", [])):
                if n in names and values.ndim == 2 and values.shape[0] == len(t):
                    axes[names.index(n)][col].plot(t, values[:, j], color="tab:blue", lw=1.2)
    for row, n in enumerate(names):
        ax_q, ax_v, ax_a = axes[row]
        ax_q.plot(t_log, q[n], ".", color="k", ms=1.5)
        ax_v.plot(t_log, qd[n], ".", color="k", ms=1.5)
        if len(t_log) > 1:
            ax_a.plot(t_log[1:], np.diff(qd[n]) / np.diff(t_log), ".", color="k", ms=1.5)
        lo, hi, vmax, amax = limits[n]
        for ax, bounds in ((ax_q, (lo, hi)), (ax_v, (-vmax, vmax) if vmax else None),
                           (ax_a, (-amax, amax) if amax else None)):
            if bounds is not None:
                for b in bounds:
                    ax.axhline(b, color="tab:red", ls="--", lw=0.8)
        ax_q.set_ylabel(n, fontsize=8)
    for col in range(3):
        axes[-1][col].set_xlabel("simulated time [s]")
    fig.suptitle(f"{log.info.get('task', '?')}: planned (lines), executed (dots), limits (red dashed)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def json_list(text: str) -> list[str]:
    import json

    try:
        value = json.loads(text)
    except ValueError:
        return []
    return [str(v) for v in value] if isinstance(value, list) else []


def _f(v: Any) -> float:
    return float(v) if isinstance(v, int | float) else float("nan")


def _limits(log: RunLog) -> dict[str, tuple[float, float, float | None, float | None]]:
    """(lower, upper, max velocity, max acceleration) per movable joint, from the attached URDF and robot.yaml."""
    import xml.etree.ElementTree as ET

    import yaml

    out: dict[str, tuple[float, float, float | None, float | None]] = {}
    urdf = log.attachments.get(S.ATTACH_URDF)
    if urdf is None:
        return out
    try:
        root = ET.fromstring(urdf)
        config = yaml.safe_load(log.attachments.get(S.ATTACH_ROBOT_YAML, b"{}")) or {}
    except (ET.ParseError, yaml.YAMLError):
        return out
    overrides = config.get("joint_limits", {}) if isinstance(config, dict) else {}
    for joint in root.iter("joint"):
        if joint.get("type") not in ("revolute", "prismatic", "continuous") or joint.find("mimic") is not None:
            continue
        limit = joint.find("limit")
        name = joint.get("name", "")
        lo = float(limit.get("lower", "-3.1416")) if limit is not None else -np.pi
        hi = float(limit.get("upper", "3.1416")) if limit is not None else np.pi
        v: float | None = float(limit.get("velocity", "0")) if limit is not None else None
        a: float | None = None
        extra = overrides.get(name, {}) if isinstance(overrides, dict) else {}
        if isinstance(extra, dict):
            v = extra.get("max_velocity", v)
            a = extra.get("max_acceleration", a)
        out[name] = (lo, hi, v or None, a)
    return out


__all__ = ["RenderOptions", "Renderer", "frames", "write_plot", "write_png", "write_video"]
