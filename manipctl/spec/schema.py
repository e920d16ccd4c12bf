"""JSON Schemas of the file formats (draft-07 compatible), derived from the pydantic models."""

from __future__ import annotations

import json
from typing import Any

from pydantic import BaseModel
from pydantic.json_schema import GenerateJsonSchema

from manipctl.spec.robot import RobotConfig
from manipctl.spec.scene import World
from manipctl.spec.task import Task

DRAFT07 = "http://json-schema.org/draft-07/schema#"


class _Draft07(GenerateJsonSchema):
    """Pydantic emits 2020-12; keep to what draft-07 validators (and editors) understand."""

    def generate(self, schema: Any, mode: Any = "validation") -> dict[str, Any]:
        out = super().generate(schema, mode=mode)
        out["$schema"] = DRAFT07
        converted: dict[str, Any] = _draft07(out)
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
        return out
    if isinstance(node, list):
        return [_draft07(v) for v in node]
    return node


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


SCHEMAS = {"task": task_schema, "world": world_schema, "robot": robot_schema}


def schema_text(kind: str = "task") -> str:
    """The schema of one file format as the text shipped in `schema/<kind>.schema.json`."""
    return json.dumps(SCHEMAS[kind](), indent=2) + "\n"
