"""Base model and strict value types shared by every part of the file format."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    StrictBool,
    StrictFloat,
    StrictInt,
    StrictStr,
    WithJsonSchema,
)
from pydantic_core import PydanticCustomError

__all__ = [
    "MAX_COORDINATE",
    "NAME_PATTERN",
    "Bool",
    "Float",
    "Int",
    "Model",
    "Name",
    "NonNegFloat",
    "PosFloat",
    "PosInt",
    "PosVec3",
    "Position",
    "Quat",
    "Str",
    "Unit",
    "Vec3",
    "Vec4",
]


class Model(BaseModel):
    """Every model of the file format: immutable, unknown keys rejected, no inf/nan."""

    model_config = ConfigDict(
        frozen=True,
        extra="forbid",
        allow_inf_nan=False,
        populate_by_name=False,
    )


Float = StrictFloat
Int = StrictInt
Str = StrictStr
Bool = StrictBool
PosFloat = Annotated[StrictFloat, Field(gt=0)]
NonNegFloat = Annotated[StrictFloat, Field(ge=0)]
Unit = Annotated[StrictFloat, Field(ge=0, le=1)]
PosInt = Annotated[StrictInt, Field(gt=0)]
NAME_PATTERN = r"^[A-Za-z_][A-Za-z0-9_.\-/]*$"
Name = Annotated[StrictStr, Field(min_length=1, max_length=128, pattern=NAME_PATTERN)]


def _vector_schema(n: int) -> dict[str, Any]:
    return {"type": "array", "items": {"type": "number"}, "minItems": n, "maxItems": n}


def _fixed_length(n: int, what: str) -> Any:
    def check(value: Any) -> Any:
        if isinstance(value, list | tuple) and len(value) != n:
            raise PydanticCustomError(
                "vector_length", "expected {n} numbers {what}, got {got}", {"n": n, "what": what, "got": len(value)}
            )
        return value

    return check


def _unit_quaternion(q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    norm = sum(c * c for c in q) ** 0.5
    if abs(norm - 1.0) > 1e-2:
        raise PydanticCustomError(
            # pydantic's message templates take no format specs: format the norm here
            "quaternion_norm",
            "quaternion [x, y, z, w] must have unit norm, got norm {norm}",
            {"norm": f"{norm:.4f}"},
        )
    x, y, z, w = (c / norm for c in q)
    return (x, y, z, w)


Vec3 = Annotated[
    tuple[StrictFloat, StrictFloat, StrictFloat],
    BeforeValidator(_fixed_length(3, "[x, y, z]")),
    WithJsonSchema(_vector_schema(3)),
]
PosVec3 = Annotated[
    tuple[PosFloat, PosFloat, PosFloat],
    BeforeValidator(_fixed_length(3, "[x, y, z]")),
    WithJsonSchema({**_vector_schema(3), "items": {"type": "number", "exclusiveMinimum": 0}}),
]
MAX_COORDINATE = 100.0
"""Largest |x|, |y| or |z| of a position [m]: the world a task happens in (1e308 is a typo, not a place)."""


def _bounded(v: tuple[float, float, float]) -> tuple[float, float, float]:
    if max(abs(c) for c in v) > MAX_COORDINATE:
        raise PydanticCustomError(
            "world_size",
            "coordinates are bounded to the world: |x|, |y|, |z| <= {limit} m, got {value}",
            {"limit": f"{MAX_COORDINATE:g}", "value": f"[{', '.join(f'{c:g}' for c in v)}]"},
        )
    return v


Position = Annotated[
    tuple[StrictFloat, StrictFloat, StrictFloat],
    BeforeValidator(_fixed_length(3, "[x, y, z]")),
    AfterValidator(_bounded),
    WithJsonSchema({**_vector_schema(3), "items": {"type": "number", "minimum": -100, "maximum": 100}}),
]
"""A point or offset [m], each coordinate within MAX_COORDINATE."""
Vec4 = Annotated[
    tuple[StrictFloat, StrictFloat, StrictFloat, StrictFloat],
    BeforeValidator(_fixed_length(4, "[r, g, b, a]")),
    WithJsonSchema(_vector_schema(4)),
]
Quat = Annotated[
    tuple[StrictFloat, StrictFloat, StrictFloat, StrictFloat],
    BeforeValidator(_fixed_length(4, "[x, y, z, w]")),
    AfterValidator(_unit_quaternion),
    WithJsonSchema(_vector_schema(4)),
]
