"""Perception in the run log: camera images, calibration, clouds and ranked grasps (Foxglove schemas), the
replay summary and overlay, and `--log-perception`."""

from __future__ import annotations

import base64
import hashlib
import json
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest
import yaml
from PIL import Image
from typer.testing import CliRunner

from manipctl.cli import app
from manipctl.geometry import quat_matrix
from manipctl.interpreter import RunOptions
from manipctl.record import perception as P
from manipctl.record import schemas as S
from manipctl.record.commands import ReplayRequest, replay_log
from manipctl.record.detections import decode_cloud
from manipctl.record.reader import RunLog, read_log
from manipctl.record.recorder import RecordOptions, RunRecorder, record_run
from manipctl.runtime import RunContext

ROOT = Path(__file__).resolve().parents[1]
DETECT = ROOT / "tasks" / "panda_grasp_detect.yaml"
FOXGLOVE = ROOT / "tests" / "fixtures" / "foxglove"
FOXGLOVE_SCHEMA = {
    S.TOPIC_CAMERA_DEPTH: "RawImage",
    S.TOPIC_CAMERA_COLOR: "RawImage",
    S.TOPIC_CAMERA_CALIBRATION: "CameraCalibration",
    S.TOPIC_CAMERA_POINTS: "PointCloud",
    S.TOPIC_GRASPS_DETECTED: "SceneUpdate",
    S.TOPIC_GRASPS_PICK: "SceneUpdate",
    S.TOPIC_SCENE: "SceneUpdate",
    S.TOPIC_TF: "FrameTransforms",
}


def _foxglove(name: str) -> dict[str, Any]:
    schema: dict[str, Any] = json.loads((FOXGLOVE / f"{name}.json").read_text())
    return schema


@pytest.fixture(scope="module")
def detect_runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, RunContext]:
    """panda_grasp_detect logged twice with --log-perception all (same command line)."""
    d = tmp_path_factory.mktemp("percep")
    paths, ctx = [], None
    for name in ("a", "b"):
        path = d / f"{name}.mcap"
        report, ctx = record_run(DETECT, path, RunOptions(), RecordOptions(command_line=("manipctl", "run"),
                                                                          perception="all"))
        assert report.status == "succeeded"
        paths.append(path)
    assert ctx is not None
    return paths[0], paths[1], ctx


@pytest.fixture(scope="module")
def log(detect_runs: tuple[Path, Path, RunContext]) -> RunLog:
    return read_log(detect_runs[0])


def _one(log: RunLog, topic: str) -> dict[str, Any]:
    messages = log.topic(topic)
    assert len(messages) == 1, topic
    return messages[0].data


@pytest.mark.slow
def test_same_task_and_seed_give_a_byte_identical_log_with_images(
        detect_runs: tuple[Path, Path, RunContext]) -> None:
    a, b = (hashlib.sha256(p.read_bytes()).hexdigest() for p in detect_runs[:2])
    assert a == b


@pytest.mark.slow
def test_perception_messages_validate_against_foxglove_schemas(log: RunLog) -> None:
    own = dict(S.CHANNELS)
    for topic in S.PERCEPTION_TOPICS:
        assert log.topic(topic), topic
        for m in log.topic(topic):
            jsonschema.validate(m.data, own[topic])
    for topic, name in FOXGLOVE_SCHEMA.items():
        schema = _foxglove(name)
        for m in log.topic(topic)[:3] + log.topic(topic)[-3:]:
            jsonschema.validate(m.data, schema)
    # the camera frame is in /tf, at the detection's time, where the record says the camera was
    detection = _one(log, S.TOPIC_DETECTIONS)
    camera_tf = [t for m in log.topic(S.TOPIC_TF) for t in m.data["transforms"]
                 if t["child_frame_id"] == "camera/wrist"]
    assert len(camera_tf) == 1 and camera_tf[0]["timestamp"] == detection["timestamp"]
    assert camera_tf[0]["translation"] == detection["camera_pose"]["position"]
    for topic in (S.TOPIC_CAMERA_DEPTH, S.TOPIC_CAMERA_COLOR, S.TOPIC_CAMERA_CALIBRATION, S.TOPIC_CAMERA_POINTS):
        assert _one(log, topic)["frame_id"] == "camera/wrist"
    # the base64 fields hold what their headers say
    depth, color = _one(log, S.TOPIC_CAMERA_DEPTH), _one(log, S.TOPIC_CAMERA_COLOR)
    assert (depth["encoding"], depth["width"], depth["height"], color["encoding"]) == ("16UC1", 640, 480, "rgb8")
    assert len(base64.b64decode(depth["data"])) == depth["step"] * depth["height"] == 2 * 640 * 480
    assert len(base64.b64decode(color["data"])) == color["step"] * color["height"] == 3 * 640 * 480
    cloud = _one(log, S.TOPIC_CAMERA_POINTS)
    assert len(base64.b64decode(cloud["data"])) == 12 * detection["logged_points"]


def _pixels(data: dict[str, Any], dtype: str, channels: int = 1) -> np.ndarray:
    raw = np.frombuffer(base64.b64decode(data["data"]), dtype=dtype)
    shape = (data["height"], data["width"]) + ((channels,) if channels > 1 else ())
    return raw.reshape(shape)


@pytest.mark.slow
def test_logged_cloud_reprojects_onto_the_logged_depth_image(log: RunLog) -> None:
    calibration = _one(log, S.TOPIC_CAMERA_CALIBRATION)
    K = np.array(calibration["K"]).reshape(3, 3)
    depth_mm = _pixels(_one(log, S.TOPIC_CAMERA_DEPTH), "<u2")
    points = decode_cloud(_one(log, S.TOPIC_CAMERA_POINTS))
    detection = _one(log, S.TOPIC_DETECTIONS)
    assert len(points) == detection["logged_points"] <= P.MAX_CLOUD_POINTS < detection["points"]
    sample = points[np.random.default_rng(0).choice(len(points), 500, replace=False)]
    uvw = sample @ K.T
    uv = uvw[:, :2] / uvw[:, 2:]
    # every logged point is a pixel's back-projection: it lands on that pixel's center (integer coordinates)
    assert np.max(np.abs(uv - np.rint(uv))) < 1e-3
    u, v = np.rint(uv).astype(int).T
    assert np.all((u >= 0) & (u < calibration["width"]) & (v >= 0) & (v < calibration["height"]))
    # and the depth image holds its z, in millimetres rounded
    assert np.max(np.abs(depth_mm[v, u] - sample[:, 2] * 1000.0)) <= 0.5 + 1e-3
    # in the world (through the logged camera pose) the cloud is the table top and the cube's top face
    pose = detection["camera_pose"]
    R = quat_matrix([pose["orientation"][k] for k in "xyzw"])
    world = points @ R.T + np.array([pose["position"][k] for k in "xyz"])
    cube = np.array([0.5, -0.2])
    on_cube = np.linalg.norm(world[:, :2] - cube, axis=1) < 0.015
    assert on_cube.sum() > 10 and np.allclose(world[on_cube, 2], 0.04, atol=0.003)
    far = np.linalg.norm(world[:, :2] - cube, axis=1) > 0.06
    # (a few pixels on the edge of the fingers escape the robot mask)
    assert np.mean(np.abs(world[far, 2]) < 0.003) > 0.995


def _matrix(pose: dict[str, Any]) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = quat_matrix([pose["orientation"][k] for k in "xyzw"])
    T[:3, 3] = [pose["position"][k] for k in "xyz"]
    return T


@pytest.mark.slow
def test_chosen_grasp_in_the_log_is_the_executed_one(detect_runs: tuple[Path, Path, RunContext],
                                                     log: RunLog) -> None:
    ctx = detect_runs[2]
    detection = _one(log, S.TOPIC_DETECTIONS)
    chosen = detection["kept"][0]
    assert chosen["score"] == max(g["score"] for g in detection["kept"] + detection["others"])
    assert detection["above_threshold"] >= len(detection["kept"]) == 10
    assert all(g["score"] < 0.5 for g in detection["others"][detection["above_threshold"] - 10:])
    # what detect_grasps stored for pick is what the log shows
    stored = ctx.state.detections["grasps"]
    assert np.allclose(_matrix(chosen["pose"]), stored[0].T_world_tcp, atol=1e-12)
    ranked, finished = (m.data for m in log.topic(S.TOPIC_PICK))
    assert not ranked["finished"] and finished["finished"]
    assert {c["status"] for c in ranked["candidates"]} == {"feasible"}
    executed = finished["candidates"][finished["executed"]]
    assert executed["status"] == "executed" and executed["pose"] == chosen["pose"]
    # the TCP really went there: its logged pose when the jaws start closing
    gripper = ctx.resolved.robot.config.gripper
    assert gripper is not None
    close = next(m for m in log.topic(S.TOPIC_COMMANDS)
                 if m.data["step"] == "pick#4" and m.data["op"] == "gripper_to_state"
                 and m.data["args"]["state"] == gripper.closed_state)
    tcp = [m for m in log.topic(S.TOPIC_TCP) if m.log_time <= close.log_time][-1].data["pose"]
    T_tcp, T_grasp = _matrix(tcp), _matrix(executed["pose"])
    assert np.linalg.norm(T_tcp[:3, 3] - T_grasp[:3, 3]) < 0.002
    angle = np.arccos(np.clip((np.trace(T_tcp[:3, :3].T @ T_grasp[:3, :3]) - 1) / 2, -1, 1))
    assert angle < 0.01
    # the scene updates: the chosen grasp green and labelled, the executed one green on /grasps/pick
    scene = _one(log, S.TOPIC_GRASPS_DETECTED)["entities"][0]
    assert scene["arrows"][0]["color"] == P.CHOSEN_COLOR and scene["texts"][0]["text"] == f"{chosen['score']:.2f}"
    assert len(scene["arrows"]) == 10 and len(scene["lines"][0]["points"]) == 8
    pick_scene = log.topic(S.TOPIC_GRASPS_PICK)[-1].data["entities"][0]
    assert pick_scene["id"] == "pick/pick#4" and pick_scene["texts"][0]["text"].startswith("executed")


@pytest.mark.slow
def test_replay_summary_lists_the_detection_and_the_pick(detect_runs: tuple[Path, Path, RunContext],
                                                         log: RunLog) -> None:
    outcome = replay_log(detect_runs[0], ReplayRequest())
    record = _one(log, S.TOPIC_DETECTIONS)
    [d] = outcome.json["detections"]  # type: ignore[misc]
    assert (d["step"], d["points"], d["above_threshold"], d["kept"]) == (
        "detect_grasps#3", record["points"], record["above_threshold"], 10)
    assert d["chosen"]["score"] == record["kept"][0]["score"]
    assert d["chosen"]["xyz"] == [record["kept"][0]["pose"]["position"][k] for k in "xyz"]
    [p] = outcome.json["picks"]  # type: ignore[misc]
    assert p["executed"]["xyz"] == d["chosen"]["xyz"] and p["feasible"] == 10
    lines = [line for line in outcome.lines if line.startswith("detection ")]
    assert len(lines) == 1 and f"{record['points']} points" in lines[0] and "chosen score" in lines[0]


def _green(image: np.ndarray) -> int:
    r, g, b = (image[:, :, i].astype(int) for i in range(3))
    return int(np.count_nonzero((g > 80) & (g > 1.5 * r) & (g > 1.5 * b)))


@pytest.mark.slow
def test_replay_overlay_draws_the_cloud_and_the_grasps(detect_runs: tuple[Path, Path, RunContext],
                                                       tmp_path: Path) -> None:
    runner = CliRunner()
    with_overlay, plain, before = tmp_path / "overlay.png", tmp_path / "plain.png", tmp_path / "before.png"
    t = read_log(detect_runs[0]).topic(S.TOPIC_DETECTIONS)[0].log_time * 1e-9
    result = runner.invoke(app, ["replay", str(detect_runs[0]), "--overlay", "perception", "--png", str(with_overlay)])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["replay", str(detect_runs[0]), "--png", str(plain), "--time", str(t)])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["replay", str(detect_runs[0]), "--overlay", "perception", "--png", str(before),
                                 "--time", "0.1"])
    assert result.exit_code == 0, result.output
    a, b, c = (np.asarray(Image.open(p).convert("RGB")) for p in (with_overlay, plain, before))
    # the overlay's PNG shows the detection moment: the chosen arrow is green, the cloud is drawn
    assert _green(a) > 200 and _green(b) == 0
    assert np.count_nonzero(np.any(a != b, axis=2)) > 0.05 * a.shape[0] * a.shape[1]
    # before the detection there is nothing to draw (but the view is the overlay's)
    assert _green(c) == 0
    bad = runner.invoke(app, ["replay", str(detect_runs[0]), "--overlay", "lidar", "--png", str(before)])
    assert bad.exit_code == 2 and "use none or perception" in bad.output


def _truncated_task(tmp_path: Path, score_threshold: float) -> Path:
    """panda_grasp_detect up to its detection (no pick)."""
    task = yaml.safe_load(DETECT.read_text())
    task["steps"] = task["steps"][:4]
    task["steps"][3]["detect_grasps"]["score_threshold"] = score_threshold
    task.pop("success")
    path = tmp_path / "detect_only.yaml"
    path.write_text(yaml.safe_dump(task, sort_keys=False))
    return path


@pytest.mark.slow
def test_log_perception_clouds_leaves_out_the_images_and_none_everything(tmp_path: Path) -> None:
    sizes = {}
    for level in ("clouds", "none"):
        # with clouds, a detection that keeps no grasp (threshold 0.999: the step fails) is logged all the same
        task = _truncated_task(tmp_path, 0.999 if level == "clouds" else 0.5)
        path = tmp_path / f"{level}.mcap"
        result = CliRunner().invoke(app, ["run", str(task), "--log", str(path), "--no-progress",
                                          "--log-perception", level])
        assert result.exit_code == (1 if level == "clouds" else 0), result.output
        log = read_log(path)
        sizes[level] = path.stat().st_size
        present = {t for t in S.PERCEPTION_TOPICS if log.topic(t)}
        if level == "clouds":
            assert present == {S.TOPIC_CAMERA_CALIBRATION, S.TOPIC_CAMERA_POINTS, S.TOPIC_GRASPS_DETECTED,
                               S.TOPIC_DETECTIONS}
            record = _one(log, S.TOPIC_DETECTIONS)
            assert record["kept"] == [] and record["detected"] > 0 and len(record["others"]) > 0
            [line] = [x for x in replay_log(path, ReplayRequest()).lines if x.startswith("detection ")]
            assert line.endswith("0 kept, none chosen")
        else:
            assert present == set()
            assert not any(t["child_frame_id"].startswith("camera/") for m in log.topic(S.TOPIC_TF)
                           for t in m.data["transforms"])
    assert sizes["clouds"] > sizes["none"]
    bad = CliRunner().invoke(app, ["run", str(task), "--log-perception", "some"])
    assert bad.exit_code == 2 and "use none, clouds or all" in bad.output


def test_recorder_hooks_follow_the_perception_level(tmp_path: Path) -> None:
    for level, hooked, color in (("none", False, False), ("clouds", True, False), ("all", True, True)):
        events = RunRecorder(tmp_path / "x.mcap", RecordOptions(perception=level)).events()  # type: ignore[arg-type]
        assert (events.on_detection is not None, events.on_grasp_candidates is not None) == (hooked, hooked)
        assert events.color_images is color


PLANNER_PICK = """\
name: planner_pick
robot: panda
world: tabletop
seed: 0
planning:
  plan_request_params: {planning_attempts: 1, planning_time: 5.0, max_velocity_scaling_factor: 0.5}
objects:
  can:
    shape: cylinder
    radius: 0.025
    length: 0.12
    pose: {xyz: [0.5, 0.1, 0.06]}
    mass: 0.1
    friction: [1.0, 0.005, 0.0001]
  crate:
    shape: box
    size: [0.08, 0.2, 0.1]
    pose: {xyz: [0.62, 0.1, 0.05]}
    static: true
steps:
  - pick: {object: can, max_candidates: 4, score_threshold: 0.9, pre_grasp: 0.1, lift: 0.05}
"""


@pytest.mark.slow
def test_planner_candidates_are_logged_with_why_they_were_rejected(tmp_path: Path) -> None:
    task = tmp_path / "planner_pick.yaml"
    task.write_text(PLANNER_PICK)
    path = tmp_path / "planner.mcap"
    report, _ = record_run(task, path)
    assert report.status == "succeeded"
    log = read_log(path)
    assert not log.topic(S.TOPIC_DETECTIONS)
    ranked, finished = (m.data for m in log.topic(S.TOPIC_PICK))
    sampled = int(finished["origin"].split()[0])
    assert finished["source"] == "planner" and len(finished["candidates"]) == sampled
    statuses = [c["status"] for c in finished["candidates"]]
    assert statuses.count("executed") == 1 and "rejected" in statuses and "unchecked" in statuses
    for c in finished["candidates"]:
        if c["status"] == "rejected":
            assert c["score"] < 0.9 and "below threshold 0.90" in c["reason"]
    executed = finished["candidates"][finished["executed"]]
    assert executed["score"] >= 0.9 and executed["pose"] == ranked["candidates"][0]["pose"]
    jsonschema.validate(log.topic(S.TOPIC_GRASPS_PICK)[-1].data, _foxglove("SceneUpdate"))
    meta = {kv["key"]: kv["value"] for kv in log.topic(S.TOPIC_GRASPS_PICK)[-1].data["entities"][0]["metadata"]}
    assert any(k.startswith("rejected #") and "below threshold" in v for k, v in meta.items())
    assert int(meta["unchecked"]) == statuses.count("unchecked")


def test_downsample_keeps_one_real_point_per_voxel() -> None:
    rng = np.random.default_rng(3)
    points = rng.uniform(-0.2, 0.2, size=(40_000, 3)) * [1.0, 1.0, 0.01]
    keep = P.downsample(points, 5000)
    assert 1000 < len(keep) <= 5000 and np.all(np.diff(keep) > 0)
    assert np.array_equal(keep, P.downsample(points, 5000))
    few = points[:100]
    assert np.array_equal(P.downsample(few, 5000), np.arange(100))


def test_depth_and_cloud_messages_round_trip() -> None:
    depth = np.array([[0.5, np.nan], [0.12345, 70.0]])
    message = P.depth_message(depth, "camera/c", 5)
    assert _pixels(message, "<u2").tolist() == [[500, 0], [123, 65535]]
    jsonschema.validate(message, _foxglove("RawImage"))
    points = np.array([[0.1, -0.2, 0.3], [1.0, 2.0, 3.5]])
    cloud = P.cloud_message(points, "camera/c", 5)
    jsonschema.validate(cloud, _foxglove("PointCloud"))
    assert np.allclose(decode_cloud(cloud), points, atol=1e-7)
    assert decode_cloud({**cloud, "data": "not base64!"}).shape == (0, 3)
    calibration = P.calibration_message(640, 480, 400.0, 400.0, 320.0, 240.0, "camera/c", 5)
    jsonschema.validate(calibration, _foxglove("CameraCalibration"))
    assert calibration["K"][2] == 319.5 and calibration["K"][5] == 239.5
