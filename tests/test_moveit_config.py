"""MoveIt's own config files (tests/fixtures/moveit/, vendored from moveit/moveit_resources) pasted verbatim:
every planning file of panda_moveit_config/config/ validates where MoveIt loads it, planners and pipelines
this build lacks are warnings while unused and errors at the line that selects them, MoveIt's group names
and mimic joints are understood."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import pytest
from typer.testing import CliRunner

from manipctl.cli import app
from manipctl.spec.description import fold_mimic_joints, load_description
from manipctl.spec.diagnostics import Diagnostic
from manipctl.spec.planning import PlanningConfig
from manipctl.spec.validate import check_file

ROOT = Path(__file__).resolve().parents[1]
MOVEIT = ROOT / "tests" / "fixtures" / "moveit"
PANDA = MOVEIT / "panda_moveit_config" / "config"


def pasted(name: str, indent: int) -> str:
    """A vendored file, verbatim, indented to sit under a key."""
    return textwrap.indent((PANDA / name).read_text(encoding="utf-8"), " " * indent)


def task(tmp_path: Path, planning: str, steps: str = "  - move: home\n", robot: str = "panda") -> Path:
    path = tmp_path / "task.yaml"
    path.write_text(f"name: t\nrobot: {robot}\nworld: empty\nplanning:\n{planning}steps:\n{steps}", encoding="utf-8")
    return path


def check(path: Path) -> tuple[list[Diagnostic], list[Diagnostic]]:
    warnings: list[Diagnostic] = []
    errors = check_file(path, warnings=warnings)
    return errors, warnings


def line_of(path: Path, text: str) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if text in line)


@pytest.mark.parametrize(
    ("file", "key"),
    [
        ("ompl_planning.yaml", "ompl"),
        ("pilz_industrial_motion_planner_planning.yaml", "pilz"),
        ("kinematics.yaml", "kinematics"),
        ("trac_ik_kinematics.yaml", "kinematics"),
    ],
)
def test_each_planning_file_pastes_where_moveit_loads_it(tmp_path: Path, file: str, key: str) -> None:
    path = task(tmp_path, f"  {key}:\n{pasted(file, 4)}")
    errors, _ = check(path)
    assert errors == []


def test_ompl_planning_pasted_at_the_top_level(tmp_path: Path) -> None:
    errors, warnings = check(task(tmp_path, pasted("ompl_planning.yaml", 2)))
    assert errors == []
    assert len(warnings) == 1


def test_unavailable_planners_are_one_warning_listing_each_type_once(tmp_path: Path) -> None:
    path = task(tmp_path, f"  ompl:\n{pasted('ompl_planning.yaml', 4)}")
    errors, warnings = check(path)
    assert errors == []
    [warning] = warnings
    assert warning.severity == "warning"
    assert warning.line == line_of(path, "APSConfigDefault:")
    assert "16 planner config(s) cannot run in this build" in warning.message
    for kind in ("AnytimePathShortening", "SBL", "EST", "BiEST", "ProjEST", "TRRT", "BiTRRT", "LBTRRT", "PDST",
                 "STRIDE", "LazyPRM", "LazyPRMstar", "SPARS", "SPARStwo", "TrajOpt"):
        assert f" {kind}," in warning.message or f" {kind};" in warning.message
    assert "BFMTkConfigDefault (balanced: 0" in warning.message
    # and the JSON form marks it as a warning, the exit code stays 0
    result = CliRunner().invoke(app, ["validate", str(path), "--format", "json"])
    assert result.exit_code == 0, result.output
    assert [d["severity"] for d in json.loads(result.stdout)] == ["warning"]


def test_selecting_an_unavailable_planner_is_an_error_at_that_line(tmp_path: Path) -> None:
    steps = ("  - move: home\n  - move: {named: ready, planner: SBLkConfigDefault}\n"
             "  - move: {named: home, planner: EST}\n")
    path = task(tmp_path, f"  ompl:\n{pasted('ompl_planning.yaml', 4)}", steps)
    errors, _ = check(path)
    assert [(e.line, e.path) for e in errors] == [
        (line_of(path, "SBLkConfigDefault}"), "steps[1].move.planner"),
        (line_of(path, "planner: EST}"), "steps[2].move.planner"),
    ]
    assert "planner config 'SBLkConfigDefault' cannot run in this build (type geometric::SBL" in errors[0].message
    assert "planners: LBKPIECEkConfigDefault, " in errors[0].message and "RRTConnect" in errors[0].message
    assert "SBLkConfigDefault," not in errors[0].message
    assert errors[1].message.startswith("planner type 'EST' is not in this build's OMPL; planners: ")


def test_a_group_default_or_planner_id_that_selects_one_is_an_error(tmp_path: Path) -> None:
    planning = (f"  ompl:\n{pasted('ompl_planning.yaml', 4)}"
                "  panda_arm_hand: {default_planner_config: BFMTkConfigDefault}\n"
                "  plan_request_params: {planner_id: TRRTkConfigDefault}\n")
    path = task(tmp_path, planning)
    errors, _ = check(path)
    assert [(e.line, e.path) for e in errors] == [
        (line_of(path, "default_planner_config: BFMT"), "planning.panda_arm_hand.default_planner_config"),
        (line_of(path, "planner_id: TRRT"), "planning.plan_request_params.planner_id"),
    ]
    assert "balanced: 0 cannot be set in this build's OMPL" in errors[0].message


def test_missing_pipelines_warn_while_unused_and_fail_where_selected(tmp_path: Path) -> None:
    planning = (f"  chomp:\n{pasted('chomp_planning.yaml', 4)}  stomp:\n{pasted('stomp_planning.yaml', 4)}"
                "  planning_pipelines: {pipeline_names: [ompl, chomp, stomp]}\n")
    path = task(tmp_path, planning)
    errors, warnings = check(path)
    assert errors == []
    assert [(w.line, w.path) for w in warnings] == [
        (line_of(path, "  chomp:"), "planning.chomp"),
        (line_of(path, "  stomp:"), "planning.stomp"),
    ]
    assert "pipeline 'chomp' (chomp_interface/CHOMPPlanner) is not in this build" in warnings[0].message
    path = task(tmp_path, planning + "  plan_request_params: {planning_pipeline: chomp}\n")
    errors, _ = check(path)
    [error] = errors
    assert error.line == line_of(path, "planning_pipeline: chomp")
    assert error.message == "pipeline 'chomp' cannot be used (this build lacks it); pipelines: ompl, pilz"


def test_trac_ik_epsilon_is_the_tolerance_and_solve_type_reaches_the_solver(tmp_path: Path) -> None:
    import yaml

    from manipctl.robot.kinematics import IkOptions

    raw = (PANDA / "trac_ik_kinematics.yaml").read_text()
    config = PlanningConfig.model_validate({"kinematics": yaml.safe_load(raw)})
    assert config.kinematics["panda_arm"].tolerance == 1e-5
    assert config.kinematics["panda_arm"].solve_type == "Speed"
    for kind in ("Distance", "Manip1", "Manip2"):
        path = task(tmp_path, "  kinematics:\n" + textwrap.indent(raw.replace('"Speed"', kind), "    "))
        assert check(path) == ([], [])
        config = PlanningConfig.model_validate({"kinematics": yaml.safe_load(raw.replace('"Speed"', kind))})
        assert IkOptions.from_config(config.kinematics["panda_arm"]).solve_type == kind
    path = task(tmp_path, "  kinematics:\n    panda_arm: {epsilon: 0.001, tolerance: 0.0001}\n")
    errors, _ = check(path)
    assert "epsilon 0.001 and tolerance 0.0001 disagree" in errors[0].message


@pytest.mark.parametrize("solver", ["trac", "dls", "compiled"])
def test_trac_ik_solve_types_rank_the_solutions(solver: str) -> None:
    """Speed stops at the first solution; Distance, Manip1 and Manip2 spend the budget and keep the best."""
    import numpy as np
    import pinocchio as pin

    from manipctl.robot.kinematics import IkOptions, IkSolver
    from manipctl.robot.model import RobotModel

    robot = RobotModel(load_description("panda"))
    group = robot.group()
    q = robot.neutral()
    target = q.copy()
    target[group.q_indices] = [0.5, 0.2, -0.3, -1.8, 0.4, 1.5, 0.3]
    T = robot.fk(target)

    def solve(kind: str) -> tuple[float, float, float, int]:
        options = IkOptions(solver=solver, timeout=None, max_iterations=3000, solve_type=kind)  # type: ignore[arg-type]
        result = IkSolver(robot, group, None, options).solve(T, q, np.random.default_rng(1))
        assert result.success, result
        assert result.position_error <= 1e-5 and result.rotation_error <= 1e-5
        J = pin.computeFrameJacobian(robot.model, robot.model.createData(), result.q, robot.tcp_frame_id,
                                     pin.LOCAL_WORLD_ALIGNED)[:, group.v_indices]
        s = np.linalg.svd(J, compute_uv=False)
        distance = float(np.linalg.norm(result.q_group - q[group.q_indices]))
        return distance, float(np.prod(s)), float(s[-1] / s[0]), result.iterations

    speed = solve("Speed")
    distance, manip1, manip2 = solve("Distance"), solve("Manip1"), solve("Manip2")
    assert speed[3] < 100 and distance[3] == manip1[3] == manip2[3] == 3000
    assert distance[0] < speed[0]
    assert manip1[1] > speed[1] and manip1[1] >= distance[1]
    assert manip2[2] > speed[2] and manip2[2] >= distance[2]


def test_a_kinematics_group_by_its_moveit_name_reaches_the_solver(tmp_path: Path) -> None:
    from manipctl.resolve import resolve_task

    path = task(tmp_path, "  kinematics:\n    panda_arm: {kinematics_solver: kdl_kinematics_plugin/KDLKinematicsPlugin,"
                          " kinematics_solver_timeout: 0.02, epsilon: 0.0001}\n",
                "  - move: {named: home, group: panda_arm}\n")
    resolved = resolve_task(path)
    k = resolved.kinematics("arm")
    assert (k.kinematics_solver, k.kinematics_solver_timeout, k.tolerance) == (
        "kdl_kinematics_plugin/KDLKinematicsPlugin", 0.02, 1e-4)


def test_robot_yaml_takes_joint_limits_cartesian_limits_and_initial_positions(tmp_path: Path) -> None:
    robot = tmp_path / "robot" / "robot.yaml"
    robot.parent.mkdir()
    base = (ROOT / "robots" / "panda" / "robot.yaml").read_text()
    base = base[: base.index("joint_limits:")] + base[base.index("planning:"):]
    robot.write_text(
        base + (PANDA / "joint_limits.yaml").read_text() + (PANDA / "pilz_cartesian_limits.yaml").read_text()
        + (PANDA / "initial_positions.yaml").read_text(),
        encoding="utf-8",
    )
    errors, _ = check(robot)
    assert errors == []
    desc = load_description(str(robot))
    assert desc.config.joint_limits["panda_joint2"].max_acceleration == 1.875
    assert desc.config.cartesian_limits is not None and desc.config.cartesian_limits.max_rot_vel == 1.57
    state = desc.named_states["initial_positions"]
    assert state.group == "arm" and state.joints["panda_joint4"] == -2.356


def test_moveit_cpp_yaml_pastes(tmp_path: Path) -> None:
    planning = textwrap.indent(textwrap.dedent("""\
        planning_scene_monitor_options:
          name: "planning_scene_monitor"
          robot_description: "robot_description"
          joint_state_topic: "/joint_states"
          attached_collision_object_topic: "/moveit_cpp/planning_scene_monitor"
          publish_planning_scene_topic: "/moveit_cpp/publish_planning_scene"
          monitored_planning_scene_topic: "/moveit_cpp/monitored_planning_scene"
          wait_for_initial_state_timeout: 10.0
        planning_pipelines:
          pipeline_names: ["ompl", "pilz_industrial_motion_planner"]
        plan_request_params:
          planning_attempts: 1
          planning_pipeline: ompl
          max_velocity_scaling_factor: 1.0
          max_acceleration_scaling_factor: 1.0
        """), "  ")
    errors, warnings = check(task(tmp_path, planning))
    assert errors == [] and warnings == []


def test_group_aliases_work_for_every_per_group_key(tmp_path: Path) -> None:
    planning = (f"  ompl:\n{pasted('ompl_planning.yaml', 4)}"
                "  panda_arm: {default_planner_config: RRTConnectkConfigDefault,"
                " longest_valid_segment_fraction: 0.01}\n")
    steps = "  - move: {named: ready, group: panda_arm}\n  - move: {named: home, group: pand_arm}\n"
    path = task(tmp_path, planning, steps)
    errors, _ = check(path)
    [error] = errors
    assert error.path == "steps[1].move.group"
    assert "(did you mean 'panda_arm'?)" in error.message
    from manipctl.resolve import resolve_task

    path = task(tmp_path, planning, "  - move: {named: ready, group: panda_arm}\n")
    resolved = resolve_task(path)
    motion = resolved.motion(None, "arm")
    assert motion.planner.name == "RRTConnectkConfigDefault"
    assert motion.longest_valid_segment_fraction == 0.01


def test_the_default_planner_is_not_the_first_of_the_list(tmp_path: Path) -> None:
    """MoveIt takes the group's default_planner_config, else RRTConnect; here the list starts with APS."""
    from manipctl.resolve import resolve_task

    resolved = resolve_task(task(tmp_path, f"  ompl:\n{pasted('ompl_planning.yaml', 4)}"))
    assert resolved.planner(None, "arm").type == "geometric::RRTConnect"


def test_an_alias_that_names_no_group_is_an_error(tmp_path: Path) -> None:
    robot = tmp_path / "r" / "robot.yaml"
    robot.parent.mkdir()
    text = (ROOT / "robots" / "panda" / "robot.yaml").read_text()
    robot.write_text(text.replace("panda_arm_hand: arm_and_hand", "panda_arm_hand: arm_hand"))
    errors, _ = check(robot)
    assert [e.path for e in errors] == ["group_aliases.panda_arm_hand"]
    assert "unknown group 'arm_hand' (did you mean 'arm_and_hand'?)" in errors[0].message


def test_mimic_joints_in_a_joint_state() -> None:
    desc = load_description("panda")
    values, notes = fold_mimic_joints(desc.joints, {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.0302})
    assert values == {"panda_finger_joint1": 0.03}
    assert notes == ["panda_finger_joint2 follows panda_finger_joint1: its value agrees and is implied"]
    with pytest.raises(ValueError, match=r"panda_finger_joint2 = 0\.01 disagrees with panda_finger_joint1 = 0\.03"):
        fold_mimic_joints(desc.joints, {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.01})


ARM = ["panda_joint1", "panda_joint2", "panda_joint3", "panda_joint4", "panda_joint5", "panda_joint6", "panda_joint7"]


def test_plan_takes_a_ros_joint_state_with_mimic_joints_and_prints_text() -> None:
    names = [*ARM, "panda_finger_joint1", "panda_finger_joint2"]
    state = json.dumps({"joint_names": names, "positions": [0.3, -0.5, 0, -2.0, 0, 1.6, 0.8, 0.035, 0.035]})
    runner = CliRunner()
    result = runner.invoke(app, ["plan", "--robot", "panda", "--world", "empty", "--start", "home", "--goal", state,
                                 "--format", "text"])
    assert result.exit_code == 0, result.output
    assert result.stdout.splitlines()[-1] == "goal:  [0.3000, -0.5000, 0.0000, -2.0000, 0.0000, 1.6000, 0.8000]"
    bad = state.replace("0.035]", "0.01]")
    result = runner.invoke(app, ["plan", "--robot", "panda", "--world", "empty", "--start", "home", "--goal", bad])
    assert result.exit_code == 2
    assert "panda_finger_joint2 = 0.01 disagrees with panda_finger_joint1 = 0.035" in result.output
    result = runner.invoke(app, ["plan", "--robot", "panda", "--world", "empty", "--start", "home", "--goal", "ready",
                                 "--planner", "SBL"])
    assert result.exit_code == 2
    assert "planner type 'SBL' is not in this build's OMPL; planners: RRTConnect," in result.output


def test_named_states_may_list_mimic_joints(tmp_path: Path) -> None:
    robot = tmp_path / "r" / "robot.yaml"
    robot.parent.mkdir()
    text = (ROOT / "robots" / "panda" / "robot.yaml").read_text()
    robot.write_text(text.replace("joints: {panda_finger_joint1: 0.04}",
                                  "joints: {panda_finger_joint1: 0.04, panda_finger_joint2: 0.04}"))
    assert check(robot) == ([], [])
    desc = load_description(str(robot))
    assert desc.named_states["open"].joints == {"panda_finger_joint1": 0.04}
    robot = tmp_path / "r2" / "robot.yaml"  # a new path: robots are cached by path
    robot.parent.mkdir()
    robot.write_text(text.replace("joints: {panda_finger_joint1: 0.04}",
                                  "joints: {panda_finger_joint1: 0.04, panda_finger_joint2: 0.01}"))
    errors, _ = check(robot)
    assert [e.path for e in errors] == ["named_states.open.joints"]
    assert "panda_finger_joint2 = 0.01 disagrees with panda_finger_joint1 = 0.04" in errors[0].message


def test_run_prints_the_warnings_validate_gives(tmp_path: Path) -> None:
    path = task(tmp_path, f"  chomp:\n{pasted('chomp_planning.yaml', 4)}", "  - wait: 0.01\n")
    result = CliRunner().invoke(app, ["run", str(path), "--no-log", "--no-progress"])
    assert result.exit_code == 0, result.output
    assert "planning.chomp: warning: pipeline 'chomp' (chomp_interface/CHOMPPlanner) is not in this build" in (
        result.output)
