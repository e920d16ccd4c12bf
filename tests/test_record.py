"""Run logs: contents, byte-identical for the same task and seed, and kept whatever ends the run."""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from typer.testing import CliRunner

from manipctl.cli import app
from manipctl.interpreter import RunOptions
from manipctl.record import schemas as S
from manipctl.record.reader import RunLog, read_log
from manipctl.record.recorder import RecordOptions, record_run
from manipctl.spec.diagnostics import DiagnosticError

ROOT = Path(__file__).resolve().parents[1]
JOINT_GOAL = ROOT / "tasks" / "joint_goal.yaml"

LONG_WAIT = """\
name: long_wait
robot: panda
world: tabletop
seed: 0
steps:
  - name: to_joint_goal
    move:
      joints: [0.0, -0.5, 0.0, -2.0, 0.0, 1.57, 0.785]
  - name: long_wait
    wait: {duration: 2000.0}
  - name: home
    move: {named: home}
"""

GRASP_NOTHING = """\
name: grasp_nothing
robot: panda
world: tabletop
seed: 0
objects:
  cube:
    shape: box
    size: [0.04, 0.04, 0.04]
    pose: {xyz: [0.5, 0.3, 0.02]}
    mass: 0.05
steps:
  - gripper: open
  - grasp: {object: cube}
  - move: {named: home}
"""


@pytest.fixture(scope="module")
def two_logs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    d = tmp_path_factory.mktemp("logs")
    out = []
    for name in ("a", "b"):
        path = d / f"{name}.mcap"
        report, _ = record_run(JOINT_GOAL, path, RunOptions(), RecordOptions(command_line=("manipctl", "run")))
        assert report.status == "succeeded"
        out.append(path)
    return out[0], out[1]


@pytest.fixture(scope="module")
def log(two_logs: tuple[Path, Path]) -> RunLog:
    return read_log(two_logs[0])


def test_same_task_and_seed_give_a_byte_identical_log(two_logs: tuple[Path, Path]) -> None:
    a, b = (hashlib.sha256(p.read_bytes()).hexdigest() for p in two_logs)
    assert a == b
    assert not two_logs[0].with_name("a.mcap.part").exists()


def test_no_wall_clock_value_is_logged(log: RunLog) -> None:
    assert log.info["wall_clock"] == "false"
    assert all(m.data["planning_s"] is None for m in log.topic(S.TOPIC_STEPS))
    assert all(m.data["planning_s"] is None for m in log.topic(S.TOPIC_TRAJECTORY))
    report = log.topic(S.TOPIC_RESULT)[-1].data["report"]
    assert all(s["planning_s"] is None for s in report["steps"])


def test_wall_clock_times_only_on_request(tmp_path: Path) -> None:
    path = tmp_path / "timed.mcap"
    record_run(JOINT_GOAL, path, RunOptions(), RecordOptions(wall_clock=True))
    steps = [m.data for m in read_log(path).topic(S.TOPIC_STEPS) if m.data["event"] == "end"]
    assert all(isinstance(s["planning_s"], float) and s["planning_s"] > 0 for s in steps)


def test_log_holds_metadata_and_everything_a_replay_needs(log: RunLog) -> None:
    assert log.intact and log.profile == S.PROFILE
    info = log.info
    assert info["task"] == "joint_goal" and info["seed"] == "0" and info["robot"] == "panda"
    assert json.loads(info["command_line"]) == ["manipctl", "run"]
    versions = json.loads(info["versions"])
    assert {"mujoco", "pin", "coal", "ompl", "toppra", "mcap"} <= set(versions)
    assert all(u.startswith("package://example-robot-data/") for u in json.loads(info["robot_mesh_uris"]))
    assert set(log.attachments) == {S.ATTACH_TASK, S.ATTACH_RESOLVED, S.ATTACH_WORLD, S.ATTACH_ROBOT_YAML,
                                    S.ATTACH_URDF, S.ATTACH_SRDF}
    assert log.attachments[S.ATTACH_TASK] == JOINT_GOAL.read_bytes()
    resolved = json.loads(log.attachments[S.ATTACH_RESOLVED])
    assert resolved["robot"] == "panda" and resolved["task"]["name"] == "joint_goal"
    assert b"<robot" in log.attachments[S.ATTACH_URDF]


def test_states_are_sampled_at_a_fixed_rate_of_simulated_time(log: RunLog) -> None:
    states = log.topic(S.TOPIC_JOINT_STATES)
    times = [m.log_time for m in states]
    assert times[0] == 0
    steps = {b - a for a, b in itertools.pairwise(times)}
    # a 20 ms grid; a sample can come at most one control block (4 ms) late, without shifting the grid
    assert all(abs(round(t / 20e6) * 20e6 - t) <= 4e6 for t in times)
    assert min(steps) > 0
    first = states[0].data
    assert first["timestamp"] == {"sec": 0, "nsec": 0}
    names = [j["name"] for j in first["joints"]]
    assert names[:7] == [f"panda_joint{i}" for i in range(1, 8)] and "panda_finger_joint2" in names
    for topic in (S.TOPIC_TF, S.TOPIC_TCP, S.TOPIC_OBJECTS, S.TOPIC_GRIPPER, S.TOPIC_CONTACTS):
        assert [m.log_time for m in log.topic(topic)] == times
    frames = {t["child_frame_id"] for t in log.topic(S.TOPIC_TF)[0].data["transforms"]}
    assert {"panda_link0", "panda_hand", "table"} <= frames
    assert log.topic(S.TOPIC_GRIPPER)[0].data["width"] == pytest.approx(0.08, abs=1e-3)


def test_every_executed_trajectory_and_step_is_logged(log: RunLog) -> None:
    trajectories = log.topic(S.TOPIC_TRAJECTORY)
    assert [m.data["step"] for m in trajectories] == ["to_joint_goal", "home"]
    t = trajectories[0].data
    assert t["planner"] == "RRTConnect" and t["fraction"] == 1.0
    assert len(t["t"]) == len(t["q"]) == len(t["qd"]) == len(t["qdd"]) and len(t["q"][0]) == 7
    executes = [m.data for m in log.topic(S.TOPIC_COMMANDS) if m.data["op"] == "execute"]
    assert [e["args"]["trajectory"] for e in executes] == [{"index": 0}, {"index": 1}]
    assert log.topic(S.TOPIC_COMMANDS)[0].data["op"] == "initial"
    events = [(m.data["name"], m.data["event"], m.data["status"]) for m in log.topic(S.TOPIC_STEPS)]
    assert events == [("to_joint_goal", "start", "running"), ("to_joint_goal", "end", "succeeded"),
                      ("home", "start", "running"), ("home", "end", "succeeded")]
    result = log.topic(S.TOPIC_RESULT)[-1].data
    assert result["status"] == "succeeded" and result["report"]["checks"][0]["passed"] is True
    assert log.metadata[S.METADATA_RESULT]["status"] == "succeeded"


def test_messages_match_their_schemas(log: RunLog) -> None:
    schemas = dict(S.CHANNELS)
    for topic, schema in schemas.items():
        if topic in S.PERCEPTION_TOPICS:  # a task without detect_grasps or pick (tests/test_perception_log.py)
            assert not log.topic(topic), topic
            continue
        messages = log.topic(topic)
        assert messages, topic
        for m in messages[:3] + messages[-1:]:
            jsonschema.validate(m.data, schema)
    names = {schema["title"] for schema in schemas.values()}
    assert {"foxglove.JointStates", "foxglove.FrameTransforms", "foxglove.PoseInFrame", "foxglove.SceneUpdate",
            "foxglove.Log"} <= names


def test_scene_update_draws_robot_and_objects(log: RunLog) -> None:
    scene = log.topic(S.TOPIC_SCENE)[0].data
    by_frame = {e["frame_id"]: e for e in scene["entities"]}
    assert by_frame["panda_link1"]["models"][0]["media_type"] == "model/stl"
    assert by_frame["table"]["cubes"][0]["size"] == {"x": 1.2, "y": 1.2, "z": 0.04}


def test_a_failing_run_writes_a_complete_log_saying_where_and_why(tmp_path: Path) -> None:
    task = tmp_path / "grasp_nothing.yaml"
    task.write_text(GRASP_NOTHING)
    path = tmp_path / "fail.mcap"
    result = CliRunner().invoke(app, ["run", str(task), "--log", str(path), "--no-progress"])
    assert result.exit_code == 1, result.output
    assert f"log: {path}" in result.output
    log = read_log(path)
    assert log.intact
    end = [m.data for m in log.topic(S.TOPIC_STEPS) if m.data["event"] == "end"]
    assert [(e["name"], e["status"]) for e in end] == [("gripper#0", "succeeded"), ("grasp#1", "failed")]
    assert "'cube' is not between the fingers" in end[-1]["message"]
    result_msg = log.topic(S.TOPIC_RESULT)[-1].data
    assert result_msg["status"] == "failed" and result_msg["report"]["aborted_at"] == "grasp#1"
    assert log.metadata[S.METADATA_RESULT]["aborted_at"] == "grasp#1"


def test_an_invalid_task_writes_no_log(tmp_path: Path) -> None:
    task = tmp_path / "bad.yaml"
    task.write_text(GRASP_NOTHING.replace("grasp: {object: cube}", "grasp: {object: ball}"))
    with pytest.raises(DiagnosticError):
        record_run(task, tmp_path / "bad.mcap")
    assert list(tmp_path.glob("bad.mcap*")) == []


# --- killed runs -------------------------------------------------------------------------------------------------
def _start(tmp_path: Path) -> tuple[subprocess.Popen[bytes], Path]:
    task = tmp_path / "long_wait.yaml"
    task.write_text(LONG_WAIT)
    path = tmp_path / "run.mcap"
    env = {k: v for k, v in os.environ.items() if k != "PYTEST_CURRENT_TEST"}
    proc = subprocess.Popen([sys.executable, "-m", "manipctl", "run", str(task), "--log", str(path), "--no-progress"],
                            cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    return proc, path


def _wait_for(part: Path, proc: subprocess.Popen[bytes], states_after_start: int) -> RunLog:
    """Poll the growing .part until the wait step started and that many state samples followed it."""
    deadline = time.monotonic() + 90.0
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
        if part.exists():
            try:
                log = read_log(part)
            except Exception:  # the header may not be there yet
                log = None
            if log is not None:
                starts = [m for m in log.topic(S.TOPIC_STEPS) if m.data["name"] == "long_wait"]
                if starts and sum(m.log_time > starts[0].log_time for m in log.topic(S.TOPIC_JOINT_STATES)) \
                        >= states_after_start:
                    return log
        time.sleep(0.1)
    raise AssertionError("the run did not reach the wait step")


def _steps(log: RunLog) -> list[tuple[str, str, str]]:
    return [(m.data["name"], m.data["event"], m.data["status"]) for m in log.topic(S.TOPIC_STEPS)]


def test_sigkill_keeps_every_closed_chunk_in_the_part_file(tmp_path: Path) -> None:
    proc, path = _start(tmp_path)
    part = path.with_name(path.name + ".part")
    try:
        seen = _wait_for(part, proc, 200)
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(30) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not path.exists() and part.exists()
    log = read_log(part)
    assert not log.complete and log.warnings()
    assert log.info["task"] == "long_wait" and len(log.attachments) == 6
    assert _steps(log) == [("to_joint_goal", "start", "running"), ("to_joint_goal", "end", "succeeded"),
                           ("long_wait", "start", "running")]
    # at least what the reader saw before the kill is still there (nothing written was lost)
    assert len(log.topic(S.TOPIC_JOINT_STATES)) >= len(seen.topic(S.TOPIC_JOINT_STATES))
    times = [m.log_time for m in log.topic(S.TOPIC_JOINT_STATES)]
    assert times == sorted(times) and times[-1] > log.topic(S.TOPIC_STEPS)[-1].log_time


@pytest.mark.parametrize(("sig", "code", "why"), [(signal.SIGTERM, 143, "terminated (SIGTERM)"),
                                                  (signal.SIGINT, 130, "interrupted (SIGINT)")])
def test_sigterm_and_sigint_finish_the_log(tmp_path: Path, sig: int, code: int, why: str) -> None:
    proc, path = _start(tmp_path)
    try:
        _wait_for(path.with_name(path.name + ".part"), proc, 50)
        os.kill(proc.pid, sig)
        assert proc.wait(30) == code
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.stderr is not None
    assert "Traceback" not in proc.stderr.read().decode()
    assert path.exists() and not path.with_name(path.name + ".part").exists()
    log = read_log(path)
    assert log.intact
    assert _steps(log)[-1] == ("long_wait", "end", "interrupted")
    last = log.topic(S.TOPIC_STEPS)[-1].data
    assert last["message"] == why and last["exec_s"] > 0
    result: dict[str, Any] = log.topic(S.TOPIC_RESULT)[-1].data
    assert result["status"] == "interrupted" and result["report"]["aborted_at"] == "long_wait"
    assert [s["status"] for s in result["report"]["steps"]] == ["succeeded", "interrupted"]
