"""With --format json, every command reports an error in one shape on stdout (and as text on stderr):
{"error": {"exit_code", "kind", "message", "diagnostics"}}."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from manipctl.cli import app

ROOT = Path(__file__).resolve().parents[1]


def error_of(args: list[str]) -> dict[str, object]:
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2, result.output
    doc = json.loads(result.stdout)
    assert set(doc) == {"error"}
    error = doc["error"]
    assert set(error) == {"exit_code", "kind", "message", "diagnostics"}
    assert error["exit_code"] == 2 and error["kind"] == "invalid_input"
    assert "Traceback" not in result.output
    return error


@pytest.mark.parametrize(
    "args",
    [
        ["plan", "--robot", "nope", "--world", "empty", "--start", "home", "--goal", "ready", "--format", "json"],
        ["ik", "nope", "--poses", "missing.json"],
        ["robot", "import", "/nonexistent", "--format", "json"],
        ["robot", "init", "/nonexistent.urdf", "--format", "json"],
    ],
    ids=["plan", "ik", "robot-import", "robot-init"],
)
def test_user_errors_have_one_json_shape(args: list[str]) -> None:
    error = error_of(args)
    assert isinstance(error["message"], str) and error["message"]
    assert error["diagnostics"] == []


def test_diagnostics_travel_in_the_error(tmp_path: Path) -> None:
    task = tmp_path / "t.yaml"
    task.write_text("name: t\nrobot: panda\nworld: empty\nsteps:\n  - move: nowhere\n", encoding="utf-8")
    error = error_of(["run", str(task), "--no-log", "--format", "json"])
    [diag] = error["diagnostics"]  # type: ignore[misc]
    assert (diag["line"], diag["path"]) == (5, "steps[0].move.named")
    assert "unknown named state 'nowhere'" in diag["message"]
