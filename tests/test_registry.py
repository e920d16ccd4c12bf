"""The step registry: every step type is documented (docstring, field descriptions, units) and used somewhere."""

from __future__ import annotations

import re
import typing
from pathlib import Path
from typing import Any

import pytest

from manipctl.spec.loader import load_file
from manipctl.spec.steps.base import StepModel
from manipctl.spec.steps.registry import STEPS, StepSpec
from manipctl.spec.task import StepEntry, Task
from manipctl.spec.validation import validate_model

ROOT = Path(__file__).resolve().parents[1]

UNIT = re.compile(r"\[[^\]]+\]")

# Real-valued fields without a physical unit: ratios and scores. Their descriptions say so. (Integer fields are
# counts and need no unit.)
DIMENSIONLESS = {
    "max_velocity_scaling_factor": "fraction",
    "max_acceleration_scaling_factor": "fraction",
    "min_fraction": "fraction",
    "jump_threshold": "moveit semantics",
    "score_threshold": "scor",
}


def is_real(annotation: Any) -> bool:
    """Whether a field holds real numbers (a float, or a tuple / list / dict of them)."""
    if annotation is float:
        return True
    return any(is_real(arg) for arg in typing.get_args(annotation))


@pytest.mark.parametrize("name", list(STEPS))
def test_step_is_documented(name: str) -> None:
    spec = STEPS[name]
    model = spec.model
    assert spec.name == name
    assert re.fullmatch(r"[a-z][a-z_]*", name)
    assert issubclass(model, StepModel)
    doc = model.__dict__.get("__doc__")
    assert doc and doc.strip(), f"{model.__name__} has no docstring of its own"
    assert spec.summary == doc.strip().splitlines()[0]
    assert len(spec.summary) >= 20
    for field_name, field in model.model_fields.items():
        description = field.description or ""
        assert len(description) >= 5, f"{name}.{field_name} has no description"
        if is_real(field.annotation):
            if field_name in DIMENSIONLESS:
                assert DIMENSIONLESS[field_name].lower() in description.lower(), (
                    f"{name}.{field_name}: say it is dimensionless"
                )
            else:
                assert UNIT.search(description), f"{name}.{field_name}: no unit in brackets in {description!r}"


@pytest.mark.parametrize("name", [n for n, s in STEPS.items() if s.model.shorthand])
def test_shorthand_names_a_field(name: str) -> None:
    model = STEPS[name].model
    assert model.shorthand in model.model_fields


def test_step_entry_has_one_field_per_step() -> None:
    assert set(StepEntry.model_fields) == {"name", *STEPS}


def valid_task_files() -> list[Path]:
    return [*sorted((ROOT / "tasks").glob("*.yaml")), *sorted((ROOT / "tests" / "good").glob("*.yaml"))]


def test_every_step_appears_in_a_valid_task_file() -> None:
    used: dict[str, list[str]] = {}
    for path in valid_task_files():
        task = validate_model(Task, load_file(path))
        for entry in task.steps:
            used.setdefault(entry.kind, []).append(path.name)
    assert set(STEPS) - set(used) == set(), "write these steps into tasks/ or tests/good/"


def test_registry_is_the_one_list() -> None:
    assert all(isinstance(s, StepSpec) for s in STEPS.values())
    models = [s.model for s in STEPS.values()]
    assert len(set(models)) == len(models)


def test_step_traits_come_from_the_registry() -> None:
    from manipctl import interpreter
    from manipctl.spec.steps.base import CartesianOptions, MotionOptions

    moves = {name for name, spec in STEPS.items() if spec.moves_arm}
    keeps = {name for name, spec in STEPS.items() if spec.keeps_released}
    assert moves == interpreter._MOTIONS and keeps == interpreter._KEEP_RELEASED
    # a step that moves the arm in a straight line takes the motion options; pick runs its own motions
    for name, spec in STEPS.items():
        if issubclass(spec.model, CartesianOptions):
            assert spec.moves_arm, name
        if spec.moves_arm:
            assert issubclass(spec.model, MotionOptions), name
    assert moves == {"move", "move_relative", "cartesian", "approach", "descend", "retreat", "place"}
    # after a release: backing off, waiting, checking and opening further keep the fingers' contact allowed
    assert keeps == {"retreat", "wait", "check", "gripper", "move_relative"}
    assert not STEPS["pick"].moves_arm and not STEPS["release"].keeps_released


def test_every_step_type_has_a_handler_and_every_handler_a_type() -> None:
    from manipctl.steps.registry import HANDLERS

    assert list(HANDLERS) == list(STEPS)
    for name, handler in HANDLERS.items():
        # the handler module of a step type is named after it and runs that type's model
        assert handler.__module__ == f"manipctl.steps.{name}", name
        assert typing.get_type_hints(handler)["step"] is STEPS[name].model, name
