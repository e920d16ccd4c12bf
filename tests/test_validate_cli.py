"""`manipctl validate` on the bad-input corpus in tests/bad/, and the other read-only commands (`steps`, `robots`).

Every file under tests/bad/ is one case. CASES below says, for each, the exact `line:col` and path of every
diagnostic and the words its message must contain. Each case is run through the CLI in the JSON and the text
format: exit code 2, exactly the expected diagnostics, the offending line quoted with a caret under the column,
and no traceback.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from manipctl.cli import app
from manipctl.spec.diagnostics import MAX_SHOWN
from manipctl.spec.resources import available_robots
from manipctl.spec.steps.registry import STEPS, markdown_table

ROOT = Path(__file__).resolve().parents[1]
BAD = ROOT / "tests" / "bad"
GOOD = ROOT / "tests" / "good"

Fragments = str | tuple[str, ...]
Expected = tuple[int, int, str, Fragments]

# name -> the diagnostics `manipctl validate` must report, in file order: (line, column, path, message words).
CASES: dict[str, list[Expected]] = {
    # --- YAML traps: the strict loader ---------------------------------------------------------------------
    "duplicate_key": [(3, 1, "name", "duplicate key 'name' (first defined at line 1, column 1)")],
    "duplicate_key_in_flow": [
        (5, 26, "steps[0].move.named", "duplicate key 'named' (first defined at line 5, column 12)")
    ],
    "anchor": [(5, 11, "steps[0].move", "YAML anchors are not supported (&goal)")],
    "alias": [(5, 11, "steps[0].move", "YAML aliases are not supported (*goal)")],
    "merge_key": [(6, 7, "steps[0].move", "YAML merge keys (<<) are not supported")],
    "custom_tag": [(5, 11, "steps[0].move", "YAML tags are not supported (!named)")],
    "python_tag": [(5, 11, "steps[0].wait", ("YAML tags are not supported", "python/object/apply:os.system"))],
    "two_documents": [(6, 1, "", "several YAML documents in one file")],
    "tab_indent": [(5, 1, "", "tab character in indentation")],
    "top_level_list": [(1, 1, "", "top level is a list: expected a mapping")],
    "top_level_scalar": [(1, 1, "", "top level is a single value: expected a mapping")],
    "only_comments": [(1, 1, "", "file is empty")],
    "empty": [(1, 1, "", "file is empty")],
    "document_marker_only": [(1, 1, "", "file is empty")],
    "unclosed_flow": [(5, 11, "", ("YAML syntax error", "while parsing a flow mapping"))],
    "unclosed_quote": [(4, 14, "", ("YAML syntax error", "while scanning a quoted scalar"))],
    "bad_indentation": [(7, 6, "", ("YAML syntax error", "check the indentation"))],
    "mapping_in_plain_scalar": [(4, 15, "", "YAML syntax error: mapping values are not allowed here")],
    "too_deep": [(5, 81, "steps[0].move.joints" + "[0]" * 61, "nesting is deeper than 64 levels")],
    "non_string_key": [(4, 1, "", "mapping keys must be plain strings")],
    "yes_is_a_string": [(7, 17, "steps[0].cartesian.relative", "expected true or false, got the string 'yes'")],
    "on_is_a_string": [(5, 57, "steps[0].move.position_only", "expected true or false, got the string 'on'")],
    "nul_byte": [(4, 15, "", "file contains a NUL byte")],
    "invalid_utf8": [(4, 17, "", "invalid UTF-8 (byte 0xe9)")],
    "utf16": [(1, 1, "", "file is UTF-16 encoded: save it as UTF-8")],
    "control_character": [(4, 18, "", "character U+0007 is not allowed in YAML")],
    # --- schema: one case per kind of model error -----------------------------------------------------------
    "unknown_key": [(4, 1, "sed", "unknown key 'sed' (did you mean 'seed'?)")],
    "unknown_key_in_step": [(5, 12, "steps[0].move.nmed", "unknown key 'nmed' (did you mean 'named'?)")],
    "unknown_step_type": [(5, 5, "steps[0].mvoe", "unknown step type 'mvoe' (did you mean 'move'?)")],
    "missing_name": [(1, 1, "name", "missing required key 'name'")],
    "missing_key_nested": [(6, 5, "objects.cube.size", "missing required key 'size'")],
    "missing_shape": [(6, 5, "objects.cube.shape", "missing required key 'shape'")],
    "bool_as_number": [(5, 25, "steps[0].retreat.distance", "expected a number, got a boolean")],
    "quoted_number": [(5, 25, "steps[0].retreat.distance", "expected a number, got the string '0.1'")],
    "infinite_number": [(5, 25, "steps[0].retreat.distance", "expected a finite number")],
    "nan_number": [(5, 33, "objects.cube.radius", "expected a finite number")],
    "float_as_integer": [(4, 7, "seed", "expected an integer, got a number")],
    "bool_as_integer": [(4, 7, "seed", "expected an integer, got a boolean")],
    "integer_as_string": [(2, 8, "robot", "expected a string, got an integer")],
    "negative_seed": [(4, 7, "seed", "expected a value greater than or equal to 0, got -1")],
    "negative_distance": [(5, 25, "steps[0].retreat.distance", "expected a value greater than 0, got -0.1")],
    "vector_too_short": [(5, 17, "regions.bin.center", "expected 3 numbers [x, y, z], got 2")],
    "quaternion_not_unit": [(5, 52, "steps[0].move.pose.quat_xyzw", "must have unit norm, got norm 2.0000")],
    "unknown_enum_value": [(5, 26, "steps[0].retreat.direction", "expected 'up' or 'back', got the string 'sideways'")],
    "unknown_shape": [(6, 12, "objects.cube.shape", "unknown shape 'cone'; expected one of: box, cylinder, sphere")],
    "mapping_instead_of_list": [(5, 28, "steps[0].cartesian.waypoints", "expected a list, got a mapping")],
    "list_instead_of_mapping": [(4, 10, "objects", "expected a mapping, got a list")],
    "step_is_a_string": [(5, 5, "steps[0]", "expected a mapping, got the string 'move'")],
    "step_without_settings": [(5, 5, "steps[0].move", "expected a mapping, got null")],
    "no_steps": [(4, 8, "steps", "expected at least 1 item(s), got 0")],
    "two_step_types": [(5, 5, "steps[0]", "a step has exactly one type, got 2: move, gripper")],
    "no_step_type": [(5, 5, "steps[0]", "missing step type: one of move, move_relative")],
    "move_two_goals": [(5, 11, "steps[0].move", "give exactly one of named, joints, pose (got named, joints)")],
    "bad_name": [(1, 7, "name", ("expected a name", "got the string 'my task!'"))],
    "bad_object_name": [(5, 3, "objects.my cube", ("expected a name", "got the string 'my cube'"))],
    "empty_robot": [(2, 8, "robot", "expected at least 1 character(s)")],
    "two_orientations": [
        (5, 18, "steps[0].move.pose", "give at most one of rpy, quat_xyzw, orientation (got rpy, orientation)")
    ],
    "yaw_without_orientation": [(5, 18, "steps[0].move.pose", "yaw goes with a named orientation")],
    "condition_two_predicates": [(7, 5, "success[0]", ("give exactly one of in_region", "(got lifted, held)"))],
    "condition_without_object": [(7, 5, "success[0]", "'lifted' needs an 'object'")],
    "move_relative_zero": [(5, 20, "steps[0].move_relative", "translation and rotation are both zero")],
    "pick_without_object": [(5, 11, "steps[0].pick", "candidates: planner needs an 'object'")],
    "place_two_targets": [(5, 12, "steps[0].place", "give exactly one of at, region, tcp (got at, region)")],
    "place_grasp_geometry": [(5, 12, "steps[0].place", "place takes no height: the TCP follows from the grasp "
                              "actually held; give the object's position in `at` (or the TCP's in `tcp`)")],
    "grasp_two_targets": [(5, 12, "steps[0].grasp", "give at most one of width, state, force (got width, force)")],
    # a union (`world: name | {moveit_scene} | World`): only the branch the user meant is reported
    "world_inline_invalid": [(5, 29, "world.objects.box.size", "expected 3 numbers [x, y, z], got 2")],
    "world_not_string_or_mapping": [(3, 8, "world", "expected a string or a mapping, got an integer")],
    "friction_negative": [(5, 80, "objects.ball.friction", "expected a value greater than 0, got -1.0")],
    "camera_far_before_near": [(5, 10, "cameras.wrist", "far must be larger than near")],
    "unknown_planner_type": [
        (6, 18, "planning.planner_configs.Fast.type", "unknown planner type 'geometric::RRTConect' (did you mean")
    ],
    "unknown_planner_parameter": [
        (6, 11, "planning.planner_configs.Fast", "unknown parameter of geometric::RRTConnect 'rnage' (did you mean")
    ],
    "unknown_kinematics_solver": [
        (6, 30, "planning.kinematics.arm.kinematics_solver", "unknown kinematics solver 'kdl'; supported:")
    ],
    "unknown_request_adapter": [
        (6, 23, "planning.ompl.request_adapters", "unknown request adapter 'default_planning_request_adapters/Fix")
    ],
    # --- semantic checks, with the robot and the world loaded -----------------------------------------------
    "unknown_robot": [(2, 8, "robot", "unknown robot 'pandaa' (did you mean 'panda'?); robots: ")],
    "unknown_world": [(3, 8, "world", "unknown world 'tabeltop' (did you mean 'tabletop'?); worlds: ")],
    "unknown_group": [(5, 33, "steps[0].move.group", "unknown group 'arms' (did you mean 'arm'?); groups: arm,")],
    "unknown_named_state": [
        (5, 11, "steps[0].move.named", ("unknown named state 'readdy' (did you mean 'ready'?)", "home, open, ready"))
    ],
    "named_state_of_other_group": [
        (5, 11, "steps[0].move.named", "named state 'open' belongs to group 'hand', not 'arm'")
    ],
    "unknown_ik_seed": [(5, 51, "steps[0].move.ik_seed", "unknown named state 'rady' (did you mean 'ready'?)")],
    "joint_out_of_limits": [
        (5, 35, "steps[0].move.joints.panda_joint1", "3.5 is outside the limits of panda_joint1 [-2.8973, 2.8973]")
    ],
    "joint_list_out_of_limits": [
        (5, 37, "steps[0].move.joints[3]", "0.5 is outside the limits of panda_joint4 [-3.0718, -0.0698]")
    ],
    "joint_list_wrong_length": [(5, 20, "steps[0].move.joints", ("group 'arm' has 7 joints", "got 2 values"))],
    "unknown_joint": [(5, 21, "steps[0].move.joints.panda_joint9", "unknown joint of group arm 'panda_joint9'")],
    "unknown_object": [(5, 24, "steps[0].approach.object", "unknown object 'tabel' (did you mean 'table'?)")],
    "removed_object": [(6, 24, "steps[1].approach.object", "unknown object 'table'; objects: (none)")],
    "unknown_region": [(7, 21, "steps[0].place.region", "unknown region 'bni' (did you mean 'bin'?); regions: bin")],
    "unknown_pose_frame": [
        (5, 48, "steps[0].move.pose.frame", "unknown frame 'panda_lnk8' (did you mean 'panda_link8'?)")
    ],
    "unknown_tcp_frame": [(5, 47, "steps[0].move.tcp", ("unknown frame 'fingertip'; frames: ", "panda_hand_tcp"))],
    "unknown_frame_parent": [
        (5, 23, "frames.wrist_cam.parent", "unknown frame 'panda_hnd' (did you mean 'panda_hand'?)")
    ],
    "unknown_camera": [
        (
            5,
            29,
            "steps[0].detect_grasps.camera",
            "unknown camera 'ovrhead' (did you mean 'overhead'?); cameras: overhead",
        )
    ],
    "duplicate_step_name": [(7, 11, "steps[1].name", "duplicate step name 'go' (also step 0)")],
    "unknown_gripper_state": [
        (5, 14, "steps[0].gripper.state", "unknown gripper state 'half_open' (did you mean 'open'?); gripper states:")
    ],
    "unknown_attach_link": [(5, 35, "steps[0].attach.link", "unknown link 'panda_hnd' (did you mean 'panda_hand'?)")],
    "unknown_collision_link": [
        (5, 45, "steps[0].allow_collision.with[0]", "unknown object or link 'panda_leftfingr' (did you mean")
    ],
    "unknown_success_object": [(7, 14, "success[0].object", "unknown object 'cub'; objects: table")],
    "unknown_success_state": [(7, 16, "success[0].robot_at", "unknown named state 'hom' (did you mean 'home'?)")],
    "unknown_check_region": [(5, 39, "steps[0].check.in_region", "unknown region 'nowhere'; regions: (none)")],
    "unknown_planner": [(5, 35, "steps[0].move.planner", "unknown planner 'RRTconect' (did you mean 'RRTConnect'?)")],
    "unknown_planning_group": [
        (5, 3, "planning.amr", "'amr' is neither a planning key nor a group (did you mean 'arm'?)")
    ],
    "unknown_planner_config": [
        (5, 27, "planning.arm.planner_configs[0]", "unknown planner config 'RRTConect' (did you mean 'RRTConnect'?)")
    ],
    "missing_mesh_file": [(5, 29, "objects.part.file", "mesh file not found: tests/bad/meshes/part.stl")],
    # every error of a file is reported, not only the first
    "several_errors": [
        (5, 11, "steps[0].move.named", "unknown named state 'readdy'"),
        (6, 24, "steps[1].approach.object", "unknown object 'tabel'"),
        (7, 14, "steps[2].gripper.state", "unknown gripper state 'half_open'"),
    ],
    "several_schema_errors": [
        (5, 3, "objects.my cube", "expected a name"),
        (5, 36, "objects.my cube.radius", "expected a value greater than 0, got -1.0"),
        (6, 27, "objects.box.size", "expected 3 numbers [x, y, z], got 2"),
        (6, 80, "objects.box.friction", "expected a list or a number, got a boolean"),
    ],
    # --- world files (tests/bad/worlds/) and robot files (tests/bad/robots/<case>/robot.yaml) ---------------
    "worlds/zero_size_box": [(3, 40, "objects.table.size[2]", "expected a value greater than 0, got 0.0")],
    "worlds/unknown_key": [(3, 1, "lihgts", "unknown key 'lihgts' (did you mean 'lights'?)")],
    "robots/unknown_tcp_link": [(7, 13, "tcp.link", "unknown link 'panda_hand_tpc' (did you mean 'panda_hand_tcp'?)")],
    "robots/state_out_of_limits": [
        (11, 28, "named_states.bent.joints.panda_joint4", "0.5 is outside the limits of panda_joint4")
    ],
    "robots/missing_urdf": [(2, 7, "urdf", ("file not found: ", "urdf/nowhere.urdf"))],
    "robots/unknown_home": [(6, 7, "home", "unknown named state 'hoem'; named states: default")],
}

# Diagnostics about a file as a whole (nothing to quote) carry no source line and no caret.
NO_SOURCE_LINE = {"empty", "only_comments", "document_marker_only", "utf16"}


def case_path(name: str) -> Path:
    if name.startswith("robots/"):
        return BAD / name / "robot.yaml"
    return BAD / f"{name}.yaml"


def case_name(path: Path) -> str:
    rel = path.relative_to(BAD)
    if rel.name == "robot.yaml":
        return str(rel.parent)
    return str(rel.with_suffix(""))


def fragments(frag: Fragments) -> tuple[str, ...]:
    return (frag,) if isinstance(frag, str) else frag


@pytest.fixture
def runner(monkeypatch: pytest.MonkeyPatch) -> CliRunner:
    """A CLI runner in the repository root, so that file names print as tests/bad/<case>.yaml."""
    monkeypatch.chdir(ROOT)
    return CliRunner()


def assert_no_traceback(output: str, exception: BaseException | None) -> None:
    assert "Traceback" not in output
    assert exception is None or isinstance(exception, SystemExit), repr(exception)


def test_corpus_and_table_match() -> None:
    on_disk = {case_name(p) for p in BAD.rglob("*.yaml")}
    assert on_disk == set(CASES)
    assert len(CASES) >= 40


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_case_json(runner: CliRunner, name: str) -> None:
    result = runner.invoke(app, ["validate", str(case_path(name).relative_to(ROOT)), "--format", "json"])
    assert_no_traceback(result.output, result.exception)
    assert result.exit_code == 2, result.output
    reported = json.loads(result.stdout)
    expected = CASES[name]
    got = [(d["line"], d["column"], d["path"]) for d in reported]
    assert got == [(line, col, path) for line, col, path, _ in expected], [d["message"] for d in reported]
    for diag, (_, _, _, frag) in zip(reported, expected, strict=True):
        assert set(diag) == {"file", "line", "column", "path", "message"}
        assert diag["file"] == str(case_path(name).relative_to(ROOT))
        for words in fragments(frag):
            assert words in diag["message"]


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_case_text(runner: CliRunner, name: str) -> None:
    rel = str(case_path(name).relative_to(ROOT))
    result = runner.invoke(app, ["validate", rel])
    assert_no_traceback(result.output, result.exception)
    assert result.exit_code == 2
    assert result.stdout == ""  # text diagnostics go to stderr
    lines = result.stderr.splitlines()
    expected = CASES[name]
    assert lines[-1] == f"{len(expected)} error(s) in 1 of 1 file(s)"
    for line, col, path, frag in expected:
        head = f"{rel}:{line}:{col}: {path}: " if path else f"{rel}:{line}:{col}: "
        at = next((i for i, text in enumerate(lines) if text.startswith(head)), None)
        assert at is not None, (head, result.stderr)
        for words in fragments(frag):
            assert words in lines[at]
        if name in NO_SOURCE_LINE:
            assert not lines[at + 1].startswith(f"{line:>5} | ")
            continue
        gutter = f"{line:>5} | "
        quoted, caret = lines[at + 1], lines[at + 2]
        assert quoted.startswith(gutter)
        assert caret.strip() == "^" and set(caret[: caret.index("^")]) <= {" ", "\t"}
        if len(quoted) - len(gutter) <= MAX_SHOWN:
            assert caret.index("^") == len(gutter) + col - 1


def test_good_files_are_valid(runner: CliRunner) -> None:
    files = [str(p.relative_to(ROOT)) for p in [*sorted((ROOT / "tasks").glob("*.yaml")), GOOD / "every_step.yaml"]]
    result = runner.invoke(app, ["validate", *files])
    assert_no_traceback(result.output, result.exception)
    assert result.exit_code == 0, result.output
    assert result.stdout.strip() == f"{len(files)} file(s) valid"
    result = runner.invoke(app, ["validate", *files, "--format", "json"])
    assert result.exit_code == 0 and json.loads(result.stdout) == []


def test_default_paths_are_the_shipped_files(runner: CliRunner) -> None:
    shipped = [p for d in ("tasks", "robots", "worlds") for p in (ROOT / d).rglob("*.yaml")]
    assert any(p.name == "robot.yaml" and p.parent.name == "panda" for p in shipped)
    assert (ROOT / "worlds" / "tabletop.yaml") in shipped
    result = runner.invoke(app, ["validate"])
    assert_no_traceback(result.output, result.exception)
    assert result.exit_code == 0, result.stderr
    assert result.stdout.strip() == f"{len(shipped)} file(s) valid"


def test_every_file_and_every_error_is_reported(runner: CliRunner) -> None:
    names = ["duplicate_key", "several_errors", "unknown_world", "worlds/zero_size_box"]
    files = [str(case_path(n).relative_to(ROOT)) for n in names]
    good = "tasks/joint_goal.yaml"
    result = runner.invoke(app, ["validate", files[0], good, *files[1:], "--format", "json"])
    assert result.exit_code == 2
    reported = json.loads(result.stdout)
    want = [(f, line, col) for n, f in zip(names, files, strict=True) for line, col, _, _ in CASES[n]]
    assert [(d["file"], d["line"], d["column"]) for d in reported] == want
    result = runner.invoke(app, ["validate", files[0], good, *files[1:]])
    assert result.exit_code == 2
    assert result.stderr.splitlines()[-1] == f"{len(want)} error(s) in {len(files)} of {len(files) + 1} file(s)"


def test_a_directory_is_searched_recursively(runner: CliRunner) -> None:
    result = runner.invoke(app, ["validate", "tests/bad/robots", "--format", "json"])
    assert result.exit_code == 2
    files = {d["file"] for d in json.loads(result.stdout)}
    assert files == {f"tests/bad/{n}/robot.yaml" for n in CASES if n.startswith("robots/")}


def test_github_format(runner: CliRunner) -> None:
    files = [str(case_path(n).relative_to(ROOT)) for n in ("several_errors", "empty")]
    result = runner.invoke(app, ["validate", *files, "--format", "github"])
    assert_no_traceback(result.output, result.exception)
    assert result.exit_code == 2
    lines = result.stdout.splitlines()
    assert len(lines) == 4
    pattern = re.compile(r"::error file=(?P<file>[^,]+),line=(?P<line>\d+),col=(?P<col>\d+)::(?P<message>.+)")
    parsed = [pattern.fullmatch(line) for line in lines]
    assert all(parsed)
    got = [(m["file"], int(m["line"]), int(m["col"])) for m in parsed if m]
    assert got == [(files[0], 5, 11), (files[0], 6, 24), (files[0], 7, 14), (files[1], 1, 1)]
    assert lines[0].endswith(
        "::steps[0].move.named: unknown named state 'readdy' (did you mean 'ready'?); "
        "named states: close, default, home, open, ready"
    )
    assert lines[3].endswith("::file is empty: expected a YAML mapping")


def test_github_format_escapes_its_separators(runner: CliRunner, tmp_path: Path) -> None:
    bad = tmp_path / "a,b:c.yaml"
    bad.write_text("name: x\nname: y\n", encoding="utf-8")
    result = runner.invoke(app, ["validate", str(bad), "--format", "github"])
    assert result.exit_code == 2
    line = result.stdout.strip()
    assert line.startswith("::error file=") and "a%2Cb%3Ac.yaml,line=2,col=1::name: duplicate key 'name'" in line


def test_json_format_of_a_valid_file_is_an_empty_list(runner: CliRunner) -> None:
    result = runner.invoke(app, ["validate", "worlds/tabletop.yaml", "--format", "json"])
    assert result.exit_code == 0
    assert json.loads(result.stdout) == []


def test_unknown_format_is_refused(runner: CliRunner) -> None:
    result = runner.invoke(app, ["validate", "tasks/joint_goal.yaml", "--format", "xml"])
    assert_no_traceback(result.output, result.exception)
    assert result.exit_code == 2
    assert "unknown format 'xml'" in result.stderr


def test_missing_file_and_empty_directory(runner: CliRunner, tmp_path: Path) -> None:
    result = runner.invoke(app, ["validate", "tests/bad/no_such_case.yaml"])
    assert_no_traceback(result.output, result.exception)
    assert result.exit_code == 2
    assert result.stderr.startswith("tests/bad/no_such_case.yaml:1:1: file not found")
    result = runner.invoke(app, ["validate", str(tmp_path)])
    assert result.exit_code == 2
    assert "no YAML files found" in result.stderr


def test_a_file_too_large_is_refused_before_parsing(runner: CliRunner, tmp_path: Path) -> None:
    big = tmp_path / "big.yaml"
    big.write_text("name: big\n" + "# padding\n" * 110_000, encoding="utf-8")
    result = runner.invoke(app, ["validate", str(big), "--format", "json"])
    assert result.exit_code == 2
    [diag] = json.loads(result.stdout)
    assert (diag["line"], diag["column"]) == (1, 1) and "file is larger than 1024 KiB" in diag["message"]


def test_a_task_file_without_robot_and_steps_is_not_taken_for_a_world(runner: CliRunner, tmp_path: Path) -> None:
    task = tmp_path / "half_written.yaml"
    task.write_text("name: half_written\n", encoding="utf-8")
    result = runner.invoke(app, ["validate", str(task), "--format", "json"])
    assert result.exit_code == 2
    assert [d["message"] for d in json.loads(result.stdout)] == [
        "missing required key 'robot'",
        "missing required key 'steps'",
    ]


def test_steps_command_lists_the_registry(runner: CliRunner) -> None:
    result = runner.invoke(app, ["steps"])
    assert result.exit_code == 0
    lines = result.stdout.splitlines()
    assert [line.split()[0] for line in lines] == list(STEPS)
    for line, spec in zip(lines, STEPS.values(), strict=True):
        assert line.endswith(spec.summary)
    result = runner.invoke(app, ["steps", "--format", "json"])
    assert result.exit_code == 0
    assert json.loads(result.stdout) == [{"type": n, "summary": s.summary} for n, s in STEPS.items()]
    result = runner.invoke(app, ["steps", "--format", "markdown"])
    assert result.exit_code == 0
    assert result.stdout == markdown_table()


def test_robots_command_describes_panda(runner: CliRunner) -> None:
    result = runner.invoke(app, ["robots", "--format", "json"])
    assert_no_traceback(result.output, result.exception)
    assert result.exit_code == 0
    robots = {r["name"]: r for r in json.loads(result.stdout)}
    assert set(robots) == set(available_robots())
    panda = robots["panda"]
    assert panda["tcp"] == "panda_hand_tcp"
    assert panda["groups"]["arm"] == [f"panda_joint{i}" for i in range(1, 8)]
    assert panda["groups"]["hand"] == ["panda_finger_joint1"]
    assert {"home": "arm", "ready": "arm", "open": "hand", "close": "hand"}.items() <= panda["named_states"].items()
    result = runner.invoke(app, ["robots"])
    assert result.exit_code == 0
    text = result.stdout
    assert "panda: Franka Emika Panda" in text
    assert "  group arm: panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, " in text
    assert "  tcp: panda_hand_tcp" in text
