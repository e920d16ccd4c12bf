"""MoveIt's CheckStartStateBounds in every planner that takes a start state: clamp within the tolerance, fail beyond."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from manipctl.cli import app
from manipctl.failures import FailureReason
from manipctl.planning.bounds import JointClamp, StartClamped, StartOutOfBounds, check_start_bounds
from manipctl.planning.cartesian import CartesianFailure, CartesianSuccess, cartesian_path, plan_lin
from manipctl.planning.collision import CollisionWorld
from manipctl.planning.joint import COMPILED_RRTCONNECT, JointPlanRequest, plan_joint
from manipctl.planning.types import PlanFailure, PlanSuccess
from manipctl.robot.model import RobotModel
from manipctl.spec.description import load_description

JOINT = "panda_joint1"


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return RobotModel(load_description("panda"))


def _start(panda: RobotModel, beyond: float) -> tuple[np.ndarray, np.ndarray, int]:
    """The `ready` state with joint 1 `beyond` [rad] above its upper limit (group order), the full state, index."""
    group = panda.group()
    q = panda.named_configuration("ready", panda.neutral())
    k = group.joint_names.index(JOINT)
    start = q[group.q_indices].copy()
    start[k] = group.upper[k] + beyond
    full = q.copy()
    full[group.q_indices] = start
    return start, full, k


def test_check_start_bounds_clamps_within_the_tolerance_and_names_the_joint_beyond_it() -> None:
    names = ("a", "b")
    lower, upper = np.array([-1.0, -2.0]), np.array([1.0, 2.0])
    inside = check_start_bounds(np.array([0.5, 0.0]), names, lower, upper)
    assert isinstance(inside, StartClamped) and inside.clamps == ()
    near = check_start_bounds(np.array([1.01, -2.03]), names, lower, upper)
    assert isinstance(near, StartClamped)
    np.testing.assert_allclose(near.q, [1.0, -2.0])
    assert [(c.joint, c.limit) for c in near.clamps] == [("a", 1.0), ("b", -2.0)]
    assert near.clamps[1].excess == pytest.approx(0.03)
    far = check_start_bounds(np.array([2.91 - 0.0127 + 0.0627, 0.0]), names, np.array([-2.8973, -1.0]),
                             np.array([2.8973, 1.0]), 0.05)
    assert isinstance(far, StartOutOfBounds)
    assert far.describe() == ("start state violates joint limits: joint a at 2.9600 rad, limit 2.8973 "
                              "(+0.0627 outside, beyond the 0.05 rad tolerance)")
    # the tolerance is the pipeline's
    assert isinstance(check_start_bounds(np.array([1.2, 0.0]), names, lower, upper, 0.3), StartClamped)


@pytest.mark.parametrize("planner", ["RRTConnect", "PTP", COMPILED_RRTCONNECT])
def test_joint_planners_plan_from_the_clamped_start(panda: RobotModel, planner: str) -> None:
    group = panda.group()
    world = CollisionWorld(panda)
    goal = panda.named_configuration("home", panda.neutral())[group.q_indices]
    start, full, k = _start(panda, 0.01)
    result = plan_joint(world, group, JointPlanRequest(start, goal, planner=planner, seed=1), q_base=full)
    assert isinstance(result, PlanSuccess), result
    assert result.path.start[k] == group.upper[k]
    assert result.start_clamp == (JointClamp(JOINT, float(start[k]), float(group.upper[k])),)
    far, full, _ = _start(panda, 0.1)
    out = plan_joint(world, group, JointPlanRequest(far, goal, planner=planner, seed=1), q_base=full)
    assert isinstance(out, PlanFailure) and out.reason is FailureReason.START_OUT_OF_BOUNDS
    assert out.message.startswith(f"start state violates joint limits: joint {JOINT} at 2.9973 rad, limit 2.8973")
    # a wider tolerance of the pipeline accepts it
    wide = plan_joint(world, group, JointPlanRequest(far, goal, planner=planner, seed=1,
                                                     start_state_max_bounds_error=0.2), q_base=full)
    assert isinstance(wide, PlanSuccess)


def test_cartesian_and_lin_start_from_the_clamped_state(panda: RobotModel) -> None:
    group = panda.group()
    _, full, k = _start(panda, 0.01)
    T_goal = panda.fk(full)
    T_goal = type(T_goal)(T_goal.rotation, T_goal.translation + np.array([0.0, 0.0, -0.05]))
    line = cartesian_path(panda, group, full, [T_goal], min_fraction=1.0)
    assert isinstance(line, CartesianSuccess), line
    assert line.path.start[k] == group.upper[k]
    assert [c.joint for c in line.start_clamp] == [JOINT]
    lin = plan_lin(panda, group, full, T_goal)
    assert not isinstance(lin, CartesianFailure), lin
    assert lin.trajectory.q[0][k] == pytest.approx(group.upper[k])
    _, far, _ = _start(panda, 0.1)
    for out in (cartesian_path(panda, group, far, [T_goal], min_fraction=1.0), plan_lin(panda, group, far, T_goal)):
        assert isinstance(out, CartesianFailure) and out.reason is FailureReason.START_OUT_OF_BOUNDS
        assert f"joint {JOINT} at 2.9973 rad" in out.message and "beyond the 0.05 rad tolerance" in out.message


def _plan_cli(panda: RobotModel, beyond: float) -> tuple[int, str, str]:
    start, _, _ = _start(panda, beyond)
    text = json.dumps({"joint_names": list(panda.group().joint_names), "positions": start.tolist()})
    result = CliRunner().invoke(app, ["plan", "--robot", "panda", "--world", "tabletop", "--start", text,
                                      "--goal", "home", "--seed", "1"])
    return result.exit_code, result.stdout, result.stderr


def test_plan_command_clamps_a_start_a_hair_outside_and_rejects_one_beyond_the_tolerance(panda: RobotModel) -> None:
    code, out, err = _plan_cli(panda, 0.01)
    assert code == 0, err
    data = json.loads(out)
    assert data["start_clamped"] == [{"joint": JOINT, "position": pytest.approx(2.9073), "limit": 2.8973}]
    assert data["points"][0]["q"][0] == pytest.approx(2.8973)
    code, out, err = _plan_cli(panda, 0.1)
    assert code == 2
    assert f"--start: start state violates joint limits: joint {JOINT} at 2.9973 rad, limit 2.8973" in err
    assert "Traceback" not in err


def test_a_run_step_reports_the_clamp_and_fails_clearly_beyond_it(tmp_path: Path) -> None:
    from manipctl.resolve import resolve_task
    from manipctl.runtime import RunContext, StepError
    from manipctl.spec.steps.base import CartesianOptions
    from manipctl.spec.steps.move import Move

    task = tmp_path / "clamp.yaml"
    task.write_text("name: clamp\nrobot: panda\nworld: tabletop\nsteps:\n  - move: ready\n")
    ctx = RunContext(resolve_task(task), np.random.default_rng(0))
    group = ctx.group(None)
    step = Move(named="home")
    _, full, _ = _start(ctx.robot, 0.01)
    ctx.sim.reset(full)
    home = ctx.robot.named_configuration("home", ctx.q())
    moved = ctx.move_joints("move", home, group, step)
    assert f"start state clamped onto the joint limits: {JOINT} 2.9073 -> 2.8973 (0.0100 rad outside)" in (
        moved.outcome("at 'home'").message)
    ctx.sim.reset(full)
    T_down = ctx.offset_tcp((0.0, 0.0, -0.03), (0.0, 0.0, 0.0), "world")
    line = ctx.move_line("down", [T_down], group, step, CartesianOptions())
    assert "start state clamped onto the joint limits" in line.outcome("down").message
    _, far, _ = _start(ctx.robot, 0.1)
    ctx.sim.reset(far)
    with pytest.raises(StepError, match=re.escape(f"start state violates joint limits: joint {JOINT} at 2.9973 rad")):
        ctx.move_joints("move", home, group, step)
    with pytest.raises(StepError, match=re.escape("beyond the 0.05 rad tolerance")):
        ctx.move_line("down", [T_down], group, step, CartesianOptions())


def test_the_tolerance_is_the_pipelines_start_state_max_bounds_error(tmp_path: Path) -> None:
    from manipctl.resolve import resolve_task
    from manipctl.spec.steps.move import Move

    task = tmp_path / "tolerance.yaml"
    task.write_text("name: tolerance\nrobot: panda\nworld: tabletop\n"
                    "planning:\n  ompl: {start_state_max_bounds_error: 0.2}\n"
                    "  pilz: {start_state_max_bounds_error: 0.01}\n"
                    "steps:\n  - move: ready\n")
    resolved = resolve_task(task)
    assert resolved.motion(None, "arm").start_state_max_bounds_error == 0.2
    assert resolved.motion(Move(named="home", planner="PTP"), "arm").start_state_max_bounds_error == 0.01
    plain = tmp_path / "plain.yaml"
    plain.write_text("name: plain\nrobot: panda\nworld: tabletop\nsteps:\n  - move: ready\n")
    assert resolve_task(plain).motion(None, "arm").start_state_max_bounds_error == 0.05


def test_the_look_ahead_lines_take_the_pipelines_tolerance(tmp_path: Path) -> None:
    """Kinematics.line (the look-ahead's and the run's straight lines) clamps within the tolerance its settings
    carry, and the look-ahead's stages carry the step's pipeline tolerance."""
    from manipctl.lookahead import sequence_stages
    from manipctl.planning.sequence import Line, LineSettings
    from manipctl.resolve import resolve_task
    from manipctl.runtime import RunContext

    task = tmp_path / "tol.yaml"
    task.write_text("name: tol\nrobot: panda\nworld: tabletop\nplanning:\n  ompl: {start_state_max_bounds_error: 0.2}\n"
                    "objects:\n  cube: {shape: box, size: [0.04, 0.04, 0.04], pose: {xyz: [0.5, 0.0, 0.02]}}\n"
                    "steps:\n  - approach: {object: cube}\n  - descend: {object: cube}\n"
                    "  - retreat: {distance: 0.05}\n")
    resolved = resolve_task(task)
    ctx = RunContext(resolved, np.random.default_rng(0))
    group = ctx.group(None)
    _, far, k = _start(ctx.robot, 0.1)
    T_down = ctx.offset_tcp((0.0, 0.0, -0.03), (0.0, 0.0, 0.0), "world", ctx.tcp_world(far))
    beyond = ctx.kin.line(far, [T_down], group, LineSettings())
    assert isinstance(beyond, CartesianFailure) and beyond.reason is FailureReason.START_OUT_OF_BOUNDS
    clamped = ctx.kin.line(far, [T_down], group, LineSettings(start_state_max_bounds_error=0.2))
    assert isinstance(clamped, CartesianSuccess), clamped
    assert clamped.path.start[k] == group.upper[k]
    stages = sequence_stages(resolved, resolved.task.steps, 0, ctx.place_function, lambda step: None, ctx.point_world)
    lines = [s for s in stages.stages if isinstance(s, Line)]
    assert [s.kind for s in lines] == ["grasp", "up"]
    assert all(s.settings.start_state_max_bounds_error == 0.2 for s in lines)
