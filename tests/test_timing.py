"""Time parameterization: limits at every sample, rest to rest, on the polyline, closed-form straight lines."""

from __future__ import annotations

import itertools
import subprocess
import sys

import numpy as np
import pytest

from manipctl.planning.timing import (
    BlendedPolyline,
    TimingFailure,
    TimingReport,
    straight_segment_time,
    time_parameterize,
    time_parameterize_report,
)
from manipctl.robot.model import Group, RobotModel
from manipctl.spec.description import load_description
from manipctl.trajectory import JointPath, Trajectory


@pytest.fixture(scope="module")
def arm() -> Group:
    return RobotModel(load_description("panda")).group("arm")


def _random_waypoints(group: Group, rng: np.random.Generator, n: int) -> np.ndarray:
    margin = 0.05 * (group.upper - group.lower)
    return rng.uniform(group.lower + margin, group.upper - margin, size=(n, group.dof))


def _timed(path: JointPath, group: Group, vs: float = 1.0, acc: float = 1.0) -> Trajectory:
    traj = time_parameterize(path, group, vs, acc)
    assert isinstance(traj, Trajectory), traj
    return traj


def _assert_within_limits(traj: Trajectory, group: Group, vs: float = 1.0, acc: float = 1.0) -> None:
    assert np.all(np.abs(traj.qd) <= 1.01 * vs * group.max_velocity)
    assert np.all(np.abs(traj.qdd) <= 1.01 * acc * group.max_acceleration)


def _distance_to_polyline(points: np.ndarray, waypoints: np.ndarray) -> np.ndarray:
    best = np.full(len(points), np.inf)
    for p0, p1 in itertools.pairwise(waypoints):
        d = p1 - p0
        t = np.clip((points - p0) @ d / (d @ d), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (p0 + t[:, None] * d), axis=1))
    return best


def test_straight_segment_matches_closed_form_time_optimum(arm: Group) -> None:
    rng = np.random.default_rng(3)
    for _ in range(8):
        w = _random_waypoints(arm, rng, 2)
        traj = _timed(JointPath(arm.joint_names, w), arm)
        optimum = straight_segment_time(w[0], w[1], arm.max_velocity, arm.max_acceleration)
        assert optimum <= traj.duration <= 1.01 * optimum
        _assert_within_limits(traj, arm)
        np.testing.assert_allclose(traj.q[0], w[0], atol=1e-12)
        np.testing.assert_allclose(traj.q[-1], w[1], atol=1e-12)
        # a straight segment stays straight
        assert np.max(_distance_to_polyline(traj.q, w)) < 1e-9


def test_scaling_factors_scale_the_limits(arm: Group) -> None:
    w = _random_waypoints(arm, np.random.default_rng(4), 2)
    traj = _timed(JointPath(arm.joint_names, w), arm, 0.5, 0.25)
    _assert_within_limits(traj, arm, 0.5, 0.25)
    optimum = straight_segment_time(w[0], w[1], 0.5 * arm.max_velocity, 0.25 * arm.max_acceleration)
    assert optimum <= traj.duration <= 1.01 * optimum


def test_polyline_respects_limits_at_every_sample_and_is_consistent(arm: Group) -> None:
    rng = np.random.default_rng(5)
    for n in (3, 6):
        w = _random_waypoints(arm, rng, n)
        traj = _timed(JointPath(arm.joint_names, w), arm)
        _assert_within_limits(traj, arm)
        # rest to rest, from start to goal
        assert np.all(traj.qd[0] == 0.0) and np.all(traj.qd[-1] == 0.0)
        np.testing.assert_allclose(traj.q[0], w[0], atol=1e-12)
        np.testing.assert_allclose(traj.q[-1], w[-1], atol=1e-12)
        # q, qd and qdd describe the same motion: integrating qd (trapezoid rule) reproduces q
        dt = np.diff(traj.t)
        q_int = traj.q[0] + np.concatenate([np.zeros((1, arm.dof)),
                                            np.cumsum(0.5 * (traj.qd[1:] + traj.qd[:-1]) * dt[:, None], axis=0)])
        assert np.max(np.abs(q_int - traj.q)) < 1e-3
        qd_int = np.cumsum(0.5 * (traj.qdd[1:] + traj.qdd[:-1]) * dt[:, None], axis=0)
        assert np.max(np.abs(qd_int - traj.qd[1:])) < 0.05


def test_timed_trajectory_stays_near_the_polyline(arm: Group) -> None:
    rng = np.random.default_rng(6)
    w = _random_waypoints(arm, rng, 6)
    for tolerance in (1e-3, 1e-2):
        result = time_parameterize_report(JointPath(arm.joint_names, w), arm, path_tolerance=tolerance)
        assert isinstance(result, TimingReport)
        deviation = _distance_to_polyline(result.trajectory.q, w)
        assert np.max(deviation) <= tolerance + 1e-9
        assert result.max_path_deviation == pytest.approx(np.max(deviation), abs=1e-9)
        # every sample stays inside the joint limits (the blends lie in the waypoints' convex hull)
        assert np.all(result.trajectory.q >= arm.lower) and np.all(result.trajectory.q <= arm.upper)


def test_sampling_is_at_a_fixed_interval_with_the_exact_end(arm: Group) -> None:
    w = _random_waypoints(arm, np.random.default_rng(7), 3)
    traj = time_parameterize(JointPath(arm.joint_names, w), arm, sample_dt=0.004)
    assert isinstance(traj, Trajectory)
    dt = np.diff(traj.t)
    np.testing.assert_allclose(dt[:-1], 0.004, atol=1e-12)
    assert 0.0 < dt[-1] <= 0.004 + 1e-12
    assert traj.t[0] == 0.0


def test_zero_length_and_duplicate_waypoints(arm: Group) -> None:
    q = arm.mid
    still = time_parameterize(JointPath(arm.joint_names, np.array([q, q, q])), arm)
    assert isinstance(still, Trajectory)
    assert still.duration == 0.0 and len(still.t) == 1
    np.testing.assert_array_equal(still.q[0], q)
    np.testing.assert_array_equal(still.qd, 0.0)

    w = _random_waypoints(arm, np.random.default_rng(8), 3)
    repeated = np.array([w[0], w[0], w[1], w[1], w[1], w[2]])
    traj = _timed(JointPath(arm.joint_names, repeated), arm)
    reference = _timed(JointPath(arm.joint_names, w), arm)
    assert traj.duration == pytest.approx(reference.duration, rel=1e-12)


def test_reversal_is_timed(arm: Group) -> None:
    a, b = arm.mid, arm.mid + 0.3
    traj = _timed(JointPath(arm.joint_names, np.array([a, b, a])), arm)
    _assert_within_limits(traj, arm)
    np.testing.assert_allclose(traj.q[-1], a, atol=1e-12)
    assert np.max(_distance_to_polyline(traj.q, np.array([a, b, a]))) <= 1e-3 + 1e-9


def test_deterministic(arm: Group) -> None:
    w = _random_waypoints(arm, np.random.default_rng(9), 5)
    one = _timed(JointPath(arm.joint_names, w), arm)
    two = _timed(JointPath(arm.joint_names, w), arm)
    np.testing.assert_array_equal(one.t, two.t)
    np.testing.assert_array_equal(one.q, two.q)
    np.testing.assert_array_equal(one.qdd, two.qdd)


def test_blended_polyline_is_c1_and_bounded() -> None:
    w = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.2, 1.1]])
    path = BlendedPolyline(w, 0.01)
    inner = path.breaks[1:-1]
    eps = 1e-9
    for order in (0, 1):
        np.testing.assert_allclose(path(inner - eps, order), path(inner + eps, order), atol=1e-6)
    np.testing.assert_allclose(path(0.0), w[0])
    np.testing.assert_allclose(path(path.length), w[-1], atol=1e-12)
    s = np.linspace(0.0, path.length, 2001)
    assert np.max(_distance_to_polyline(path(s), w)) <= 0.01 + 1e-12
    assert path.length == pytest.approx(float(np.sum(np.linalg.norm(np.diff(w, axis=0), axis=1))))


def test_bad_inputs_raise(arm: Group) -> None:
    w = _random_waypoints(arm, np.random.default_rng(10), 2)
    with pytest.raises(ValueError, match="do not match"):
        time_parameterize(JointPath(tuple(reversed(arm.joint_names)), w), arm)
    with pytest.raises(ValueError, match="velocity_scaling"):
        time_parameterize(JointPath(arm.joint_names, w), arm, velocity_scaling=0.0)
    bad = w.copy()
    bad[1, 0] = np.nan
    assert isinstance(time_parameterize(JointPath(arm.joint_names, bad), arm), TimingFailure)


def test_zero_tolerance_stretches_time_until_every_sample_is_within_the_limits(arm: Group) -> None:
    w = _random_waypoints(arm, np.random.default_rng(11), 6)
    result = time_parameterize_report(JointPath(arm.joint_names, w), arm, limit_tolerance=0.0)
    assert isinstance(result, TimingReport)
    traj = result.trajectory
    assert result.time_scale >= 1.0
    assert np.all(np.abs(traj.qd) <= arm.max_velocity * (1.0 + 1e-9))
    assert np.all(np.abs(traj.qdd) <= arm.max_acceleration * (1.0 + 1e-9))
    loose = time_parameterize_report(JointPath(arm.joint_names, w), arm)
    assert isinstance(loose, TimingReport)
    # (the finer grid it needs is less conservative elsewhere, so it is not necessarily slower)
    assert abs(traj.duration - loose.trajectory.duration) <= 0.01 * loose.trajectory.duration


@pytest.mark.parametrize("use", [
    "import matplotlib\nmatplotlib.use('Agg')\nimport matplotlib.pyplot as plt\nplt.figure()",
    "import matplotlib.pyplot as plt\nplt.figure()\nimport matplotlib\nassert matplotlib.pyplot.figure",
])
def test_toppra_without_pyplot_until_it_is_used(use: str) -> None:
    """toppra's import leaves matplotlib unloaded; code that then plots gets the real modules."""
    script = (
        "import sys\n"
        "from manipctl.planning.timing import _defer_pyplot\n"
        "_defer_pyplot()\n"
        "import toppra.algorithm\n"
        "assert 'matplotlib.figure' not in sys.modules\n"
        f"{use}\n"
        "import matplotlib, matplotlib.pyplot\n"
        "assert type(sys.modules['matplotlib']) is type(sys) and type(sys.modules['matplotlib.pyplot']) is type(sys)\n"
        "assert matplotlib.pyplot.figure is sys.modules['matplotlib.pyplot'].figure\n"
        "print('ok')\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"
