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
