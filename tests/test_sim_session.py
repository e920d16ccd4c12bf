"""The simulator session: trajectory tracking, gripper, grasping with real contacts, sensing, recording."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from manipctl.geometry import RigidPose
from manipctl.planning.timing import time_parameterize
from manipctl.robot.model import RobotModel
from manipctl.sim.scene import Scene, build_scene
from manipctl.sim.session import (
    ExecutionFailure,
    ExecutionFailureReason,
    ExecutionResult,
    Session,
    Snapshot,
    sample_trajectory,
)
from manipctl.spec.description import load_description
from manipctl.spec.loader import load_file
from manipctl.spec.resources import available_robots, worlds_dir
from manipctl.spec.scene import BoxObject, World
from manipctl.spec.validation import validate_model
from manipctl.trajectory import JointPath, Trajectory

CUBE = 0.04
"""Cube side [m]."""


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return RobotModel(load_description("panda"))


def tabletop() -> World:
    return validate_model(World, load_file(worlds_dir() / "tabletop.yaml"))


def cube_at(x: float, y: float, mass: float = 0.05) -> BoxObject:
    return BoxObject.model_validate({"shape": "box", "size": [CUBE] * 3, "mass": mass,
                                     "pose": {"xyz": [x, y, CUBE / 2]}, "color": [0.9, 0.2, 0.2, 1.0]})


def ik(model: RobotModel, q: np.ndarray, target: pin.SE3, tol: float = 1e-10) -> np.ndarray:
    """Damped least squares on the arm group (enough for the nearby targets of these tests).

    tol: accepted norm of the 6-D error [m, rad] (a 5-DoF arm reaches a 6-D target only approximately)."""
    group = model.group()
    q = q.copy()
    for _ in range(500):
        current = model.fk(q)
        err = pin.log6(current.actInv(target)).vector
        if np.linalg.norm(err) < tol:
            return q
        jac = -pin.Jlog6(current.actInv(target)) @ pin.computeFrameJacobian(
            model.model, model.data, q, model.tcp_frame_id, pin.LOCAL)
        jg = jac[:, group.v_indices]
        q[group.q_indices] += -jg.T @ np.linalg.solve(jg @ jg.T + 1e-6 * np.eye(6), err)
        q = np.clip(q, model.lower, model.upper)
    raise AssertionError("IK did not converge")


def joint_move(model: RobotModel, q0: np.ndarray, q1: np.ndarray, scaling: float = 0.5) -> Trajectory:
    group = model.group()
    traj = time_parameterize(JointPath(group.joint_names, np.array([q0[group.q_indices], q1[group.q_indices]])),
                             group, scaling, scaling)
    assert isinstance(traj, Trajectory)
    return traj


def finite_difference_trajectory(names: tuple[str, ...], q0: np.ndarray, q1: np.ndarray, duration: float,
                                 dt: float = 0.002) -> Trajectory:
    """A linear interpolation with a smoothstep time law; qd and qdd by finite differences."""
    t = np.arange(0.0, duration + 1e-12, dt)
    s = t / duration
    blend = s * s * (3.0 - 2.0 * s)
    q = q0 + blend[:, None] * (q1 - q0)
    qd = np.gradient(q, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    qd[0] = qd[-1] = 0.0
    return Trajectory(names, t, q, qd, qdd)


@pytest.fixture(scope="module")
def grasp_setup(panda: RobotModel) -> tuple[Scene, np.ndarray, np.ndarray]:
    """A tabletop scene with a 4 cm, 50 g cube under the open hand; (scene, q_grasp, q_lift)."""
    q_ready = panda.configuration({"panda_finger_joint1": 0.04}, panda.named_configuration("ready"))
    T_ready = panda.fk(q_ready)
    x, y = float(T_ready.translation[0]), float(T_ready.translation[1])
    q_grasp = ik(panda, q_ready, pin.SE3(T_ready.rotation, np.array([x, y, CUBE / 2])))
    q_lift = ik(panda, q_grasp, pin.SE3(T_ready.rotation, np.array([x, y, CUBE / 2 + 0.10])))
    scene = build_scene(panda.description, tabletop(), {"cube": cube_at(x, y)}, joint_names=panda.joint_names)
    return scene, q_grasp, q_lift


# --- tracking ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("scaling", [0.5, 1.0])
def test_tracks_a_joint_trajectory_within_2mm(panda: RobotModel, scaling: float) -> None:
    scene = build_scene(panda.description, tabletop(), joint_names=panda.joint_names)
    session = Session(scene)
    q0 = session.q
    q1 = q0.copy()
    q1[panda.group().q_indices] += [0.8, 0.3, -0.5, 0.4, 0.6, -0.4, 0.9]
    traj = joint_move(panda, q0, q1, scaling)
    result = session.execute(traj)
    assert isinstance(result, ExecutionResult)
    assert result.samples == int(np.ceil(traj.duration / session.control_period - 1e-9))
    assert result.max_tcp_error < 2e-3
    assert result.mean_tcp_error < result.max_tcp_error
    assert result.final_tcp_error < 1e-4
    assert result.contacts == ()
    np.testing.assert_allclose(session.q, q1, atol=2e-4)
    assert session.warnings() == {}


def test_executed_tcp_matches_pinocchio_after_settling(panda: RobotModel) -> None:
    scene = build_scene(panda.description, tabletop(), joint_names=panda.joint_names)
    session = Session(scene)
    q1 = session.q
    q1[panda.group().q_indices[:3]] += [0.5, -0.2, 0.3]
    result = session.execute(joint_move(panda, session.q, q1), settle_position=1e-7, settle_velocity=1e-6,
                             settle_timeout=2.0)
    assert isinstance(result, ExecutionResult)
    np.testing.assert_allclose(session.tcp_pose().xyz, (scene.T_world_base @ panda.fk(q1).homogeneous)[:3, 3],
                               atol=1e-6)


def test_finite_difference_trajectory_of_one_joint(panda: RobotModel) -> None:
    scene = build_scene(panda.description, tabletop(), joint_names=panda.joint_names)
    session = Session(scene)
    j = scene.joint_index("panda_joint1")
    start = session.q[j:j + 1]
    traj = finite_difference_trajectory(("panda_joint1",), start, start + 0.6, 1.5)
    others = np.delete(session.q, j)
    result = session.execute(traj)
    assert isinstance(result, ExecutionResult)
    assert result.max_tcp_error < 2e-3
    assert session.q[j] == pytest.approx(float(start[0]) + 0.6, abs=2e-4)
    np.testing.assert_allclose(np.delete(session.q, j), others, atol=1e-4)  # the other joints hold


def test_refuses_bad_trajectories(panda: RobotModel) -> None:
    scene = build_scene(panda.description, tabletop(), joint_names=panda.joint_names)
    session = Session(scene)
    q0 = session.q
    far = q0.copy()
    far[0] += 0.5
    away = joint_move(panda, far, q0)
    result = session.execute(away)
    assert isinstance(result, ExecutionFailure) and result.reason == ExecutionFailureReason.START_MISMATCH
    good = joint_move(panda, q0, far)
    backwards = Trajectory(good.joint_names, good.t[::-1].copy(), good.q, good.qd, good.qdd)
    result = session.execute(backwards)
    assert isinstance(result, ExecutionFailure) and result.reason == ExecutionFailureReason.INVALID_TRAJECTORY
    assert session.time == 0.0  # nothing was simulated
    with pytest.raises(KeyError, match="unknown joint"):
        session.execute(Trajectory(("nope",), good.t, good.q[:, :1], good.qd[:, :1], good.qdd[:, :1]))


def test_sample_trajectory_interpolates_samples() -> None:
    t = np.array([0.0, 1.0, 2.0])
    q = np.array([[0.0], [1.0], [1.5]])
    qd = np.array([[0.0], [1.0], [0.0]])
    traj = Trajectory(("j",), t, q, qd, np.zeros((3, 1)))
    qs, qds, _ = sample_trajectory(traj, np.array([-1.0, 0.0, 1.0, 0.5, 5.0]))
    np.testing.assert_allclose(qs[:, 0], [0.0, 0.0, 1.0, 0.375, 1.5])  # Hermite at 0.5: 0.5 - 0.125
    np.testing.assert_allclose(qds[:, 0], [0.0, 0.0, 1.0, 0.5, 0.0])


# --- gripper and grasping -----------------------------------------------------------------------------------------
def test_gripper_width_commands(panda: RobotModel) -> None:
    scene = build_scene(panda.description, tabletop(), joint_names=panda.joint_names)
    session = Session(scene)
    opened = session.open_gripper()
    assert opened.reached and opened.width == pytest.approx(0.08, abs=1e-3)
    half = session.move_gripper(0.05)
    assert half.reached and not half.stalled and half.width == pytest.approx(0.05, abs=1e-3)
    assert half.held == () and half.force == 0.0
    # the finger speed limit (0.2 m/s per finger joint, width 2x) bounds how fast 3 cm can close
    assert half.duration >= 0.015 / 0.2


def test_grasp_and_lift_a_cube_with_real_contacts(panda: RobotModel,
                                                 grasp_setup: tuple[Scene, np.ndarray, np.ndarray]) -> None:
    scene, q_grasp, q_lift = grasp_setup
    session = Session(scene)
    session.reset(q_grasp)
    session.step(0.1)
    cube0 = session.object_pose("cube").xyz
    assert cube0[2] == pytest.approx(CUBE / 2, abs=5e-4)  # resting on the table
    closed = session.close_gripper(force=40.0)
    assert closed.stalled and not closed.reached
    assert closed.held == ("cube",)
    assert closed.width == pytest.approx(CUBE, abs=1.5e-3)  # stopped by the cube (little penetration)
    # squeezed with the commanded effort; the Panda's coupled second finger splits it between the jaws
    left, right = session.jaw_forces("cube")
    assert left == pytest.approx(20.0, rel=0.05) and right == pytest.approx(20.0, rel=0.05)
    assert session.gripper_force("cube") == pytest.approx(40.0, rel=0.02)
    T_tcp_cube_0 = np.linalg.inv(session.tcp_pose().matrix()) @ session.object_pose("cube").matrix()

    result = session.execute(joint_move(panda, session.q, q_lift))
    assert isinstance(result, ExecutionResult)
    assert result.max_tcp_error < 2e-3
    assert not result.touched("table")
    cube1 = session.object_pose("cube").xyz
    assert cube1[2] - cube0[2] == pytest.approx(0.10, abs=5e-3)
    T_tcp_cube_1 = np.linalg.inv(session.tcp_pose().matrix()) @ session.object_pose("cube").matrix()
    slip = float(np.linalg.norm(T_tcp_cube_1[:3, 3] - T_tcp_cube_0[:3, 3]))
    assert slip < 5e-3
    # held by friction, not welded: the cube touches both fingers and nothing else
    assert session.held_objects() == ("cube",)
    others = {c.body1 if c.body2 == "cube" else c.body2 for c in session.contacts() if "cube" in (c.body1, c.body2)}
    assert others <= {"panda_leftfinger", "panda_rightfinger"}
    assert all(robot != "table" and other != "table" for robot, other, _ in session.robot_world_contacts())

    # release: the cube falls back onto the table
    session.open_gripper()
    session.step(0.5)
    assert session.object_pose("cube").xyz[2] == pytest.approx(CUBE / 2, abs=2e-3)
    assert session.held_objects() == ()
    assert session.warnings() == {}


@pytest.mark.skipif("so101" not in available_robots(), reason="robots/so101 not present")
def test_so101_grasps_a_small_cube_between_its_jaw_pads() -> None:
    model = RobotModel(load_description("so101"))
    side = 0.025
    q_ready = model.configuration({"gripper": 0.6}, model.named_configuration("ready"))
    R = model.fk(q_ready).rotation  # top-down
    center = np.array([0.21, 0.0, side / 2])
    # the TCP lies on the fixed jaw's inner face: half the cube away from the centre, against the closing axis
    closing = R @ np.array(model.description.config.tcp.closing_axis)
    tcp = center - closing * side / 2 + np.array([0.0, 0.0, 0.008])
    q_grasp = ik(model, q_ready, pin.SE3(R, tcp), tol=1e-5)
    q_lift = ik(model, q_grasp, pin.SE3(R, tcp + np.array([0.0, 0.0, 0.05])), tol=1e-5)
    box = BoxObject.model_validate({"shape": "box", "size": [side] * 3, "mass": 0.02, "pose": {"xyz": center.tolist()}})
    scene = build_scene(model.description, tabletop(), {"cube": box}, joint_names=model.joint_names)
    session = Session(scene)
    session.reset(q_grasp)
    closed = session.close_gripper(force=1.0)
    assert closed.held == ("cube",)
    assert closed.width == pytest.approx(side, abs=2e-3)
    z0 = session.object_pose("cube").xyz[2]
    result = session.execute(joint_move(model, session.q, q_lift))
    assert isinstance(result, ExecutionResult) and result.max_tcp_error < 2e-3
    assert session.object_pose("cube").xyz[2] - z0 == pytest.approx(0.05, abs=3e-3)
    assert session.held_objects() == ("cube",)
    assert session.warnings() == {}


def test_touching_the_table_is_reported(panda: RobotModel,
                                        grasp_setup: tuple[Scene, np.ndarray, np.ndarray]) -> None:
    scene, q_grasp, _ = grasp_setup
    session = Session(scene)
    cube = scene.objects["cube"]
    assert cube.qpos_address is not None
    session.reset(q_grasp)
    session.set_object_pose("cube", RigidPose(np.array([0.0, 0.6, CUBE / 2]), np.array([0.0, 0.0, 0.0, 1.0])))
    T = panda.fk(q_grasp)
    q_low = ik(panda, q_grasp, pin.SE3(T.rotation, T.translation + np.array([0.0, 0.0, -0.04])))
    result = session.execute(joint_move(panda, q_grasp, q_low, 0.2), settle_timeout=0.1)
    assert isinstance(result, ExecutionResult)
    assert result.touched("table")
    assert {(r, o) for r, o, f in session.robot_world_contacts() if f > 0.0} & {
        ("panda_leftfinger", "table"), ("panda_rightfinger", "table")}


# --- recording, determinism ---------------------------------------------------------------------------------------
def run_pick(panda: RobotModel, scene: Scene, q_grasp: np.ndarray, q_lift: np.ndarray,
             snapshots: list[Snapshot] | None) -> np.ndarray:
    session = Session(scene, recorder=snapshots.append if snapshots is not None else None, record_period=0.02)
    session.reset(q_grasp)
    session.close_gripper(force=30.0)
    session.execute(joint_move(panda, session.q, q_lift))
    session.step(0.1)
    return np.array(session.data.qpos)


def test_recorder_snapshots_at_a_fixed_rate_without_changing_physics(
        panda: RobotModel, grasp_setup: tuple[Scene, np.ndarray, np.ndarray]) -> None:
    scene, q_grasp, q_lift = grasp_setup
    snapshots: list[Snapshot] = []
    recorded = run_pick(panda, scene, q_grasp, q_lift, snapshots)
    plain = run_pick(panda, scene, q_grasp, q_lift, None)
    np.testing.assert_array_equal(recorded, plain)  # deterministic, and recording does not perturb it
    times = np.array([s.time for s in snapshots])
    assert times[0] == 0.0
    np.testing.assert_allclose(np.diff(times[1:]), 0.02, atol=1e-9)  # first one at reset, then every 20 ms
    last = snapshots[-1]
    assert last.gripper_width == pytest.approx(CUBE, abs=2e-3)
    assert last.gripper_force is not None and last.gripper_force > 10.0
    assert set(last.objects) == {"cube"}
    assert last.objects["cube"].xyz[2] > 0.1
    assert {("cube", "panda_leftfinger"), ("cube", "panda_rightfinger")} <= {
        tuple(sorted((c.body1, c.body2))) for c in last.contacts}
    # snapshots are copies, not views of MuJoCo's live arrays
    assert not np.array_equal(snapshots[1].q, last.q)
    assert snapshots[1].T_world_tcp.xyz[2] < last.T_world_tcp.xyz[2]


def test_reset_restores_objects_time_and_configuration(
        panda: RobotModel, grasp_setup: tuple[Scene, np.ndarray, np.ndarray]) -> None:
    scene, q_grasp, _ = grasp_setup
    session = Session(scene)
    start = session.object_pose("cube").xyz
    session.set_object_pose("cube", RigidPose(np.array([0.3, 0.3, 0.3]), np.array([0.0, 0.0, 0.0, 1.0])))
    session.step(0.3)
    session.reset_named("ready")
    assert session.time == 0.0
    np.testing.assert_allclose(session.object_pose("cube").xyz, start)
    np.testing.assert_allclose(session.q, panda.named_configuration("ready"))
    session.reset(q_grasp)
    np.testing.assert_allclose(session.q, q_grasp)
    finger2 = scene.joint_qpos["panda_finger_joint2"]
    assert session.data.qpos[finger2] == pytest.approx(q_grasp[scene.joint_index("panda_finger_joint1")])


def test_recorder_keeps_a_fixed_grid_when_blocks_do_not_divide_it(panda: RobotModel) -> None:
    scene = build_scene(panda.description, tabletop(), joint_names=panda.joint_names)
    times: list[float] = []
    session = Session(scene, control_period=0.004, recorder=lambda snap: times.append(snap.time),
                      record_period=0.01)
    q1 = session.q
    q1[0] += 0.2
    session.execute(joint_move(panda, session.q, q1), settle_timeout=0.0)
    grid = 0.01 * np.arange(len(times))
    # each snapshot comes at the end of the first control block at or after its grid time
    assert np.all(np.array(times) >= grid - 1e-9)
    assert np.all(np.array(times) < grid + session.control_period - 1e-9)
