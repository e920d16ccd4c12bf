"""The shipped tasks run for real: planned, executed in MuJoCo, checked on the simulated world."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from manipctl.cli import app
from manipctl.interpreter import RunOptions, run_task
from manipctl.report import RunReport
from manipctl.runtime import RunContext

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"


@pytest.fixture(scope="module")
def runs() -> dict[str, tuple[RunReport, RunContext]]:
    return {}


def _run(runs: dict[str, tuple[RunReport, RunContext]], name: str) -> tuple[RunReport, RunContext]:
    if name not in runs:
        runs[name] = run_task(TASKS / f"{name}.yaml")
    return runs[name]


def _in_region(ctx: RunContext, obj: str, region: str) -> bool:
    r = ctx.resolved.regions[region]
    p = np.asarray(ctx.sim.object_pose(obj).xyz)
    lo = np.asarray(r.center) - 0.5 * np.asarray(r.size)
    hi = np.asarray(r.center) + 0.5 * np.asarray(r.size)
    return bool(np.all(p >= lo) and np.all(p <= hi))


def test_pick_cube_puts_the_cube_in_the_drop_zone(runs: dict[str, tuple[RunReport, RunContext]]) -> None:
    report, ctx = _run(runs, "pick_cube")
    assert report.status == "succeeded", report.summary_lines()
    assert [s.status for s in report.steps] == ["succeeded"] * len(report.steps)
    # the cube really lies in the drop zone, resting on the table, and the gripper no longer holds it
    assert _in_region(ctx, "cube", "drop_zone")
    z = float(ctx.sim.object_pose("cube").xyz[2])
    assert abs(z - 0.0125) < 0.003
    assert "cube" not in ctx.sim.held_objects()
    # no robot link touched the table (or anything else that no step planned to touch)
    assert report.robot_world_contacts == ()


def test_pick_cube_really_lifted_the_cube(runs: dict[str, tuple[RunReport, RunContext]]) -> None:
    report, _ = _run(runs, "pick_cube")
    grasp = next(s for s in report.steps if s.type == "grasp")
    assert "holding 'cube'" in grasp.message


def test_panda_pick_place_goes_around_the_obstacle(runs: dict[str, tuple[RunReport, RunContext]]) -> None:
    report, ctx = _run(runs, "panda_pick_place")
    assert report.status == "succeeded", report.summary_lines()
    assert _in_region(ctx, "cube", "bin")
    assert report.robot_world_contacts == ()
    # the obstacle is static and the table untouched: nothing but the cube moved
    moved = {
        n
        for n, p in ctx.sim.object_poses().items()
        if np.linalg.norm(np.asarray(p.xyz) - np.asarray(ctx.state.initial_poses[n].xyz)) > 1e-3
    }
    assert moved == {"cube"}


def test_cartesian_line_and_joint_goal_succeed(runs: dict[str, tuple[RunReport, RunContext]]) -> None:
    for name in ("cartesian_line", "joint_goal"):
        report, _ = _run(runs, name)
        assert report.status == "succeeded", report.summary_lines()
        assert report.robot_world_contacts == ()


def test_cartesian_line_tcp_ends_40_cm_along_y(runs: dict[str, tuple[RunReport, RunContext]]) -> None:
    _, ctx = _run(runs, "cartesian_line")
    p = ctx.tcp_world().translation
    assert np.allclose(p, [0.30, 0.20, 0.35], atol=2e-3)


def test_same_seed_same_run(tmp_path: Path) -> None:
    a, _ = run_task(TASKS / "joint_goal.yaml", RunOptions(seed=3))
    b, _ = run_task(TASKS / "joint_goal.yaml", RunOptions(seed=3))
    strip = [(s.name, s.status, s.exec_s) for s in a.steps]
    assert strip == [(s.name, s.status, s.exec_s) for s in b.steps]


def test_unreachable_pose_aborts_with_exit_1(tmp_path: Path) -> None:
    task = tmp_path / "far.yaml"
    task.write_text(
        "name: far\nrobot: panda\nworld: tabletop\nsteps:\n"
        "  - name: too_far\n    move: {pose: {xyz: [1.5, 0.0, 0.3], orientation: top_down}}\n"
        "  - move: home\n",
        encoding="utf-8",
    )
    result = CliRunner().invoke(app, ["run", str(task), "--format", "json", "--no-progress", "--no-log"])
    assert result.exit_code == 1, result.output
    out = json.loads(result.stdout)
    assert out["status"] == "failed"
    assert out["steps"][0]["status"] == "failed"
    assert "IK has no solution" in out["steps"][0]["message"]
    assert "reach" in out["steps"][0]["message"]
    assert out["steps"][1]["status"] == "skipped"


def test_run_json_shape() -> None:
    result = CliRunner().invoke(
        app, ["run", str(TASKS / "joint_goal.yaml"), "--format", "json", "--no-progress", "--no-log"]
    )
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert set(out) >= {"task", "status", "seed", "log", "steps", "checks", "objects"}
    assert out["status"] == "succeeded"
    assert all(set(s) == {"name", "type", "status", "planning_s", "exec_s", "message"} for s in out["steps"])
    assert out["checks"] == [{"description": "arm at 'home'", "passed": True}]


def test_invalid_task_exits_2_without_traceback(tmp_path: Path) -> None:
    task = tmp_path / "bad.yaml"
    task.write_text("name: bad\nrobot: panda\nsteps:\n  - move: {named: nowhere}\n", encoding="utf-8")
    result = CliRunner().invoke(app, ["run", str(task), "--no-log"])
    assert result.exit_code == 2
    assert "4:19" in result.output and "unknown named state 'nowhere'" in result.output
    assert "Traceback" not in result.output


def test_scene_steps_edit_the_world_and_the_simulation(tmp_path: Path) -> None:
    task = tmp_path / "scene_steps.yaml"
    task.write_text(
        """name: scene_steps
robot: panda
world: tabletop
objects:
  cube: {shape: box, size: [0.04, 0.04, 0.04], pose: {xyz: [0.5, -0.25, 0.02]}, mass: 0.05}
steps:
  - move: ready
  - name: add
    add_object:
      name: block
      object: {shape: box, size: [0.05, 0.05, 0.05], pose: {xyz: [0.4, 0.3, 0.025]}, mass: 0.1}
  - wait: 0.3
  - check: {object: block, near: [0.4, 0.3, 0.025], tolerance: 0.005}
  - name: up
    move_relative: {translation: [0.0, 0.0, 0.05]}
  - allow_collision: {object: cube, with: [panda_hand]}
  - gripper: {width: 0.06}
  - attach: cube
  - detach: cube
  - name: remove
    remove_object: block
  - check: {object: cube, unmoved: true}
""",
        encoding="utf-8",
    )
    report, ctx = run_task(task)
    assert report.status == "succeeded", report.summary_lines()
    assert "block" not in ctx.sim.object_poses() and "block" not in ctx.world.object_names
    assert abs((ctx.sim.gripper_width() or 0.0) - 0.06) < 2e-3
    up = next(s for s in report.steps if s.name == "up")
    assert up.exec_s > 0
    assert ctx.world.attached_objects() == {}


def test_a_pick_and_place_run_does_not_load_numba(tmp_path: Path) -> None:
    """The compiled kernels (the sphere checker, the compiled planner and IK) stay out of an ordinary run:
    importing numba alone costs ~0.25 s. In a fresh interpreter, since the test process has loaded it."""
    import subprocess
    import sys

    code = ("import sys; from manipctl.cli import app; from typer.testing import CliRunner; "
            f"r = CliRunner().invoke(app, ['run', 'tasks/pick_cube.yaml', '--log', {str(tmp_path / 'a.mcap')!r}]); "
            "print(r.exit_code, 'numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=Path(__file__).resolve().parents[1])
    assert out.stdout.split()[-2:] == ["0", "False"], out.stdout + out.stderr
