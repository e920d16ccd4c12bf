"""Validate loaded YAML against a pydantic model; turn every error into a positioned diagnostic."""

from __future__ import annotations

import types
import typing
from collections.abc import Sequence
from typing import Any, TypeVar, Union, get_args, get_origin

from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

from manipctl.spec.diagnostics import Diagnostic, DiagnosticError, FieldPath
from manipctl.spec.loader import LoadedYaml
from manipctl.spec.suggest import closest

M = TypeVar("M", bound=BaseModel)


def data_path(data: Any, loc: Sequence[str | int]) -> tuple[FieldPath, list[str | int]]:
    """Split a pydantic `loc` into the part that exists in `data` and the rest.

    Components that name no key of the data at hand (discriminator tags, union branch names, a model's
    internal field after a `mode="before"` reshaping) are skipped, as rendercv does.
    """
    path: list[str | int] = []
    skipped: list[str | int] = []
    node = data
    for part in loc:
        if isinstance(node, dict) and isinstance(part, str) and part in node:
            path.append(part)
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            path.append(part)
            node = node[part]
        else:
            skipped.append(part)
    return tuple(path), skipped


def _unwrap(tp: Any) -> list[Any]:
    """Member types of an annotation: Optional/Union/Annotated peeled off."""
    origin = get_origin(tp)
    if origin is typing.Annotated:
        return _unwrap(get_args(tp)[0])
    if origin in (Union, types.UnionType):
        out: list[Any] = []
        for arg in get_args(tp):
            out += _unwrap(arg)
        return out
    return [tp]


def model_at(root: type[BaseModel], loc: Sequence[str | int]) -> type[BaseModel] | None:
    """The model class whose fields apply at `loc` (best effort), for suggesting keys."""
    current: list[Any] = [root]
    for part in loc:
        nxt: list[Any] = []
        for tp in current:
            origin = get_origin(tp)
            if isinstance(tp, type) and issubclass(tp, BaseModel):
                field = tp.model_fields.get(str(part))
                if field is not None:
                    nxt += _unwrap(field.annotation)
                elif tp.__name__ == part or _tag_matches(tp, part):
                    nxt.append(tp)
                else:
                    extra = tp.__pydantic_fields__ and getattr(tp, "__annotations__", {}).get("__pydantic_extra__")
                    if extra is not None:
                        nxt += _unwrap(_extra_value_type(tp))
            elif origin in (dict,):
                nxt += _unwrap(get_args(tp)[1])
            elif origin in (list, tuple):
                args = get_args(tp)
                if args:
                    nxt += _unwrap(args[0])
        current = [t for t in nxt if t is not type(None)]
        if not current:
            return None
    for tp in current:
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            return tp
    return None


def _extra_value_type(tp: type[BaseModel]) -> Any:
    hints = typing.get_type_hints(tp)
    extra = hints.get("__pydantic_extra__")
    if extra is None:
        return type(None)
    args = get_args(extra)
    return args[1] if len(args) == 2 else type(None)


def _tag_matches(tp: type[BaseModel], part: str | int) -> bool:
    for name in ("shape", "type", "kind"):
        field = tp.model_fields.get(name)
        if field is not None and get_origin(field.annotation) is typing.Literal:
            return part in get_args(field.annotation)
    return False


def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return f"the string '{value}'" if len(value) < 40 else "a string"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    if value is None:
        return "null"
    return type(value).__name__


def _message(err: ErrorDetails, root: type[BaseModel], loc: Sequence[str | int]) -> str:
    kind = err["type"]
    value = err.get("input")
    if kind == "missing":
        return f"missing required key '{loc[-1]}'"
    if kind == "extra_forbidden":
        key = str(loc[-1])
        owner = model_at(root, loc[:-1])
        allowed = sorted(owner.model_fields) if owner is not None else []
        if owner is not None and owner.__name__ == "StepEntry":
            from manipctl.steps.registry import STEPS

            hint = closest(key, STEPS)
            did = f" (did you mean '{hint}'?)" if hint else ""
            return f"unknown step type '{key}'{did}; step types: {', '.join(STEPS)} (see manipctl steps)"
        hint = closest(key, allowed)
        did = f" (did you mean '{hint}'?)" if hint else ""
        listing = f"; allowed keys: {', '.join(allowed)}" if allowed else ""
        return f"unknown key '{key}'{did}{listing}"
    if kind in ("float_type", "float_parsing", "int_type", "int_parsing"):
        want = "an integer" if kind.startswith("int") else "a number"
        return f"expected {want}, got {_type_name(value)}"
    if kind == "int_from_float":
        return f"expected an integer, got {value}"
    if kind in ("string_type",):
        return f"expected a string, got {_type_name(value)}"
    if kind in ("bool_type", "bool_parsing"):
        return f"expected true or false, got {_type_name(value)}"
    if kind in ("dict_type", "model_type", "model_attributes_type"):
        return f"expected a mapping, got {_type_name(value)}"
    if kind in ("list_type", "tuple_type"):
        return f"expected a list, got {_type_name(value)}"
    if kind == "finite_number":
        return "expected a finite number (inf and nan are not allowed)"
    if kind == "union_tag_invalid":
        ctx = err.get("ctx") or {}
        return f"unknown {ctx.get('discriminator', 'kind').strip(chr(39))} '{ctx.get('tag')}'; expected one of: " + str(
            ctx.get("expected_tags", "")
        ).replace("'", "")
    if kind == "union_tag_not_found":
        ctx = err.get("ctx") or {}
        return f"missing key {ctx.get('discriminator', '')}"
    if kind == "literal_error":
        ctx = err.get("ctx") or {}
        return f"got {_type_name(value)}; expected one of: {str(ctx.get('expected', '')).replace(chr(39), '')}"
    if kind == "too_short" or kind == "too_long":
        return err["msg"].replace("Value should", "expected").replace("List should", "expected a list with")
    msg = err["msg"]
    for prefix in ("Value error, ", "Assertion failed, "):
        msg = msg.removeprefix(prefix)
    return msg[:1].lower() + msg[1:] if msg[:2] != msg[:2].upper() else msg


def diagnostics_from(
    exc: ValidationError, loaded: LoadedYaml, root: type[BaseModel], prefix: FieldPath = ()
) -> list[Diagnostic]:
    out: list[Diagnostic] = []
    seen: set[tuple[int, int, str]] = set()
    data = loaded.data
    for part in prefix:
        data = data[part]
    for err in exc.errors(include_url=False):
        loc = list(err["loc"])
        kind = err["type"]
        if kind == "missing":
            parent, skipped = data_path(data, loc[:-1])
            path = (*prefix, *parent)
            semantic = [*parent, loc[-1]]
            diag = loaded.source.diagnostic(loaded.mark(path), [*prefix, *semantic], _message(err, root, loc))
        elif kind == "extra_forbidden":
            found, skipped = data_path(data, loc)
            clean = [p for p in loc if p not in skipped or p == loc[-1]]
            diag = loaded.diagnostic((*prefix, *found), _message(err, root, clean), prefer_key=True)
        else:
            found, skipped = data_path(data, loc)
            clean_loc = [p for p in loc if p not in skipped]
            if kind == "union_tag_invalid":
                tag_key = str((err.get("ctx") or {}).get("discriminator", "")).strip("'")
                node = loaded.data
                for part in (*prefix, *found):
                    node = node[part]
                if isinstance(node, dict) and tag_key in node:
                    found = (*found, tag_key)
            diag = loaded.diagnostic((*prefix, *found), _message(err, root, clean_loc))
        ident = (diag.line, diag.column, diag.message)
        if ident in seen:
            continue
        seen.add(ident)
        out.append(diag)
    return out


def validate_model(model: type[M], loaded: LoadedYaml, prefix: FieldPath = ()) -> M:
    """Validate `loaded.data` (or its sub-tree at `prefix`) as `model`; DiagnosticError on failure."""
    data = loaded.data
    for part in prefix:
        data = data[part]
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise DiagnosticError(diagnostics_from(exc, loaded, model, prefix)) from None
