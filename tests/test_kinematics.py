"""Inverse kinematics: solutions checked by forward kinematics, limits, failure reasons, modes, determinism, CLI."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from typer.testing import CliRunner

from manipctl import compiled
from manipctl.cli import app
from manipctl.failures import FailureReason
from manipctl.robot.kinematics import (
    IkFailure,
    IkOptions,
    IkSolver,
    IkSuccess,
    load_pose_targets,
    solve_ik,
    solver_kind,
)
from manipctl.robot.model import RobotModel
from manipctl.spec.description import load_description
from manipctl.spec.resources import robots_dir

TOL = 1e-5
# Iteration budgets, never time budgets: the answers must not depend on the machine's speed or load.
BUDGET = IkOptions(timeout=None, max_iterations=3000)


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return RobotModel(load_description("panda"))


@pytest.fixture(scope="module")
def panda_ik(panda: RobotModel) -> IkSolver:
    solver = IkSolver(panda, options=BUDGET)
    solver.prepare()
    return solver


def random_targets(robot: RobotModel, n: int, seed: int) -> tuple[list[pin.SE3], np.ndarray]:
    """FK poses of n configurations uniform within the arm's limits (so every target is reachable)."""
    group = robot.group()
    rng = np.random.default_rng(seed)
    q = robot.neutral()
    targets, configs = [], []
    for qg in rng.uniform(group.lower, group.upper, size=(n, group.dof)):
        q[group.q_indices] = qg
        targets.append(robot.fk(q))
        configs.append(q.copy())
    return targets, np.array(configs)


def pose_errors(robot: RobotModel, q: np.ndarray, target: pin.SE3, frame: int | None = None) -> tuple[float, float]:
    """Position [m] and rotation [rad] error of a frame at q against a target, by an independent FK."""
    err = robot.fk(q, frame).actInv(target)
    return float(np.linalg.norm(err.translation)), float(np.linalg.norm(pin.log3(err.rotation)))


def assert_solution(robot: RobotModel, result: object, target: pin.SE3, q_given: np.ndarray) -> IkSuccess:
    assert isinstance(result, IkSuccess), getattr(result, "message", result)
    group = robot.group()
    ep, er = pose_errors(robot, result.q, target)
    assert ep <= TOL and er <= TOL
    assert group.within_limits(result.q_group)
    np.testing.assert_array_equal(result.q[group.q_indices], result.q_group)
    others = np.setdiff1d(np.arange(robot.nq), group.q_indices)
    np.testing.assert_array_equal(result.q[others], q_given[others])  # non-group joints untouched
    return result


@pytest.mark.parametrize("solver", ["trac", "dls", "compiled"])
def test_solutions_reach_the_pose_within_tolerance_and_limits(panda: RobotModel, solver: str) -> None:
    ik = IkSolver(panda, options=dataclasses.replace(BUDGET, solver=solver))  # type: ignore[arg-type]
    targets, _ = random_targets(panda, 12, seed=1)
    rng = np.random.default_rng(0)
    q = panda.neutral()
    q[panda.joint_index("panda_finger_joint1")] = 0.03
    for target in targets:
        assert_solution(panda, ik.solve(target, q, rng), target, q)


def test_moveit_plugin_names_select_the_solvers() -> None:
    assert solver_kind("kdl_kinematics_plugin/KDLKinematicsPlugin") == "dls"
    assert solver_kind("trac_ik_kinematics_plugin/TRAC_IKKinematicsPlugin") == "trac"
    assert solver_kind("trac") == "trac"
    assert solver_kind("manipctl/CompiledTracIK") == "compiled"
    with pytest.raises(ValueError, match="unknown kinematics solver 'kdl'"):
        solver_kind("kdl")


def test_options_need_a_budget_and_exclusive_modes() -> None:
    with pytest.raises(ValueError, match="timeout or max_iterations"):
        IkOptions(timeout=None, max_iterations=None)
    with pytest.raises(ValueError, match="position_only or free_axis"):
        IkOptions(position_only=True, free_axis=(0.0, 0.0, 1.0))


def test_unreachable_target_is_out_of_reach_with_the_distances(panda: RobotModel, panda_ik: IkSolver) -> None:
    target = pin.SE3(np.eye(3), np.array([2.0, 0.0, 0.5]))
    result = panda_ik.solve(target, panda.neutral(), np.random.default_rng(0))
    assert isinstance(result, IkFailure)
    assert result.reason is FailureReason.OUT_OF_REACH
    assert re.fullmatch(r"target 2\.\d{3} m from the shoulder of group 'arm', reach 0\.\d{3} m", result.message)
    assert result.iterations == 0  # decided before any search


def test_reach_bounds_every_sampled_configuration(panda: RobotModel, panda_ik: IkSolver) -> None:
    reach = panda_ik.reach()
    shoulder = panda_ik.shoulder(panda.neutral())
    np.testing.assert_allclose(shoulder, [0.0, 0.0, 0.333], atol=1e-9)  # panda_joint2 height on the z axis
    _, configs = random_targets(panda, 2000, seed=7)
    distances = [np.linalg.norm(panda.fk(q).translation - shoulder) for q in configs]
    assert max(distances) <= reach
    assert reach < 1.05 * max(distances) + 0.05  # and is not a loose bound like the sum of the links
    assert reach < panda.reach


@pytest.mark.parametrize("solver", ["trac", "compiled"])
def test_position_only_ignores_the_orientation(panda: RobotModel, solver: str) -> None:
    ik = IkSolver(panda, options=dataclasses.replace(BUDGET, position_only=True, solver=solver))  # type: ignore[arg-type]
    targets, _ = random_targets(panda, 8, seed=2)
    rng = np.random.default_rng(3)
    for target in targets:
        # The same position with an arbitrary orientation, which in general no configuration reaches.
        wild = pin.SE3(pin.exp3(rng.normal(size=3)), target.translation)
        result = ik.solve(wild, panda.neutral(), rng)
        assert isinstance(result, IkSuccess), getattr(result, "message", result)
        ep, _ = pose_errors(panda, result.q, wild)
        assert ep <= TOL
        assert result.rotation_error == 0.0
        assert panda.group().within_limits(result.q_group)


@pytest.mark.parametrize("solver", ["trac", "compiled"])
def test_free_axis_mode_leaves_the_rotation_about_the_axis_free(panda: RobotModel, solver: str) -> None:
    ik = IkSolver(panda, options=dataclasses.replace(BUDGET, free_axis=(0.0, 0.0, 1.0), solver=solver))  # type: ignore[arg-type]
    targets, _ = random_targets(panda, 8, seed=4)
    rng = np.random.default_rng(5)
    for target in targets:
        spun = target * pin.SE3(pin.exp3(np.array([0.0, 0.0, rng.uniform(-math.pi, math.pi)])), np.zeros(3))
        result = ik.solve(spun, panda.neutral(), rng)
        assert isinstance(result, IkSuccess), getattr(result, "message", result)
        reached = panda.fk(result.q)
        assert np.linalg.norm(reached.translation - spun.translation) <= TOL
        # The approach axes agree; the rotation about them is whatever it came out as.
        z_reached, z_target = reached.rotation[:, 2], spun.rotation[:, 2]
        assert math.atan2(np.linalg.norm(np.cross(z_reached, z_target)), z_reached @ z_target) <= TOL


@pytest.mark.parametrize("solver", ["trac", "compiled"])
def test_same_seed_same_answer(panda: RobotModel, solver: str) -> None:
    targets, _ = random_targets(panda, 10, seed=6)
    runs = []
    for _ in range(2):
        # a fresh solver: no state carried between the runs
        ik = IkSolver(panda, options=dataclasses.replace(BUDGET, solver=solver))  # type: ignore[arg-type]
        rng = np.random.default_rng(42)
        runs.append([ik.solve(t, panda.neutral(), rng) for t in targets])
    for a, b in zip(*runs, strict=True):
        assert isinstance(a, IkSuccess) and isinstance(b, IkSuccess)
        np.testing.assert_array_equal(a.q, b.q)
        assert a.iterations == b.iterations and a.restarts == b.restarts
    assert any(isinstance(r, IkSuccess) and r.restarts > 0 for r in runs[0])  # restarts took part


def test_seed_from_a_named_state_and_the_result_stays_near_it(panda: RobotModel, panda_ik: IkSolver) -> None:
    q_home = panda.named_configuration("home")
    group = panda.group()
    q_near = q_home.copy()
    q_near[group.q_indices] += 0.05
    target = panda.fk(q_near)
    result = panda_ik.solve(target, panda.neutral(), np.random.default_rng(0), seed="home")
    assert_solution(panda, result, target, panda.neutral())
    assert isinstance(result, IkSuccess)
    assert result.restarts == 0  # converged from the named seed
    assert np.max(np.abs(result.q_group - q_near[group.q_indices])) < 0.2


def test_a_cpu_time_budget_also_solves(panda: RobotModel, panda_ik: IkSolver) -> None:
    targets, _ = random_targets(panda, 3, seed=14)
    options = IkOptions(timeout=0.5, clock="cpu")
    for target in targets:
        result = panda_ik.solve(target, panda.neutral(), np.random.default_rng(0), options=options)
        assert_solution(panda, result, target, panda.neutral())


@pytest.mark.parametrize("solver", ["trac", "compiled"])
def test_another_frame(panda: RobotModel, solver: str) -> None:
    ik = IkSolver(panda, frame="panda_link8", options=dataclasses.replace(BUDGET, solver=solver))  # type: ignore[arg-type]
    _, configs = random_targets(panda, 3, seed=8)
    frame = panda.frame_id("panda_link8")
    for q in configs:
        target = panda.fk(q, frame)
        result = ik.solve(target, panda.neutral(), np.random.default_rng(0))
        assert isinstance(result, IkSuccess)
        assert max(pose_errors(panda, result.q, target, frame)) <= TOL


@pytest.mark.parametrize("solver", ["trac", "compiled"])
def test_invalid_solutions_are_rejected_and_reported_as_collision(panda: RobotModel, solver: str) -> None:
    panda_ik = IkSolver(panda, options=dataclasses.replace(BUDGET, solver=solver))  # type: ignore[arg-type]
    targets, _ = random_targets(panda, 4, seed=9)
    group = panda.group()
    j1 = int(group.q_indices[0])

    def left_only(q: np.ndarray) -> bool:  # a stand-in for a collision check
        return bool(q[j1] <= 0.0)

    rng = np.random.default_rng(1)
    for target in targets:
        result = panda_ik.solve(target, panda.neutral(), rng, is_valid=left_only)
        assert isinstance(result, IkSuccess)
        assert result.q[j1] <= 0.0
    never = solve_ik(panda, targets[0], panda.neutral(), rng,
                     options=IkOptions(solver=panda_ik.options.solver, timeout=None, max_iterations=300),
                     is_valid=lambda q: False)
    assert isinstance(never, IkFailure)
    assert never.reason is FailureReason.COLLISION
    assert "rejected as invalid" in never.message


@pytest.mark.parametrize("solver", ["trac", "compiled"])
def test_target_reachable_only_outside_the_limits(panda: RobotModel, solver: str) -> None:
    # A group whose joints may move only 0.05 rad around home, and a target that needs joint 1 at +1.5 rad
    # (the same distance from the shoulder, so the reach test lets it through).
    group = panda.group()
    q_home = panda.named_configuration("home")
    qg = q_home[group.q_indices]
    narrow = dataclasses.replace(group, lower=qg - 0.05, upper=qg + 0.05)
    q_far = q_home.copy()
    q_far[group.q_indices[0]] += 1.5
    ik = IkSolver(panda, narrow, options=IkOptions(solver=solver, timeout=None, max_iterations=200))  # type: ignore[arg-type]
    result = ik.solve(panda.fk(q_far), q_home, np.random.default_rng(0))
    assert isinstance(result, IkFailure)
    assert result.reason is FailureReason.JOINT_LIMITS
    assert result.message.startswith("no solution within the joint limits in 200 iterations")
    assert "ignoring the limits there is one with panda_joint1" in result.message
    quick = ik.solve(panda.fk(q_far), q_home, np.random.default_rng(0),
                     options=IkOptions(solver=solver, timeout=None, max_iterations=200, diagnose=False))  # type: ignore[arg-type]
    assert isinstance(quick, IkFailure) and quick.reason is FailureReason.TIMEOUT  # no diagnosis asked for


@pytest.mark.parametrize("solver", ["trac", "compiled"])
def test_iteration_budget_exhausted_is_a_timeout(panda: RobotModel, solver: str) -> None:
    targets, _ = random_targets(panda, 1, seed=10)
    result = solve_ik(panda, targets[0], panda.neutral(), np.random.default_rng(0),
                      options=IkOptions(solver=solver, timeout=None, max_iterations=2))  # type: ignore[arg-type]
    assert isinstance(result, IkFailure)
    assert result.reason is FailureReason.TIMEOUT
    assert result.message.startswith("no solution within 2 iterations (")
    assert result.best_q is not None and math.isfinite(result.best_error)


SO101 = robots_dir() / "so101" / "robot.yaml"


@pytest.mark.skipif(not SO101.exists(), reason="robots/so101/robot.yaml is not there yet")
@pytest.mark.parametrize("mode", ["axis", "position"])
def test_so101_five_dof_and_position_only(mode: str) -> None:
    robot = RobotModel(load_description("so101"))
    options = (dataclasses.replace(BUDGET, free_axis=(0.0, 0.0, 1.0)) if mode == "axis"
               else dataclasses.replace(BUDGET, position_only=True))
    ik = IkSolver(robot, options=options)
    _, configs = random_targets(robot, 500, seed=15)
    shoulder = ik.shoulder(robot.neutral())
    assert max(np.linalg.norm(robot.fk(q).translation - shoulder) for q in configs) <= ik.reach()
    targets, _ = random_targets(robot, 10, seed=11)
    rng = np.random.default_rng(12)
    for target in targets:
        if mode == "axis":  # spin about the approach axis: a 5-DoF arm can still reach it
            target = target * pin.SE3(pin.exp3(np.array([0.0, 0.0, rng.uniform(-3.0, 3.0)])), np.zeros(3))
        else:
            target = pin.SE3(pin.exp3(rng.normal(size=3)), target.translation)
        result = ik.solve(target, robot.neutral(), rng)
        assert isinstance(result, IkSuccess), getattr(result, "message", result)
        reached = robot.fk(result.q)
        assert np.linalg.norm(reached.translation - target.translation) <= TOL
        if mode == "axis":
            assert np.linalg.norm(np.cross(reached.rotation[:, 2], target.rotation[:, 2])) <= TOL
        assert robot.group().within_limits(result.q_group)


# --- the CLI ---------------------------------------------------------------------------------------------------
runner = CliRunner()


def write_poses(path: Path, poses: object) -> Path:
    path.write_text(json.dumps({"poses": poses}), encoding="utf-8")
    return path


def test_cli_ik_json_shape(panda: RobotModel, tmp_path: Path) -> None:
    targets, _ = random_targets(panda, 1, seed=13)
    t = targets[0]
    x, y, z, w = pin.Quaternion(t.rotation).coeffs()
    poses = [{"xyz": t.translation.tolist(), "quat_xyzw": [x, y, z, w]}, {"xyz": [3.0, 0.0, 0.0]}]
    result = runner.invoke(app, ["ik", "panda", "--poses", str(write_poses(tmp_path / "p.json", poses)),
                                 "--timeout-ms", "100", "--seed", "1", "--format", "json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert out["joint_names"] == [f"panda_joint{i}" for i in range(1, 8)]
    first, second = out["solutions"]
    assert set(first) >= {"success", "joints", "reason", "time_ms"}
    assert first["success"] is True and first["reason"] is None and len(first["joints"]) == 7
    q = panda.neutral()
    q[panda.group().q_indices] = first["joints"]
    assert max(pose_errors(panda, q, t)) <= TOL
    assert second["success"] is False and second["joints"] is None and second["reason"] == "out_of_reach"
    assert isinstance(second["time_ms"], float)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "no such file"),
        ("{not json", "invalid JSON"),
        ('{"targets": []}', 'a list "poses"'),
        ('{"poses": [{"xyz": [1, 2]}]}', "poses[0].xyz: expected a list of 3 numbers"),
        ('{"poses": [{"xyz": [1, 2, 3], "quat_xyzw": [0, 0, 0, 0]}]}', "zero quaternion"),
        ('{"poses": [{"xyz": [1, 2, 3], "rpy": [0, 0, 0]}]}', "unknown key(s) rpy"),
    ],
)
def test_cli_ik_bad_poses_file_exits_2_without_traceback(tmp_path: Path, content: str | None, message: str) -> None:
    path = tmp_path / "poses.json"
    if content is not None:
        path.write_text(content, encoding="utf-8")
    result = runner.invoke(app, ["ik", "panda", "--poses", str(path)])
    assert result.exit_code == 2, result.output
    assert message in result.output
    assert "Traceback" not in result.output
    assert not isinstance(result.exception, Exception) or isinstance(result.exception, SystemExit)


def test_cli_ik_unknown_group_exits_2(tmp_path: Path) -> None:
    path = write_poses(tmp_path / "p.json", [{"xyz": [0.4, 0.0, 0.4]}])
    result = runner.invoke(app, ["ik", "panda", "--poses", str(path), "--group", "armm"])
    assert result.exit_code == 2
    assert "unknown group 'armm' (did you mean 'arm'?)" in result.output


def test_load_pose_targets_normalizes_quaternions(tmp_path: Path) -> None:
    path = write_poses(tmp_path / "p.json", [{"xyz": [0.1, 0.2, 0.3], "quat_xyzw": [0, 0, 0, 2]}])
    (target,) = load_pose_targets(path)
    np.testing.assert_allclose(target.rotation, np.eye(3))
    np.testing.assert_allclose(target.translation, [0.1, 0.2, 0.3])


def test_cli_bench_ik_json() -> None:
    result = runner.invoke(app, ["bench", "ik", "--robot", "panda", "--samples", "20", "--seed", "3",
                                 "--timeout-ms", "50", "--format", "json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert {"robot", "samples", "success_rate", "mean_ms", "median_ms", "p95_ms", "solver"} <= set(out)
    assert out["robot"] == "panda" and out["samples"] == 20 and out["solver"] == "trac"
    assert out["invalid_solutions"] == 0
    assert 0.9 <= out["success_rate"] <= 1.0


@pytest.mark.parametrize("frame", [None, "panda_leftfinger"])
def test_compiled_pose_and_jacobian_match_pinocchio(panda: RobotModel, frame: str | None) -> None:
    """The compiled search's forward kinematics and Jacobian (the group's chain) against pinocchio's, for
    the TCP and for a frame on a locked joint away from zero (folded into the chain)."""
    from manipctl.robot import ik_kernels

    ik = IkSolver(panda, frame=frame)
    q = panda.neutral()
    q[panda.joint_index("panda_finger_joint1")] = 0.03
    terms, links, frame, tcp, axes, moves = ik._chain(q)
    group = panda.group()
    data = panda.model.createData()
    T = np.empty((len(links) + 1, 12))
    A = compiled.sine_scratch(group.dof)
    R, p, J = np.empty((3, 3)), np.empty(3), np.empty((6, group.dof))
    for qg in np.random.default_rng(2).uniform(group.lower, group.upper, size=(20, group.dof)):
        q[group.q_indices] = qg
        ik_kernels._tcp_pose(qg, terms, links, int(frame[0]), tcp, T, A, R, p)
        ik_kernels._jacobian(T, p, links, axes, moves, J)
        ref = pin.computeFrameJacobian(panda.model, data, q, ik.frame_id, pin.LOCAL_WORLD_ALIGNED)[:, group.v_indices]
        M = data.oMf[ik.frame_id]
        np.testing.assert_allclose(p, M.translation, atol=1e-12)
        np.testing.assert_allclose(R, M.rotation, atol=1e-12)
        np.testing.assert_allclose(J, ref, atol=1e-12)


def test_compiled_log3_matches_pinocchio_near_zero_and_pi() -> None:
    from manipctl.robot import ik_kernels

    rng = np.random.default_rng(3)
    out = np.empty(3)
    for angle in [0.0, 1e-9, 1e-5, 0.3, 2.0, math.pi - 2e-3, math.pi - 1e-6, math.pi]:
        for _ in range(20):
            u = rng.normal(size=3)
            w = angle * u / np.linalg.norm(u)
            M = pin.exp3(w)
            ik_kernels._log3(M, out)
            np.testing.assert_allclose(pin.exp3(out), M, atol=1e-10)  # the same rotation
            assert np.linalg.norm(out) <= math.pi + 1e-12
            if angle < math.pi - 1e-6:
                np.testing.assert_allclose(out, pin.log3(M), atol=1e-9)


def test_cli_bench_ik_with_the_compiled_solver() -> None:
    result = CliRunner().invoke(app, ["bench", "ik", "--robot", "panda", "--samples", "40", "--seed", "3",
                                      "--timeout-ms", "50", "--solver", "manipctl/CompiledTracIK", "--format", "json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["solver"] == "compiled" and report["samples"] == 40
    assert report["success_rate"] == 1.0 and report["invalid_solutions"] == 0
