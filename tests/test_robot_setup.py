"""`manipctl robot import` (a MoveIt config package) and `manipctl robot init` (a bare URDF): the written
robot validates and runs a move + Cartesian task with no hand edits."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from manipctl.cli import app

ROOT = Path(__file__).resolve().parents[1]
MOVEIT = ROOT / "tests" / "fixtures" / "moveit"

FANUC_TASK = """\
name: fanuc_lines
robot: robot.yaml
world: empty
steps:
  - move: {joints: [0.4, 0.3, -0.2, 0.0, -0.6, 0.0]}
  - move_relative: {translation: [0.0, 0.0, -0.1]}
  - cartesian: {waypoints: [{xyz: [0.0, 0.1, 0.0]}, {xyz: [0.1, 0.1, 0.0]}], relative: true}
  - move: initial_positions
  - move: all-zeros
success:
  - {robot_at: all-zeros}
"""


def import_fanuc(tmp_path: Path, *extra: str) -> tuple[Path, dict[str, object]]:
    result = CliRunner().invoke(app, ["robot", "import", str(MOVEIT / "fanuc_moveit_config"), "--output",
                                      str(tmp_path / "fanuc"), "--format", "json", *extra])
    assert result.exit_code == 0, result.output
    return tmp_path / "fanuc" / "robot.yaml", json.loads(result.stdout)


def test_import_the_fanuc_config(tmp_path: Path) -> None:
    path, report = import_fanuc(tmp_path)
    assert report["arm_group"] == "manipulator" and report["tcp"] == "tool0" and report["gripper"] is False
    assert report["named_states"] == ["all-zeros", "initial_positions"]
    config = yaml.safe_load(path.read_text())
    assert config["urdf"] == "package://moveit_resources_fanuc_description/urdf/fanuc.urdf"
    assert config["srdf"] == "package://moveit_resources_fanuc_moveit_config/config/fanuc.srdf"
    assert (path.parent / config["package_paths"][0]).resolve() == MOVEIT
    assert config["joint_limits"]["joint_2"]["max_acceleration"] == 0.664
    assert config["planning"]["ompl"]["manipulator"]["default_planner_config"] == "RRTConnect"
    assert config["planning"]["kinematics"]["manipulator"]["kinematics_solver_timeout"] == 0.015
    assert config["planning"]["planning_pipelines"] == {"pipeline_names": ["ompl"]}
    assert set(config["simulation"]["actuators"]) == {f"joint_{i}" for i in range(1, 7)}
    # the pasted files' planners this build lacks are one warning, chomp another
    messages = [w["message"] for w in report["warnings"]]  # type: ignore[attr-defined]
    assert len(messages) == 2 and "15 planner config(s) cannot run" in messages[0] and "chomp" in messages[1]
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 0, result.output


def test_import_with_the_packages_elsewhere(tmp_path: Path) -> None:
    for name in ("fanuc_description", "fanuc_moveit_config"):
        shutil.copytree(MOVEIT / name, tmp_path / "src" / name)
    shutil.move(tmp_path / "src" / "fanuc_description", tmp_path / "descriptions")
    runner = CliRunner()
    result = runner.invoke(app, ["robot", "import", str(tmp_path / "src" / "fanuc_moveit_config"),
                                 "--output", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert "the URDF's package 'moveit_resources_fanuc_description' was not found; searched: " in result.output
    assert "--package-path" in result.output
    result = runner.invoke(app, ["robot", "import", str(tmp_path / "src" / "fanuc_moveit_config"),
                                 "--output", str(tmp_path / "out"), "--package-path", str(tmp_path / "descriptions")])
    assert result.exit_code == 0, result.output


@pytest.mark.slow
def test_the_imported_fanuc_plans_to_its_named_states_and_draws_lines(tmp_path: Path) -> None:
    path, _ = import_fanuc(tmp_path)
    task = path.parent / "task.yaml"
    task.write_text(FANUC_TASK, encoding="utf-8")
    result = CliRunner().invoke(app, ["run", str(task), "--no-log", "--format", "json", "--no-progress"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    assert report["status"] == "succeeded"
    steps = report["steps"]
    assert [s["status"] for s in steps] == ["succeeded"] * 5
    assert steps[2]["type"] == "cartesian"


Z1 = "package://example-robot-data/robots/z1_description/urdf/z1.urdf"
UR5 = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
PANDA = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"

INIT_TASK = """\
name: init_check
robot: robot.yaml
world: empty
steps:
  - move: {{joints: [{goal}]}}
  - move_relative: {{translation: [0.0, 0.0, -0.05]}}
  - cartesian: {{waypoints: [{{xyz: [0.0, 0.05, 0.0]}}], relative: true}}
  - move: home
success:
  - {{robot_at: home}}
"""


def init(tmp_path: Path, urdf: str, name: str, *extra: str) -> tuple[Path, dict[str, object]]:
    result = CliRunner().invoke(app, ["robot", "init", urdf, "--output", str(tmp_path / name), "--samples", "100",
                                      "--format", "json", *extra])
    assert result.exit_code == 0, result.output
    return tmp_path / name / "robot.yaml", json.loads(result.stdout)


def disabled_pairs(srdf: Path) -> list[tuple[str, str, str]]:
    import xml.etree.ElementTree as ET

    root = ET.parse(srdf).getroot()
    return [(e.get("link1", ""), e.get("link2", ""), e.get("reason", "")) for e in root.iter("disable_collisions")]


def test_init_a_bare_urdf(tmp_path: Path) -> None:
    path, report = init(tmp_path, Z1, "z1")
    assert (report["arm_group"], report["tcp"], report["gripper"]) == ("arm", "link06", False)
    config = yaml.safe_load(path.read_text())
    assert config["urdf"] == Z1
    srdf = path.parent / config["srdf"]
    pairs = disabled_pairs(srdf)
    reasons = {(a, b): r for a, b, r in pairs}
    # joined by a joint, and through link05, which has no collision geometry
    assert reasons[("link02", "link03")] == "Adjacent" and reasons[("link04", "link06")] == "Adjacent"
    assert {r for _, _, r in pairs} <= {"Adjacent", "Default", "Always", "Never"}
    assert "Never" in reasons.values()
    # the arm skips the gripper's revolute jaw; every actuated joint has a servo
    from manipctl.spec.description import load_description

    desc = load_description(str(path))
    assert desc.groups["arm"] == ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
    assert set(config["simulation"]["actuators"]) == {*desc.groups["arm"], "jointGripper"}
    # same seed, same SRDF
    again, _ = init(tmp_path, Z1, "z1_again")
    assert disabled_pairs(again.parent / yaml.safe_load(again.read_text())["srdf"]) == pairs


def test_init_finds_the_gripper(tmp_path: Path) -> None:
    path, report = init(tmp_path, PANDA, "panda")
    assert report["gripper"] is True and report["tcp"] == "panda_link8"
    gripper = yaml.safe_load(path.read_text())["gripper"]
    assert gripper["joints"] == ["panda_finger_joint1"]
    assert gripper["width"]["table"] == [[0.0, 0.0], [0.04, 0.08]]
    assert gripper["finger_links"] == ["panda_leftfinger", "panda_rightfinger"]
    assert report["named_states"] == ["home", "open", "close"]


def test_init_errors(tmp_path: Path) -> None:
    runner = CliRunner()
    result = runner.invoke(app, ["robot", "init", str(tmp_path / "none.urdf")])
    assert result.exit_code == 2 and "no such URDF" in result.output
    result = runner.invoke(app, ["robot", "init", Z1, "--tip", "nowhere", "--output", str(tmp_path / "x")])
    assert result.exit_code == 2 and "tip link 'nowhere' is not below base link 'world'" in result.output


@pytest.mark.slow
@pytest.mark.parametrize(
    ("urdf", "goal"),
    [(Z1, "0.0, 1.0, -1.0, 0.0, 0.0, 0.0"), (UR5, "0.0, -1.2, 1.2, -1.57, -1.57, 0.0")],
    ids=["z1", "ur5"],
)
def test_an_initialised_robot_moves_and_draws_lines(tmp_path: Path, urdf: str, goal: str) -> None:
    path, _ = init(tmp_path, urdf, "robot")
    task = path.parent / "task.yaml"
    task.write_text(INIT_TASK.format(goal=goal), encoding="utf-8")
    runner = CliRunner()
    result = runner.invoke(app, ["validate", "--deep", str(path.parent)])
    assert result.exit_code == 0, result.output
    result = runner.invoke(app, ["run", str(task), "--no-log", "--format", "json", "--no-progress"])
    assert result.exit_code == 0, result.output
    assert [s["status"] for s in json.loads(result.stdout)["steps"]] == ["succeeded"] * 4
