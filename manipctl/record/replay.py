"""`manipctl replay`: a log's summary, and `--verify`: re-simulate the logged commands and compare.

The summary needs only the reader (no MuJoCo). Verification rebuilds the MuJoCo scene from the log's own
attachments (resolved task and world, robot.yaml, URDF, SRDF; robot meshes from the installed
example-robot-data), replays every logged Session command in order (the initial state, each executed
trajectory, gripper motions, waits, teleports) with the logged arguments, samples the state on the same grid
of simulated time and compares it with the logged joint states and object poses.
"""

from __future__ import annotations

import json
import math
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from manipctl.record import schemas as S
from manipctl.record.detections import DetectionSummary, PickSummary, detection_summaries, pick_summaries
from manipctl.record.reader import LogMessage, RunLog

if TYPE_CHECKING:
    from manipctl.sim.scene import Scene

DEFAULT_TOLERANCE = 1e-6
"""Largest accepted deviation of re-simulated joint positions [rad or m] and object positions [m]. The same
versions on the same machine reproduce a log exactly (deviation 0); contacts amplify any difference."""


@dataclass(frozen=True)
class StepSummary:
    index: int
    name: str
    type: str
    status: str
    """succeeded, failed, interrupted, error, or running (the log ends inside the step)."""
    planning_s: float | None
    """Wall time [s], None unless the run logged wall-clock times."""
    exec_s: float | None
    """Simulated time [s]."""
    message: str
    start_time: float
    """Simulated time of the step start [s]."""

    def to_json(self) -> dict[str, object]:
        return {"name": self.name, "type": self.type, "status": self.status, "planning_s": self.planning_s,
                "exec_s": None if self.exec_s is None else round(self.exec_s, 6), "message": self.message}


@dataclass(frozen=True)
class ReplaySummary:
    """What `manipctl replay LOG` prints."""

    log: str
    task: str
    seed: str
    status: str
    """succeeded, failed, interrupted, error, or incomplete (the log ends before the result)."""
    message: str
    versions: dict[str, str]
    command_line: list[str]
    steps: tuple[StepSummary, ...]
    checks: list[dict[str, Any]]
    objects: dict[str, dict[str, list[float]]]
    """Final object poses (the result's, else the last logged ones)."""
    duration: float
    """Last logged simulated time [s]."""
    warnings: list[str]
    report: dict[str, Any] = field(default_factory=dict)
    detections: tuple[DetectionSummary, ...] = ()
    picks: tuple[PickSummary, ...] = ()

    def to_json(self) -> dict[str, object]:
        """`manipctl run --format json`'s object, plus what only the log knows."""
        out: dict[str, object] = {
            "task": self.task, "status": self.status, "seed": _int_or_str(self.seed), "log": self.log,
            "steps": [s.to_json() for s in self.steps],
            "checks": [{"description": c.get("description"), "passed": c.get("passed")} for c in self.checks],
            "objects": self.objects,
            "contacts": self.report.get("contacts", []),
            "message": self.message,
            "duration": self.duration,
            "versions": self.versions,
            "command_line": self.command_line,
            "complete": not self.warnings,
            "warnings": self.warnings,
            "detections": [d.to_json() for d in self.detections],
            "picks": [p.to_json() for p in self.picks],
        }
        return out

    def lines(self) -> list[str]:
        out = [f"log {self.log}: task {self.task}, seed {self.seed}, {self.status}",
               "versions: " + ", ".join(f"{k} {v}" for k, v in sorted(self.versions.items()))]
        if self.command_line:
            out.append("command: " + " ".join(self.command_line))
        rows = [("step", "type", "status", "plan [s]", "exec [s]", "message")]
        for s in self.steps:
            rows.append((s.name, s.type, s.status, "-" if s.planning_s is None else f"{s.planning_s:.3f}",
                         "-" if s.exec_s is None else f"{s.exec_s:.2f}", s.message))
        widths = [max(len(r[i]) for r in rows) for i in range(5)]
        out += ["  ".join(r[i].ljust(widths[i]) for i in range(5)) + "  " + r[5] for r in rows]
        for c in self.checks:
            detail = f" ({c['detail']})" if c.get("detail") else ""
            out.append(f"check {'PASS' if c.get('passed') else 'FAIL'}: {c.get('description')}{detail}")
        for name, p in self.objects.items():
            xyz = ", ".join(f"{v:.3f}" for v in p["xyz"])
            quat = ", ".join(f"{v:.3f}" for v in p["quat_xyzw"])
            out.append(f"object {name}: xyz ({xyz}), quat_xyzw ({quat})")
        out += [d.line() for d in self.detections] + [p.line() for p in self.picks]
        out.append(f"simulated {self.duration:.2f} s; {self.message}")
        return out


def _int_or_str(v: str) -> int | str:
    try:
        return int(v)
    except ValueError:
        return v


def summarize(log: RunLog) -> ReplaySummary:
    """The summary of a (possibly damaged) log."""
    info = log.info
    steps: dict[int, StepSummary] = {}
    for m in log.topic(S.TOPIC_STEPS):
        d = m.data
        try:
            index = int(d["index"])
            prev = steps.get(index)
            start = prev.start_time if prev is not None else m.log_time * 1e-9
            steps[index] = StepSummary(
                index, str(d.get("name", "")), str(d.get("type", "")),
                str(d.get("status", "")), d.get("planning_s") if d.get("event") == "end" else None,
                d.get("exec_s") if d.get("event") == "end" else None, str(d.get("message", "")), start)
        except (KeyError, TypeError, ValueError):
            continue
    results = log.topic(S.TOPIC_RESULT)
    report: dict[str, Any] = results[-1].data.get("report", {}) if results else {}
    if results:
        status = str(results[-1].data.get("status", "unknown"))
        message = str(results[-1].data.get("message", ""))
    else:
        status = "incomplete"
        running = [s for s in steps.values() if s.status == "running"]
        message = (f"the log ends during step '{running[-1].name}'" if running
                   else "the log ends before the run's result")
    objects: dict[str, dict[str, list[float]]] = {}
    final = report.get("final_state", {}).get("objects") if isinstance(report.get("final_state"), dict) else None
    if isinstance(final, dict):
        objects = {str(k): v for k, v in final.items() if isinstance(v, dict)}
    else:
        last = log.topic(S.TOPIC_OBJECTS)
        if last:
            for o in last[-1].data.get("objects", []):
                p = o["pose"]
                objects[o["name"]] = {"xyz": [p["position"][k] for k in "xyz"],
                                      "quat_xyzw": [p["orientation"][k] for k in "xyzw"]}
    times = [msgs[-1].log_time for msgs in log.messages.values() if msgs]
    try:
        versions = json.loads(info.get("versions", "{}"))
        command = json.loads(info.get("command_line", "[]"))
    except ValueError:
        versions, command = {}, []
    versions = {"manipctl": info.get("manipctl_version", "?"), "python": info.get("python_version", "?"),
                **versions}
    return ReplaySummary(
        log=str(log.path), task=info.get("task", report.get("task") or "?"), seed=info.get("seed", "?"),
        status=status, message=message, versions={str(k): str(v) for k, v in versions.items()},
        command_line=[str(c) for c in command], steps=tuple(steps[i] for i in sorted(steps)),
        checks=[c for c in report.get("checks", []) if isinstance(c, dict)], objects=objects,
        duration=max(times) * 1e-9 if times else 0.0, warnings=log.warnings(), report=report,
        detections=tuple(detection_summaries(log)), picks=tuple(pick_summaries(log)),
    )


# --- the scene from the log's attachments ------------------------------------------------------------------------
class ReplayError(Exception):
    """The log lacks what a re-simulation or a rendering needs."""


@contextmanager
def scene_from_log(log: RunLog) -> Iterator[Scene]:
    """Compile the run's MuJoCo scene from the log alone (files are unpacked into a temporary directory)."""
    import yaml

    from manipctl.sim.scene import build_scene
    from manipctl.spec.description import load_description
    from manipctl.spec.scene import World
    from manipctl.spec.task import Task

    info = log.info
    needed = [S.ATTACH_RESOLVED, S.ATTACH_ROBOT_YAML, S.ATTACH_URDF, S.ATTACH_SRDF]
    missing = [n for n in needed if n not in log.attachments]
    if missing or not info:
        raise ReplayError(f"the log lacks {', '.join(missing) or 'its run metadata'}: cannot rebuild the scene")
    with tempfile.TemporaryDirectory(prefix="manipctl-replay-") as tmp:
        root = Path(tmp)
        robot_dir = root / "robot"
        robot_dir.mkdir()
        urdf = robot_dir / info.get("urdf", "robot.urdf")
        srdf = robot_dir / info.get("srdf", "robot.srdf")
        urdf.write_bytes(log.attachments[S.ATTACH_URDF])
        srdf.write_bytes(log.attachments[S.ATTACH_SRDF])
        config = yaml.safe_load(log.attachments[S.ATTACH_ROBOT_YAML])
        config["urdf"] = urdf.name
        config["srdf"] = srdf.name
        (robot_dir / "robot.yaml").write_text(yaml.safe_dump(config, sort_keys=False), encoding="utf-8")
        try:
            robot = load_description(str(robot_dir / "robot.yaml"))
            resolved = json.loads(log.attachments[S.ATTACH_RESOLVED])
            task = Task.model_validate(resolved["task"])
            world = World.model_validate(resolved["world"])
        except Exception as exc:  # DiagnosticError, ValidationError, ValueError, KeyError: all mean "unusable"
            raise ReplayError(f"cannot rebuild the scene from the log's attachments: {exc}") from None
        meshes = {name.split("/")[1]: name for name in log.attachments if name.startswith(S.ATTACH_MESH_PREFIX)}
        objects = dict(task.objects)
        world_objects = dict(world.objects)
        for group in (objects, world_objects):
            for name, obj in list(group.items()):
                if name in meshes:
                    file = root / meshes[name]
                    file.parent.mkdir(parents=True, exist_ok=True)
                    file.write_bytes(log.attachments[meshes[name]])
                    group[name] = obj.model_copy(update={"file": str(file)})
        world = world.model_copy(update={"objects": world_objects})
        try:
            joint_names = json.loads(info.get("joint_names", "null"))
            scene = build_scene(robot, world, objects, dict(task.cameras), frames=dict(task.frames),
                                joint_names=joint_names, world_dir=root, task_dir=root)
        except Exception as exc:  # SceneError, MuJoCo compile errors
            raise ReplayError(f"cannot rebuild the scene from the log's attachments: {exc}") from None
        yield scene


# --- verification ---------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class VerifyResult:
    """Re-simulated vs logged states."""

    commands: int
    """Commands re-executed."""
    samples: int
    """State samples compared."""
    max_joint_deviation: float
    """Largest |q_resim - q_logged| [rad or m]."""
    max_velocity_deviation: float
    """Largest |qd_resim - qd_logged| [rad/s or m/s]."""
    max_object_deviation: float
    """Largest object position deviation over the samples [m]."""
    final_object_deviation: float | None
    """Largest position deviation of the final object poses [m]; None when not compared."""
    final_object_angle: float | None
    """Largest orientation deviation of the final object poses [rad]; None when not compared."""
    tolerance: float
    notes: tuple[str, ...]
    partial: bool = False
    """Only a part of the run was re-simulated (a damaged log, a scene rebuild, a missing trajectory)."""

    @property
    def passed(self) -> bool:
        """Every compared value is within the tolerance (of the part re-simulated, when partial)."""
        values = [self.max_joint_deviation, self.max_object_deviation]
        if self.final_object_deviation is not None:
            values.append(self.final_object_deviation)
        return self.samples > 0 and all(math.isfinite(v) and v <= self.tolerance for v in values)

    def to_json(self) -> dict[str, object]:
        return {"passed": self.passed, "partial": self.partial, "commands": self.commands, "samples": self.samples,
                "max_joint_deviation": self.max_joint_deviation,
                "max_velocity_deviation": self.max_velocity_deviation,
                "max_object_deviation": self.max_object_deviation,
                "final_object_deviation": self.final_object_deviation,
                "final_object_angle": self.final_object_angle, "tolerance": self.tolerance,
                "notes": list(self.notes)}

    def lines(self) -> list[str]:
        verdict = ("PASS" if self.passed else "FAIL") + (" (partial)" if self.partial else "")
        final = ("not compared" if self.final_object_deviation is None or self.final_object_angle is None
                 else f"{self.final_object_deviation:.3g} m, {self.final_object_angle:.3g} rad")
        out = [f"verify: {verdict}: {self.commands} commands re-executed, "
               f"{self.samples} states compared (tolerance {self.tolerance:g})",
               f"  max joint deviation {self.max_joint_deviation:.3g} rad|m, velocity "
               f"{self.max_velocity_deviation:.3g} rad/s|m/s, object {self.max_object_deviation:.3g} m",
               f"  final object poses: {final}"]
        out += [f"  note: {n}" for n in self.notes]
        return out


def _trajectory(data: dict[str, Any]) -> Any:
    import numpy as np

    from manipctl.trajectory import Trajectory

    return Trajectory(tuple(data["joint_names"]), np.asarray(data["t"], dtype=float),
                      np.asarray(data["q"], dtype=float), np.asarray(data["qd"], dtype=float),
                      np.asarray(data["qdd"], dtype=float))


def _pose(p: Any) -> Any:
    import numpy as np

    from manipctl.geometry import RigidPose

    return RigidPose(np.asarray(p["xyz"], dtype=float), np.asarray(p["quat_xyzw"], dtype=float))


def verify(log: RunLog, tolerance: float = DEFAULT_TOLERANCE) -> VerifyResult:
    """Re-execute the logged commands on a scene rebuilt from the log; compare with the logged states."""
    import numpy as np

    from manipctl.sim.session import Session, Snapshot

    info = log.info
    notes: list[str] = []
    if log.warnings():
        notes.append("the log is damaged or incomplete: only its intact part is verified")
    from manipctl.record.writer import package_version

    try:
        logged_versions = json.loads(info.get("versions", "{}"))
    except ValueError:
        logged_versions = {}
    for lib in ("mujoco", "numpy"):
        if isinstance(logged_versions, dict) and logged_versions.get(lib, package_version(lib)) != package_version(lib):
            notes.append(f"logged with {lib} {logged_versions[lib]}, re-simulated with {package_version(lib)}")
    trajectories = {int(m.data["index"]): m.data for m in log.topic(S.TOPIC_TRAJECTORY) if "index" in m.data}
    commands = log.topic(S.TOPIC_COMMANDS)
    if not commands or commands[0].data.get("op") != "initial":
        raise ReplayError("the log has no initial state command: nothing to re-simulate")
    period = float(info.get("record_period", "0.02"))
    logged_q = _logged_joint_states(log, list(json.loads(info.get("joint_names", "[]"))))
    results = log.topic(S.TOPIC_RESULT)
    ended = str(results[-1].data.get("status", "")) if results else ""
    # a run stopped by a signal (or an error) ends in the middle of its last command: re-simulate up to the
    # last state it logged, not to the end of a motion it never finished
    t_stop = logged_q[-1][0] if ended in ("interrupted", "error") and logged_q else None
    snaps: list[Snapshot] = []

    def record(snap: Snapshot) -> None:
        if t_stop is not None and snap.time > t_stop + 1e-9:
            raise _Stopped
        snaps.append(snap)

    done = 0
    stopped = False
    with scene_from_log(log) as scene:
        control = float(info.get("control_period", "0.004"))
        session = Session(scene, control_period=control)
        first = commands[0].data["args"]
        session.reset(np.asarray(first["q"], dtype=float))
        session.set_recorder(record, period)
        done = 1
        for m in commands[1:]:
            op, args = m.data.get("op"), dict(m.data.get("args", {}))
            if op == "rebuild":
                notes.append(f"the scene was rebuilt (add_object / remove_object) in step '{m.data.get('step')}': "
                             "verified up to there")
                break
            try:
                _apply(session, str(op), args, trajectories)
            except _Missing as exc:
                notes.append(f"{exc}: verified up to there")
                break
            except _Stopped:
                stopped = True
                break
            done += 1
        final_objects = session.object_poses()
    if t_stop is not None:
        notes.append(f"the run ended {ended} at {t_stop:.2f} s: verified up to its last logged state")
    logged_objects = log.topic(S.TOPIC_OBJECTS)
    n = min(len(snaps), len(logged_q))
    if len(snaps) != len(logged_q) and not log.warnings():
        notes.append(f"{len(snaps)} re-simulated states for {len(logged_q)} logged ones")
    jdev = vdev = odev = 0.0
    time_mismatch = 0
    for i in range(n):
        snap = snaps[i]
        t_log, q_log, qd_log = logged_q[i]
        if abs(snap.time - t_log) > 0.5e-9 + 1e-12 * t_log:
            time_mismatch += 1
        jdev = max(jdev, float(np.max(np.abs(snap.q - q_log))) if len(q_log) else 0.0)
        vdev = max(vdev, float(np.max(np.abs(snap.qd - qd_log))) if len(qd_log) else 0.0)
        if i < len(logged_objects):
            for o in logged_objects[i].data.get("objects", []):
                p = snap.objects.get(o["name"])
                if p is not None:
                    pos = o["pose"]["position"]
                    odev = max(odev, float(np.linalg.norm(np.asarray(p.xyz) - [pos["x"], pos["y"], pos["z"]])))
    if time_mismatch:
        notes.append(f"{time_mismatch} states at other times than logged")
        jdev = max(jdev, math.inf)
    fdev: float | None
    fang: float | None
    fdev, fang = _final_deviation(log, final_objects)
    if t_stop is not None:
        fdev = fang = None  # taken at the signal, between two logged states: the logged states were compared
    elif done < len(commands):
        fdev = fang = None
        notes.append("final object poses not compared (not every command was re-executed)")
    elif math.isnan(fdev):
        notes.append("the log has no final state: final object poses not compared")
        fdev = fang = None
    partial = done < len(commands) or bool(log.warnings()) or fdev is None or stopped
    return VerifyResult(done, n, jdev, vdev, odev, fdev, fang, tolerance, tuple(notes), partial)


class _Missing(Exception):
    pass


class _Stopped(Exception):
    """The re-simulation reached the end of an interrupted run's log."""


def _apply(session: Any, op: str, args: dict[str, Any], trajectories: dict[int, dict[str, Any]]) -> None:
    import numpy as np

    if op == "execute":
        ref = args.pop("trajectory")
        if "inline" in ref:
            traj = _trajectory(ref["inline"])
        elif int(ref["index"]) in trajectories:
            traj = _trajectory(trajectories[int(ref["index"])])
        else:
            raise _Missing(f"trajectory {ref['index']} is not in the log")
        session.execute(traj, **args)
    elif op == "move_gripper":
        session.move_gripper(args.pop("width"), args.pop("force", None), **args)
    elif op == "gripper_to_state":
        session.gripper_to_state(args.pop("state"), args.pop("force", None), **args)
    elif op == "step":
        session.step(args["duration"])
    elif op == "reset":
        q = args.get("q")
        session.reset(None if q is None else np.asarray(q, dtype=float))
    elif op == "set_object_pose":
        session.set_object_pose(args["name"], _pose(args["pose"]))
    elif op == "set_configuration":
        session.set_configuration(np.asarray(args["q"], dtype=float))
    else:
        raise _Missing(f"unknown command '{op}'")


def _logged_joint_states(log: RunLog, names: list[str]) -> list[tuple[float, Any, Any]]:
    import numpy as np

    out = []
    for m in log.topic(S.TOPIC_JOINT_STATES):
        by_name = {j["name"]: j for j in m.data.get("joints", []) if isinstance(j, dict)}
        q = np.array([_num(by_name.get(n, {}).get("position")) for n in names])
        qd = np.array([_num(by_name.get(n, {}).get("velocity")) for n in names])
        out.append((m.log_time * 1e-9, q, qd))
    return out


def _num(v: Any) -> float:
    return float(v) if isinstance(v, int | float) else math.nan


def _final_deviation(log: RunLog, final: dict[str, Any]) -> tuple[float, float]:
    import numpy as np

    results = log.topic(S.TOPIC_RESULT)
    if not results:
        return math.nan, math.nan
    logged = results[-1].data.get("report", {}).get("final_state", {}).get("objects", {})
    dpos = dang = 0.0
    for name, p in logged.items():
        mine = final.get(name)
        if mine is None:
            return math.inf, math.inf
        dpos = max(dpos, float(np.linalg.norm(np.asarray(mine.xyz) - np.asarray(p["xyz"]))))
        a, b = np.asarray(mine.quat_xyzw, dtype=float), np.asarray(p["quat_xyzw"], dtype=float)
        if float(np.dot(a, b)) < 0.0:
            b = -b
        # atan2 form: exactly 0 for equal quaternions (acos of a rounded dot product is not)
        dang = max(dang, 2.0 * math.atan2(float(np.linalg.norm(a - b)), float(np.linalg.norm(a + b))))
    return dpos, dang


def last_message(messages: list[LogMessage]) -> LogMessage | None:
    return messages[-1] if messages else None


__all__ = ["DEFAULT_TOLERANCE", "ReplayError", "ReplaySummary", "StepSummary", "VerifyResult", "scene_from_log",
           "summarize", "verify"]
