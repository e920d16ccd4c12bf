"""`manipctl validate --deep`: the kinematic dry run (manipctl/deep.py) and `manipctl bench validate`.

The failing cases are the files of tests/fixtures/deep/: each passes the plain validate and must fail the deep
one at an exact line:col with an exact message (distances recomputed here from the robot model). The shipped
tasks must pass, the dry run must compute the same targets and IK solutions as a run, and a plain validate
must not import the heavy libraries.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from manipctl.cli import app
from manipctl.spec.diagnostics import DiagnosticError
from manipctl.spec.loader import LoadedYaml, load_file

ROOT = Path(__file__).resolve().parents[1]
DEEP = ROOT / "tests" / "fixtures" / "deep"
TASKS = ROOT / "tasks"


def _panda_shoulder_and_reach() -> tuple[np.ndarray, float]:
    from manipctl.robot.kinematics import IkSolver
    from manipctl.robot.model import RobotModel
    from manipctl.spec.description import load_description

    model = RobotModel(load_description("panda"))
    solver = IkSolver(model)
    return solver.shoulder(model.neutral()), solver.reach()


def _out_of_reach(xyz: tuple[float, float, float]) -> str:
    shoulder, reach = _panda_shoulder_and_reach()
    distance = float(np.linalg.norm(np.asarray(xyz) - shoulder))
    assert distance > reach
    return f"target {distance:.3f} m from the shoulder of group 'arm', reach {reach:.3f} m"


def _far_pose(message: str) -> None:
    assert message == "no IK solution: " + _out_of_reach((1.2, 0.0, 0.3))


def _far_cube(message: str) -> None:
    # pre-grasp: 10 cm above the cube's center, top-down; a box has 4 grasp yaws
    expected = _out_of_reach((1.3, 0.0, 0.12))
    assert message == f"pre-grasp above 'cube': no IK solution: {expected} (4 grasp orientations tried)"


def _pose_in_box(message: str) -> None:
    head = re.fullmatch(
        r"no collision-free IK solution: (\d+) solution\(s\) found, all rejected as invalid \(in collision\); "
        r"e\.g\. (.+)",
        message,
    )
    assert head is not None, message
    assert int(head[1]) >= 1
    assert "panda_hand - box" in head[2]


def _joints_in_post(message: str) -> None:
    assert message.startswith("the joint goal is in collision: ")
    assert "panda_hand - post" in message


def _named_in_crate(message: str) -> None:
    assert message.startswith("named state 'home' is in collision: ")
    assert "panda_leftfinger - crate" in message and "panda_rightfinger - crate" in message


def _line_through_wall(message: str) -> None:
    m = re.fullmatch(
        r"Cartesian path feasible for ([\d.]+) % only \(min_fraction 95\.0 %\): "
        r"the state with the TCP at \[0\.3, ([-\d.]+), 0\.35\] m is in collision",
        message,
    )
    assert m is not None, message
    fraction, y_stop = float(m[1]) / 100.0, float(m[2])
    # the wall's near face is at y = 0.14 and the open hand reaches ~0.1 m to its side
    assert 0.0 < y_stop < 0.14
    # the line starts at y = -0.2 and is 0.4 m long: the fraction is how far the TCP got
    assert abs(fraction * 0.4 - (y_stop + 0.2)) < 0.01
    # ... which lies on the segment ending at waypoint 2 (offsets 0.2 -> 0.3 m), where the error points
    assert 0.2 < y_stop + 0.2 <= 0.3


# case -> (line, column, path, check of the message)
CASES: dict[str, tuple[int, int, str, Callable[[str], None]]] = {
    "far_pose": (8, 18, "steps[1].move.pose", _far_pose),
    "pose_in_box": (9, 18, "steps[0].move.pose", _pose_in_box),
    "joints_in_post": (9, 20, "steps[0].move.joints", _joints_in_post),
    "named_in_crate": (9, 11, "steps[0].move.named", _named_in_crate),
    "line_through_wall": (15, 11, "steps[1].cartesian.waypoints[2]", _line_through_wall),
    "far_cube": (11, 24, "steps[2].approach.object", _far_cube),
}


@pytest.fixture
def runner(monkeypatch: pytest.MonkeyPatch) -> CliRunner:
    monkeypatch.chdir(ROOT)
    return CliRunner()


def _no_traceback(output: str, exception: BaseException | None) -> None:
    assert "Traceback" not in output
    assert exception is None or isinstance(exception, SystemExit), repr(exception)


def test_the_fixtures_are_the_cases_and_pass_the_plain_validate(runner: CliRunner) -> None:
    assert {p.stem for p in DEEP.glob("*.yaml")} == set(CASES)
    result = runner.invoke(app, ["validate", str(DEEP.relative_to(ROOT))])
    _no_traceback(result.output, result.exception)
    assert result.exit_code == 0, result.output
    assert result.stdout.strip() == f"{len(CASES)} file(s) valid"


def test_every_case_fails_deep_at_its_value(runner: CliRunner) -> None:
    files = [str((DEEP / f"{name}.yaml").relative_to(ROOT)) for name in sorted(CASES)]
    result = runner.invoke(app, ["validate", "--deep", *files, "--format", "json"])
    _no_traceback(result.output, result.exception)
    assert result.exit_code == 2, result.output
    reported = json.loads(result.stdout)
    assert [d["file"] for d in reported] == files  # one diagnostic per file, in order
    for diag, name in zip(reported, sorted(CASES), strict=True):
        line, column, path, check = CASES[name]
        assert (diag["line"], diag["column"], diag["path"]) == (line, column, path), (name, diag)
        check(diag["message"])


@pytest.mark.parametrize("name", ["far_pose", "line_through_wall"])
def test_text_output_quotes_the_value(runner: CliRunner, name: str) -> None:
    rel = str((DEEP / f"{name}.yaml").relative_to(ROOT))
    result = runner.invoke(app, ["validate", rel, "--deep"])
    _no_traceback(result.output, result.exception)
    assert result.exit_code == 2
    assert result.stdout == ""
    line, column, path, check = CASES[name]
    lines = result.stderr.splitlines()
    head = f"{rel}:{line}:{column}: {path}: "
    assert lines[0].startswith(head), lines[0]
    check(lines[0][len(head) :])
    assert lines[1].startswith(f"{line:>5} | ")
    assert lines[2].index("^") == len(f"{line:>5} | ") + column - 1
    assert lines[-1] == "1 error(s) in 1 of 1 file(s)"


def test_shipped_files_pass_deep(runner: CliRunner) -> None:
    shipped = [p for d in ("tasks", "robots", "worlds") for p in (ROOT / d).rglob("*.yaml")]
    result = runner.invoke(app, ["validate", "--deep"])
    _no_traceback(result.output, result.exception)
    assert result.exit_code == 0, result.stderr
    assert result.stdout.strip() == f"{len(shipped)} file(s) valid"
    result = runner.invoke(app, ["validate", "--deep", "tests/good/every_step.yaml", "--format", "json"])
    assert result.exit_code == 0, result.stdout
    assert json.loads(result.stdout) == []


def test_the_pick_and_place_tasks_are_really_checked() -> None:
    from manipctl.deep import DeepSession, dry_run
    from manipctl.resolve import resolve_task

    session = DeepSession()
    for name in ("panda_pick_place", "pick_cube"):
        report = dry_run(resolve_task(TASKS / f"{name}.yaml"), session)
        assert report.findings == ()
        checks = {(c.at, c.check): c.status for c in report.checks}
        assert "failed" not in checks.values()
        assert checks[("steps[0].move", "joint_goal")] == "passed"
        # the look-ahead plans the whole sequence, as a run does: approach, descend, grasp (the cube attached
        # to the hand), retreat, place (the targets of planning.placement for the planned grasp, on the table),
        # release, retreat
        for step in ("2].approach", "3].descend", "5].retreat", "6].place", "8].retreat"):
            assert checks[(f"steps[{step}", "sequence")] == "passed"
        assert report.choices[0][0] == "steps[2].approach"
        assert checks[("steps[9].move", "joint_goal")] == "passed"


def test_relative_checks_after_a_simulated_step_are_skipped_not_guessed(tmp_path: Path) -> None:
    from manipctl.deep import dry_run
    from manipctl.resolve import resolve_task

    task = tmp_path / "after_pick.yaml"
    task.write_text(
        "name: after_pick\nrobot: panda\nworld: tabletop\n"
        "objects:\n  cube: {shape: box, size: [0.04, 0.04, 0.04], pose: {xyz: [0.5, 0.0, 0.02]}, mass: 0.05}\n"
        "steps:\n"
        "  - move: ready\n"
        "  - pick: {object: cube}\n"
        # 3 m sideways: impossible, but it starts wherever the simulated pick left the arm
        "  - cartesian: {relative: true, waypoints: [{xyz: [0.0, 3.0, 0.0]}]}\n"
        "  - move: {pose: {xyz: [1.2, 0.0, 0.3], orientation: top_down}}\n",
        encoding="utf-8",
    )
    report = dry_run(resolve_task(task))
    assert [(f.path, f.message.split(":")[0]) for f in report.findings] == [
        (("steps", 3, "move", "pose"), "no IK solution")
    ]
    statuses = [(c.at, c.status) for c in report.checks]
    assert ("steps[2].cartesian", "skipped") in statuses


def test_deep_checks_only_files_without_other_errors(runner: CliRunner, tmp_path: Path) -> None:
    task = tmp_path / "two_problems.yaml"
    task.write_text(
        "name: two_problems\nrobot: panda\nworld: tabletop\nsteps:\n"
        "  - move: {named: readdy}\n"
        "  - move: {pose: {xyz: [1.2, 0.0, 0.3], orientation: top_down}}\n",
        encoding="utf-8",
    )
    result = runner.invoke(app, ["validate", "--deep", str(task), "--format", "json"])
    _no_traceback(result.output, result.exception)
    assert result.exit_code == 2
    assert [(d["line"], d["path"]) for d in json.loads(result.stdout)] == [(5, "steps[0].move.named")]


def test_deep_results_are_deterministic() -> None:
    from manipctl.deep import DeepSession

    files = [DEEP / "pose_in_box.yaml", DEEP / "line_through_wall.yaml", TASKS / "panda_pick_place.yaml"]
    first = [DeepSession().check(f) for f in files]
    second = [DeepSession().check(f) for f in files]
    assert first == second
    assert first[0] and first[1] and not first[2]


def test_dry_run_targets_and_ik_match_a_run() -> None:
    """The dry run computes what RunContext computes: grasp poses, pose targets, IK budget and IK answers."""
    from manipctl import deep
    from manipctl.planning.sequence import SequenceFailure
    from manipctl.resolve import resolve_task
    from manipctl.runtime import RunContext
    from manipctl.spec.steps.approach import Approach
    from manipctl.spec.steps.move import Move

    # one implementation of targets, IK and lines: the dry run's is the run's, on another world and state
    assert type(deep._DryRun(resolve_task(TASKS / "cartesian_line.yaml"), deep.DeepSession()).kin) is type(
        RunContext(resolve_task(TASKS / "cartesian_line.yaml"), np.random.default_rng(0)).kin
    )

    # cartesian_line: the first IK query of the run and of the dry run draw the same seed
    resolved = resolve_task(TASKS / "cartesian_line.yaml")
    ctx = RunContext(resolved, np.random.default_rng(resolved.task.seed))
    dry = deep._DryRun(resolved, deep.DeepSession())
    assert dry.build_world()
    assert np.allclose(dry.q, ctx.q(), atol=1e-12)
    move = resolved.task.steps[0].body
    assert isinstance(move, Move) and move.pose is not None
    T_run, T_dry = ctx.pose_target(move.pose), dry.pose_target(move.pose)
    assert T_dry is not None and T_run.isApprox(T_dry, 1e-12)
    group = ctx.group(None)
    assert dry.kin.ik_options(group.name) == ctx.ik_options(group.name)
    ik = ctx.solve_ik(T_run, group)
    dry.at = ("steps", 0, "move")
    dry.step(dry.at, move)
    assert ik.success and np.allclose(dry.q, ik.q, atol=1e-9)

    # panda_pick_place: after `move: ready` (one plan seed drawn) the pre-grasp IK of the approach agrees too
    resolved = resolve_task(TASKS / "panda_pick_place.yaml")
    ctx = RunContext(resolved, np.random.default_rng(resolved.task.seed))
    dry = deep._DryRun(resolved, deep.DeepSession())
    assert dry.build_world()
    for i in (0, 1):
        dry.step(("steps", i, resolved.task.steps[i].kind), resolved.task.steps[i].body)
    ctx.next_seed()  # the joint-space plan of `move: ready`
    ctx.sim.set_configuration(dry.q)
    approach = resolved.task.steps[2].body
    assert isinstance(approach, Approach) and approach.object == "cube"
    run_candidates = ctx.grasp_candidates("cube", approach)
    dry_candidates = dry.grasp_candidates("cube", approach)
    assert dry_candidates is not None and len(dry_candidates) == len(run_candidates) == 4
    for a, b in zip(run_candidates, dry_candidates, strict=True):
        assert a.isApprox(b, 1e-9)
    # the approach is the look-ahead's choice in both
    ctx.state.step_index = 2
    ctx.allow_fingers("cube")
    planned = ctx.look_ahead()
    dry.step(("steps", 2, "approach"), approach)
    assert not isinstance(planned, SequenceFailure)
    q_goal = ctx.state.plan[2].q_goal
    assert q_goal is not None and np.allclose(dry.q, q_goal, atol=1e-9)


def test_plain_validate_imports_no_heavy_library() -> None:
    code = (
        "import sys\n"
        "from manipctl.cli import app\n"
        "try:\n"
        "    app(['validate'])\n"
        "except SystemExit as exc:\n"
        "    assert exc.code == 0, exc.code\n"
        "heavy = sorted(m for m in ('pinocchio', 'coal', 'ompl', 'mujoco', 'toppra') if m in sys.modules)\n"
        "print(','.join(heavy) or 'none')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "none", out.stdout + out.stderr


def _yaml_files() -> list[Path]:
    return sorted(p for d in ("tasks", "robots", "worlds", "tests") for p in (ROOT / d).rglob("*.yaml"))


def test_libyaml_and_python_parsers_load_the_same(monkeypatch: pytest.MonkeyPatch) -> None:
    """The loader parses with libyaml when it can: same data and positions, same diagnostics, on every file."""
    from manipctl.spec import loader

    if loader._FAST_LOADER is None:
        pytest.skip("PyYAML without libyaml")

    def load(path: Path) -> LoadedYaml | tuple[object, ...]:
        try:
            return load_file(path)
        except DiagnosticError as exc:
            return exc.diagnostics

    fast = {p: load(p) for p in _yaml_files()}
    monkeypatch.setattr(loader, "_FAST_LOADER", None)
    slow = {p: load(p) for p in _yaml_files()}
    assert len(fast) > 100
    for path, got in fast.items():
        want = slow[path]
        if isinstance(want, LoadedYaml):
            assert isinstance(got, LoadedYaml), path
            assert _same(got.data, want.data), path
            assert got.positions == want.positions, path
        else:
            assert got == want, path


def _same(a: object, b: object) -> bool:
    """Equal, with NaN equal to NaN."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def test_bench_validate_json(runner: CliRunner) -> None:
    result = runner.invoke(
        app, ["bench", "validate", "tasks/joint_goal.yaml", "--repeat", "2", "--deep-repeat", "1", "--format", "json"]
    )
    _no_traceback(result.output, result.exception)
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert set(out) == {"files", "repeat", "deep_repeat", "files_per_s", "deep_files_per_s"}
    assert (out["files"], out["repeat"], out["deep_repeat"]) == (1, 2, 1)
    assert out["files_per_s"] > 0 and out["deep_files_per_s"] > 0
