"""`manipctl replay`: summaries, verification by re-simulation, rendering, and damaged files."""

from __future__ import annotations

import json
import random
import re
import struct
from pathlib import Path

import pytest
from mcap.writer import Writer
from PIL import Image
from typer.testing import CliRunner

from manipctl.cli import app
from manipctl.errors import ExitCode
from manipctl.interpreter import RunOptions
from manipctl.record import schemas as S
from manipctl.record.commands import ReplayRequest, replay_log
from manipctl.record.reader import LogError, LogMessage, parse_log, read_log
from manipctl.record.recorder import RecordOptions, record_run
from manipctl.record.replay import summarize, verify

ROOT = Path(__file__).resolve().parents[1]
JOINT_GOAL = ROOT / "tasks" / "joint_goal.yaml"
PICK_PLACE = ROOT / "tasks" / "panda_pick_place.yaml"


@pytest.fixture(scope="module")
def joint_goal_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("replay") / "joint_goal.mcap"
    record_run(JOINT_GOAL, path, RunOptions(), RecordOptions(command_line=("manipctl", "run", "joint_goal")))
    return path


@pytest.fixture(scope="module")
def pick_place_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("replay") / "pick_place.mcap"
    report, _ = record_run(PICK_PLACE, path)
    assert report.status == "succeeded"
    return path


def test_summary_lists_steps_times_and_final_poses(pick_place_log: Path) -> None:
    result = CliRunner().invoke(app, ["replay", str(pick_place_log)])
    assert result.exit_code == 0, result.output
    out = result.output
    assert "task panda_pick_place, seed 0, succeeded" in out
    assert "mujoco 4.0.1" in out or "mujoco" in out
    assert "grasp#4" in out and "holding 'cube'" in out
    assert "check PASS: cube in bin" in out
    found = re.search(r"object cube: xyz \(([-0-9.]+), ([-0-9.]+), ([-0-9.]+)\)", out)
    assert found is not None, out
    xyz = [float(v) for v in found.groups()]
    # the bin region: center (0.5, 0.25, 0.02), size 0.12 x 0.12 x 0.06
    assert abs(xyz[0] - 0.5) <= 0.06 and abs(xyz[1] - 0.25) <= 0.06 and abs(xyz[2] - 0.02) <= 0.005


def test_json_mirrors_run_json(pick_place_log: Path, tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["replay", str(pick_place_log), "--format", "json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    run_keys = {"task", "status", "seed", "log", "steps", "checks", "objects", "contacts"}
    assert run_keys <= set(data)
    assert data["status"] == "succeeded" and data["seed"] == 0 and data["complete"] is True
    assert [s["type"] for s in data["steps"]][:3] == ["move", "gripper", "approach"]
    assert set(data["steps"][0]) == {"name", "type", "status", "planning_s", "exec_s", "message"}
    assert data["steps"][0]["planning_s"] is None  # no wall clock in a deterministic log
    assert data["objects"]["cube"]["xyz"] == pytest.approx([0.5, 0.25, 0.02], abs=0.01)


def test_verify_reproduces_the_run_exactly(pick_place_log: Path) -> None:
    log = read_log(pick_place_log)
    result = verify(log)
    assert result.passed, result.lines()
    # every logged state was re-simulated and compared
    assert result.samples == len(log.messages[S.TOPIC_JOINT_STATES]) and result.commands > 10
    # the same code and versions give bit-identical states
    assert result.max_joint_deviation == 0.0 and result.max_object_deviation == 0.0
    assert result.final_object_deviation == 0.0 and result.final_object_angle == 0.0


def test_verify_detects_a_state_that_differs(joint_goal_log: Path) -> None:
    log = read_log(joint_goal_log)
    states = log.messages[S.TOPIC_JOINT_STATES]
    k = len(states) // 2
    data = json.loads(json.dumps(states[k].data))
    data["joints"][3]["position"] += 0.01
    states[k] = LogMessage(states[k].topic, states[k].log_time, data)
    result = verify(log)
    assert not result.passed
    assert result.max_joint_deviation == pytest.approx(0.01, rel=1e-6)


def test_verify_cli_exit_codes(joint_goal_log: Path) -> None:
    ok = CliRunner().invoke(app, ["replay", str(joint_goal_log), "--verify", "--format", "json"])
    assert ok.exit_code == 0, ok.output
    verdict = json.loads(ok.output)["verify"]
    assert verdict["passed"] is True and verdict["max_joint_deviation"] == 0.0


def test_verify_a_cut_log_checks_its_intact_part(joint_goal_log: Path, tmp_path: Path) -> None:
    data = joint_goal_log.read_bytes()
    cut = tmp_path / "cut.mcap.part"
    cut.write_bytes(data[: int(len(data) * 0.7)])
    log = read_log(cut)
    assert not log.complete
    result = verify(log)
    assert result.passed and 0 < result.samples < len(read_log(joint_goal_log).topic(S.TOPIC_JOINT_STATES))
    assert any("intact part" in n for n in result.notes)


def test_render_png_video_and_plot(joint_goal_log: Path, tmp_path: Path) -> None:
    png, video, plot = tmp_path / "f.png", tmp_path / "v.mp4", tmp_path / "j.png"
    outcome = replay_log(joint_goal_log, ReplayRequest(png=png, video=video, plot=plot, fps=5, width=320,
                                                       height=240))
    assert outcome.code == 0, outcome.error
    with Image.open(png) as im:
        assert im.size == (320, 240)
        pixels = im.convert("RGB").getcolors(maxcolors=1 << 20)
        assert pixels is not None and len(pixels) > 20  # a picture, not a blank frame
    head = video.read_bytes()[:12]
    assert head[4:8] == b"ftyp"
    assert any(line.startswith("video: ") and line.endswith(" frames at 5 fps") for line in outcome.lines)
    with Image.open(plot) as im:
        assert im.size[0] > 600


def test_run_video_and_default_log_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    result = CliRunner().invoke(app, ["run", str(JOINT_GOAL), "--no-progress", "--video", "v.mp4"])
    assert result.exit_code == 0, result.output
    logs = list((tmp_path / "runs").glob("joint_goal-*.mcap"))
    assert len(logs) == 1
    assert f"log: {Path('runs') / logs[0].name}" in result.output
    assert (tmp_path / "v.mp4").stat().st_size > 1000


# --- damaged and foreign files -------------------------------------------------------------------------------
def _foreign_mcap(path: Path) -> None:
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="someone else")
        sid = w.register_schema("x", "jsonschema", b"{}")
        cid = w.register_channel("/x", "json", sid)
        w.add_message(cid, 1, b"{}", 1)
        w.finish()  # type: ignore[no-untyped-call]


def test_not_a_manipctl_log_exits_2_with_a_message(tmp_path: Path) -> None:
    cases = {"empty.mcap": b"", "seven.mcap": b"\x89MCAP0\r", "text.mcap": b"name: joint_goal\n" * 20}
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
    _foreign_mcap(tmp_path / "foreign.mcap")
    cases["foreign.mcap"] = b""
    runner = CliRunner()
    for name in [*cases, "missing.mcap"]:
        result = runner.invoke(app, ["replay", str(tmp_path / name), "--verify"])
        assert result.exit_code == ExitCode.INVALID_INPUT, (name, result.output)
        assert "Traceback" not in result.output and "error:" in result.output
        assert result.exception is None or isinstance(result.exception, SystemExit)
    assert "not a manipctl log" in runner.invoke(app, ["replay", str(tmp_path / "foreign.mcap")]).output
    assert "empty file" in runner.invoke(app, ["replay", str(tmp_path / "empty.mcap")]).output


def test_truncated_logs_replay_what_is_intact(joint_goal_log: Path, tmp_path: Path) -> None:
    data = joint_goal_log.read_bytes()
    offsets = sorted({*range(0, 200, 13), *range(200, len(data), len(data) // 40), len(data) - 1, len(data) - 9})
    path = tmp_path / "cut.mcap"
    shown = 0
    for n in offsets:
        path.write_bytes(data[:n])
        outcome = replay_log(path, ReplayRequest())
        strict = replay_log(path, ReplayRequest(strict=True))
        if outcome.code == ExitCode.INVALID_INPUT:
            # nothing to replay before the header is complete
            assert n < 100 and strict.code == ExitCode.INVALID_INPUT and outcome.error
            continue
        assert outcome.code == 0 and outcome.warnings, n
        assert strict.code == ExitCode.DAMAGED_LOG, n
        shown += 1
    assert shown > 35


def test_bit_flips_are_detected_and_never_crash(joint_goal_log: Path, tmp_path: Path) -> None:
    data = joint_goal_log.read_bytes()
    rng = random.Random(7)
    path = tmp_path / "flipped.mcap"
    positions = [rng.randrange(len(data)) for _ in range(60)] + [0, 9, 30, len(data) - 1, len(data) - 20]
    crc_noticed = 0
    for pos in positions:
        damaged = bytearray(data)
        damaged[pos] ^= 1 << rng.randrange(8)
        path.write_bytes(bytes(damaged))
        outcome = replay_log(path, ReplayRequest())
        assert outcome.code in (0, ExitCode.INVALID_INPUT), pos
        # every single flipped bit is noticed: a CRC, the framing or the magic catches it
        assert outcome.warnings or outcome.code == ExitCode.INVALID_INPUT, pos
        crc_noticed += any("CRC" in w for w in outcome.warnings)
        assert replay_log(path, ReplayRequest(strict=True)).code in (ExitCode.INVALID_INPUT, ExitCode.DAMAGED_LOG)
    assert crc_noticed > 40


def test_a_damaged_chunk_is_skipped_and_reading_goes_on(joint_goal_log: Path) -> None:
    data = bytearray(joint_goal_log.read_bytes())
    intact = parse_log(bytes(data), joint_goal_log)
    # find the second chunk record (opcode 0x06) by walking the framing, and flip a bit inside its payload
    pos, chunks = 8, []
    while pos < len(data):
        opcode, length = data[pos], struct.unpack_from("<Q", data, pos + 1)[0]
        if opcode == 0x06:
            chunks.append((pos, length))
        if opcode == 0x0F:
            break
        pos += 9 + length
    start, length = chunks[1]
    data[start + 9 + length - 10] ^= 0x10
    log = parse_log(bytes(data), joint_goal_log)
    n_intact = len(intact.topic(S.TOPIC_JOINT_STATES))
    n_damaged = len(log.topic(S.TOPIC_JOINT_STATES))
    assert 0 < n_damaged < n_intact
    # messages after the damaged chunk are still read
    assert log.topic(S.TOPIC_RESULT) and log.topic(S.TOPIC_JOINT_STATES)[-1].log_time == \
        intact.topic(S.TOPIC_JOINT_STATES)[-1].log_time
    assert any("chunk" in d.message for d in log.damage)
    summary = summarize(log)
    assert summary.status == "succeeded" and summary.warnings


def test_parse_log_error_messages(tmp_path: Path) -> None:
    with pytest.raises(LogError, match="no such file"):
        read_log(tmp_path / "nothing.mcap")
    with pytest.raises(LogError, match="not an MCAP file"):
        parse_log(b"PK\x03\x04" * 10, tmp_path / "x.zip")


def test_verify_stops_at_a_scene_rebuild_and_says_so(tmp_path: Path) -> None:
    task = tmp_path / "add.yaml"
    task.write_text(JOINT_GOAL.read_text().replace(
        "  - name: home\n",
        "  - add_object:\n      name: box2\n      object: {shape: box, size: [0.05, 0.05, 0.05], "
        "pose: {xyz: [0.6, -0.3, 0.025]}, mass: 0.1}\n  - name: home\n"))
    path = tmp_path / "add.mcap"
    report, _ = record_run(task, path)
    assert report.status == "succeeded"
    log = read_log(path)
    assert [m.data["op"] for m in log.topic(S.TOPIC_COMMANDS)][-2:] == ["rebuild", "execute"]
    assert len(log.topic(S.TOPIC_SCENE)) == 2
    result = verify(log)
    assert result.partial and result.passed and result.final_object_deviation is None
    assert any("rebuilt" in n for n in result.notes)
