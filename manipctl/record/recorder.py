"""Recording a run: every planned trajectory, every simulation command and the simulated state, to MCAP.

`record_run` wraps `interpreter.run_task`. When the run context exists (`RunEvents.on_start`), the log gets
its metadata and attachments (resolved task, task and world files, robot.yaml, URDF, SRDF, mesh files of
mesh objects), the scene as a `foxglove.SceneUpdate` and the initial state; then

- the Session's state-changing calls (execute, gripper motions, step/wait, reset, teleports) are logged with
  their arguments on `/manipctl/commands` before they run: what `manipctl replay --verify` re-executes;
- a Session recorder samples the state every `period` of simulated time: joint states, link and object
  frames, TCP pose, object poses, gripper width and force, contacts;
- each planned trajectory (`RunEvents.on_trajectory`), each step start and end, and the final result;
- each detection (`RunEvents.on_detection`) and each pick's candidates (`RunEvents.on_grasp_candidates`), as
  `RecordOptions.perception` says (`manipctl.record.perception`).

No wall-clock value is logged unless `RecordOptions.wall_clock` is set, so the same task and seed give a
byte-identical file (planning times are then `null`; `manipctl run --log-timing` logs them).
"""

from __future__ import annotations

import inspect
import json
import platform
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

import manipctl
from manipctl.errors import UserError
from manipctl.geometry import RigidPose
from manipctl.interpreter import ProgressFn, RunOptions, run_task
from manipctl.record import perception as P
from manipctl.record import schemas as S
from manipctl.record.scene3d import body_frames, scene_update
from manipctl.record.writer import LogWriter, SignalGuard, log_target_problem, package_version
from manipctl.report import RunReport, StepReport
from manipctl.runtime import RunContext, RunEvents
from manipctl.sim.session import DEFAULT_RECORD_PERIOD, Session, Snapshot
from manipctl.spec.description import robot_yaml_path
from manipctl.spec.diagnostics import printable
from manipctl.spec.scene import MeshObject
from manipctl.spec.validate import world_path
from manipctl.trajectory import Trajectory

if TYPE_CHECKING:
    from manipctl.detection import Detection
    from manipctl.grasps import PickCandidates

PerceptionLevel = Literal["none", "clouds", "all"]
PERCEPTION_LEVELS: tuple[PerceptionLevel, ...] = ("none", "clouds", "all")

LIBRARIES = ("mujoco", "pin", "coal", "ompl", "toppra", "numpy", "mcap", "example-robot-data", "pydantic")
"""Distributions whose versions go into the log's metadata."""

_TAPPED = ("execute", "move_gripper", "gripper_to_state", "step", "wait", "reset", "set_object_pose",
           "set_configuration")
"""Session methods that change the simulation (open_gripper / close_gripper / reset_named go through these)."""


@dataclass(frozen=True)
class RecordOptions:
    """How a run is logged."""

    period: float = DEFAULT_RECORD_PERIOD
    """State sampling period [s] of simulated time."""
    wall_clock: bool = False
    """Also log wall-clock planning times (then two runs no longer give byte-identical files)."""
    command_line: tuple[str, ...] = ()
    """The command line to record (the CLI passes sys.argv)."""
    perception: PerceptionLevel = "clouds"
    """What detections and picks log: `none`; `clouds`: per detection the camera calibration and frame, the
    cloud the detector saw (downsampled) and the ranked grasps, per pick its candidates; `all`: also the depth
    and color images of every detection."""


def _floats(a: np.ndarray) -> list[Any]:
    return list(np.asarray(a, dtype=float).tolist())


def _json_arg(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return _floats(value)
    if isinstance(value, RigidPose):
        return value.to_json()
    if isinstance(value, np.floating | np.integer):
        return value.item()
    if isinstance(value, float | int | str | bool) or value is None:
        return value
    return repr(value)


def trajectory_json(traj: Trajectory) -> dict[str, Any]:
    return {"joint_names": list(traj.joint_names), "t": _floats(traj.t), "q": _floats(traj.q),
            "qd": _floats(traj.qd), "qdd": _floats(traj.qdd)}


class RunRecorder:
    """Receives a run's events and writes them to one log. Use through `record_run`."""

    def __init__(self, path: Path, options: RecordOptions | None = None, *, seed: int | None = None,
                 guard: SignalGuard | None = None) -> None:
        self.path = Path(path)
        self.seed = seed
        """The seed that overrides the task's (RunOptions.seed), if any."""
        self.options = options or RecordOptions()
        self.guard = guard or SignalGuard()
        self.writer: LogWriter | None = None
        self.ctx: RunContext | None = None
        self._session: Session | None = None
        self._frames: dict[int, str] = {}
        self._mimic: list[tuple[str, int, float, float]] = []
        self._step: tuple[int, str, str, float] | None = None
        """(index, label, type, sim start time) of the running step."""
        self._steps_started = 0
        self._ended: list[dict[str, Any]] = []
        self._trajectories = 0
        self._last_traj: Trajectory | None = None
        self._commands = 0
        self._in_call = 0

    # --- hooks -----------------------------------------------------------------------------------------------
    def events(self) -> RunEvents:
        level = self.options.perception
        if level == "none":
            return RunEvents(on_trajectory=self.on_trajectory, on_start=self.on_start)
        return RunEvents(on_trajectory=self.on_trajectory, on_start=self.on_start, on_detection=self.on_detection,
                         on_grasp_candidates=self.on_grasp_candidates, color_images=level == "all")

    def progress(self, inner: ProgressFn | None) -> ProgressFn:
        def progress(label: str, kind: str, report: StepReport | None) -> None:
            if report is None:
                self.step_start(label, kind)
            else:
                self.step_end(report)
            if inner is not None:
                inner(label, kind, report)

        return progress

    def _now_ns(self) -> int:
        return S.time_ns(self._session.time) if self._session is not None else 0

    def _msg(self, topic: str, payload: dict[str, Any], ns: int | None = None) -> None:
        if self.writer is not None:
            self.writer.message(topic, self._now_ns() if ns is None else ns, payload)

    def _log_line(self, level: int, message: str, ns: int | None = None) -> None:
        t = self._now_ns() if ns is None else ns
        self._msg(S.TOPIC_LOG, {"timestamp": S.stamp(t), "level": level, "message": message, "name": "manipctl",
                                "file": "", "line": 0}, t)

    def on_start(self, ctx: RunContext) -> None:
        """The run context exists and the robot is at its start state: open the log, write what it replays from."""
        self.ctx = ctx
        try:
            self.writer = LogWriter(self.path, guard=self.guard)
        except OSError as exc:
            raise UserError(f"cannot write the log {self.path}: {exc.strerror or exc}") from None
        resolved = ctx.resolved
        scene = ctx.scene
        self._write_metadata(ctx)
        self._write_attachments(ctx)
        self._session = ctx.sim
        self._frames = body_frames(scene)
        self._mimic = [(m.name, scene.joint_names.index(m.leader) if m.leader in scene.joint_names else -1,
                        m.multiplier, m.offset) for m in scene.mimic]
        ns = self._now_ns()
        self._msg(S.TOPIC_SCENE, scene_update(scene, ns), ns)
        self._command("initial", {"q": _floats(ctx.sim.q), "time": ctx.sim.time})
        self._log_line(S.LOG_INFO, f"task {resolved.task.name}: {len(resolved.task.steps)} steps", ns)
        self._attach_session(ctx.sim)
        self.writer.flush()

    def _attach_session(self, session: Session) -> None:
        self._session = session
        for name in _TAPPED:
            setattr(session, name, self._tap(name, getattr(session, name)))
        session.set_recorder(self._on_snapshot, self.options.period)

    def _check_rebuilt(self) -> None:
        """add_object / remove_object replace the Session: follow the new one (verify stops there)."""
        if self.ctx is None or self._session is None or self.ctx.sim is self._session:
            return
        self._session.set_recorder(None)
        session = self.ctx.sim
        self._session = session
        self._frames = body_frames(self.ctx.scene)
        objects = {n: o.model_dump(mode="json") for n, o in self.ctx._sim_objects().items()}
        self._command("rebuild", {"q": _floats(session.q), "time": session.time, "objects": objects})
        ns = self._now_ns()
        self._msg(S.TOPIC_SCENE, scene_update(self.ctx.scene, ns), ns)
        for name in _TAPPED:
            setattr(session, name, self._tap(name, getattr(session, name)))
        session.set_recorder(self._on_snapshot, self.options.period)

    def _tap(self, op: str, method: Callable[..., Any]) -> Callable[..., Any]:
        signature = inspect.signature(method)

        def call(*args: Any, **kwargs: Any) -> Any:
            if self._in_call:
                return method(*args, **kwargs)
            bound = signature.bind(*args, **kwargs)
            arguments: dict[str, Any] = {}
            for key, value in bound.arguments.items():
                if isinstance(value, Trajectory):
                    if value is self._last_traj:
                        arguments[key] = {"index": self._trajectories - 1}
                    else:
                        arguments[key] = {"inline": trajectory_json(value)}
                else:
                    arguments[key] = _json_arg(value)
            self._command("step" if op == "wait" else op, arguments)
            self._in_call += 1
            try:
                return method(*args, **kwargs)
            finally:
                self._in_call -= 1

        return call

    def _command(self, op: str, args: dict[str, Any]) -> None:
        ns = self._now_ns()
        self._msg(S.TOPIC_COMMANDS, {"timestamp": S.stamp(ns), "seq": self._commands,
                                     "step": self._step[1] if self._step else None, "op": op, "args": args}, ns)
        self._commands += 1

    def on_trajectory(self, label: str, traj: Trajectory, planner: str, planning_s: float, fraction: float) -> None:
        ns = self._now_ns()
        self._msg(S.TOPIC_TRAJECTORY, {
            "timestamp": S.stamp(ns), "index": self._trajectories, "step": label, "planner": planner,
            "fraction": float(fraction), "duration": traj.duration,
            "planning_s": float(planning_s) if self.options.wall_clock else None, **trajectory_json(traj),
        }, ns)
        self._trajectories += 1
        self._last_traj = traj

    def _tcp_axes(self) -> tuple[np.ndarray, np.ndarray]:
        assert self.ctx is not None
        tcp = self.ctx.resolved.robot.config.tcp
        a = np.asarray(tcp.approach_axis, dtype=float)
        c = np.asarray(tcp.closing_axis, dtype=float)
        return a / np.linalg.norm(a), c / np.linalg.norm(c)

    def on_detection(self, label: str, detection: Detection) -> None:
        """A detect_grasps ran: its camera frame in /tf, the calibration, the cloud, the grasps (and the images)."""
        if self.writer is None:
            return
        ns = self._now_ns()
        frame = P.camera_frame(detection.camera)
        k = detection.image.intrinsics
        self._msg(S.TOPIC_TF, P.camera_transform(detection.T_world_camera, frame, ns), ns)
        self._msg(S.TOPIC_CAMERA_CALIBRATION,
                  P.calibration_message(k.width, k.height, k.fx, k.fy, k.cx, k.cy, frame, ns), ns)
        if self.options.perception == "all":
            self._msg(S.TOPIC_CAMERA_DEPTH, P.depth_message(detection.image.depth, frame, ns), ns)
            if detection.color is not None:
                self._msg(S.TOPIC_CAMERA_COLOR, P.color_message(detection.color, frame, ns), ns)
        keep = P.downsample(detection.points)
        self._msg(S.TOPIC_CAMERA_POINTS, P.cloud_message(detection.points[keep], frame, ns), ns)
        approach, closing = self._tcp_axes()
        n_kept = len(detection.candidates)
        kept = [P.grasp_json(i, c, approach, closing) for i, c in enumerate(detection.candidates)]
        kept_ids = {id(c) for c in detection.candidates}
        others = [P.grasp_json(n_kept + i, c, approach, closing)
                  for i, c in enumerate(c for c in detection.detected if id(c) not in kept_ids)]
        record = P.detection_record(label, detection.camera, ns, detection.T_world_camera, k.width, k.height,
                                    detection.n_points, len(keep), detection.n_above, detection.score_threshold,
                                    detection.max_grasps, kept, others, detection.n_detected)
        self._msg(S.TOPIC_DETECTIONS, record, ns)
        self._msg(S.TOPIC_GRASPS_DETECTED, P.detection_scene(record, ns), ns)

    def on_grasp_candidates(self, label: str, pick: PickCandidates) -> None:
        """A pick ranked its candidates, or finished: the record and the scene update (same entity each time)."""
        if self.writer is None:
            return
        ns = self._now_ns()
        approach, closing = self._tcp_axes()
        record = P.pick_record(label, pick, ns, approach, closing)
        self._msg(S.TOPIC_PICK, record, ns)
        self._msg(S.TOPIC_GRASPS_PICK, P.pick_scene(record, ns), ns)

    def _on_snapshot(self, snap: Snapshot) -> None:
        session = self._session
        if self.writer is None or session is None:
            return
        ns = S.time_ns(snap.time)
        ts = S.stamp(ns)
        names = session.scene.joint_names
        q, qd = snap.q.tolist(), snap.qd.tolist()
        joints = [{"name": n, "position": S.finite(q[i]), "velocity": S.finite(qd[i])} for i, n in enumerate(names)]
        for name, leader, mult, offset in self._mimic:
            if leader >= 0:
                joints.append({"name": name, "position": S.finite(offset + mult * q[leader]),
                               "velocity": S.finite(mult * qd[leader])})
        w = self.writer
        w.message(S.TOPIC_JOINT_STATES, ns, {"timestamp": ts, "joints": joints})
        frames: list[tuple[str, RigidPose]] = [(link, session.link_pose(link)) for link in session.scene.links]
        frames += list(snap.objects.items())
        frames += [(o.name, session.object_pose(o.name)) for o in session.scene.objects.values() if not o.movable]
        w.message(S.TOPIC_TF, ns, {"transforms": self._tf(ts, frames)})
        tcp = snap.T_world_tcp
        w.message(S.TOPIC_TCP, ns, {"timestamp": ts, "frame_id": S.WORLD_FRAME, "pose": S.pose(tcp.xyz, tcp.quat_xyzw)})
        w.message(S.TOPIC_OBJECTS, ns, {"timestamp": ts, "objects": [
            {"name": n, "pose": S.pose(p.xyz, p.quat_xyzw)} for n, p in snap.objects.items()]})
        w.message(S.TOPIC_GRIPPER, ns, {"timestamp": ts, "width": S.finite(snap.gripper_width),
                                        "force": S.finite(snap.gripper_force)})
        w.message(S.TOPIC_CONTACTS, ns, {"timestamp": ts, "contacts": [
            {"body1": c.body1, "body2": c.body2, "force": S.finite(c.normal_force), "position": S.vec3(c.position),
             "distance": S.finite(c.distance)} for c in snap.contacts]})

    @staticmethod
    def _tf(ts: dict[str, int], frames: list[tuple[str, RigidPose]]) -> list[dict[str, Any]]:
        """`world` -> each frame. Frames are for display (the replayed state is in /joint_states and
        /manipctl/objects): rounding to 1e-9 halves the bytes of the largest topic."""
        if not frames:
            return []
        values = np.round(np.array([np.concatenate([p.xyz, p.quat_xyzw]) for _, p in frames], dtype=float), 9)
        if not np.all(np.isfinite(values)):
            values = np.nan_to_num(values)
        out = []
        for (child, _), (x, y, z, qx, qy, qz, qw) in zip(frames, values.tolist(), strict=True):
            out.append({"timestamp": ts, "parent_frame_id": S.WORLD_FRAME, "child_frame_id": child,
                        "translation": {"x": x, "y": y, "z": z}, "rotation": {"x": qx, "y": qy, "z": qz, "w": qw}})
        return out

    # --- steps ---------------------------------------------------------------------------------------------------
    def step_start(self, label: str, kind: str) -> None:
        self._check_rebuilt()
        index = self._steps_started
        self._steps_started += 1
        t = self._session.time if self._session is not None else 0.0
        self._step = (index, label, kind, t)
        self._step_event("start", "running", "", 0.0, None)
        self._log_line(S.LOG_INFO, f"step {label} ({kind}) started")
        if self.writer is not None:
            self.writer.flush()

    def step_end(self, report: StepReport) -> None:
        self._check_rebuilt()
        planning = report.planning_s if self.options.wall_clock else None
        self._step_event("end", report.status, report.message, report.exec_s, planning)
        level = S.LOG_INFO if report.status == "succeeded" else S.LOG_ERROR
        self._log_line(level, f"step {report.name} {report.status}: {report.message}")
        self._step = None
        if self.writer is not None:
            self.writer.flush()

    def _step_event(self, event: str, status: str, message: str, exec_s: float, planning_s: float | None) -> None:
        if self._step is None:
            return
        index, label, kind, _ = self._step
        ns = self._now_ns()
        payload = {"timestamp": S.stamp(ns), "index": index, "name": label, "type": kind, "event": event,
                   "status": status, "message": message, "exec_s": S.finite(exec_s), "planning_s": planning_s}
        if event == "end":
            self._ended.append(payload)
        self._msg(S.TOPIC_STEPS, payload, ns)

    # --- the end -------------------------------------------------------------------------------------------------
    def _final_state(self) -> dict[str, Any]:
        s = self._session
        if s is None:
            return {}
        return {"time": s.time, "q": _floats(s.q),
                "objects": {n: p.to_json() for n, p in s.object_poses().items()}}

    def end_run(self, report: RunReport) -> None:
        """The run returned: log its report (the status says whether it failed and where)."""
        self._check_rebuilt()
        data = report.to_json()
        data["log"] = None
        if not self.options.wall_clock:
            for step in data["steps"]:  # type: ignore[attr-defined]
                step["planning_s"] = None
        data["checks"] = [{**c.to_json(), "detail": c.detail} for c in report.checks]
        if report.aborted_at is not None:
            data["aborted_at"] = report.aborted_at
            data["abort_message"] = report.abort_message
        message = (f"aborted at step '{report.aborted_at}': {report.abort_message}" if report.aborted_at
                   else f"task {report.task}: {report.status}")
        for c in report.checks:
            if not c.passed:
                self._log_line(S.LOG_ERROR, f"check failed: {c.description} ({c.detail})")
        self._result(report.status, data, message)

    def abort(self, exc: BaseException) -> None:
        """The run raised (a signal, an interrupt, a bug): close the running step and say why."""
        if self.writer is None:
            return
        if isinstance(exc, KeyboardInterrupt):
            status, why = "interrupted", "interrupted (SIGINT)"
        elif isinstance(exc, SystemExit):
            code = exc.code if isinstance(exc.code, int) else 1
            status, why = "interrupted", "terminated (SIGTERM)" if code == 143 else f"exited with code {code}"
        else:
            status, why = "error", f"internal error: {type(exc).__name__}: {exc}"
        where = self._step[1] if self._step is not None else None
        if self._step is not None:
            t0 = self._step[3]
            exec_s = (self._session.time - t0) if self._session is not None else 0.0
            self._step_event("end", status, why, exec_s, None)
            self._log_line(S.LOG_ERROR, f"step {where} {status}: {why}")
            self._step = None
        ctx = self.ctx
        report: dict[str, Any] = {
            "task": ctx.resolved.task.name if ctx else None, "status": status,
            "seed": None, "log": None,
            "steps": [{k: e[k] for k in ("name", "type", "status", "planning_s", "exec_s", "message")}
                      for e in self._ended],
            "checks": [], "objects": {}, "contacts": [], "aborted_at": where, "abort_message": why,
        }
        self._result(status, report, f"{why} during step '{where}'" if where else why)

    def _result(self, status: str, report: dict[str, Any], message: str) -> None:
        if self.writer is None:
            return
        ns = self._now_ns()
        report["final_state"] = self._final_state()
        self._msg(S.TOPIC_RESULT, {"timestamp": S.stamp(ns), "status": status, "report": report,
                                   "message": message}, ns)
        self.writer.metadata(S.METADATA_RESULT, {"status": status, "message": message,
                                                 "aborted_at": str(report.get("aborted_at") or "")})

    def close(self) -> Path | None:
        """Finish the log (footer, rename `.part`); returns its path, None when no log was opened."""
        if self.ctx is not None and self._session is not None:
            self._session.set_recorder(None)
        if self.writer is None:
            return None
        return self.writer.finish()

    # --- what the log replays from ----------------------------------------------------------------------------
    def _write_metadata(self, ctx: RunContext) -> None:
        assert self.writer is not None
        resolved = ctx.resolved
        scene = ctx.scene
        desc = resolved.robot
        versions = {name: package_version(name) for name in LIBRARIES}
        mesh_uris = sorted({uri for uri in _urdf_mesh_uris(desc.urdf_path)})
        info = {
            "format_version": S.FORMAT_VERSION,
            "manipctl_version": manipctl.__version__,
            "python_version": platform.python_version(),
            "versions": json.dumps(versions, sort_keys=True),
            "command_line": json.dumps(list(self.options.command_line)),
            "task": resolved.task.name,
            "task_file": str(resolved.path),
            "seed": str(self.seed if self.seed is not None else resolved.task.seed),
            "robot": desc.name,
            "world": resolved.world.name or "",
            "joint_names": json.dumps(list(scene.joint_names)),
            "record_period": repr(self.options.period),
            "control_period": repr(ctx.sim.control_period),
            "timestep": repr(scene.timestep),
            "wall_clock": "true" if self.options.wall_clock else "false",
            "urdf": desc.urdf_path.name,
            "srdf": desc.srdf_path.name,
            "robot_mesh_uris": json.dumps(mesh_uris),
            "robot_mesh_note": "robot meshes are not attached: their package:// URIs resolve against the installed "
                               "example-robot-data (cmeel.prefix/share)",
        }
        self.writer.metadata(S.METADATA_RUN, info)

    def _write_attachments(self, ctx: RunContext) -> None:
        assert self.writer is not None
        resolved = ctx.resolved
        w = self.writer
        base_dir = resolved.path.resolve().parent
        w.attachment(S.ATTACH_TASK, "application/yaml", resolved.path.read_bytes())
        w.attachment(S.ATTACH_RESOLVED, "application/json",
                     json.dumps(resolved.to_json(), sort_keys=True, indent=1).encode("utf-8"))
        if isinstance(resolved.task.world, str):
            wp = world_path(resolved.task.world, base_dir)
            if wp is not None:
                w.attachment(S.ATTACH_WORLD, "application/yaml", wp.read_bytes())
        desc = resolved.robot
        yaml_path = robot_yaml_path(resolved.task.robot, relative_to=base_dir)
        if yaml_path.exists():
            w.attachment(S.ATTACH_ROBOT_YAML, "application/yaml", yaml_path.read_bytes())
        w.attachment(S.ATTACH_URDF, "application/xml", desc.urdf_path.read_bytes())
        w.attachment(S.ATTACH_SRDF, "application/xml", desc.srdf_path.read_bytes())
        for name, obj in sorted(resolved.objects.items()):
            if isinstance(obj, MeshObject):
                file = Path(obj.file)
                for base in (base_dir, base_dir.parent / "worlds"):
                    candidate = file if file.is_absolute() else base / file
                    if candidate.exists():
                        w.attachment(f"{S.ATTACH_MESH_PREFIX}{name}/{candidate.name}", "model/stl",
                                     candidate.read_bytes())
                        break


def _urdf_mesh_uris(urdf: Path) -> list[str]:
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(urdf).getroot()
    except ET.ParseError:
        return []
    return [m.get("filename", "") for m in root.iter("mesh") if m.get("filename")]


def record_run(
    task: Path,
    log: Path,
    options: RunOptions | None = None,
    record: RecordOptions | None = None,
    *,
    progress: ProgressFn | None = None,
) -> tuple[RunReport, RunContext]:
    """`run_task` with a log written to `log` (through `<log>.part`); the log is finished whatever happens.

    A DiagnosticError (invalid task) is raised before any log is opened. Signals (SIGTERM, SIGINT) raise as
    they would without the log, after the log says where the run was interrupted.
    """
    problem = log_target_problem(log, protect=(task,))
    if problem is not None:
        raise UserError(f"--log {printable(str(log))}: {problem}")
    guard = SignalGuard()
    guard.install()
    recorder = RunRecorder(log, record, seed=options.seed if options is not None else None, guard=guard)
    try:
        report, ctx = run_task(task, options, progress=recorder.progress(progress), events=recorder.events(),
                               log=str(log))
        recorder.end_run(report)
        return report, ctx
    except BaseException as exc:
        recorder.abort(exc)
        raise
    finally:
        try:
            recorder.close()
        finally:
            guard.uninstall()


__all__ = ["PERCEPTION_LEVELS", "PerceptionLevel", "RecordOptions", "RunRecorder", "record_run", "trajectory_json"]
