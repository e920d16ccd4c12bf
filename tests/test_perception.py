"""Simulated depth camera, antipodal grasp detection, and the camera -> world/base transform of detections."""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from manipctl.detection import DepthImage
from manipctl.geometry import quat_matrix, rpy_matrix
from manipctl.perception.camera import DepthCamera, camera_pose
from manipctl.perception.detector import AntipodalDetector, DetectedGrasp, GripperGeometry, to_tcp
from manipctl.perception.pipeline import camera_in_world, candidates_in_world
from manipctl.resolve import resolve_task
from manipctl.robot.kinematics import IkSuccess
from manipctl.robot.model import RobotModel
from manipctl.runtime import RunContext, StepError
from manipctl.sim.scene import Scene, build_scene, transform_matrix
from manipctl.sim.session import Session
from manipctl.spec.description import load_description
from manipctl.spec.loader import load_file
from manipctl.spec.poses import Pose
from manipctl.spec.resources import worlds_dir
from manipctl.spec.scene import BoxObject, Camera, World
from manipctl.spec.steps.detect_grasps import DetectGrasps
from manipctl.spec.validation import validate_model
from manipctl.steps import detect_grasps

ROOT = Path(__file__).resolve().parents[1]
CUBE_XYZ = np.array([0.55, -0.35, 0.02])
CUBE_YAW = 0.3
BOX_XYZ = np.array([0.56, -0.34, 0.03])
BOX_SIZE = np.array([0.07, 0.05, 0.06])
BOX_RPY = (0.0, 0.0, -0.5)
# a camera 45 cm above the table, tilted a little: the arm at `ready` is out of its view
CAMERA = {"pose": {"xyz": [0.62, -0.3, 0.45], "rpy": [3.0, 0.1, 1.0]}, "width": 320, "height": 240, "fovy": 45.0}


@cache
def panda() -> RobotModel:
    return RobotModel(load_description("panda"))


@cache
def scene(obj: str, noise: float = 0.0) -> tuple[Scene, Session]:
    """The tabletop with one object (`cube` or `box`) under the test camera; the arm at `ready`."""
    world = validate_model(World, load_file(worlds_dir() / "tabletop.yaml"))
    if obj == "cube":
        spec = {"shape": "box", "size": [0.04, 0.04, 0.04], "mass": 0.05,
                "pose": {"xyz": CUBE_XYZ.tolist(), "rpy": [0.0, 0.0, CUBE_YAW]}}
    else:
        spec = {"shape": "box", "size": BOX_SIZE.tolist(), "static": True,
                "pose": {"xyz": BOX_XYZ.tolist(), "rpy": list(BOX_RPY)}}
    camera = Camera.model_validate({**CAMERA, "depth_noise": noise})
    model = panda()
    s = build_scene(model.description, world, {obj: BoxObject.model_validate(spec)}, {"test": camera},
                    joint_names=model.joint_names)
    session = Session(s)
    session.reset(model.named_configuration("ready", model.neutral()))
    return s, session


@cache
def render(obj: str, noise: float = 0.0, seed: int = 0) -> DepthImage:
    s, session = scene(obj, noise)
    with DepthCamera(s, "test") as cam:
        return cam.render(session.data, np.random.default_rng(seed))


def to_world(image: DepthImage) -> np.ndarray:
    T = image.T_world_camera
    return np.asarray(image.point_cloud() @ T[:3, :3].T + T[:3, 3])


def box_distance(points: np.ndarray, center: np.ndarray, R: np.ndarray, size: np.ndarray) -> np.ndarray:
    """Unsigned distance [m] of points to the surface of a box (center, rotation, full size)."""
    local = np.abs((points - center) @ R)
    half = 0.5 * size
    outside = np.linalg.norm(np.maximum(local - half, 0.0), axis=1)
    inside = np.minimum(np.min(half - local, axis=1), 0.0) * -1.0
    inner = np.all(local <= half, axis=1)
    return np.where(inner, np.min(half - local, axis=1), outside + inside)


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def test_point_cloud_matches_the_box_and_table_surfaces() -> None:
    image = render("box")
    pts = to_world(image)
    on_table = pts[np.abs(pts[:, 2]) < 0.003]
    on_box = pts[pts[:, 2] > 0.003]
    assert len(on_box) > 500 and len(on_table) > 10_000
    R = rpy_matrix(*BOX_RPY)
    d = box_distance(on_box, BOX_XYZ, R, BOX_SIZE)
    assert float(d.mean()) < 0.002
    assert float(np.percentile(d, 99)) < 0.005
    assert float(np.abs(on_table[:, 2]).mean()) < 0.002
    # the box's top face is seen where it is: its points span the top's extent
    top = on_box[on_box[:, 2] > BOX_SIZE[2] - 0.003]
    extent = (top - BOX_XYZ)[:, :2] @ R[:2, :2]
    assert np.allclose(extent.max(axis=0) - extent.min(axis=0), BOX_SIZE[:2], atol=0.004)


def test_camera_pose_is_the_optical_frame_of_the_spec() -> None:
    s, session = scene("box")
    T_expected = transform_matrix(Camera.model_validate(CAMERA).pose)
    T = camera_pose(s, session.data, "test")
    assert np.allclose(T, T_expected, atol=1e-6)
    # the optical axis (z) sees the table at positive depth along z: the back-projection is consistent
    image = render("box")
    assert image.intrinsics.fx == pytest.approx(0.5 * 240 / math.tan(math.radians(22.5)))
    assert np.nanmin(image.depth) > 0.3


def test_detected_grasp_on_a_cube_is_the_true_antipodal_grasp() -> None:
    image = render("cube")
    grasps = AntipodalDetector().detect(image.point_cloud(), np.random.default_rng(3))
    assert grasps and all(0.0 <= g.score <= 1.0 for g in grasps)
    assert [g.score for g in grasps] == sorted((g.score for g in grasps), reverse=True)
    best = grasps[0]
    assert best.score >= 0.5
    T = image.T_world_camera @ best.T_camera_grasp
    assert np.linalg.norm(T[:3, 3] - CUBE_XYZ) < 0.005
    closing, approach = T[:3, 1], T[:3, 2]
    faces = [rpy_matrix(0.0, 0.0, CUBE_YAW)[:, k] for k in (0, 1)]
    assert min(min(angle_deg(closing, f), angle_deg(closing, -f)) for f in faces) < 10.0
    assert angle_deg(approach, np.array([0.0, 0.0, -1.0])) < 10.0
    assert best.width == pytest.approx(0.04, abs=0.004)


def test_detection_is_deterministic_with_a_seed_and_noise_comes_from_the_generator() -> None:
    a = render("cube", 0.001, 5)
    b = render("cube", 0.001, 5)
    s, session = scene("cube", 0.001)
    with DepthCamera(s, "test") as cam:
        again = cam.render(session.data, np.random.default_rng(5))
        other = cam.render(session.data, np.random.default_rng(6))
    assert np.array_equal(a.depth, again.depth, equal_nan=True)
    assert not np.array_equal(a.depth, other.depth, equal_nan=True)
    g1 = AntipodalDetector().detect(a.point_cloud(), np.random.default_rng(1))
    g2 = AntipodalDetector().detect(b.point_cloud(), np.random.default_rng(1))
    assert len(g1) == len(g2) > 0
    for x, y in zip(g1, g2, strict=True):
        assert np.array_equal(x.T_camera_grasp, y.T_camera_grasp) and x.score == y.score
    # with 1 mm depth noise the best grasp still is the cube's
    T = a.T_world_camera @ g1[0].T_camera_grasp
    assert np.linalg.norm(T[:3, 3] - CUBE_XYZ) < 0.005


def test_collision_with_the_cloud_rejects_a_cramped_grasp() -> None:
    """Two cubes 3 cm apart: no finger fits between them, so no grasp closes across the gap side."""
    image = render("cube")
    pts = image.point_cloud()
    T = image.T_world_camera
    # a copy of the cube's points shifted 7 cm along a face normal (world), i.e. a second cube 3 cm away
    normal = rpy_matrix(0.0, 0.0, CUBE_YAW)[:, 0]
    world = pts @ T[:3, :3].T + T[:3, 3]
    cube = world[world[:, 2] > 0.006]
    shifted = (cube + 0.07 * normal - T[:3, 3]) @ T[:3, :3]

    def closing_angles(points: np.ndarray) -> list[float]:
        """Angle [deg] of the closing axis to `normal` for each grasp on the first cube."""
        out = []
        for g in AntipodalDetector().detect(points, np.random.default_rng(0)):
            Tw = T @ g.T_camera_grasp
            if np.linalg.norm(Tw[:3, 3] - CUBE_XYZ) < 0.01:
                out.append(min(angle_deg(Tw[:3, 1], normal), angle_deg(Tw[:3, 1], -normal)))
        return out

    alone = closing_angles(pts)
    assert min(alone) < 10.0  # alone, the cube is grasped across `normal` too
    crowded = closing_angles(np.vstack([pts, shifted]))
    # an open finger (8 cm opening) would land in the 3 cm gap: only the other axis is left
    assert crowded and min(crowded) > 45.0


def test_gripper_width_limits_come_from_the_width_table() -> None:
    g = GripperGeometry.from_width_table([[0.0, 0.0], [0.04, 0.08]])
    assert (g.min_width, g.max_width) == (0.0, 0.08)
    # a gripper that opens only 3 cm finds nothing on a 4 cm cube
    narrow = AntipodalDetector(gripper=GripperGeometry(max_width=0.03))
    assert narrow.detect(render("cube").point_cloud(), np.random.default_rng(0)) == []


def test_grasp_frame_to_tcp_and_world() -> None:
    T_cam_grasp = np.eye(4)
    T_cam_grasp[:3, :3] = rpy_matrix(0.2, -0.1, 0.7)
    T_cam_grasp[:3, 3] = [0.01, -0.02, 0.4]
    # a TCP that approaches along x and closes along z
    T_cam_tcp = to_tcp(T_cam_grasp, np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]))
    assert np.allclose(T_cam_tcp[:3, :3] @ [1.0, 0.0, 0.0], T_cam_grasp[:3, 2])
    assert np.allclose(T_cam_tcp[:3, :3] @ [0.0, 0.0, 1.0], T_cam_grasp[:3, 1])
    assert np.allclose(T_cam_tcp[:3, 3], T_cam_grasp[:3, 3])
    T_world_cam = transform_matrix(Camera.model_validate(CAMERA).pose)
    (c,) = candidates_in_world([DetectedGrasp(T_cam_grasp, 0.03, 0.8)], T_world_cam, (0.0, 0.0, 1.0),
                               (0.0, 1.0, 0.0), 0.12)
    assert np.allclose(c.T_world_tcp, T_world_cam @ T_cam_grasp)
    assert (c.source, c.pre_grasp, c.score, c.width) == ("detected", 0.12, 0.8, 0.03)


@cache
def wrist_context() -> RunContext:
    """panda_grasp_detect with the arm at its `observe` pose (set directly: no planning needed here)."""
    resolved = resolve_task(ROOT / "tasks" / "panda_grasp_detect.yaml")
    ctx = RunContext(resolved, np.random.default_rng(resolved.task.seed))
    # the task's `observe` step
    target = ctx.pose_target(Pose.model_validate({"xyz": [0.45, -0.2, 0.42], "orientation": "top_down"}))
    ik = ctx.solve_ik(target, ctx.group(None))
    assert isinstance(ik, IkSuccess)
    ctx.sim.set_configuration(ik.q)
    ctx.sim.step(0.05)
    return ctx


def test_wrist_camera_pose_through_the_hand_eye_frame() -> None:
    ctx = wrist_context()
    T_frame_tree = camera_in_world(ctx, "wrist")
    # by hand: T_world_base * FK(panda_hand) * the calibration's (xyz, quaternion)
    T_hand = (ctx.T_world_base * ctx.robot.fk(ctx.q(), "panda_hand")).homogeneous
    extrinsic = np.eye(4)
    extrinsic[:3, :3] = quat_matrix([0.0, -0.0741, 0.0, 0.99725])
    extrinsic[:3, 3] = [0.06, 0.0, 0.03]
    assert np.allclose(T_frame_tree, T_hand @ extrinsic, atol=1e-9)
    # the simulator's camera (mounted on the panda_hand body) agrees with the frame tree
    assert np.allclose(camera_pose(ctx.scene, ctx.sim.data, "wrist"), T_frame_tree, atol=1e-5)
    # camera -> base: the robot base of the tabletop is the world origin
    assert np.allclose(ctx.T_world_base.homogeneous, np.eye(4))


def test_detect_grasps_step_stores_world_grasps_for_pick() -> None:
    ctx = wrist_context()
    step = DetectGrasps.model_validate({"camera": "wrist", "max_grasps": 4, "store": "seen"})
    outcome = detect_grasps.run(step, ctx, "detect")
    stored = ctx.state.detections["seen"]
    assert 0 < len(stored) <= 4 and "seen" in outcome.message
    assert all(c.score >= 0.5 and c.source == "detected" for c in stored)
    cube = np.asarray(ctx.object_pose("cube").xyz)
    best = stored[0]
    assert np.linalg.norm(best.position - cube) < 0.005
    # the Panda's TCP approaches along its z axis: straight down onto the table
    assert angle_deg(best.rotation[:, 2], np.array([0.0, 0.0, -1.0])) < 10.0
    with pytest.raises(StepError, match="unknown camera"):
        detect_grasps.run(DetectGrasps.model_validate({"camera": "nope"}), ctx, "detect")
