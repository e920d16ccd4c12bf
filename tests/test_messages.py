"""Messages that say what to do: planning overrides written beside a step, failures said once."""

from __future__ import annotations

from pathlib import Path

from typer.testing import CliRunner

from manipctl.cli import app

_TASK = """name: beside
robot: panda
world: tabletop
steps:
  - {move: {named: ready}, planner: PTP}
  - name: down
    descend: {distance: 0.05}
    eef_step: 0.002
    planning_time: 2.0
  - {move: ready, max_velocity_scaling_factor: 0.3}
  - {gripper: open, planner: PTP}
  - {move: ready, plannr: PTP}
  - {mvoe: ready}
"""


def _errors(tmp_path: Path) -> list[str]:
    path = tmp_path / "beside.yaml"
    path.write_text(_TASK, encoding="utf-8")
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 2, result.output
    return [line.split("beside.yaml:", 1)[1] for line in result.output.splitlines() if "beside.yaml:" in line]


def test_overrides_beside_the_step_say_where_they_go_with_the_fixed_line(tmp_path: Path) -> None:
    errors = _errors(tmp_path)
    assert errors[0] == (
        "5:28: steps[0].planner: `planner` is a planning override of the `move` step, so it goes inside the "
        "step's mapping: - move: {named: ready, planner: PTP}"
    )
    fixed = "- {name: down, descend: {distance: 0.05, eef_step: 0.002, planning_time: 2.0}}"
    assert errors[1] == (
        "8:5: steps[1].eef_step: `eef_step`, `planning_time` are keys of the `descend` step, so they go inside "
        f"the step's mapping: {fixed}"
    )
    assert errors[2].startswith("9:5: steps[1].planning_time: ") and errors[2].endswith(fixed)
    # a shorthand (`move: ready`) is spelled out in the fixed line
    assert errors[3] == (
        "10:19: steps[2].max_velocity_scaling_factor: `max_velocity_scaling_factor` is a planning override of "
        "the `move` step, so it goes inside the step's mapping: - move: {named: ready, max_velocity_scaling_factor: "
        "0.3}"
    )


def test_keys_of_other_steps_typos_and_unknown_types_are_named_for_what_they_are(tmp_path: Path) -> None:
    errors = _errors(tmp_path)
    assert errors[4] == (
        "11:21: steps[3].planner: `planner` is not a key of the `gripper` step (it is a key of the approach, "
        "cartesian, descend, move, move_relative, pick, place, retreat steps, inside the step's mapping)"
    )
    assert errors[5] == (
        "12:19: steps[4].plannr: `plannr` (did you mean `planner`?) is a planning override of the `move` step, so "
        "it goes inside the step's mapping: - move: {named: ready, planner: PTP}"
    )
    assert errors[6].startswith("13:6: steps[5].mvoe: unknown step type 'mvoe' (did you mean 'move'?)")
    assert len(errors) == 7


def test_a_cartesian_failure_is_said_once(tmp_path: Path) -> None:
    from manipctl.interpreter import run_task

    path = tmp_path / "cartfail.yaml"
    path.write_text(
        """name: cartfail
robot: panda
world: tabletop
steps:
  - move: ready
  - move_relative: {translation: [0.0, 0.0, 1.5], min_fraction: 1.0}
""",
        encoding="utf-8",
    )
    report, _ = run_task(path)
    assert report.status == "failed"
    message = report.steps[-1].message
    assert message.startswith("Cartesian path feasible for ") and "% only (min_fraction 100.0 %): IK finds" in message
    assert message.count("feasible") == 1 and message.count("min_fraction") == 1, message


def test_a_key_beside_a_step_whose_own_value_is_wrong_still_says_where_it_goes(tmp_path: Path) -> None:
    path = tmp_path / "b.yaml"
    path.write_text("name: b\nrobot: panda\nworld: tabletop\nsteps:\n  - {descend: 0.05, eef_step: 0.01}\n",
                    encoding="utf-8")
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 2
    assert "b.yaml:5:15: steps[0].descend: expected a mapping, got a number" in result.output
    assert (
        "b.yaml:5:21: steps[0].eef_step: `eef_step` is a key of the `descend` step, so it goes inside the step's "
        "mapping\n"
    ) in result.output
