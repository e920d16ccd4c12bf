"""The `manipctl` command line. Commands are thin: they call library functions and map errors to exit codes."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

import typer

from manipctl.errors import DiagnosticError, ExitCode, UserError
from manipctl.spec.diagnostics import render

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

Format = Literal["text", "json"]
F = TypeVar("F", bound=Callable[..., Any])


def fail(message: str, code: ExitCode = ExitCode.INVALID_INPUT) -> typer.Exit:
    """Print a user-facing error to stderr and return the Exit to raise."""
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    return typer.Exit(int(code))


def guarded(fn: Callable[[], int]) -> int:
    """Run a command body, mapping user errors to exit 2 (no traceback) and interrupts to 130."""
    try:
        return fn()
    except DiagnosticError as exc:
        typer.echo(render(exc.diagnostics, "text"), err=True)
        return int(ExitCode.INVALID_INPUT)
    except UserError as exc:
        typer.secho(f"error: {exc}", fg=typer.colors.RED, err=True)
        return int(ExitCode.INVALID_INPUT)
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        return int(ExitCode.INTERRUPTED)


def print_json(obj: object) -> None:
    typer.echo(json.dumps(obj, indent=2))


@app.command()
def validate(
    paths: Annotated[
        list[Path] | None,
        typer.Argument(help="Task, robot or world files or directories (default: tasks/ robots/ worlds/)."),
    ] = None,
    fmt: Annotated[str, typer.Option("--format", help="Output format: text, json or github (annotations).")] = "text",
) -> None:
    """Check task, robot and world files; report every error as file:line:col.

    Example: manipctl validate tasks/pick_cube.yaml --format github
    """
    from manipctl.spec.validate import validate_paths

    if fmt not in ("text", "json", "github"):
        raise fail(f"unknown format '{fmt}': use text, json or github")

    def body() -> int:
        report = validate_paths(paths or [])
        if fmt == "json":
            print_json([d.as_dict() for d in report.diagnostics])
        elif report.diagnostics:
            typer.echo(render(report.diagnostics, "github" if fmt == "github" else "text"), err=fmt == "text")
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
    kind: Annotated[str, typer.Option("--kind", help="Which file format: task, world or robot.")] = "task",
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
    from manipctl.steps.registry import STEPS, markdown_table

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
    from manipctl.robot.description import load_description
    from manipctl.robot.resources import available_robots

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

    raise typer.Exit(guarded(body))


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
