"""Regression tests of issue 17: file-system oddities, bad values deep inside robot files, `--log` targets,
runaway costs, silent mis-reads and damaged logs. Every case must end in a diagnostic (exit 2) or a failed
run (exit 1), never a traceback (exit 70) or a hang."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from manipctl.cli import app
from manipctl.spec.files import UnreadableFile, read_regular, regular_file_problem

ROOT = Path(__file__).resolve().parents[1]
PICK = (ROOT / "tasks" / "pick_cube.yaml").read_text(encoding="utf-8")


def validate(*args: str) -> tuple[int, list[dict[str, object]], str]:
    """Exit code, JSON diagnostics and the text output of `manipctl validate ARGS`."""
    result = CliRunner().invoke(app, ["validate", *args, "--format", "json"])
    assert "Traceback" not in result.output, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    diags = json.loads(result.stdout) if result.stdout.strip() else []
    return result.exit_code, diags, result.output


def task_with(tmp_path: Path, old: str, new: str, name: str = "task.yaml") -> Path:
    assert old in PICK, old
    path = tmp_path / name
    path.write_text(PICK.replace(old, new), encoding="utf-8")
    return path


def line_of(path: Path, text: str) -> int:
    return next(i for i, ln in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1) if text in ln)


# --- 1. paths and file reading -------------------------------------------------------------------------------


def test_read_regular_reads_at_most_the_limit(tmp_path: Path) -> None:
    f = tmp_path / "f.txt"
    f.write_bytes(b"x" * 11)
    assert read_regular(f, 11) == b"x" * 11
    with pytest.raises(UnreadableFile, match="larger than 10 bytes"):
        read_regular(f, 10)
    with pytest.raises(UnreadableFile, match="is a device"):
        read_regular(Path("/dev/zero"), 1 << 20)  # its size reads as 0: it must not be read until memory runs out


def test_regular_file_problem_names_each_oddity(tmp_path: Path) -> None:
    (tmp_path / "loop").symlink_to(tmp_path / "loop")
    os.mkfifo(tmp_path / "fifo")
    assert regular_file_problem(tmp_path / "loop") is not None
    assert "symbolic link loop" in str(regular_file_problem(tmp_path / "loop"))
    assert "FIFO" in str(regular_file_problem(tmp_path / "fifo"))
    assert "directory" in str(regular_file_problem(tmp_path))
    assert "NUL" in str(regular_file_problem("a\x00b"))
    assert "255 bytes" in str(regular_file_problem("x" * 300))
    assert regular_file_problem(tmp_path / "missing") == "file not found"
    assert regular_file_problem("") == "the path is empty"


@pytest.mark.parametrize("kind", ["loop", "fifo", "dir", "long", "zero"])
def test_validate_argument_oddities(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, kind: str) -> None:
    monkeypatch.chdir(tmp_path)
    target = {"loop": "loop.yaml", "fifo": "fifo.yaml", "dir": "d.yaml", "long": "a" * 300 + ".yaml",
              "zero": "/dev/zero"}[kind]
    if kind == "loop":
        Path("loop.yaml").symlink_to("loop.yaml")
    elif kind == "fifo":
        os.mkfifo("fifo.yaml")  # validate must not block on it
    elif kind == "dir":
        Path("d.yaml").mkdir()
        (Path("d.yaml") / "x.yaml").write_text("name: [\n", encoding="utf-8")
    code, diags, _ = validate(target)
    assert code == 2 and diags, diags
    assert all(isinstance(d["line"], int) for d in diags)


@pytest.mark.parametrize(
    ("key", "value", "words"),
    [
        ("robot: so101", "robot: loop.yaml", "symbolic link loop"),
        ("robot: so101", "robot: " + "r" * 300 + ".yaml", "longer than 255 bytes"),
        ("world: tabletop", "world: " + "w" * 300 + ".yaml", "longer than 255 bytes"),
        ("world: tabletop", "world: /dev/zero", "is a device"),
        ("world: tabletop", 'world: "a\\0b.yaml"', "NUL"),
        ("world: tabletop", "world: fifo.yaml", "FIFO"),
        ("world: tabletop", "world: {moveit_scene: /dev/null}", "is a device"),
        ("world: tabletop", "world: {moveit_scene: .}", "is a directory"),
        ("world: tabletop", "world: {moveit_scene: " + "m" * 300 + "}", "longer than 255 bytes"),
    ],
)
def test_paths_in_a_task_are_errors_at_their_key(tmp_path: Path, key: str, value: str, words: str) -> None:
    (tmp_path / "loop.yaml").symlink_to(tmp_path / "loop.yaml")
    os.mkfifo(tmp_path / "fifo.yaml")
    task = task_with(tmp_path, key, value)
    code, diags, _ = validate(str(task))
    assert code == 2
    first_key = key.split(":")[0]
    hits = [d for d in diags if d["line"] == line_of(task, value.split(":")[0] + ":") and words in str(d["message"])]
    assert hits, (first_key, diags)


def robot_dir(tmp_path: Path, *, srdf: str | None = None, urdf: str | None = None) -> Path:
    """A copy of the SO-101's robot.yaml and SRDF, with the SRDF text or the URDF path replaced."""
    d = tmp_path / "bot"
    d.mkdir()
    text = (ROOT / "robots" / "so101" / "robot.yaml").read_text(encoding="utf-8")
    shutil.copy(ROOT / "robots" / "so101" / "so101.srdf", d / "so101.srdf")
    if srdf is not None:
        (d / "so101.srdf").write_text(srdf, encoding="utf-8")
    if urdf is not None:
        text = text.replace("urdf: package://example-robot-data/robots/so_arm_description/urdf/so101.urdf",
                            f"urdf: {urdf}")
    (d / "robot.yaml").write_text(text, encoding="utf-8")
    return d / "robot.yaml"


@pytest.mark.parametrize("urdf", [".", "/dev/zero", "u" * 300 + ".urdf", "missing.urdf"])
def test_urdf_paths(tmp_path: Path, urdf: str) -> None:
    robot = robot_dir(tmp_path, urdf=urdf)
    code, diags, _ = validate(str(robot))
    assert code == 2
    assert [(d["path"], d["line"]) for d in diags] == [("urdf", line_of(robot, "urdf:"))]


# --- 2. SRDF and URDF values at their own line ----------------------------------------------------------------

SRDF_STATE = '<joint name="shoulder_pan" value="0"/>'


def srdf_text() -> str:
    text = (ROOT / "robots" / "so101" / "so101.srdf").read_text(encoding="utf-8")
    assert SRDF_STATE in text
    return text


@pytest.mark.parametrize("value", ["abc", "", "nan", "1e999", "inf"])
def test_srdf_group_state_value(tmp_path: Path, value: str) -> None:
    text = srdf_text().replace(SRDF_STATE, f'<joint name="shoulder_pan" value="{value}"/>', 1)
    robot = robot_dir(tmp_path, srdf=text)
    line = next(i for i, ln in enumerate(text.splitlines(), start=1) if f'value="{value}"' in ln)
    code, diags, _ = validate(str(robot))
    assert code == 2
    assert [(Path(str(d["file"])).name, d["line"]) for d in diags] == [("so101.srdf", line)]
    assert "not a finite number" in str(diags[0]["message"])


def test_urdf_limit_that_is_not_a_number(tmp_path: Path) -> None:
    from manipctl.spec.resources import resolve_uri

    src = resolve_uri("package://example-robot-data/robots/so_arm_description/urdf/so101.urdf", ROOT)
    text = src.read_text(encoding="utf-8")
    at = text.index("<limit ")
    end = text.index(">", at)
    tag = text[at:end]
    lower = tag[tag.index('lower="') :].split('"')[1]
    bad = text[:at] + tag.replace(f'lower="{lower}"', 'lower="abc"') + text[end:]
    # meshes resolve next to the URDF: keep the copy in the same directory tree by pointing at a copy of it
    urdf = tmp_path / "so101.urdf"
    urdf.write_text(bad.replace('filename="../', f'filename="{src.parent.parent}/'), encoding="utf-8")
    robot = robot_dir(tmp_path, urdf=str(urdf))
    code, diags, _ = validate(str(robot))
    line = bad[:at].count("\n") + 1
    assert code == 2
    assert [(Path(str(d["file"])).name, d["line"]) for d in diags] == [("so101.urdf", line)], diags
    assert 'lower="abc"' in str(diags[0]["message"])


# --- 3. values plain validate must catch (they crashed --deep or run) ------------------------------------------

PLANNING = "  kinematics:\n    arm:\n      kinematics_solver: kdl_kinematics_plugin/KDLKinematicsPlugin\n"


@pytest.mark.parametrize(
    ("old", "new", "path", "words"),
    [
        ("      kinematics_solver_timeout: 0.05", "      kinematics_solver_timeout: 1e308",
         "planning.kinematics.arm.kinematics_solver_timeout", "at most 10 s"),
        ("      kinematics_solver_timeout: 0.05", "      free_axis: [0, 0, 0]",
         "planning.kinematics.arm.free_axis", "zero vector"),
        ("planning:\n", "planning:\n  arm: {default_planner_config: Nope}\n",
         "planning.arm.default_planner_config", "unknown planner 'Nope'"),
        ("planning:\n", "planning:\n  planner_configs: {Far: {type: geometric::RRTConnect, range: far}}\n",
         "planning.planner_configs.Far.range", "range must be a number"),
        ("planning:\n", "planning:\n  planner_configs: {B: {type: geometric::RRT, goal_bias: 5}}\n",
         "planning.planner_configs.B.goal_bias", "fraction in [0, 1]"),
        ("planning:\n", "planning:\n  planner_configs: {C: {type: manipctl::CompiledRRTConnect, dynamic_domain: 2}}\n",
         "planning.planner_configs.C.dynamic_domain", "dynamic_domain is a boolean"),
        ("planning:\n", "planning:\n  planner_configs: {C: {type: manipctl::CompiledRRTConnect, range: 0.5, "
         "domain_min_radius: 2}}\n", "planning.planner_configs.C.domain_min_radius",
         "domain_min_radius (2 rad) exceeds domain_radius (1.5 rad"),
        ("planning:\n", "planning:\n  planning_pipelines: {pipeline_names: [chomp]}\n",
         "planning.planning_pipelines.pipeline_names", "pipeline 'ompl', which pipeline_names does not load"),
        ("{planning_attempts: 10,", "{planning_pipeline: chomp, planning_attempts: 10,",
         "planning.plan_request_params.planning_pipeline", "pipeline 'chomp' cannot be used (this build lacks it)"),
        ("regions:\n", "frames:\n  a: {parent: b, transform: {xyz: [0, 0, 0]}}\n"
         "  b: {parent: a, transform: {xyz: [0, 0, 0]}}\nregions:\n", "frames.a.parent",
         "frames form a cycle: a -> b -> a"),
        ("description: SO-101 picks", 'description: "x\\ud800" #', "description", "lone surrogate"),
    ],
)
def test_values_that_crashed_deep_or_run(tmp_path: Path, old: str, new: str, path: str, words: str) -> None:
    task = task_with(tmp_path, old, new)
    code, diags, _ = validate(str(task))
    assert code == 2
    hits = [d for d in diags if d["path"] == path and words in str(d["message"])]
    assert hits, diags


@pytest.mark.parametrize(
    ("content", "words"),
    [
        (b"root:x:0:0:root:/root:/bin/bash\n", "not a valid STL"),
        (b"", "empty"),
        (b"solid x\nendsolid x\n", "without vertices"),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\n", "flat"),
        (b"DIR", "is a directory"),
    ],
)
def test_mesh_objects_are_checked_in_plain_validate(tmp_path: Path, content: bytes, words: str) -> None:
    suffix = ".obj" if content.startswith(b"v ") else ".stl"
    mesh = tmp_path / f"m{suffix}"
    if content == b"DIR":
        mesh.mkdir()
    else:
        mesh.write_bytes(content)
    new = f"cube:\n    shape: mesh\n    file: m{suffix}\n    pose: {{xyz: [0.21, 0.0, 0.0125]}}\n    mass: 0.03\n  old:"
    task = task_with(tmp_path, "cube:\n    shape: box", new + "\n    shape: box")
    code, diags, _ = validate(str(task))
    assert code == 2
    assert any(d["path"] == "objects.cube.file" and words in str(d["message"]) for d in diags), diags


def test_a_mesh_that_is_a_mesh_passes(tmp_path: Path) -> None:
    from manipctl.spec.meshes import mesh_problem

    obj = tmp_path / "t.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n", encoding="utf-8")
    assert mesh_problem(obj) is None
    assert "unsupported mesh format" in str(mesh_problem(tmp_path / "t.dae"))


@pytest.mark.parametrize(
    ("scene", "words"),
    [
        ("/etc/passwd", "expected a mapping"),
        ("/dev/null", "is a device"),
        ("nan", "finite number"),
        ("two", "needs 3 dimensions"),
        ("type99", "unknown primitive type 99"),
    ],
)
def test_moveit_scene_contents_are_checked(tmp_path: Path, scene: str, words: str) -> None:
    box = ("world:\n  collision_objects:\n    - id: box\n      header: {{frame_id: world}}\n      primitives:\n"
           "        - type: {t}\n          dimensions: {d}\n      primitive_poses:\n"
           "        - position: [0.5, 0, 0.1]\n          orientation: [0, 0, 0, 1]\n")
    bodies = {"nan": box.format(t=1, d="[.nan, 0.1, 0.1]"), "two": box.format(t=1, d="[0.1, 0.1]"),
              "type99": box.format(t=99, d="[0.1, 0.1, 0.1]")}
    ref = scene
    if scene in bodies:
        (tmp_path / "scene.yaml").write_text(bodies[scene], encoding="utf-8")
        ref = "scene.yaml"
    task = task_with(tmp_path, "world: tabletop", f"world: {{moveit_scene: {ref}}}")
    code, diags, _ = validate(str(task))
    assert code == 2
    assert any(words in str(d["message"]) for d in diags), diags
    assert any(d["path"] == "world.moveit_scene" for d in diags), diags


def test_camera_size_is_bounded(tmp_path: Path) -> None:
    task = task_with(tmp_path, "regions:\n", "cameras:\n  big:\n    pose: {xyz: [0, 0, 1]}\n    width: 20000\n"
                     "    height: 20000\nregions:\n")
    code, diags, _ = validate(str(task))
    assert code == 2
    assert {d["path"] for d in diags} == {"cameras.big.width", "cameras.big.height"}


def test_run_seed_must_not_be_negative(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["run", str(ROOT / "tasks" / "pick_cube.yaml"), "--seed", "-1", "--no-log"])
    assert result.exit_code == 2
    assert "Traceback" not in result.output


def test_metadata_with_undecodable_file_name(tmp_path: Path) -> None:
    from manipctl.record.writer import LogWriter

    target = tmp_path / "log.mcap"
    w = LogWriter(target)
    w.metadata("manipctl.run", {"task_file": os.fsdecode(b"/tmp/t\xff.yaml")})
    w.finish()
    assert b"/tmp/t\\xff.yaml" in target.read_bytes()


# --- 4. --log targets -------------------------------------------------------------------------------------------


def run_cli(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(app, ["run", *args])
    assert "Traceback" not in result.output, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    return result.exit_code, result.output


@pytest.mark.parametrize("target", ["/dev/null", "/dev/full", "DIR", "", "TASK", "TEXT", "LONG", "PARTDIR"])
def test_log_targets_are_refused_before_the_run(tmp_path: Path, target: str) -> None:
    task = tmp_path / "t.yaml"
    task.write_text(PICK, encoding="utf-8")
    (tmp_path / "d").mkdir()
    (tmp_path / "notes.txt").write_text("keep me", encoding="utf-8")
    (tmp_path / "x.mcap.part").mkdir()
    log = {"DIR": str(tmp_path / "d"), "TASK": str(task), "TEXT": str(tmp_path / "notes.txt"),
           "LONG": str(tmp_path / ("l" * 300)), "PARTDIR": str(tmp_path / "x.mcap")}.get(target, target)
    code, out = run_cli(str(task), "--log", log, "--no-progress")
    assert code == 2, out
    assert "--log" in out and "simulated" not in out
    assert task.read_text(encoding="utf-8") == PICK
    assert (tmp_path / "notes.txt").read_text(encoding="utf-8") == "keep me"
    assert Path("/dev/null").is_char_device()


def test_log_target_problem_accepts_new_files_and_previous_logs(tmp_path: Path) -> None:
    from manipctl.record.writer import MCAP_MAGIC, log_target_problem

    assert log_target_problem(tmp_path / "new.mcap") is None
    assert log_target_problem(tmp_path / "sub" / "dir" / "new.mcap") is None
    old = tmp_path / "old.mcap"
    old.write_bytes(MCAP_MAGIC + b"rest")
    assert log_target_problem(old) is None
    assert "NUL" in str(log_target_problem(Path("a\x00b")))
    (tmp_path / "dangling.mcap").symlink_to(tmp_path / "nowhere")
    assert "symbolic link" in str(log_target_problem(tmp_path / "dangling.mcap"))
    (tmp_path / "file").write_text("x", encoding="utf-8")
    assert "not a directory" in str(log_target_problem(tmp_path / "file" / "x.mcap")).lower()


def test_a_full_disk_keeps_the_part_and_says_where(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import errno as errno_

    from manipctl.record import writer as W
    from manipctl.record.reader import read_log

    target = tmp_path / "log.mcap"
    w = W.LogWriter(target, chunk_size=1024)
    written = {"n": 0}
    real_write = os.write

    def limited(fd: int, data: bytes | memoryview) -> int:
        if written["n"] + len(data) > 20_000:
            raise OSError(errno_.EFBIG, "File too large")
        written["n"] += len(data)
        return real_write(fd, data)

    monkeypatch.setattr(W.os, "write", limited)
    with pytest.raises(W.LogWriteError, match=r"File too large.*log\.mcap\.part"):
        for i in range(10_000):
            w.message("/log", i, {"timestamp": {"sec": 0, "nsec": i}, "level": 2, "message": "m" * 50,
                                  "name": "x", "file": "", "line": 0})
            if i % 10 == 0:
                w.flush()
    w.message("/log", 0, {"message": "ignored"})  # a broken log writes nothing more
    assert w.finish() == target.with_name("log.mcap.part")
    assert not target.exists()
    monkeypatch.setattr(W.os, "write", real_write)
    log = read_log(target.with_name("log.mcap.part"))
    assert log.topic("/log")  # what was written before the disk filled is readable


# --- 5. hangs and runaway cost --------------------------------------------------------------------------------------


def test_eef_step_has_a_lower_bound(tmp_path: Path) -> None:
    task = task_with(tmp_path, "  - name: open\n", "  - cartesian: {waypoints: [{xyz: [0.2, 0, 0.1]}], "
                     "eef_step: 1.0e-9}\n  - name: open\n")
    code, diags, _ = validate(str(task))
    assert code == 2
    assert [d["path"] for d in diags] == ["steps[1].cartesian.eef_step"], diags


def test_cartesian_path_caps_its_interpolated_states() -> None:
    import numpy as np
    import pinocchio as pin

    from manipctl.planning.cartesian import MAX_CARTESIAN_STEPS, CartesianFailure, cartesian_path
    from manipctl.robot.model import RobotModel
    from manipctl.spec.description import load_description

    robot = RobotModel(load_description("panda"))
    group = robot.group("arm")
    q = robot.named_configuration("ready", robot.neutral())
    T = robot.fk(q)
    goal = pin.SE3(T.rotation, T.translation + np.array([0.0, 0.0, 20.0]))
    result = cartesian_path(robot, group, q, [goal], eef_step=1e-4)
    assert isinstance(result, CartesianFailure) and result.fraction == 0.0
    assert f"more than {MAX_CARTESIAN_STEPS}" in result.message


@pytest.mark.slow
def test_max_sim_time_fails_the_run_clearly(tmp_path: Path) -> None:
    task = tmp_path / "slow.yaml"
    task.write_text("name: slow\nrobot: panda\nworld: tabletop\nsteps:\n  - move: {joints: [0.0, -0.5, 0.0, -2.0, "
                    "0.0, 1.57, 0.785], max_velocity_scaling_factor: 0.0001}\n", encoding="utf-8")
    code, out = run_cli(str(task), "--no-log", "--no-progress", "--format", "json", "--max-sim-time", "60")
    assert code == 1, out
    data = json.loads(out[out.index("{"):])
    assert data["steps"][0]["status"] == "failed"
    assert "past the limit of 60 s" in data["steps"][0]["message"]
    assert "max_velocity_scaling_factor" in data["steps"][0]["message"]


@pytest.mark.slow
def test_a_motion_of_minutes_is_warned_about(tmp_path: Path) -> None:
    task = tmp_path / "slow.yaml"
    task.write_text("name: slow\nrobot: panda\nworld: tabletop\nsteps:\n  - move: {joints: [0.0, -0.5, 0.0, -2.0, "
                    "0.0, 1.57, 0.785], max_velocity_scaling_factor: 0.0015}\n", encoding="utf-8")
    code, out = run_cli(str(task), "--no-log", "--no-progress", "--format", "json")
    assert code == 0, out
    message = json.loads(out[out.index("{"):])["steps"][0]["message"]
    assert "warning: this motion lasts" in message and "velocity scaling 0.0015" in message, message


# --- 7. logs ---------------------------------------------------------------------------------------------------------

JOINT_GOAL = ROOT / "tasks" / "joint_goal.yaml"


@pytest.fixture(scope="module")
def joint_goal_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from manipctl.interpreter import RunOptions
    from manipctl.record.recorder import record_run

    path = tmp_path_factory.mktemp("logs") / "joint_goal.mcap"
    report, _ = record_run(JOINT_GOAL, path, RunOptions())
    assert report.status == "succeeded"
    return path


def record_offsets(data: bytes) -> list[tuple[int, int]]:
    """(offset, opcode) of every top-level record of an intact MCAP file."""
    out, pos = [], 8
    while pos < len(data) - 8:
        out.append((pos, data[pos]))
        pos += 9 + int.from_bytes(data[pos + 1 : pos + 9], "little")
    return out


@pytest.mark.parametrize("which", ["first_chunk", "middle_chunk", "attachment"])
def test_one_damaged_length_field_skips_only_that_record(joint_goal_log: Path, tmp_path: Path, which: str) -> None:
    from manipctl.record import schemas as S
    from manipctl.record.reader import read_log

    data = bytearray(joint_goal_log.read_bytes())
    records = record_offsets(bytes(data))
    chunks = [o for o, op in records if op == 0x06]
    offset = {"first_chunk": chunks[0], "middle_chunk": chunks[len(chunks) // 2],
              "attachment": next(o for o, op in records if op == 0x09)}[which]
    opcode = data[offset]
    data[offset + 1 : offset + 9] = (2**63 - 1).to_bytes(8, "little")
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    good, log = read_log(joint_goal_log), read_log(bad)
    assert any("damaged length field" in d.message and d.offset == offset for d in log.damage), log.damage
    assert log.topic(S.TOPIC_RESULT), "the records after the damaged one were lost"
    assert log.info == good.info
    lost_attachments = set(good.attachments) - set(log.attachments)
    assert len(lost_attachments) == (1 if opcode == 0x09 else 0)
    lost_states = len(good.topic(S.TOPIC_JOINT_STATES)) - len(log.topic(S.TOPIC_JOINT_STATES))
    assert (lost_states > 0) == (which == "middle_chunk")
    result = CliRunner().invoke(app, ["replay", str(bad)])
    assert result.exit_code == 0 and "Traceback" not in result.output
    assert "succeeded" in result.output


def test_a_summary_keeps_only_what_it_shows(joint_goal_log: Path) -> None:
    from manipctl.record import schemas as S
    from manipctl.record.reader import read_log
    from manipctl.record.replay import summarize

    full = read_log(joint_goal_log)
    light = read_log(joint_goal_log, keep=(S.TOPIC_STEPS, S.TOPIC_RESULT))
    assert summarize(light).to_json() == summarize(full).to_json()
    assert len(light.topic(S.TOPIC_JOINT_STATES)) == 1 < len(full.topic(S.TOPIC_JOINT_STATES))


def test_verify_of_a_log_without_metadata_is_exit_3_as_documented(joint_goal_log: Path, tmp_path: Path) -> None:
    data = bytearray(joint_goal_log.read_bytes())
    offset = next(o for o, op in record_offsets(bytes(data)) if op == 0x0C)  # the metadata record
    data[offset] = 0x7F  # an unknown opcode: the record is skipped
    bad = tmp_path / "nometa.mcap"
    bad.write_bytes(bytes(data))
    plain = CliRunner().invoke(app, ["replay", str(bad)])
    assert plain.exit_code == 0
    verify = CliRunner().invoke(app, ["replay", str(bad), "--verify"])
    assert verify.exit_code == 3 and "Traceback" not in verify.output
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "exit 3, with or without `--strict`, when the log is too damaged to re-simulate" in readme


MID_MOTION = """\
name: mid_motion
robot: panda
world: tabletop
seed: 0
steps:
  - name: slow
    move:
      joints: [0.0, -0.5, 0.0, -2.0, 0.0, 1.57, 0.785]
      max_velocity_scaling_factor: 0.02
      max_acceleration_scaling_factor: 0.02
  - name: back
    move:
      joints: [0.6, -0.2, 0.4, -1.6, 0.3, 1.9, 0.2]
      max_velocity_scaling_factor: 0.02
      max_acceleration_scaling_factor: 0.02
  - name: again
    move:
      joints: [0.0, -0.5, 0.0, -2.0, 0.0, 1.57, 0.785]
      max_velocity_scaling_factor: 0.02
      max_acceleration_scaling_factor: 0.02
"""
"""Slow moves, so that the run is still moving when the test has seen 30 states of the first one, however
slowly a loaded machine lets the test read the growing log (one move alone finished first at load ~6)."""


@pytest.mark.slow
@pytest.mark.parametrize("sig", [15, 2])
def test_a_log_finished_after_a_signal_mid_motion_verifies(tmp_path: Path, sig: int) -> None:
    import subprocess
    import sys
    import time

    from manipctl.record import schemas as S
    from manipctl.record.reader import read_log
    from manipctl.record.replay import verify

    task = tmp_path / "mid.yaml"
    task.write_text(MID_MOTION, encoding="utf-8")
    path = tmp_path / "run.mcap"
    part = path.with_name("run.mcap.part")
    env = {k: v for k, v in os.environ.items() if k != "PYTEST_CURRENT_TEST"}
    proc = subprocess.Popen([sys.executable, "-m", "manipctl", "run", str(task), "--log", str(path), "--no-progress"],
                            cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline:
            assert proc.poll() is None
            try:
                seen = read_log(part) if part.exists() else None
            except Exception:
                seen = None
            if seen is not None and seen.topic(S.TOPIC_TRAJECTORY):
                t0 = seen.topic(S.TOPIC_TRAJECTORY)[0].log_time
                if sum(m.log_time > t0 for m in seen.topic(S.TOPIC_JOINT_STATES)) >= 30:
                    break
            time.sleep(0.05)
        os.kill(proc.pid, sig)
        assert proc.wait(60) in (130, 143)
    finally:
        if proc.poll() is None:
            proc.kill()
    log = read_log(path)
    assert log.intact and log.topic(S.TOPIC_RESULT)[-1].data["status"] == "interrupted"
    result = verify(log)
    assert result.passed, result.lines()
    assert result.samples == len(log.topic(S.TOPIC_JOINT_STATES))
    assert any("verified up to its last logged state" in n for n in result.notes)


# --- 6. silent mis-reads ---------------------------------------------------------------------------------------------

PANDA = (ROOT / "robots" / "panda" / "robot.yaml").read_text(encoding="utf-8")


def panda_with(tmp_path: Path, old: str, new: str) -> Path:
    assert old in PANDA, old
    d = tmp_path / "panda"
    d.mkdir()
    path = d / "robot.yaml"
    path.write_text(PANDA.replace(old, new), encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("old", "new", "path", "words"),
    [
        ("  gravity_compensation: true", "  gravity_compensation: no", "simulation.gravity_compensation",
         "expected true or false"),
        ("  gravity_compensation: true", "  gravity_compensation: 1", "simulation.gravity_compensation",
         "expected true or false"),
        ("  approach_axis: [0.0, 0.0, 1.0]", "  approach_axis: [0.0, 0.0, 0.0]", "tcp", "zero vector"),
        ("  closing_axis: [0.0, 1.0, 0.0]", "  closing_axis: [0.0, 0.0, 1.0]", "tcp", "perpendicular"),
        ("base_link: panda_link0", "base_link: panda_link3", "base_link", "not the URDF's root link"),
        ("  joints: [panda_finger_joint1]", "  joints: [panda_joint1]", "gripper.joints[0]",
         "not in the gripper group 'hand'"),
        ("table: [[0.0, 0.0], [0.04, 0.08]]", "table: [[0.0, 0.0], [0.09, 0.08]]", "gripper.width.table[1][0]",
         "outside the limits of panda_finger_joint1"),
        ("table: [[0.0, 0.0], [0.04, 0.08]]", "table: [[0.0, -0.01], [0.04, 0.08]]", "gripper.width",
         "cannot be negative"),
        ("joint_limits:\n", "joint_limits:\n  panda_joint8: {has_velocity_limits: true, max_velocity: 1.0}\n",
         "joint_limits.panda_joint8", "it has no limits to set"),
    ],
)
def test_robot_mis_reads(tmp_path: Path, old: str, new: str, path: str, words: str) -> None:
    robot = panda_with(tmp_path, old, new)
    code, diags, _ = validate(str(robot))
    assert code == 2
    assert any(d["path"] == path and words in str(d["message"]) for d in diags), diags


def test_strict_booleans_in_every_model() -> None:
    """No model field takes a lax `bool` (which reads `no`, `off`, `y`, `0` and `1`): each is StrictBool."""
    import typing

    import pydantic

    import manipctl.steps.registry  # noqa: F401  (imports every step model)
    from manipctl.spec import moveit_scene, planning, robot, scene, task  # noqa: F401
    from manipctl.spec.base import Model

    def lax(annotation: object, metadata: list[object]) -> bool:
        if annotation is bool:
            return not any(isinstance(m, pydantic.Strict) for m in metadata)
        origin = typing.get_origin(annotation)
        if origin is typing.Annotated:
            inner, *meta = typing.get_args(annotation)
            return lax(inner, [*metadata, *meta])
        return any(lax(a, []) for a in typing.get_args(annotation))

    seen, todo, found = set(), [Model], []
    while todo:
        cls = todo.pop()
        for sub in cls.__subclasses__():
            if sub not in seen:
                seen.add(sub)
                todo.append(sub)
                for name, info in sub.model_fields.items():
                    if lax(info.annotation, list(info.metadata)):
                        found.append(f"{sub.__name__}.{name}")
    assert len(seen) > 30 and not found, found


def test_approach_axis_is_normalized() -> None:
    from manipctl.spec.robot import Tcp

    tcp = Tcp.model_validate({"link": "x", "approach_axis": [0.0, 0.0, 2.0], "closing_axis": [0.0, 3.0, 0.0]})
    assert tcp.approach_axis == (0.0, 0.0, 1.0) and tcp.closing_axis == (0.0, 1.0, 0.0)


@pytest.mark.parametrize(
    ("old", "new", "path", "words"),
    [
        ("    color: [0.9, 0.3, 0.1, 1.0]", "    color: [5, -3, 2, 9]", "objects.cube.color[0]", "less than or equal"),
        ("pose: {xyz: [0.21, 0.0, 0.0125]}", "pose: {xyz: [1.0e308, 0.0, 0.0125]}", "objects.cube.pose.xyz",
         "bounded to the world"),
        ("  - name: open\n", "  - add_object: {name: cube, object: {shape: sphere, radius: 0.01, "
         "pose: {xyz: [0.3, 0, 0.1]}, mass: 0.01}}\n  - name: open\n", "steps[1].add_object.name", "already exists"),
    ],
)
def test_task_mis_reads(tmp_path: Path, old: str, new: str, path: str, words: str) -> None:
    task = task_with(tmp_path, old, new)
    code, diags, _ = validate(str(task))
    assert code == 2
    assert any(d["path"] == path and words in str(d["message"]) for d in diags), diags


def test_pick_detections_must_be_stored_before(tmp_path: Path) -> None:
    import yaml as pyyaml

    text = (ROOT / "tasks" / "panda_grasp_detect.yaml").read_text(encoding="utf-8")
    task = tmp_path / "t.yaml"

    data = pyyaml.safe_load(text)
    pick = next(i for i, s in enumerate(data["steps"]) if "pick" in s)
    data["steps"][pick]["pick"]["detections"] = "never_filled"
    data["steps"][pick]["pick"]["candidates"] = "detected"
    task.write_text(pyyaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    code, diags, _ = validate(str(task))
    assert code == 2
    assert [d["path"] for d in diags] == [f"steps[{pick}].pick.detections"], diags


def test_an_object_inside_another_is_refused_at_its_line(tmp_path: Path) -> None:
    task = task_with(tmp_path, "pose: {xyz: [0.21, 0.0, 0.0125]}", "pose: {xyz: [0.21, 0.0, 0.0]}")
    result = CliRunner().invoke(app, ["validate", str(task), "--deep", "--format", "json"])
    assert result.exit_code == 2, result.output
    diags = json.loads(result.stdout)
    assert any(d["path"] == "objects.cube.pose" and "12.5 mm inside 'table'" in d["message"] for d in diags), diags
    code, out = run_cli(str(task), "--no-log", "--no-progress")
    assert code == 2 and "12.5 mm inside 'table'" in out and f"{task.name}:{line_of(task, 'xyz: [0.21')}:" in out


def test_printable_escapes_what_no_terminal_can_print() -> None:
    from manipctl.spec.diagnostics import printable

    assert printable("x\ud800") == "x\\ud800"
    assert printable(os.fsdecode(b"t\xff.yaml")) == "t\\xff.yaml"
    assert printable("a\x00b") == "a\\x00b"
    assert printable("plain") == "plain"
