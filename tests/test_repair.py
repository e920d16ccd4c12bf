"""Timed trajectories whose corner blends leave the checked path into an obstacle are repaired, not failed."""

from __future__ import annotations

import numpy as np
import pytest

from manipctl.failures import FailureReason
from manipctl.planning.collision import interpolate_path
from manipctl.planning.repair import SampleCheck, SampleCollisions, pin_corners, time_collision_free
from manipctl.planning.timing import BlendedPolyline, TimingFailure, time_parameterize, time_parameterize_report
from manipctl.robot.model import Group, RobotModel
from manipctl.spec.description import load_description
from manipctl.trajectory import JointPath


@pytest.fixture(scope="module")
def group() -> Group:
    return RobotModel(load_description("panda")).group()


def _corner_path(group: Group) -> tuple[JointPath, np.ndarray]:
    """An L in the plane of joints 1 and 2 (joint 1 first, then joint 2), corner at `q1`."""
    q1 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    q0, q2 = q1.copy(), q1.copy()
    q0[0] -= 0.6
    q2[1] -= 0.5
    return JointPath(group.joint_names, np.array([q0, q1, q2])), q1


def _inside_the_corner(q1: np.ndarray, margin: float) -> np.ndarray:
    """A joint-space obstacle filling the inside of the corner: joint 1 below q1 and joint 2 below q1, each
    by more than `margin` [rad]. The polyline runs along its boundary (free), a blend cutting the corner enters."""
    return q1[:2] - margin


def _obstacle_check(corner: np.ndarray, step: float) -> SampleCheck:
    def check(q: np.ndarray) -> SampleCollisions | None:
        states, segment_of = interpolate_path(q, step)
        bad = np.all(states[:, :2] < corner, axis=1)
        return SampleCollisions(np.unique(segment_of[bad]), "in the corner") if bad.any() else None

    return check


def test_the_constructed_case_collides_without_repair(group: Group) -> None:
    path, q1 = _corner_path(group)
    corner = _inside_the_corner(q1, 1e-4)
    fine = _obstacle_check(corner, 1e-4)
    # the checked polyline is free at any resolution: it runs along the obstacle's faces
    assert fine(path.waypoints) is None
    timed = time_parameterize(path, group, 1.0, 1.0)
    assert not isinstance(timed, TimingFailure)
    assert fine(timed.q) is not None


def test_a_blend_into_an_obstacle_is_repaired_and_rechecks_free_at_fine_resolution(group: Group) -> None:
    path, q1 = _corner_path(group)
    corner = _inside_the_corner(q1, 1e-4)
    result = time_collision_free(path, group, 1.0, 1.0, _obstacle_check(corner, 0.01))
    assert not isinstance(result, TimingFailure), result
    assert result.repairs >= 1 and result.pinned >= 1
    traj = result.trajectory
    # checked 100 times finer than the repair loop checked it
    assert _obstacle_check(corner, 1e-4)(traj.q) is None
    np.testing.assert_allclose(traj.q[0], path.start, atol=1e-12)
    np.testing.assert_allclose(traj.q[-1], path.goal, atol=1e-12)
    # still timed within the limits
    assert np.all(np.abs(traj.qd) <= 1.01 * np.asarray(group.max_velocity))


def test_pinning_a_corner_shrinks_its_blend_eightfold(group: Group) -> None:
    path, q1 = _corner_path(group)
    before = time_parameterize_report(path, group, 1.0, 1.0)
    pinned, n = pin_corners(path.waypoints, q1[None, :], 1e-3)
    assert n == 1 and len(pinned) == 5
    # the corner stays a waypoint; the two new ones lie on its segments
    np.testing.assert_array_equal(pinned[2], q1)
    half_before = BlendedPolyline(path.waypoints, 1e-3).blend_half_lengths[1]
    half_after = BlendedPolyline(pinned, 1e-3).blend_half_lengths[2]
    assert half_after == pytest.approx(half_before / 8, rel=1e-9)
    after = time_parameterize_report(JointPath(path.joint_names, pinned), group, 1.0, 1.0)
    assert not isinstance(before, TimingFailure) and not isinstance(after, TimingFailure)
    assert after.max_path_deviation < before.max_path_deviation / 4


def test_a_collision_on_a_straight_part_is_the_paths_not_repaired(group: Group) -> None:
    path, q1 = _corner_path(group)

    def leg_blocked(q: np.ndarray) -> SampleCollisions | None:
        # an obstacle across the first leg, far from the corner
        bad = np.flatnonzero(np.abs(q[:, 0] - (q1[0] - 0.3)) < 0.01)
        return SampleCollisions(bad, "across the leg") if len(bad) else None

    result = time_collision_free(path, group, 1.0, 1.0, leg_blocked)
    assert isinstance(result, TimingFailure) and result.reason == FailureReason.INVALID_PATH
    assert result.message.startswith("timed trajectory collides away from the corner blends")


def test_a_free_trajectory_is_the_plain_timing(group: Group) -> None:
    path, _ = _corner_path(group)
    result = time_collision_free(path, group, 0.5, 0.5, lambda q: None)
    plain = time_parameterize(path, group, 0.5, 0.5)
    assert not isinstance(result, TimingFailure) and not isinstance(plain, TimingFailure)
    assert result.repairs == 0
    np.testing.assert_array_equal(result.trajectory.q, plain.q)


def test_the_runs_checker_skips_what_the_planner_checked(group: Group) -> None:
    """With `checked`, only states off the planned polyline (on the blends) are checked again."""
    from manipctl.planning.collision import CollisionWorld
    from manipctl.planning.repair import sample_checker
    from manipctl.spec.poses import Pose
    from manipctl.spec.scene import SphereObject

    robot = RobotModel(load_description("panda"))
    path, q1 = _corner_path(group)
    base = robot.neutral()
    mid = base.copy()
    mid[group.q_indices] = 0.75 * path.waypoints[0] + 0.25 * q1
    hand = robot.fk(mid, "panda_hand").translation
    world = CollisionWorld(robot)
    world.add_object("ball", SphereObject(shape="sphere", radius=0.01, pose=Pose(xyz=tuple(float(v) for v in hand))))
    timed = time_parameterize(path, group, 1.0, 1.0)
    assert not isinstance(timed, TimingFailure)
    found = sample_checker(world, group, base)(timed.q)
    assert found is not None and "ball" in found.message
    # the ball sits on a straight leg, which the planner would have checked: not checked again
    assert sample_checker(world, group, base, checked=path.waypoints)(timed.q) is None
