"""The `manipctl` command line. Commands are thin: they call library functions and map errors to exit codes."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Annotated, Any, Literal, Protocol, TypeVar

import typer

from manipctl.errors import ExitCode, UserError
from manipctl.spec.diagnostics import Diagnostic, DiagnosticError, printable, render

app = typer.Typer(
    name="manipctl",
    help="Robot manipulation from a YAML task file: validate, plan, simulate, log, replay.",
    rich_markup_mode="rich",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
bench_app = typer.Typer(help="Benchmarks (JSON with --format json).", no_args_is_help=True)
app.add_typer(bench_app, name="bench")
robot_app = typer.Typer(help="Write a robot.yaml: from a MoveIt config package, or from a bare URDF.",
                        no_args_is_help=True)
app.add_typer(robot_app, name="robot")

Format = Literal["text", "json"]
F = TypeVar("F", bound=Callable[..., Any])


def fail(message: str, code: ExitCode = ExitCode.INVALID_INPUT) -> typer.Exit:
    """Print a user-facing error to stderr and return the Exit to raise."""
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    return typer.Exit(int(code))


def error_json(code: int, kind: str, message: str, diagnostics: Sequence[Diagnostic] = ()) -> dict[str, object]:
    """The one JSON shape of an error, for every command's `--format json`:
    `{"error": {"exit_code", "kind", "message", "diagnostics": [{file, line, column, path, message}, ...]}}`."""
    return {"error": {"exit_code": int(code), "kind": kind, "message": message,
                      "diagnostics": [d.as_dict() for d in diagnostics]}}


def guarded(fn: Callable[[], int], fmt: str = "text") -> int:
    """Run a command body, mapping user errors to exit 2 (no traceback) and interrupts to 130.

    The message goes to stderr; with `fmt` json, stdout also gets it as `error_json`."""
    try:
        return fn()
    except DiagnosticError as exc:
        typer.echo(render(exc.diagnostics, "text"), err=True)
        if fmt == "json":
            first = exc.diagnostics[0]
            print_json(error_json(ExitCode.INVALID_INPUT, "invalid_input",
                                  f"{len(exc.diagnostics)} error(s), first: {first.file}:{first.line}:{first.column}: "
                                  f"{first.message}", exc.diagnostics))
        return int(ExitCode.INVALID_INPUT)
    except UserError as exc:
        typer.secho(f"error: {exc}", fg=typer.colors.RED, err=True)
        if fmt == "json":
            print_json(error_json(ExitCode.INVALID_INPUT, "invalid_input", str(exc)))
        return int(ExitCode.INVALID_INPUT)
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        if fmt == "json":
            print_json(error_json(ExitCode.INTERRUPTED, "interrupted", "interrupted"))
        return int(ExitCode.INTERRUPTED)


def text_or_json(fmt: str) -> None:
    """Refuse a `--format` other than text or json (exit 2)."""
    if fmt not in ("text", "json"):
        raise fail(f"unknown format '{fmt}': use text or json")


class _Written(Protocol):
    def to_json(self) -> dict[str, object]: ...
    def summary(self) -> str: ...


def print_written(written: _Written, fmt: str) -> None:
    """What `robot import` / `robot init` wrote: JSON, or its text summary."""
    if fmt == "json":
        print_json(written.to_json())
    else:
        typer.echo(written.summary())


def print_json(obj: object) -> None:
    typer.echo(json.dumps(obj, indent=2))


@app.command()
def validate(
    paths: Annotated[
        list[Path] | None,
        typer.Argument(help="Task, robot or world files or directories (default: tasks/ robots/ worlds/)."),
    ] = None,
    fmt: Annotated[str, typer.Option("--format", help="Output format: text, json or github (annotations).")] = "text",
    deep: Annotated[
        bool,
        typer.Option("--deep", help="Also dry-run the kinematics of valid tasks: IK, joint goals, lines, grasps."),
    ] = False,
) -> None:
    """Check task, robot and world files; report every error as file:line:col.

    With --deep, valid task files also get a kinematic dry run (robot model and collision world, no
    simulation): named states and joint goals collision-free, pose targets and grasps with a collision-free
    IK solution, straight lines reaching their min_fraction.

    Example: manipctl validate tasks/pick_cube.yaml --format github
    """
    from manipctl.spec.validate import validate_paths

    if fmt not in ("text", "json", "github"):
        raise fail(f"unknown format '{fmt}': use text, json or github")

    def body() -> int:
        if deep:
            from manipctl.deep import validate_deep  # pinocchio and coal: only for --deep

            report = validate_deep(paths or [])
        else:
            report = validate_paths(paths or [])
        if fmt == "json":
            print_json([d.as_dict() for d in [*report.diagnostics, *report.warnings]])
        else:
            shown = [*report.diagnostics, *report.warnings]
            if shown:
                typer.echo(render(shown, "github" if fmt == "github" else "text"), err=fmt == "text")
        if fmt == "text":
            n = len(report.files)
            if report.diagnostics:
                typer.echo(f"{len(report.diagnostics)} error(s) in {report.failed_files} of {n} file(s)", err=True)
            else:
                typer.echo(f"{n} file(s) valid")
        return int(ExitCode.INVALID_INPUT if report.diagnostics else ExitCode.OK)

    raise typer.Exit(guarded(body))


@app.command()
def schema(
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Write the schema to this file.")] = None,
    kind: Annotated[str, typer.Option("--kind", help="Which file format: task, world, robot or sweep.")] = "task",
) -> None:
    """Print the JSON Schema (draft-07) of the task file (or of world / robot files), for editor completion.

    Example: manipctl schema --output schema/task.schema.json
    """
    from manipctl.spec.schema import SCHEMAS, schema_text

    if kind not in SCHEMAS:
        raise fail(f"unknown kind '{kind}': use one of {', '.join(SCHEMAS)}")
    text = schema_text(kind)
    if output is None:
        typer.echo(text, nl=False)
    else:
        output.parent.mkdir(parents=True, exist_ok=True)
        output.write_text(text, encoding="utf-8")
        typer.echo(f"wrote {output}")


@app.command()
def steps(
    fmt: Annotated[str, typer.Option("--format", help="text, json or markdown (the README's table).")] = "text",
) -> None:
    """List the step types a task file can use, each with its one-line description.

    Example: manipctl steps --format markdown
    """
    from manipctl.spec.steps.registry import STEPS, markdown_table

    rows = [(name, spec.summary) for name, spec in STEPS.items()]
    if fmt == "json":
        print_json([{"type": n, "summary": s} for n, s in rows])
        return
    if fmt == "markdown":
        typer.echo(markdown_table(), nl=False)
        return
    width = max(len(n) for n, _ in rows)
    for name, summary in rows:
        typer.echo(f"{name:<{width}}  {summary}")


@app.command()
def robots(
    fmt: Annotated[str, typer.Option("--format", help="text or json.")] = "text",
) -> None:
    """List the robots under robots/ with their groups and named states.

    Example: manipctl robots --format json
    """
    from manipctl.spec.description import load_description
    from manipctl.spec.resources import available_robots

    def body() -> int:
        descs = [load_description(name) for name in available_robots()]
        if fmt == "json":
            print_json(
                [
                    {
                        "name": d.name,
                        "description": d.config.description,
                        "groups": {g: list(j) for g, j in d.groups.items()},
                        "named_states": {s: v.group for s, v in d.named_states.items()},
                        "tcp": d.config.tcp.link,
                    }
                    for d in descs
                ]
            )
            return 0
        for d in descs:
            typer.echo(f"{d.name}: {d.config.description or ''}")
            for g, joints in d.groups.items():
                typer.echo(f"  group {g}: {', '.join(joints)}")
            typer.echo(f"  named states: {', '.join(f'{s} ({v.group})' for s, v in d.named_states.items())}")
            typer.echo(f"  tcp: {d.config.tcp.link}")
        return 0

    raise typer.Exit(guarded(body, fmt))


@bench_app.command("timing")
def bench_timing(
    samples: Annotated[
        int, typer.Option("--samples", min=1, help="Random straight segments (and as many polylines).")
    ] = 100,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the random segments.")] = 0,
    robot: Annotated[str, typer.Option("--robot", help="Robot name (robots/<name>/robot.yaml).")] = "panda",
    fmt: Annotated[str, typer.Option("--format", help="text or json.")] = "text",
) -> None:
    """Time random straight joint-space segments with toppra against the closed-form optimum; limit overshoot.

    Example: manipctl bench timing --samples 200 --seed 1 --format json
    """
    from manipctl.bench.timing import format_timing_bench, run_timing_bench

    def body() -> int:
        result = run_timing_bench(robot, samples, seed)
        if fmt == "json":
            print_json(result)
        else:
            typer.echo(format_timing_bench(result))
        return 0

    raise typer.Exit(guarded(body, fmt))


@bench_app.command("tracking")
def bench_tracking(
    robot: Annotated[str, typer.Option("--robot", help="Robot name (robots/<name>/robot.yaml).")] = "panda",
    moves: Annotated[int, typer.Option("--moves", min=1, help="Random collision-free joint moves.")] = 10,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the random moves.")] = 0,
    world: Annotated[str, typer.Option("--world", help="World name (worlds/<name>.yaml).")] = "tabletop",
    velocity_scaling: Annotated[
        float, typer.Option("--velocity-scaling", min=0.01, max=1.0, help="Fraction of the velocity limits.")
    ] = 0.5,
    acceleration_scaling: Annotated[
        float, typer.Option("--acceleration-scaling", min=0.01, max=1.0, help="Fraction of the acceleration limits.")
    ] = 0.5,
    control_period: Annotated[
        float, typer.Option("--control-period", min=0.0005, help="Setpoint update period in seconds.")
    ] = 0.004,
    fmt: Annotated[str, typer.Option("--format", help="text or json.")] = "text",
) -> None:
    """Execute random joint moves in MuJoCo: executed-vs-planned TCP error and real-time factor.

    Example: manipctl bench tracking --robot panda --moves 20 --format json
    """
    from manipctl.bench.tracking import run_tracking_bench

    def body() -> int:
        result = run_tracking_bench(robot, moves, seed, world=world, velocity_scaling=velocity_scaling,
                                    acceleration_scaling=acceleration_scaling, control_period=control_period)
        if fmt == "json":
            print_json(result.to_json())
        else:
            typer.echo(result.format())
        return 0

    raise typer.Exit(guarded(body, fmt))


@app.command()
def plan(
    robot: Annotated[str, typer.Option("--robot", help="Robot name (robots/<name>/robot.yaml) or path.")],
    world: Annotated[
        str, typer.Option("--world", help="World name (worlds/<name>.yaml), world YAML or MoveIt PlanningScene YAML.")
    ],
    start: Annotated[
        str, typer.Option("--start", help='Named state or JSON {"joint_names": [...], "positions": [...]}.')
    ],
    goal: Annotated[str, typer.Option("--goal", help="Named state or JSON, like --start.")],
    planner: Annotated[
        str | None, typer.Option("--planner", help="Planner config name, OMPL type (RRTConnect, ...) or PTP.")
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed: same seed, same trajectory.")] = 0,
    fmt: Annotated[str, typer.Option("--format", help="json (the trajectory) or text (a summary).")] = "json",
) -> None:
    """Plan a collision-free, time-parameterized joint trajectory of the arm; print it as JSON (or a summary).

    A JSON start or goal may be a ROS / MoveIt joint state: mimic joints (the Panda's panda_finger_joint2) are
    accepted when they agree with the joints they follow.

    Example: manipctl plan --robot panda --world tabletop --start home --goal ready --seed 1
    """
    from manipctl.planning.joint import PlanningFailed, plan_command

    text_or_json(fmt)

    def body() -> int:
        try:
            result = plan_command(robot, world, start, goal, planner, seed)
        except PlanningFailed as exc:
            typer.secho(f"error: {exc}", fg=typer.colors.RED, err=True)
            if fmt == "json":
                print_json(error_json(ExitCode.TASK_FAILED, f"planning_failed:{exc.failure.reason.value}", str(exc)))
            return int(ExitCode.TASK_FAILED)
        if fmt == "json":
            print_json(result)
        else:
            typer.echo(_plan_summary(result))
        return 0

    raise typer.Exit(guarded(body, fmt))


def _plan_summary(result: dict[str, Any]) -> str:
    """`manipctl plan --format text`: planner, duration, waypoints, start and goal."""
    names = result["joint_names"]
    points = result["points"]
    lines = [
        f"planner {result['planner']}, seed {result['seed']}, planning {result['planning_time']:.3f} s",
        f"trajectory {points[-1]['t']:.3f} s, {len(points)} points, joints {', '.join(names)}",
        "start: [" + ", ".join(f"{v:.4f}" for v in points[0]["q"]) + "]",
        "goal:  [" + ", ".join(f"{v:.4f}" for v in points[-1]["q"]) + "]",
    ]
    return "\n".join(lines)


def _param_value(text: str) -> float | int | bool | str:
    """`true`/`false`, an integer, a number, else the text."""
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


@robot_app.command("import")
def robot_import(
    config_dir: Annotated[Path, typer.Argument(help="A MoveIt config package (with .setup_assistant or config/).")],
    package_path: Annotated[
        list[Path] | None,
        typer.Option("--package-path", help="A directory that is, or holds, the packages it refers to (repeatable)."),
    ] = None,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Where to write (default robots/NAME).")] = None,
    fmt: Annotated[str, typer.Option("--format", help="text or json.")] = "text",
) -> None:
    """Write a robot.yaml from a MoveIt config package: URDF, SRDF, kinematics, joint limits, pipelines.

    Example: manipctl robot import ~/ws/src/fanuc_moveit_config --package-path ~/ws/src --output robots/fanuc
    """
    from manipctl.authoring.moveit_import import import_moveit_config

    text_or_json(fmt)

    def body() -> int:
        written = import_moveit_config(config_dir, package_path, output)
        print_written(written, fmt)
        return 0

    raise typer.Exit(guarded(body, fmt))


@robot_app.command("init")
def robot_init(
    urdf: Annotated[str, typer.Argument(help="The URDF: a path or a package:// URI.")],
    output: Annotated[Path | None, typer.Option("--output", "-o", help="Where to write (default robots/NAME).")] = None,
    base: Annotated[str | None, typer.Option("--base", help="Base link of the arm (default: the URDF's root).")] = None,
    tip: Annotated[str | None, typer.Option("--tip", help="Tip link of the arm (default: from the chain).")] = None,
    name: Annotated[str | None, typer.Option("--name", help="Robot name (default: the URDF's).")] = None,
    samples: Annotated[int, typer.Option("--samples", min=10, help="Random configurations sampled.")] = 2000,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the self-collision sampling.")] = 0,
    fmt: Annotated[str, typer.Option("--format", help="text or json.")] = "text",
) -> None:
    """Set up a robot from a bare URDF (MoveIt Setup Assistant's core): arm group, disabled collision pairs,
    TCP, gripper, home state, servos; writes robot.yaml and an SRDF, then validates them.

    Example: manipctl robot init package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf
    """
    from manipctl.authoring.urdf_init import init_robot

    text_or_json(fmt)

    def body() -> int:
        written = init_robot(urdf, output, base=base, tip=tip, name=name, samples=samples, seed=seed)
        print_written(written, fmt)
        return 0

    raise typer.Exit(guarded(body, fmt))


@bench_app.command("mbm")
def bench_mbm(
    archive: Annotated[Path, typer.Option("--archive", help="MotionBenchMaker problems (.tar.bz2 or directory).")],
    sets: Annotated[
        list[str] | None, typer.Option("--sets", help="Sets to run (repeat or comma-separate; default: all 7).")
    ] = None,
    per_set: Annotated[int | None, typer.Option("--per-set", min=1, help="First N problems of each set.")] = None,
    planner: Annotated[str, typer.Option("--planner", help="Planner config name, OMPL type or PTP.")] = "RRTConnect",
    param: Annotated[
        list[str] | None, typer.Option("--param", help="Planner parameter NAME=VALUE (repeatable), e.g. range=1.0.")
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of every planning query.")] = 0,
    planning_time: Annotated[float, typer.Option("--planning-time", min=0.001, help="Limit per problem [s].")] = 5.0,
    finger: Annotated[
        float, typer.Option("--finger", min=0.0, help="Finger joint position [m] (0.04 = open, the gap is twice it).")
    ] = 0.04,
    restart_checks: Annotated[
        int | None, typer.Option("--restart-checks", min=1, help="Restart from a new seed after N edge checks.")
    ] = None,
    paths_out: Annotated[
        Path | None, typer.Option("--paths-out", help="Write every valid problem's path here (bench recheck's format).")
    ] = None,
    fmt: Annotated[str, typer.Option("--format", help="text or json.")] = "text",
) -> None:
    """Plan the MotionBenchMaker Panda problems: valid, solved, planning time, re-checked paths per set.

    Example: manipctl bench mbm --archive ../shared/bench/mbm/problems.tar.bz2 --sets box --per-set 10 --format json
    """
    from manipctl.bench.mbm import MbmProblem, format_mbm, run_mbm
    from manipctl.bench.recheck import write_paths

    written: list[dict[str, Any]] = []

    def keep(problem: MbmProblem, path: Any, planning_ms: float | None) -> None:
        written.append({"set": problem.set_name, "index": problem.index,
                        "path": None if path is None else path.tolist(), "planning_ms": planning_ms})

    def body() -> int:
        chosen = [s for item in (sets or []) for s in item.split(",") if s] or None
        params: dict[str, float | int | bool | str] = {}
        for item in param or []:
            key, sep, value = item.partition("=")
            if not sep or not key:
                raise UserError(f"--param expects NAME=VALUE, got '{item}'")
            params[key] = _param_value(value)
        if paths_out is not None and not paths_out.parent.is_dir():
            # before planning, not after minutes of it
            raise UserError(f"cannot write {paths_out}: no directory {paths_out.parent}")
        try:
            result = run_mbm(archive, sets=chosen, per_set=per_set, planner=planner, params=params, seed=seed,
                             planning_time=planning_time, finger_opening=finger, restart_checks=restart_checks,
                             progress=None if fmt == "json" else (lambda line: typer.echo(line, err=True)),
                             on_path=None if paths_out is None else keep)
        except (FileNotFoundError, ValueError) as exc:
            raise UserError(str(exc)) from None
        if paths_out is not None:
            try:
                write_paths(paths_out, written)
            except OSError as exc:
                raise UserError(f"cannot write {paths_out}: {exc.strerror}") from None
        if fmt == "json":
            print_json(result)
        else:
            typer.echo(format_mbm(result))
        return 0

    raise typer.Exit(guarded(body, fmt))


@bench_app.command("recheck")
def bench_recheck(
    archive: Annotated[Path, typer.Option("--archive", help="MotionBenchMaker problems (.tar.bz2 or directory).")],
    paths: Annotated[Path, typer.Option("--paths", help="JSON list of {set, index, path} entries (any planner's).")],
    resolution: Annotated[
        float, typer.Option("--resolution", min=1e-6, help="Largest step between checked states, per joint [rad].")
    ] = 0.01,
    finger: Annotated[
        float, typer.Option("--finger", min=0.0, help="Finger joint position [m] (0.04 = open, as bench mbm).")
    ] = 0.04,
    ignore_links: Annotated[
        list[str] | None,
        typer.Option("--ignore-links", help="Links left out of the check (repeat or comma-separate), e.g. fingers "
                                            "another planner models elsewhere."),
    ] = None,
    fmt: Annotated[str, typer.Option("--format", help="text or json.")] = "text",
) -> None:
    """Re-check paths of any planner on the MotionBenchMaker problems against the exact model (no planning):
    colliding paths and their share per set, penetration depths, the links involved.

    Example: manipctl bench recheck --archive ../shared/bench/mbm/problems.tar.bz2 --paths paths.json
    """
    from manipctl.bench.recheck import format_recheck, recheck_paths

    text_or_json(fmt)

    def body() -> int:
        try:
            ignored = [link for item in (ignore_links or []) for link in item.split(",") if link]
            result = recheck_paths(archive, paths, resolution=resolution, finger_opening=finger, ignore_links=ignored)
        except (FileNotFoundError, ValueError) as exc:
            raise UserError(str(exc)) from None
        if fmt == "json":
            print_json(result)
        else:
            typer.echo(format_recheck(result))
        return 0

    raise typer.Exit(guarded(body, fmt))


@app.command()
def ik(
    robot: Annotated[str, typer.Argument(help="Robot name (robots/<name>/robot.yaml).")],
    poses: Annotated[
        Path, typer.Option("--poses", help='JSON {"poses": [{"xyz": [..], "quat_xyzw": [..]}, ...]}, base frame [m].')
    ],
    group: Annotated[str | None, typer.Option("--group", help="Planning group (default: the arm group).")] = None,
    tcp: Annotated[str | None, typer.Option("--tcp", help="Frame to place (default: the robot's TCP).")] = None,
    solver: Annotated[
        str | None, typer.Option("--solver", help="dls, trac, compiled or a plugin name (default: kinematics config).")
    ] = None,
    timeout_ms: Annotated[float | None, typer.Option("--timeout-ms", help="Time budget per pose [ms].")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the random restarts.")] = 0,
    start: Annotated[
        str | None, typer.Option("--start", help="Named state to start every pose from (default: home).")
    ] = None,
    position_only: Annotated[
        bool | None, typer.Option("--position-only/--full-pose", help="Ignore the orientation (default: config).")
    ] = None,
    free_axis: Annotated[
        str | None, typer.Option("--free-axis", help="5-DoF mode: free rotation axis in the TCP frame, e.g. 0,0,1.")
    ] = None,
    fmt: Annotated[str, typer.Option("--format", help="json or text.")] = "json",
) -> None:
    """Inverse kinematics for poses from a JSON file; prints the group's joint values per pose.

    Example: manipctl ik panda --poses poses.json --solver trac --timeout-ms 5 --seed 1
    """
    from manipctl.robot.kinematics import format_pose_report, solve_pose_file

    def body() -> int:
        if fmt not in ("json", "text"):
            raise UserError(f"unknown format '{fmt}': use json or text")
        axis: tuple[float, float, float] | None = None
        if free_axis is not None:
            try:
                x, y, z = (float(v) for v in free_axis.split(","))
            except ValueError:
                raise UserError(f"--free-axis expects three comma-separated numbers, got '{free_axis}'") from None
            axis = (x, y, z)
        report = solve_pose_file(robot, poses, group=group, tcp=tcp, solver=solver, timeout_ms=timeout_ms,
                                 seed=seed, start=start, position_only=position_only, free_axis=axis)
        if fmt == "json":
            print_json(report)
        else:
            typer.echo(format_pose_report(report))
        return 0

    raise typer.Exit(guarded(body, fmt))


@bench_app.command("ik")
def bench_ik(
    robot: Annotated[str, typer.Option("--robot", help="Robot name (robots/<name>/robot.yaml).")] = "panda",
    samples: Annotated[int, typer.Option("--samples", min=1, help="Random reachable target poses.")] = 10_000,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the targets and of the restarts.")] = 0,
    timeout_ms: Annotated[float, typer.Option("--timeout-ms", min=0.001, help="Time budget per query [ms].")] = 5.0,
    solver: Annotated[str, typer.Option("--solver", help="dls, trac, compiled or a plugin name.")] = "trac",
    group: Annotated[str | None, typer.Option("--group", help="Planning group (default: the arm group).")] = None,
    clock: Annotated[
        str, typer.Option("--clock", help="wall, or cpu: the timeout counts this thread's CPU time (shared machines).")
    ] = "wall",
    mode: Annotated[
        str, typer.Option("--mode", help="pose, axis (5-DoF: free rotation about the TCP z axis) or position.")
    ] = "pose",
    fmt: Annotated[str, typer.Option("--format", help="text or json.")] = "text",
) -> None:
    """The TRAC-IK protocol: FK of random configurations, solved from the mid-limits seed (1e-5 tolerance).

    Example: manipctl bench ik --robot panda --samples 10000 --seed 0 --timeout-ms 5 --format json
    """
    from manipctl.bench.ik import format_ik_bench, run_ik_bench

    def body() -> int:
        if clock not in ("wall", "cpu"):
            raise UserError(f"unknown clock '{clock}': use wall or cpu")
        if mode not in ("pose", "axis", "position"):
            raise UserError(f"unknown mode '{mode}': use pose, axis or position")
        try:
            result = run_ik_bench(robot, samples, seed, timeout_ms, solver, group,
                                  clock="cpu" if clock == "cpu" else "wall",
                                  mode="axis" if mode == "axis" else "position" if mode == "position" else "pose")
        except (KeyError, ValueError) as exc:
            raise UserError(str(exc).strip("'\"")) from None
        if fmt == "json":
            print_json(result)
        else:
            typer.echo(format_ik_bench(result))
        return 0

    raise typer.Exit(guarded(body, fmt))


@app.command()
def run(
    task: Annotated[Path, typer.Argument(help="The task file.")],
    seed: Annotated[int | None, typer.Option("--seed", min=0, help="Override the task's seed (>= 0).")] = None,
    log: Annotated[
        Path | None, typer.Option("--log", help="Where to write the MCAP log (default: runs/<task>-<time>.mcap).")
    ] = None,
    fmt: Annotated[str, typer.Option("--format", help="text (a summary table) or json (one object).")] = "text",
    no_progress: Annotated[bool, typer.Option("--no-progress", help="No per-step progress lines.")] = False,
    no_log: Annotated[bool, typer.Option("--no-log", help="Write no log.")] = False,
    log_timing: Annotated[
        bool, typer.Option("--log-timing", help="Also log wall-clock planning times (logs then differ run to run).")
    ] = False,
    video: Annotated[Path | None, typer.Option("--video", help="Also render the run to this MP4.")] = None,
    log_perception: Annotated[
        str, typer.Option("--log-perception", help="What detections and picks log: none, clouds (calibration, "
                          "downsampled cloud, ranked grasps) or all (also depth and color images).")
    ] = "clouds",
    max_sim_time: Annotated[
        float,
        typer.Option("--max-sim-time", min=0.001, help="Simulated seconds the run may take; the step past it fails."),
    ] = 3600.0,  # runtime.DEFAULT_MAX_SIM_TIME (not imported: it loads the simulator)
) -> None:
    """Plan every step with the real planners and execute it in the MuJoCo simulation; log it to MCAP.

    Exit code 0 when every step and success condition passed, 1 when the task failed, 2 for an invalid file,
    130 / 143 when interrupted (the log is finished and says where).

    Example: manipctl run tasks/pick_cube.yaml --format json --log pick.mcap
    """
    text_or_json(fmt)
    if no_log and (log is not None or video is not None):
        raise fail("--no-log excludes --log and --video")
    if log_perception not in ("none", "clouds", "all"):
        raise fail(f"unknown --log-perception '{log_perception}': use none, clouds or all")
    perception: Literal["none", "clouds", "all"] = (
        "none" if log_perception == "none" else "all" if log_perception == "all" else "clouds")

    def body() -> int:
        from rich.console import Console

        from manipctl.interpreter import RunOptions, run_task
        from manipctl.report import StepReport
        from manipctl.spec.validate import check_file

        warnings: list[Diagnostic] = []
        check_file(task, warnings=warnings)  # what validate would warn about (errors: the run reports them)
        if warnings:
            typer.echo(render(warnings, "text"), err=True)
        console = Console(stderr=True, highlight=False)
        live: list[Any] = []

        def progress(label: str, kind: str, report: StepReport | None) -> None:
            if not console.is_terminal:  # plain lines for logs and pipes
                if report is None:
                    typer.echo(f"-> {label} ({kind})", err=True)
                else:
                    typer.echo(f"   {report.status}: {report.message}", err=True)
                return
            if report is None:
                status = console.status(f"[bold]{label}[/] ({kind}) ...")
                status.start()
                live.append(status)
                return
            while live:
                live.pop().stop()
            mark = "[green]ok[/]" if report.status == "succeeded" else "[red]FAILED[/]"
            console.print(f"{mark} [bold]{label}[/] ({kind}): {report.message}", markup=True)

        if no_log:
            report, _ = run_task(task, RunOptions(seed=seed, max_sim_time=max_sim_time),
                                 progress=None if no_progress else progress)
        else:
            from manipctl.record.commands import default_log_path
            from manipctl.record.recorder import RecordOptions, record_run
            from manipctl.record.writer import log_target_problem

            log_path = log if log is not None else default_log_path(task)
            problem = log_target_problem(log_path, protect=(task,))
            if problem is not None:  # before the run: a refused target must not cost a whole run
                raise UserError(f"--log {printable(str(log_path))}: {problem}")
            try:
                report, _ = record_run(task, log_path, RunOptions(seed=seed, max_sim_time=max_sim_time),
                                       RecordOptions(wall_clock=log_timing, command_line=tuple(sys.argv),
                                                     perception=perception),
                                       progress=None if no_progress else progress)
            finally:
                part = log_path.with_name(log_path.name + ".part")
                shown = part if os.path.exists(part) else log_path if os.path.exists(log_path) else None
                if shown is not None:
                    typer.echo(f"log: {printable(str(shown))}", err=True)
            if video is not None:
                from manipctl.record.commands import ReplayRequest, replay_log

                outcome = replay_log(log_path, ReplayRequest(video=video))
                typer.echo(outcome.error or f"video: {video}", err=True)
        if fmt == "json":
            print_json(report.to_json())
        elif Console().is_terminal:
            _print_summary_table(report)
        else:
            for line in report.summary_lines():
                typer.echo(line)
        return int(ExitCode.OK if report.status == "succeeded" else ExitCode.TASK_FAILED)

    raise typer.Exit(guarded(body, fmt))


@bench_app.command("validate")
def bench_validate(
    paths: Annotated[
        list[Path] | None,
        typer.Argument(help="Files or directories to validate (default: the shipped tasks/ robots/ worlds/)."),
    ] = None,
    repeat: Annotated[int, typer.Option("--repeat", min=1, help="Timed passes of plain validate.")] = 20,
    deep_repeat: Annotated[
        int, typer.Option("--deep-repeat", min=0, help="Timed passes of validate --deep (0: skip).")
    ] = 1,
    fmt: Annotated[str, typer.Option("--format", help="text or json.")] = "text",
) -> None:
    """Validate speed in files/s, without and with --deep (after one untimed warm-up pass).

    Example: manipctl bench validate --repeat 50 --format json
    """
    from manipctl.bench.validate import format_validate_bench, run_validate_bench

    def body() -> int:
        text_or_json(fmt)
        result = run_validate_bench(paths or [], repeat, deep_repeat)
        if fmt == "json":
            print_json(result)
        else:
            typer.echo(format_validate_bench(result))
        return 0

    raise typer.Exit(guarded(body, fmt))


@app.command()
def replay(
    log: Annotated[Path, typer.Argument(help="A run log (.mcap, or an interrupted run's .mcap.part).")],
    verify: Annotated[
        bool, typer.Option("--verify", help="Re-simulate the logged commands and compare with the logged states.")
    ] = False,
    tolerance: Annotated[
        float | None, typer.Option("--tolerance", min=0.0, help="Largest --verify deviation (rad or m).")
    ] = None,
    video: Annotated[Path | None, typer.Option("--video", help="Render the run to this MP4.")] = None,
    png: Annotated[Path | None, typer.Option("--png", help="Render the final state to this PNG.")] = None,
    plot: Annotated[
        Path | None, typer.Option("--plot", help="Plot joint positions, velocities, accelerations and limits.")
    ] = None,
    camera: Annotated[str | None, typer.Option("--camera", help="World camera to render from.")] = None,
    fps: Annotated[float, typer.Option("--fps", min=0.1, help="Video frames per simulated second.")] = 30.0,
    fmt: Annotated[str, typer.Option("--format", help="text or json (as manipctl run --format json).")] = "text",
    strict: Annotated[bool, typer.Option("--strict", help="Exit 3 for a damaged or incomplete log.")] = False,
    overlay: Annotated[
        str, typer.Option("--overlay", help="none, or perception: draw the logged clouds and ranked grasps into "
                          "--png / --video (the PNG then shows the last detection unless --time is given).")
    ] = "none",
    at: Annotated[
        float | None, typer.Option("--time", min=0.0, help="Simulated time [s] of the --png frame (default: the end).")
    ] = None,
) -> None:
    """Summarize a run log (steps, times, final object poses); verify it by re-simulation; render it.

    Exit code 0 (also for a damaged log), 1 when --verify deviates, 2 for a bad file, 3 for damage with --strict.

    Example: manipctl replay runs/pick_cube.mcap --verify --video pick.mp4
    """
    text_or_json(fmt)
    if overlay not in ("none", "perception"):
        raise fail(f"unknown --overlay '{overlay}': use none or perception")
    drawn: Literal["none", "perception"] = "perception" if overlay == "perception" else "none"

    def body() -> int:
        from manipctl.record.commands import ReplayRequest, replay_log

        outcome = replay_log(log, ReplayRequest(verify=verify, tolerance=tolerance, video=video, png=png, plot=plot,
                                                strict=strict, camera=camera, fps=fps, overlay=drawn, time=at))
        for line in outcome.warnings:
            typer.secho(f"warning: {line}", fg=typer.colors.YELLOW, err=True)
        if outcome.error is not None:
            typer.secho(f"error: {outcome.error}", fg=typer.colors.RED, err=True)
            if fmt == "json" and not outcome.json:
                kind = "invalid_input" if outcome.code == ExitCode.INVALID_INPUT else "replay_failed"
                print_json(error_json(outcome.code, kind, outcome.error))
        if outcome.json or outcome.lines:
            if fmt == "json":
                print_json(outcome.json)
            else:
                for line in outcome.lines:
                    typer.echo(line)
        return outcome.code

    raise typer.Exit(guarded(body, fmt))


@bench_app.command("record")
def bench_record(
    task: Annotated[Path, typer.Argument(help="The task file.")],
    repeat: Annotated[int, typer.Option("--repeat", min=1, help="Runs without and with a log.")] = 3,
    fmt: Annotated[str, typer.Option("--format", help="text or json.")] = "text",
) -> None:
    """Logging cost (wall time and bytes against an unlogged run), byte-identity and --verify deviation.

    Example: manipctl bench record tasks/panda_pick_place.yaml --repeat 3 --format json
    """
    from manipctl.record.bench import format_record_bench, run_record_bench

    def body() -> int:
        result = run_record_bench(task, repeat)
        if fmt == "json":
            print_json(result)
        else:
            typer.echo(format_record_bench(result))
        return 0

    raise typer.Exit(guarded(body, fmt))


@bench_app.command("fuzz")
def bench_fuzz(
    validate_cases: Annotated[int, typer.Option("--validate", min=0, help="Mutated files to validate.")] = 1400,
    runs: Annotated[int, typer.Option("--runs", min=0, help="Runs of tasks with extreme but legal values.")] = 50,
    logs: Annotated[int, typer.Option("--logs", min=0, help="Damaged logs to replay.")] = 200,
    seed: Annotated[int, typer.Option("--seed", help="Seed of every mutation.")] = 0,
    timeout: Annotated[float, typer.Option("--timeout", min=0.1, help="Per validate / replay case [s].")] = 20.0,
    run_timeout: Annotated[float, typer.Option("--run-timeout", min=1.0, help="Per run [s].")] = 300.0,
    max_sim_time: Annotated[
        float, typer.Option("--max-sim-time", min=0.001, help="--max-sim-time of each run [s].")
    ] = 120.0,
    fmt: Annotated[str, typer.Option("--format", help="text or json.")] = "text",
) -> None:
    """Hostile inputs: mutated task / world / robot / MoveIt files and file-system oddities against validate,
    extreme but legal tasks against run, damaged logs against replay. Counts exit codes, tracebacks and hangs.

    Example: manipctl bench fuzz --validate 1400 --runs 50 --logs 200 --seed 0 --format json
    """
    from manipctl.bench.fuzz import format_fuzz, run_fuzz_bench

    def body() -> int:
        text_or_json(fmt)
        result = run_fuzz_bench(validate_cases, runs, logs, seed, timeout, run_timeout, max_sim_time,
                                progress=None if fmt == "json" else (lambda line: typer.echo(line, err=True)))
        if fmt == "json":
            print_json(result)
        else:
            typer.echo(format_fuzz(result))
        return 0

    raise typer.Exit(guarded(body))


@bench_app.command("grasp")
def bench_grasp(
    task: Annotated[Path, typer.Option("--task", help="Task file to repeat.")],
    trials: Annotated[int, typer.Option("--trials", min=1, help="Randomized runs.")] = 50,
    seed: Annotated[int, typer.Option("--seed", help="Seed: trial i is drawn from (seed, i).")] = 0,
    workers: Annotated[
        int | None, typer.Option("--workers", min=1, help="Worker processes (default: one per core).")
    ] = None,
    obj: Annotated[
        str | None, typer.Option("--object", help="Object to move (default: the one the task grasps).")
    ] = None,
    fmt: Annotated[str, typer.Option("--format", help="text or json.")] = "text",
) -> None:
    """Repeat a task with its object moved +-5 cm and turned +-45 deg: success rate and failure reasons.

    Example: manipctl bench grasp --task tasks/grasp_planner.yaml --trials 50 --seed 0 --format json
    """
    from manipctl.bench.grasp import format_grasp_bench
    from manipctl.sweep.grasp import run_grasp_bench

    def body() -> int:
        text_or_json(fmt)
        result = run_grasp_bench(task, trials, seed, workers=workers, obj=obj)
        if fmt == "json":
            print_json(result)
        else:
            typer.echo(format_grasp_bench(result))
        return 0

    raise typer.Exit(guarded(body, fmt))


@bench_app.command("pick")
def bench_pick(
    task: Annotated[Path, typer.Argument(help="Task file with a `pick` step (planner candidates).")],
    seed: Annotated[int | None, typer.Option("--seed", help="Run seed (default: the task's).")] = None,
    repeat: Annotated[int, typer.Option("--repeat", min=1, help="Evaluations from the same state.")] = 1,
    fmt: Annotated[str, typer.Option("--format", help="text or json.")] = "text",
) -> None:
    """The candidate evaluation of a task's first pick: candidates, IK calls, wall and CPU time.

    Example: manipctl bench pick tests/fixtures/lookahead/shelf_side_pick.yaml --format json
    """
    from manipctl.bench.pick import format_pick_bench, run_pick_bench

    def body() -> int:
        text_or_json(fmt)
        result = run_pick_bench(task, seed, repeat)
        if fmt == "json":
            print_json(result)
        else:
            typer.echo(format_pick_bench(result))
        return 0

    raise typer.Exit(guarded(body))


@bench_app.command("tasks")
def bench_tasks(
    generate: Annotated[int, typer.Option("--generate", min=1, help="How many tasks to generate and run.")] = 200,
    seed: Annotated[int, typer.Option("--seed", help="Seed: task i is drawn from (seed, i).")] = 0,
    robot: Annotated[
        str | None, typer.Option("--robot", help="Generate for this robot only: panda or so101 (default: both).")
    ] = None,
    workers: Annotated[
        int, typer.Option("--workers", min=1, help="Worker processes (the results do not depend on it).")
    ] = 1,
    keep: Annotated[
        Path | None, typer.Option("--keep", help="Write the generated task files into this directory.")
    ] = None,
    fmt: Annotated[str, typer.Option("--format", help="text or json.")] = "text",
) -> None:
    """Generate feasible tasks (both robots, shapes, regions, obstacles, narrow gaps, side grasps, task frames,
    planner overrides, several objects) and run each: success rate per category, failures by cause, times.

    Example: manipctl bench tasks --generate 200 --seed 0 --workers 2 --format json
    """
    from manipctl.bench.taskgen import ROBOTS
    from manipctl.bench.tasks import format_tasks_bench, run_tasks_bench

    def body() -> int:
        text_or_json(fmt)
        if robot is not None and robot not in ROBOTS:
            raise UserError(f"unknown robot '{robot}' for generated tasks: use {' or '.join(ROBOTS)}")
        result = run_tasks_bench(generate, seed, robot=robot, workers=workers, keep=keep)
        if fmt == "json":
            print_json(result)
        else:
            typer.echo(format_tasks_bench(result))
        return 0

    raise typer.Exit(guarded(body))


@app.command()
def sweep(
    sweep_file: Annotated[Path, typer.Argument(help="The sweep file (YAML).")],
    workers: Annotated[
        int | None, typer.Option("--workers", min=1, help="Local worker processes (default: one per core).")
    ] = None,
    ray: Annotated[
        str | None, typer.Option("--ray", help="Run on a Ray cluster: auto, ray://host:port or host:port.")
    ] = None,
    out: Annotated[Path | None, typer.Option("--out", help="Output directory (default: runs/sweep-<name>).")] = None,
    logs: Annotated[str, typer.Option("--logs", help="MCAP logs to keep: none, failed or all.")] = "failed",
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue the sweep in --out: run only the missing trials.")
    ] = False,
    min_success: Annotated[
        float | None, typer.Option("--min-success", min=0.0, max=1.0, help="Exit 1 if a cell's success rate is lower.")
    ] = None,
    fmt: Annotated[str, typer.Option("--format", help="text or json (the summary).")] = "text",
) -> None:
    """Run a task many times with randomized objects and planning settings, in every cell of a matrix.

    Writes results.jsonl (one line per finished trial), results.parquet, summary.json (success per cell with a
    Wilson 95 % interval, failure causes, timings), success.png and logs/ to --out. Exit 0 when every trial ran,
    1 when --min-success is not met, 2 for an invalid sweep file, 130 when interrupted (results so far written;
    continue with --resume).

    Example: manipctl sweep sweeps/pick_cube.yaml --workers 2 --out runs/pick-sweep --format json
    """
    text_or_json(fmt)
    if logs not in ("none", "failed", "all"):
        raise fail(f"unknown --logs '{logs}': use none, failed or all")
    if ray is not None and workers is not None:
        raise fail("--workers is for the local engine: Ray schedules by the cluster's CPUs")

    def body() -> int:
        from manipctl.sweep.engine import SweepOptions, run_sweep
        from manipctl.sweep.trials import load_sweep

        plan, tasks = load_sweep(sweep_file)
        jobs = list(plan.jobs(tasks))
        target = out or Path("runs") / f"sweep-{plan.name}"
        tty = sys.stderr.isatty()
        last = [0.0]

        def progress(done: int, total: int, ok: int, ran: int, elapsed: float) -> None:
            if not tty and elapsed - last[0] < 2.0 and done < total:
                return
            last[0] = elapsed
            eta = (total - done) * elapsed / ran if ran else 0.0
            line = (f"sweep {plan.name}: {done}/{total} trials, {ok} succeeded ({100.0 * ok / max(done, 1):.1f} %), "
                    f"{ran / max(elapsed, 1e-9):.2f} trials/s, ETA {eta:.0f} s")
            typer.echo(("\r" + line) if tty else line, err=True, nl=not tty)

        options = SweepOptions(out=target, workers=workers, ray=ray, logs=logs, resume=resume)  # type: ignore[arg-type]
        outcome = run_sweep(plan, jobs, options, progress=progress,
                            command=("manipctl", "sweep", sweep_file.name))
        if tty:
            typer.echo("", err=True)
        summary = {**outcome.summary, "out": str(target), "engine": outcome.engine, "ran": outcome.ran,
                   "elapsed_s": round(outcome.elapsed_s, 3)}
        if outcome.engine == "ray":
            summary["nodes"] = list(outcome.nodes)
        if fmt == "json":
            print_json(summary)
        else:
            typer.echo(f"sweep {plan.name}: {summary['successes']}/{summary['done']} succeeded "
                       f"({100.0 * summary['success_rate']:.1f} %) of {summary['trials']} trials, results in {target}")
            for c in summary["cells"]:
                lo, hi = c["wilson95"]
                typer.echo(f"  {c['task']} [{c['cell']}]: {c['successes']}/{c['trials']} "
                           f"({100.0 * c['success_rate']:.1f} %, 95 % {100.0 * lo:.1f}-{100.0 * hi:.1f} %)")
            for cause in summary["causes"][:5]:
                typer.echo(f"  {cause['count']} x {cause['cause']}")
        if outcome.interrupted:
            typer.echo(f"interrupted: continue with --resume --out {target}", err=True)
            return int(ExitCode.INTERRUPTED)
        if min_success is not None and any(c["success_rate"] < min_success for c in summary["cells"]):
            return int(ExitCode.TASK_FAILED)
        return int(ExitCode.OK)

    raise typer.Exit(guarded(body))


@bench_app.command("sweep")
def bench_sweep(
    sweep_file: Annotated[Path, typer.Option("--sweep", help="Sweep file.")] = Path("sweeps/pick_cube.yaml"),
    trials: Annotated[int, typer.Option("--trials", min=1, help="Trials per measurement.")] = 8,
    workers: Annotated[
        list[int] | None, typer.Option("--workers", min=1, help="Local worker counts to measure (repeatable).")
    ] = None,
    ray: Annotated[str | None, typer.Option("--ray", help="Also measure on this Ray cluster.")] = None,
    run_repeat: Annotated[
        int, typer.Option("--run-repeat", min=0, help="Separate `manipctl run` processes to time (0: none).")
    ] = 2,
    fmt: Annotated[str, typer.Option("--format", help="text or json.")] = "text",
) -> None:
    """Sweep throughput (trials/s) on 1 and 2 local workers (and Ray), and a warm worker's trial against a
    separate `manipctl run` process. Gives the load average beside every number.

    Example: manipctl bench sweep --sweep sweeps/pick_cube.yaml --trials 8 --workers 1 --workers 2 --format json
    """
    from manipctl.sweep.bench import format_sweep_bench, run_sweep_bench

    def body() -> int:
        text_or_json(fmt)
        result = run_sweep_bench(sweep_file, trials, workers or [1, 2], ray=ray, run_repeat=run_repeat)
        if fmt == "json":
            print_json(result)
        else:
            typer.echo(format_sweep_bench(result))
        return 0

    raise typer.Exit(guarded(body))


def _print_summary_table(report: Any) -> None:
    """The run summary as a rich table (on a terminal)."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"task {report.task}: {report.status}")
    for column in ("step", "type", "status", "plan \\[s]", "exec \\[s]", "message"):
        table.add_column(column, overflow="fold")
    for s in report.steps:
        style = {"succeeded": "green", "failed": "red"}.get(s.status, "dim")
        table.add_row(s.name, s.type, f"[{style}]{s.status}[/]", f"{s.planning_s:.3f}", f"{s.exec_s:.2f}", s.message)
    console = Console()
    console.print(table)
    for line in report.summary_lines()[len(report.steps) + 1 :]:
        console.print(line, markup=False, highlight=False)


class Terminated(SystemExit):
    """SIGTERM, raised as an exception so `finally` blocks (log finishing) still run."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise Terminated(int(ExitCode.TERMINATED))


def main() -> None:
    """Console entry point: exit codes 0/1/2/3/70/130/143; internal errors keep their traceback."""
    import signal

    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        app()
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        raise SystemExit(int(ExitCode.INTERRUPTED)) from None
    except SystemExit:
        raise
    except BaseException:
        import traceback

        traceback.print_exc()
        sys.stderr.write("manipctl: internal error (a bug): please report it with the traceback above\n")
        raise SystemExit(int(ExitCode.INTERNAL_ERROR)) from None
