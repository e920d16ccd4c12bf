"""JSON Schemas of the file formats (draft-07 compatible), derived from the pydantic models."""

from __future__ import annotations

import itertools
import json
import re
from collections.abc import Callable
from typing import Any

from pydantic import BaseModel
from pydantic.json_schema import GenerateJsonSchema

from manipctl.spec.conditions import PREDICATES, Condition
from manipctl.spec.planning import (
    KINEMATICS_SOLVERS,
    PLANNER_PARAMETERS,
    PLANNING_PLUGINS,
    REQUEST_ADAPTERS,
    RESPONSE_ADAPTERS,
    UNAVAILABLE_PLUGINS,
    UNSETTABLE_PARAMETERS,
    KinematicsConfig,
    PipelineConfig,
    PlannerConfig,
    PlanningConfig,
)
from manipctl.spec.poses import Pose, Transform
from manipctl.spec.robot import RobotConfig
from manipctl.spec.scene import World
from manipctl.spec.steps.approach import Approach
from manipctl.spec.steps.check import Check
from manipctl.spec.steps.descend import Descend
from manipctl.spec.steps.grasp import Grasp
from manipctl.spec.steps.gripper import Gripper
from manipctl.spec.steps.move import Move
from manipctl.spec.steps.move_relative import MoveRelative
from manipctl.spec.steps.pick import Pick
from manipctl.spec.steps.place import Place
from manipctl.spec.steps.release import Release
from manipctl.spec.sweep import Sweep
from manipctl.spec.task import Task

DRAFT07 = "http://json-schema.org/draft-07/schema#"


class _Draft07(GenerateJsonSchema):
    """Pydantic emits 2020-12; keep to what draft-07 validators (and editors) understand."""

    def generate(self, schema: Any, mode: Any = "validation") -> dict[str, Any]:
        out = super().generate(schema, mode=mode)
        out["$schema"] = DRAFT07
        converted: dict[str, Any] = _draft07(out)
        _add_validator_rules(converted.get("definitions", {}))
        return converted


def _draft07(node: Any) -> Any:
    if isinstance(node, dict):
        out = {k: _draft07(v) for k, v in node.items()}
        if "$defs" in out:
            out["definitions"] = out.pop("$defs")
        if "$ref" in out and isinstance(out["$ref"], str):
            out["$ref"] = out["$ref"].replace("#/$defs/", "#/definitions/")
            # draft-07 ignores siblings of $ref: wrap when there are any
            siblings = {k: v for k, v in out.items() if k != "$ref"}
            if siblings:
                return {"allOf": [{"$ref": out["$ref"]}], **siblings}
        if "prefixItems" in out:
            raise ValueError("tuple schema (prefixItems) is not draft-07 compatible")
        if out.get("discriminator") is not None:
            out.pop("discriminator")
        _name_keys(out)
        return out
    if isinstance(node, list):
        return [_draft07(v) for v in node]
    return node


def _name_keys(node: dict[str, Any]) -> None:
    """`dict[Name, X]`: pydantic puts the key pattern in `patternProperties`, which lets any key that does not
    match through unchecked; draft-07's `propertyNames` rejects it, as pydantic does."""
    patterns = node.get("patternProperties")
    names = node.get("propertyNames")
    if not isinstance(patterns, dict) or len(patterns) != 1 or "additionalProperties" in node:
        return
    ((pattern, value),) = patterns.items()
    node.pop("patternProperties")
    node["propertyNames"] = {**(names if isinstance(names, dict) else {}), "pattern": pattern}
    node["additionalProperties"] = value


# --- what the models' validators check, said in JSON Schema ----------------------------------------------
# Pydantic cannot turn a `model_validator` into schema; these rules do, so that an editor flags what
# `manipctl validate` flags. tests/test_schema.py checks that every validated model reachable from a task file
# is listed here (or in NOT_EXPRESSIBLE) and that both reject the bad-case corpus alike.

Rule = dict[str, Any]


def _given(field: str) -> Rule:
    """`field` is present and not null (the models treat null as absent)."""
    return {"required": [field], "properties": {field: {"not": {"type": "null"}}}}


def exactly_one(*fields: str) -> Rule:
    return {"oneOf": [_given(f) for f in fields]}


def at_most_one(*fields: str) -> Rule:
    return {"not": {"anyOf": [{"allOf": [_given(a), _given(b)]} for a, b in itertools.combinations(fields, 2)]}}


def _all_zero_or_absent(field: str) -> Rule:
    return {"properties": {field: {"items": {"const": 0}}}}


def _condition_rules() -> list[Rule]:
    return [exactly_one(*PREDICATES), {"if": {"not": _given("robot_at")}, "then": _given("object")}]


def _planner_params_rule() -> Rule:
    value = {"type": ["number", "boolean", "string"]}
    return {
        "allOf": [
            {
                "if": {"required": ["type"], "properties": {"type": {"const": kind}}},
                "then": {
                    "propertyNames": {"enum": ["type", "params", *params]},
                    "properties": {
                        "params": {
                            "type": "object",
                            "propertyNames": {"enum": list(params)},
                            "additionalProperties": value,
                        }
                    },
                },
            }
            for kind, params in (
                (kind, (*params, *UNSETTABLE_PARAMETERS.get(kind, {}))) for kind, params in PLANNER_PARAMETERS.items()
            )
        ]
    }


def _name_list(names: tuple[str, ...]) -> Rule:
    """A list of names, or MoveIt's older form: one whitespace-separated string of them."""
    one = "|".join(re.escape(n) for n in names)
    return {
        "anyOf": [
            {"type": "array", "items": {"enum": list(names)}},
            {"type": "string", "pattern": f"^\\s*({one})(\\s+({one}))*\\s*$"},
        ]
    }


PropertyFix = Callable[[dict[str, Any]], dict[str, Any]]


def _enum(names: tuple[str, ...] | list[str]) -> PropertyFix:
    def fix(prop: dict[str, Any]) -> dict[str, Any]:
        changed: dict[str, Any] = _map_strings(prop, lambda node: {**node, "enum": list(names)})
        return changed

    return fix


def _replace(rule: Rule) -> PropertyFix:
    def fix(prop: dict[str, Any]) -> dict[str, Any]:
        kept = {k: v for k, v in prop.items() if k in ("description", "title", "default")}
        return {**kept, **rule}

    return fix


def _map_strings(node: Any, change: Callable[[dict[str, Any]], dict[str, Any]]) -> Any:
    if isinstance(node, dict):
        out = {k: _map_strings(v, change) for k, v in node.items()}
        return change(out) if out.get("type") == "string" else out
    if isinstance(node, list):
        return [_map_strings(v, change) for v in node]
    return node


VALIDATOR_RULES: dict[type[BaseModel], list[Rule]] = {
    Move: [exactly_one("named", "joints", "pose")],
    Approach: [exactly_one("object", "pose")],
    Descend: [exactly_one("object", "to", "distance")],
    Place: [exactly_one("at", "region", "tcp")],
    Gripper: [exactly_one("state", "width")],
    Grasp: [at_most_one("width", "state", "force")],
    Release: [at_most_one("state", "width")],
    MoveRelative: [{"not": {"allOf": [_all_zero_or_absent("translation"), _all_zero_or_absent("rotation")]}}],
    Pick: [{"if": {"properties": {"candidates": {"const": "planner"}}}, "then": _given("object")}],
    Pose: [at_most_one("rpy", "quat_xyzw", "orientation"), {"if": _given("yaw"), "then": _given("orientation")}],
    Transform: [at_most_one("quat_xyzw", "rpy")],
    Condition: _condition_rules(),
    Check: _condition_rules(),
    PlannerConfig: [_planner_params_rule()],
}
"""Cross-field rules of a model's `model_validator`, by model."""

PROPERTY_RULES: dict[type[BaseModel], dict[str, PropertyFix]] = {
    PipelineConfig: {
        "planning_plugin": _enum((*PLANNING_PLUGINS, *UNAVAILABLE_PLUGINS)),
        "planning_plugins": _enum((*PLANNING_PLUGINS, *UNAVAILABLE_PLUGINS)),
        "request_adapters": _replace(_name_list(REQUEST_ADAPTERS)),
        "response_adapters": _replace(_name_list(RESPONSE_ADAPTERS)),
    },
    PlanningConfig: {
        "planning_plugins": _enum((*PLANNING_PLUGINS, *UNAVAILABLE_PLUGINS)),
        "request_adapters": _replace(_name_list(REQUEST_ADAPTERS)),
        "response_adapters": _replace(_name_list(RESPONSE_ADAPTERS)),
    },
    KinematicsConfig: {"kinematics_solver": _enum(list(KINEMATICS_SOLVERS))},
}
"""Name checks of a model's `field_validator`s, as changes to the property schemas."""

NOT_EXPRESSIBLE: dict[str, str] = {
    "Camera": "far > near compares two values",
    "Quat": "a unit norm needs arithmetic",
    "KinematicsConfig": "epsilon equal to tolerance compares two values",
}
"""Checks JSON Schema cannot state; only `manipctl validate` makes them."""


def _object_schema(definition: dict[str, Any]) -> dict[str, Any]:
    """The object form of a definition (a step with a shorthand is `anyOf: [object, shorthand value]`)."""
    if "properties" in definition or "anyOf" not in definition:
        return definition
    for branch in definition["anyOf"]:
        if isinstance(branch, dict) and branch.get("type") == "object":
            return branch
    return definition


def _drop_null_shorthand(definition: dict[str, Any]) -> None:
    """`gripper: null` is not the shorthand `gripper: open`: the shorthand branch takes no null."""
    if "properties" in definition or "anyOf" not in definition:
        return
    for branch in definition["anyOf"]:
        if isinstance(branch, dict) and isinstance(branch.get("anyOf"), list):
            branch["anyOf"] = [b for b in branch["anyOf"] if b != {"type": "null"}]


def _add_validator_rules(definitions: dict[str, Any]) -> None:
    for definition in definitions.values():
        _drop_null_shorthand(definition)
    for model, rules in VALIDATOR_RULES.items():
        definition = definitions.get(model.__name__)
        if definition is None:
            continue
        target = _object_schema(definition)
        target["allOf"] = [*target.get("allOf", []), *rules]
    for model, fixes in PROPERTY_RULES.items():
        definition = definitions.get(model.__name__)
        if definition is None:
            continue
        props = _object_schema(definition).get("properties", {})
        for name, fix in fixes.items():
            props[name] = fix(props[name])


def model_schema(model: type[BaseModel], title: str) -> dict[str, Any]:
    schema = model.model_json_schema(schema_generator=_Draft07)
    schema["title"] = title
    return schema


def task_schema() -> dict[str, Any]:
    return model_schema(Task, "manipctl task")


def world_schema() -> dict[str, Any]:
    return model_schema(World, "manipctl world")


def robot_schema() -> dict[str, Any]:
    return model_schema(RobotConfig, "manipctl robot")


def sweep_schema() -> dict[str, Any]:
    return model_schema(Sweep, "manipctl sweep")


SCHEMAS = {"task": task_schema, "world": world_schema, "robot": robot_schema, "sweep": sweep_schema}


def schema_text(kind: str = "task") -> str:
    """The schema of one file format as the text shipped in `schema/<kind>.schema.json`."""
    return json.dumps(SCHEMAS[kind](), indent=2) + "\n"
