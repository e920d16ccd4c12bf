"""Cartesian paths and LIN on the Panda: on the line within MoveIt's precision, fractions, failures."""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

from manipctl.failures import FailureReason
from manipctl.planning.cartesian import (
    CartesianFailure,
    CartesianIkOptions,
    CartesianSuccess,
    DlsLocalIk,
    LinSuccess,
    LocalIk,
    _truncate_at_jump,
    cartesian_path,
    default_local_ik,
    interpolate_pose,
    plan_lin,
    pose_error,
)
from manipctl.robot.model import Group, RobotModel
from manipctl.spec.description import load_description
from manipctl.spec.resources import share_dirs

Validity = Callable[[np.ndarray], bool]


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel(load_description("panda"))


@pytest.fixture(scope="module")
def arm(robot: RobotModel) -> Group:
    return robot.group("arm")


@pytest.fixture(scope="module")
def self_collision_free(robot: RobotModel) -> Validity:
    """Self-collision check from the URDF meshes and the SRDF's disabled pairs (pinocchio + coal)."""
    geom = pin.buildGeomFromUrdf(robot.model, str(robot.description.urdf_path), pin.COLLISION,
                                 package_dirs=[str(s) for s in share_dirs()])
    geom.addAllCollisionPairs()
    pin.removeCollisionPairs(robot.model, geom, str(robot.description.srdf_path))
    geom_data = pin.GeometryData(geom)
    data = robot.model.createData()

    def valid(q: np.ndarray) -> bool:
        return not pin.computeCollisions(robot.model, data, geom, geom_data, q, True)

    return valid


def _full(robot: RobotModel, arm: Group, q_start: np.ndarray, qg: np.ndarray) -> np.ndarray:
    q = q_start.copy()
    q[arm.q_indices] = qg
    return q


def _line_errors(robot: RobotModel, arm: Group, q_start: np.ndarray, configurations: np.ndarray,
                 T_a: pin.SE3, T_b: pin.SE3) -> tuple[float, float]:
    """Largest TCP distance from the segment T_a -> T_b [m] and orientation error vs the nearest line pose."""
    p_a, p_b = T_a.translation, T_b.translation
    d = p_b - p_a
    worst_t = worst_r = 0.0
    for qg in configurations:
        T = robot.fk(_full(robot, arm, q_start, qg))
        u = float(np.clip((T.translation - p_a) @ d / (d @ d), 0.0, 1.0))
        line = interpolate_pose(T_a, T_b, u)
        worst_t = max(worst_t, float(np.linalg.norm(T.translation - line.translation)))
        worst_r = max(worst_r, float(np.linalg.norm(pin.log3(T.rotation.T @ line.rotation))))
    return worst_t, worst_r


def _densify(states: np.ndarray, sub: int) -> np.ndarray:
    out = [states[0]]
    for a, b in itertools.pairwise(states):
        out.extend(a + (k / sub) * (b - a) for k in range(1, sub + 1))
    return np.array(out)


def _ik_backends(robot: RobotModel, arm: Group) -> dict[str, LocalIk]:
    return {"dls": DlsLocalIk(robot, arm), "default": default_local_ik(robot, arm)}


@pytest.mark.parametrize("backend", ["dls", "default"])
def test_vertical_line_is_straight_and_complete(robot: RobotModel, arm: Group, backend: str,
                                                self_collision_free: Validity) -> None:
    q0 = robot.neutral()
    T0 = robot.fk(q0)
    goal = pin.SE3(T0.rotation, T0.translation + np.array([0.0, 0.05, -0.15]))
    ik = _ik_backends(robot, arm)[backend]
    result = cartesian_path(robot, arm, q0, [goal], eef_step=0.005, is_valid=self_collision_free, ik=ik)
    assert isinstance(result, CartesianSuccess), result.message
    assert result.fraction == 1.0 and result.stop_reason is None
    states = result.path.waypoints
    np.testing.assert_array_equal(states[0], q0[arm.q_indices])
    assert len(states) >= 32  # 0.158 m at <= 5 mm per step
    # every state, and the joint-space motion between states, within MoveIt's precision of the line
    t_err, r_err = _line_errors(robot, arm, q0, states, T0, goal)
    assert t_err <= 1e-4 and r_err <= 1e-4
    t_err, r_err = _line_errors(robot, arm, q0, _densify(states, 8), T0, goal)
    assert t_err <= 1e-3 and r_err <= 0.01
    end = robot.fk(_full(robot, arm, q0, states[-1]))
    assert np.linalg.norm(end.translation - goal.translation) < 1e-4
    assert all(self_collision_free(_full(robot, arm, q0, q)) for q in _densify(states, 4))
    assert np.all(states >= arm.lower) and np.all(states <= arm.upper)


def test_waypoint_list_visits_every_corner(robot: RobotModel, arm: Group) -> None:
    q0 = robot.neutral()
    T0 = robot.fk(q0)
    offsets = ([0.08, 0.0, 0.0], [0.08, 0.08, 0.0], [0.0, 0.08, -0.05], [0.0, 0.0, 0.0])
    poses = [pin.SE3(T0.rotation, T0.translation + np.array(o)) for o in offsets]
    result = cartesian_path(robot, arm, q0, poses)
    assert isinstance(result, CartesianSuccess), result.message
    assert result.fraction == 1.0
    tcp = np.array([robot.fk(_full(robot, arm, q0, q)).translation for q in result.path.waypoints])
    for pose in poses:
        assert np.min(np.linalg.norm(tcp - pose.translation, axis=1)) < 1e-4
    assert result.max_translation_error <= 1e-3 and result.max_rotation_error <= 0.01


def test_out_of_reach_line_stops_and_fails_min_fraction(robot: RobotModel, arm: Group) -> None:
    q0 = robot.neutral()
    T0 = robot.fk(q0)
    far = pin.SE3(T0.rotation, T0.translation + np.array([1.0, 0.0, 0.0]))
    failure = cartesian_path(robot, arm, q0, [far], min_fraction=0.95)
    assert isinstance(failure, CartesianFailure)
    assert 0.0 < failure.fraction < 0.95
    assert failure.reason in (FailureReason.OUT_OF_REACH, FailureReason.JOINT_LIMITS)
    assert "feasible for" in failure.message
    np.testing.assert_array_equal(failure.path.start, q0[arm.q_indices])
    assert len(failure.path.waypoints) > 1
    # the partial path is as good as a complete one, and min_fraction 0 accepts it
    partial = cartesian_path(robot, arm, q0, [far], min_fraction=0.0)
    assert isinstance(partial, CartesianSuccess)
    assert partial.fraction == pytest.approx(failure.fraction)
    assert partial.stop_reason == failure.reason
    np.testing.assert_array_equal(partial.path.waypoints, failure.path.waypoints)
    t_err, _ = _line_errors(robot, arm, q0, _densify(partial.path.waypoints, 4), T0, far)
    assert t_err <= 1e-3


def test_line_through_the_base_is_infeasible(robot: RobotModel, arm: Group, self_collision_free: Validity) -> None:
    q0 = robot.neutral()
    T0 = robot.fk(q0)
    behind = pin.SE3(T0.rotation, np.array([-0.46, 0.0, 0.40]))  # straight over (through) the base column
    result = cartesian_path(robot, arm, q0, [behind], is_valid=self_collision_free, min_fraction=0.95)
    assert isinstance(result, CartesianFailure)
    assert result.fraction < 0.6
    assert all(self_collision_free(_full(robot, arm, q0, q)) for q in result.path.waypoints)


def test_collision_stops_the_path_at_the_obstacle(robot: RobotModel, arm: Group) -> None:
    """A virtual wall at x = 0.55 m: the path stops at the last 5 mm step before it."""
    q0 = robot.neutral()
    T0 = robot.fk(q0)
    data = robot.model.createData()

    def before_wall(q: np.ndarray) -> bool:
        return bool(robot.fk(q, data=data).translation[0] <= 0.55)

    goal = pin.SE3(T0.rotation, T0.translation + np.array([0.14, 0.0, 0.0]))
    result = cartesian_path(robot, arm, q0, [goal], is_valid=before_wall, min_fraction=0.95)
    assert isinstance(result, CartesianFailure)
    assert result.reason == FailureReason.COLLISION
    steps = round(0.14 / 0.005)
    reached = int(np.floor((0.55 - T0.translation[0]) / 0.005))
    assert result.fraction == pytest.approx(reached / steps)
    assert all(before_wall(_full(robot, arm, q0, q)) for q in result.path.waypoints)


def test_collision_world_box_blocks_the_line(robot: RobotModel, arm: Group) -> None:
    import coal

    from manipctl.planning.cartesian import collision_free
    from manipctl.planning.collision import CollisionWorld

    q0 = robot.neutral()
    T0 = robot.fk(q0)
    world = CollisionWorld(robot)
    world.add_geometry("box", coal.Box(0.04, 0.04, 0.04), pin.SE3(np.eye(3), np.array([0.62, 0.0, T0.translation[2]])))
    goal = pin.SE3(T0.rotation, T0.translation + np.array([0.2, 0.0, 0.0]))
    result = cartesian_path(robot, arm, q0, [goal], is_valid=collision_free(world))
    assert isinstance(result, CartesianFailure)
    assert result.reason == FailureReason.COLLISION and 0.3 < result.fraction < 0.8
    assert "in collision" in result.message
    full = np.tile(q0, (len(result.path.waypoints), 1))
    full[:, arm.q_indices] = result.path.waypoints
    assert world.check_path(full, max_step=0.002).valid


def test_start_in_collision_and_zero_length(robot: RobotModel, arm: Group) -> None:
    q0 = robot.neutral()
    T0 = robot.fk(q0)
    blocked = cartesian_path(robot, arm, q0, [T0], is_valid=lambda q: False)
    assert isinstance(blocked, CartesianFailure) and blocked.reason == FailureReason.START_IN_COLLISION
    still = cartesian_path(robot, arm, q0, [T0, T0])
    assert isinstance(still, CartesianSuccess) and still.fraction == 1.0
    assert len(still.path.waypoints) == 1


def test_axis_and_position_only_modes(robot: RobotModel, arm: Group) -> None:
    """5-DoF: the approach axis follows the line while the twist about it is free; position only: no orientation."""
    q0 = robot.neutral()
    T0 = robot.fk(q0)
    # the requested orientation spins 2.5 rad about the tool z axis: a 5-DoF arm could not follow it
    goal = pin.SE3(T0.rotation @ pin.rpy.rpyToMatrix(0.0, 0.0, 2.5), T0.translation + np.array([0.0, 0.1, -0.1]))
    axis = CartesianIkOptions(orientation="axis", free_axis=(0.0, 0.0, 1.0))
    result = cartesian_path(robot, arm, q0, [goal], ik_options=axis)
    assert isinstance(result, CartesianSuccess) and result.fraction == 1.0
    for qg in _densify(result.path.waypoints, 4):
        T = robot.fk(_full(robot, arm, q0, qg))
        assert pose_error(T, goal, axis)[1] <= 0.01  # the approach axis never tilts (T0 and goal share it)
    t_err, _ = _line_errors(robot, arm, q0, _densify(result.path.waypoints, 4), T0, goal)
    assert t_err <= 1e-3

    position = CartesianIkOptions(orientation="none")
    tilted = pin.SE3(pin.rpy.rpyToMatrix(0.3, 1.0, 0.0), T0.translation + np.array([0.0, -0.1, -0.1]))
    result = cartesian_path(robot, arm, q0, [tilted], ik_options=position)
    assert isinstance(result, CartesianSuccess) and result.fraction == 1.0
    t_err, _ = _line_errors(robot, arm, q0, _densify(result.path.waypoints, 4), T0, tilted)
    assert t_err <= 1e-3


def test_project_ik_options_select_the_mode(robot: RobotModel, arm: Group) -> None:
    from manipctl.robot.kinematics import IkOptions

    q0 = robot.neutral()
    T0 = robot.fk(q0)
    goal = pin.SE3(pin.rpy.rpyToMatrix(0.3, 1.0, 0.0), T0.translation + np.array([0.0, -0.1, -0.1]))
    result = cartesian_path(robot, arm, q0, [goal], ik_options=IkOptions(position_only=True))
    assert isinstance(result, CartesianSuccess) and result.fraction == 1.0


def test_jump_threshold_truncates_at_the_first_jump() -> None:
    states = np.cumsum(np.full((12, 2), 0.01), axis=0)
    states[7:] += 0.5  # a jump between states 6 and 7
    assert _truncate_at_jump(states, 0.0, 0.0) == 12
    assert _truncate_at_jump(states, 3.0, 0.0) == 7
    assert _truncate_at_jump(states, 0.0, 0.1) == 7
    assert _truncate_at_jump(states, 1000.0, 0.0) == 12


def test_deterministic(robot: RobotModel, arm: Group) -> None:
    q0 = robot.neutral()
    T0 = robot.fk(q0)
    goal = pin.SE3(T0.rotation, T0.translation + np.array([0.1, -0.1, 0.05]))
    one = cartesian_path(robot, arm, q0, [goal])
    two = cartesian_path(robot, arm, q0, [goal])
    assert isinstance(one, CartesianSuccess) and isinstance(two, CartesianSuccess)
    np.testing.assert_array_equal(one.path.waypoints, two.path.waypoints)


def test_lin_is_timed_within_limits_and_stays_on_the_line(robot: RobotModel, arm: Group) -> None:
    q0 = robot.neutral()
    T0 = robot.fk(q0)
    goal = pin.SE3(T0.rotation, T0.translation + np.array([0.0, 0.2, -0.1]))
    lin = plan_lin(robot, arm, q0, goal, velocity_scaling=0.5, acceleration_scaling=0.5)
    assert isinstance(lin, LinSuccess)
    traj = lin.trajectory
    assert np.all(np.abs(traj.qd) <= 1.01 * 0.5 * arm.max_velocity)
    assert np.all(np.abs(traj.qdd) <= 1.01 * 0.5 * arm.max_acceleration)
    assert np.all(traj.qd[0] == 0.0) and np.all(traj.qd[-1] == 0.0)
    assert lin.max_line_deviation <= 1e-3
    t_err, r_err = _line_errors(robot, arm, q0, traj.q, T0, goal)
    assert t_err <= 1e-3 and r_err <= 0.01
    end = robot.fk(_full(robot, arm, q0, traj.q[-1]))
    assert np.linalg.norm(end.translation - goal.translation) < 1e-4
    # an unreachable LIN is a Cartesian failure (LIN needs the whole line)
    far = plan_lin(robot, arm, q0, pin.SE3(T0.rotation, T0.translation + np.array([1.0, 0.0, 0.0])))
    assert isinstance(far, CartesianFailure) and far.fraction < 1.0
