"""The JSON Schema (draft-07) of the file formats: `manipctl schema`, and agreement with the pydantic models.

An editor with the schema should flag what `manipctl validate` flags, short of the checks that need the robot
or the world (semantic checks) and the few value checks JSON Schema cannot state (`NOT_EXPRESSIBLE`).
"""

from __future__ import annotations

import json
import math
import typing
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from pydantic import BaseModel, ValidationError
from typer.testing import CliRunner

from manipctl.cli import app
from manipctl.spec.diagnostics import DiagnosticError, format_path
from manipctl.spec.loader import LoadedYaml, load_file, loads
from manipctl.spec.planning import PlannerConfig
from manipctl.spec.robot import RobotConfig
from manipctl.spec.scene import World
from manipctl.spec.schema import NOT_EXPRESSIBLE, PROPERTY_RULES, SCHEMAS, VALIDATOR_RULES, task_schema
from manipctl.spec.task import StepEntry, Task
from manipctl.spec.validate import check_file, file_kind

ROOT = Path(__file__).resolve().parents[1]
BAD = ROOT / "tests" / "bad"
MODELS: dict[str, type[BaseModel]] = {"task": Task, "world": World, "robot": RobotConfig}
MODELINE = {"task": "../schema/task.schema.json", "world": "../schema/world.schema.json"}

# Bad cases that only the models reject, and the NOT_EXPRESSIBLE entry that says why.
PYDANTIC_ONLY = {"camera_far_before_near": "Camera", "quaternion_not_unit": "Quat"}


def as_json(data: Any) -> Any:
    """The data as a JSON document: what a JSON Schema validates. JSON has no inf or nan (ValueError)."""
    return json.loads(json.dumps(data, allow_nan=False))


def schema_errors(kind: str, data: Any) -> list[jsonschema.ValidationError]:
    return list(jsonschema.Draft7Validator(SCHEMAS[kind]()).iter_errors(as_json(data)))


def pydantic_accepts(kind: str, data: Any) -> bool:
    try:
        MODELS[kind].model_validate(data)
    except ValidationError:
        return False
    return True


# --- the command ------------------------------------------------------------------------------------------------


def test_schema_command_prints_the_task_schema() -> None:
    result = CliRunner().invoke(app, ["schema"])
    assert result.exit_code == 0
    schema = json.loads(result.stdout)
    assert schema == task_schema()
    assert schema["$schema"] == "http://json-schema.org/draft-07/schema#"
    assert schema["title"] == "manipctl task"
    jsonschema.Draft7Validator.check_schema(schema)


def test_schema_command_writes_a_file(tmp_path: Path) -> None:
    out = tmp_path / "sub" / "task.schema.json"
    result = CliRunner().invoke(app, ["schema", "--output", str(out)])
    assert result.exit_code == 0
    assert result.stdout.strip() == f"wrote {out}"
    assert json.loads(out.read_text(encoding="utf-8")) == task_schema()


@pytest.mark.parametrize("kind", sorted(SCHEMAS))
def test_every_schema_is_draft07(kind: str) -> None:
    result = CliRunner().invoke(app, ["schema", "--kind", kind])
    assert result.exit_code == 0
    schema = json.loads(result.stdout)
    jsonschema.Draft7Validator.check_schema(schema)
    text = json.dumps(schema)
    for keyword in ("prefixItems", "$defs", "discriminator", "unevaluatedProperties", "dependentRequired"):
        assert f'"{keyword}"' not in text, keyword
    assert "#/definitions/" in text


def test_unknown_schema_kind_is_refused() -> None:
    result = CliRunner().invoke(app, ["schema", "--kind", "scene"])
    assert result.exit_code == 2
    assert "unknown kind 'scene'" in result.stderr


# --- shipped files pass both --------------------------------------------------------------------------------------


def shipped() -> list[Path]:
    return [
        *sorted((ROOT / "tasks").glob("*.yaml")),
        *sorted((ROOT / "worlds").glob("*.yaml")),
        ROOT / "robots" / "panda" / "robot.yaml",
        ROOT / "tests" / "good" / "every_step.yaml",
    ]


@pytest.mark.parametrize("path", shipped(), ids=lambda p: str(p.relative_to(ROOT)))
def test_shipped_files_pass_the_schema_and_the_models(path: Path) -> None:
    loaded = load_file(path)
    kind = file_kind(path, loaded.data, loaded.source.lines)
    assert kind == ("robot" if path.name == "robot.yaml" else "world" if path.parent.name == "worlds" else "task")
    assert schema_errors(kind, loaded.data) == []
    assert pydantic_accepts(kind, loaded.data)
    assert check_file(path) == []
    if path.parent.name in ("tasks", "worlds"):
        assert loaded.source.lines[0] == f"# yaml-language-server: $schema={MODELINE[kind]}"


def test_there_are_shipped_tasks() -> None:
    assert len(list((ROOT / "tasks").glob("*.yaml"))) >= 3


# --- the bad-case corpus: both reject the same cases ------------------------------------------------------------


def corpus() -> list[tuple[Path, LoadedYaml]]:
    """The bad cases the loader accepts (the rest are YAML-level errors, before any schema)."""
    out = []
    for path in sorted(BAD.rglob("*.yaml")):
        try:
            out.append((path, load_file(path)))
        except DiagnosticError:
            continue
    return out


def case_id(path: Path) -> str:
    rel = path.relative_to(BAD)
    return str(rel.parent if rel.name == "robot.yaml" else rel.with_suffix(""))


CORPUS = corpus()


@pytest.mark.parametrize(("path", "loaded"), CORPUS, ids=[case_id(p) for p, _ in CORPUS])
def test_schema_and_models_agree_on_the_bad_cases(path: Path, loaded: LoadedYaml) -> None:
    kind = file_kind(path, loaded.data, loaded.source.lines)
    name = case_id(path)
    models_accept = pydantic_accepts(kind, loaded.data)
    try:
        errors = schema_errors(kind, loaded.data)
    except ValueError:  # inf / nan: not a JSON document, so no JSON Schema accepts it
        assert not models_accept
        return
    if name in PYDANTIC_ONLY:
        assert PYDANTIC_ONLY[name] in NOT_EXPRESSIBLE
        assert not models_accept and errors == []
        return
    assert (errors == []) == models_accept, [e.message[:200] for e in errors]
    if models_accept:
        # a semantic case: the schema cannot know, `manipctl validate` does
        assert check_file(path) != []
        return
    # both reject, and at the same place: every schema error is at (or above) a path the models point at
    paths = [d.path for d in check_file(path)]
    for err in errors:
        where = format_path(tuple(err.absolute_path))
        assert any(p == where or p.startswith((where + ".", where + "[")) or not where for p in paths), (where, paths)


def test_the_agreement_test_is_not_vacuous() -> None:
    kinds = {case_id(p): (file_kind(p, lo.data, lo.source.lines), lo) for p, lo in CORPUS}
    rejected = [n for n, (k, lo) in kinds.items() if not pydantic_accepts(k, lo.data)]
    accepted = [n for n, (k, lo) in kinds.items() if pydantic_accepts(k, lo.data)]
    assert len(rejected) >= 40
    assert len(accepted) >= 25


def test_non_finite_numbers_are_not_json() -> None:
    data = loads("name: t\nrobot: panda\nsteps:\n  - wait: .inf\n").data
    assert data["steps"][0]["wait"] == math.inf
    with pytest.raises(ValueError):
        as_json(data)
    assert not pydantic_accepts("task", data)


GOOD_VARIANTS = [
    # null is "not given" for the models; the schema rules agree
    "steps:\n  - move: {named: ready, joints: null, pose: null}\n",
    "steps:\n  - gripper: open\n  - gripper: {width: 0.02}\n",
    "steps:\n  - pick: {candidates: detected}\n",
    "steps:\n  - move_relative: {rotation: [0.0, 0.0, 0.5]}\n",
    "steps:\n  - move: {pose: {xyz: [0.3, 0.0, 0.3], orientation: top_down, yaw: 1.0}}\n",
    "steps:\n  - grasp: {object: table}\n  - release: table\n",
    "steps:\n  - wait: 1\n  - wait: {duration: 0}\n",
    "steps:\n  - check: {robot_at: home}\n",
    "planning:\n  ompl:\n    request_adapters: >-\n      default_planning_request_adapters/CheckStartStateBounds\n"
    "      default_planning_request_adapters/CheckStartStateCollision\n"
    "  planner_configs:\n    Star: {type: geometric::RRTstar, range: 0.1, goal_bias: 0.05}\n"
    "  kinematics:\n    arm: {kinematics_solver: kdl_kinematics_plugin/KDLKinematicsPlugin}\n"
    "steps:\n  - move: {named: ready, planner: Star}\n",
    "world: {moveit_scene: scene.yaml}\nsteps:\n  - wait: 1\n",
    "world: {floor: false, objects: {box: {shape: box, size: [0.1, 0.1, 0.1], pose: {xyz: [0.5, 0.0, 0.05]}}}}\n"
    "steps:\n  - wait: 1\n",
]

BAD_VARIANTS = [
    "steps:\n  - move: {named: ready, joints: null, pose: {xyz: [0.3, 0.0, 0.3]}}\n",
    "steps:\n  - gripper: null\n",
    "steps:\n  - gripper: {}\n",
    "steps:\n  - release: {state: open, width: 0.04}\n",
    "steps:\n  - move_relative: {}\n",
    "steps:\n  - approach: {object: table, pose: {xyz: [0.3, 0.0, 0.3]}}\n",
    "steps:\n  - descend: {}\n",
    "steps:\n  - move: {pose: {xyz: [0.3, 0.0, 0.3], rpy: [0.0, 0.0, 0.0], quat_xyzw: [0.0, 0.0, 0.0, 1.0]}}\n",
    "frames:\n  f: {transform: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0], quat_xyzw: [0.0, 0.0, 0.0, 1.0]}}\n"
    "steps:\n  - wait: 1\n",
    "steps:\n  - check: {in_region: bin}\n",
    "planning:\n  ompl: {planning_plugin: ompl_interface/Nope}\nsteps:\n  - wait: 1\n",
    "planning:\n  ompl: {request_adapters: default_planning_request_adapters/Nope}\nsteps:\n  - wait: 1\n",
    "planning:\n  planner_configs:\n    P: {type: geometric::PRM, range: 0.1}\nsteps:\n  - wait: 1\n",
    "regions:\n  1bin: {center: [0.0, 0.0, 0.0], size: [0.1, 0.1, 0.1]}\nsteps:\n  - wait: 1\n",
]


@pytest.mark.parametrize("body", GOOD_VARIANTS)
def test_both_accept(body: str) -> None:
    data = loads("name: t\nrobot: panda\n" + body).data
    assert pydantic_accepts("task", data)
    assert [e.message for e in schema_errors("task", data)] == []


@pytest.mark.parametrize("body", BAD_VARIANTS)
def test_both_reject(body: str) -> None:
    data = loads("name: t\nrobot: panda\n" + body).data
    assert not pydantic_accepts("task", data)
    assert schema_errors("task", data) != []


# --- the rules cover every validator -----------------------------------------------------------------------------


def reachable_models(root: type[BaseModel]) -> set[type[BaseModel]]:
    """Every model class a file of `root` can contain."""
    seen: set[type[BaseModel]] = set()
    todo: list[Any] = [root]
    while todo:
        tp = todo.pop()
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            if tp in seen:
                continue
            seen.add(tp)
            todo += [f.annotation for f in tp.model_fields.values()]
            extra = typing.get_type_hints(tp).get("__pydantic_extra__")
            if extra is not None:
                todo += list(typing.get_args(extra))
        else:
            todo += list(typing.get_args(tp))
    return seen


def test_every_validated_model_of_a_task_has_schema_rules() -> None:
    handled_elsewhere = {
        StepEntry: "task.py's json_schema_extra: exactly one step type",
        PlannerConfig: "its own __get_pydantic_json_schema__ lists the planner types",
    }
    for model in reachable_models(Task):
        decorators = model.__pydantic_decorators__
        checks = [d for d in decorators.model_validators.values() if d.info.mode == "after"]
        if checks:
            assert model in VALIDATOR_RULES or model.__name__ in NOT_EXPRESSIBLE or model in handled_elsewhere, model
        fields = [d for d in decorators.field_validators.values() if d.info.mode != "before"]
        if fields:
            assert model in PROPERTY_RULES or model in handled_elsewhere, model
    assert set(VALIDATOR_RULES) <= reachable_models(Task)
