"""Validate loaded YAML against a pydantic model; turn every error into a positioned diagnostic."""

from __future__ import annotations

import json
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar, Union, get_args, get_origin

from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

from manipctl.spec.base import NAME_PATTERN
from manipctl.spec.diagnostics import Diagnostic, DiagnosticError, FieldPath
from manipctl.spec.loader import LoadedYaml
from manipctl.spec.suggest import closest

M = TypeVar("M", bound=BaseModel)


def data_path(data: Any, loc: Sequence[str | int]) -> tuple[FieldPath, list[str | int]]:
    """Split a pydantic `loc` into the part that exists in `data` and the rest.

    Components that name no key of the data at hand (discriminator tags, union branch names, a model's
    internal field after a `mode="before"` reshaping) are skipped, as rendercv does.
    """
    path, skipped = _walk(data, loc)
    return path, [loc[k] for k in skipped]


def _walk(data: Any, loc: Sequence[str | int]) -> tuple[FieldPath, tuple[int, ...]]:
    """The components of `loc` that are keys (indices) of `data`, and the indices of those that are not."""
    path: list[str | int] = []
    skipped: list[int] = []
    node = data
    for i, part in enumerate(loc):
        if isinstance(node, dict) and isinstance(part, str) and part in node:
            path.append(part)
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            path.append(part)
            node = node[part]
        else:
            skipped.append(i)
    return tuple(path), tuple(skipped)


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


_BOUNDS = {
    "greater_than": ("greater than", "gt"),
    "greater_than_equal": ("greater than or equal to", "ge"),
    "less_than": ("less than", "lt"),
    "less_than_equal": ("less than or equal to", "le"),
}

# What a value of the wrong type was expected to be, by pydantic error type (strict mode).
_TYPE_ERRORS = {
    "string_type": "a string",
    "float_type": "a number",
    "float_parsing": "a number",
    "int_type": "an integer",
    "int_parsing": "an integer",
    "bool_type": "true or false",
    "bool_parsing": "true or false",
    "dict_type": "a mapping",
    "model_type": "a mapping",
    "model_attributes_type": "a mapping",
    "list_type": "a list",
    "tuple_type": "a list",
    "none_required": "null",
}


def _flow(value: Any) -> str:
    """`value` as YAML flow text, for a corrected line in a message."""
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_flow(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_flow(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, str):
        plain = value and not any(c in value for c in ":{}[],#&*!|>'\"%@`") and value.strip() == value
        return value if plain else json.dumps(value)
    return str(value)


def _step_models(entry_model: type[BaseModel]) -> dict[str, type[BaseModel]]:
    """The step models of a step entry model, by step type (its fields other than `name`, in the registry's
    order)."""
    out: dict[str, type[BaseModel]] = {}
    for key, info in entry_model.model_fields.items():
        if key != "name" and isinstance(info.annotation, type) and issubclass(info.annotation, BaseModel):
            out[key] = info.annotation
    return out


def _misplaced_step_keys(entry: Mapping[str, Any], models: Mapping[str, type[BaseModel]]) -> str | None:
    """For a step entry with keys beside its step type that belong inside it (or are typos of its keys): the
    message, with the corrected line. `models`: the step models by step type."""
    kinds = [k for k in entry if k in models]
    if len(kinds) != 1:
        return None
    kind = kinds[0]
    model = models[kind]
    fields = [f for f in model.model_fields if f != "name"]
    beside = [k for k in entry if k not in models and k != "name"]
    # a near-miss of a key of this step, unless it is rather a near-miss of another step type
    renamed = {k: (k if k in fields else None if closest(k, models) else closest(k, fields)) for k in beside}
    if not beside or any(v is None for v in renamed.values()):
        others = sorted(s for s, spec in models.items() if beside and beside[0] in spec.model_fields)
        if len(beside) == 1 and others:
            return (
                f"`{beside[0]}` is not a key of the `{kind}` step (it is a key of the {', '.join(others)} steps, "
                "inside the step's mapping)"
            )
        return None
    names = ", ".join(f"`{k}`" if renamed[k] == k else f"`{k}` (did you mean `{renamed[k]}`?)" for k in beside)
    # the planning overrides: the fields of the step's `MotionOptions` base (found by name: spec imports no step
    # module, planning reads this one)
    options = next((c for c in model.__mro__ if c.__name__ == "MotionOptions"), None)
    motion = (
        options is not None
        and issubclass(options, BaseModel)
        and all(renamed[k] in options.model_fields for k in beside)
    )
    one = len(beside) == 1
    what = ("a planning override" if one else "planning overrides") if motion else ("a key" if one else "keys")
    it = "it goes" if one else "they go"
    message = f"{names} {'is' if one else 'are'} {what} of the `{kind}` step, so {it} inside the step's mapping"
    body = entry[kind]
    if body is None:
        body = {}
    elif not isinstance(body, dict | list) and (shorthand := getattr(model, "shorthand", None)) is not None:
        body = {shorthand: body}
    if not isinstance(body, dict):
        return message  # the step's own value is wrong too; its error says how
    fixed = {**body, **{renamed[k]: entry[k] for k in beside}}
    rest = {k: v for k, v in entry.items() if k not in beside}
    line = f"- {kind}: {_flow(fixed)}" if len(rest) == 1 else f"- {_flow({**rest, kind: fixed})}"
    return f"{message}: {line}"


def _message(
    err: ErrorDetails, root: type[BaseModel], loc: Sequence[str | int], entry: Mapping[str, Any] | None = None
) -> str:
    kind = err["type"]
    value = err.get("input")
    if kind == "missing":
        return f"missing required key '{loc[-1]}'"
    if kind == "extra_forbidden":
        key = str(loc[-1])
        owner = model_at(root, loc[:-1])
        allowed = sorted(owner.model_fields) if owner is not None else []
        if owner is not None and owner.__name__ == "StepEntry":
            # a step entry's keys are its name and the step types, in the registry's order
            types = [k for k in owner.model_fields if k != "name"]
            misplaced = _misplaced_step_keys(entry, _step_models(owner)) if entry is not None else None
            if misplaced is not None:
                return misplaced
            hint = closest(key, types)
            did = f" (did you mean '{hint}'?)" if hint else ""
            return f"unknown step type '{key}'{did}; step types: {', '.join(types)} (see manipctl steps)"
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
        return f"missing required key {ctx.get('discriminator', '')}"
    if kind == "literal_error":
        ctx = err.get("ctx") or {}
        return f"expected {ctx.get('expected', '')}, got {_type_name(value)}"
    ctx = err.get("ctx") or {}
    if kind == "too_short":
        return f"expected at least {ctx.get('min_length')} item(s), got {ctx.get('actual_length')}"
    if kind == "too_long":
        return f"expected at most {ctx.get('max_length')} item(s), got {ctx.get('actual_length')}"
    if kind == "string_too_short":
        return f"expected at least {ctx.get('min_length')} character(s), got {_type_name(value)}"
    if kind == "string_too_long":
        return f"expected at most {ctx.get('max_length')} characters, got {len(str(value))}"
    if kind == "string_pattern_mismatch":
        if ctx.get("pattern") == NAME_PATTERN:
            rule = "a letter or '_', then letters, digits, '_', '.', '-' or '/'"
            return f"expected a name ({rule}), got {_type_name(value)}"
        return f"expected a string matching {ctx.get('pattern')}, got {_type_name(value)}"
    if kind in _BOUNDS:
        op, key = _BOUNDS[kind]
        bound = ctx.get(key)
        shown = f"{bound:g}" if isinstance(bound, float) else bound
        return f"expected a value {op} {shown}, got {value}"
    msg = err["msg"]
    for prefix in ("Value error, ", "Assertion failed, "):
        msg = msg.removeprefix(prefix)
    return msg[:1].lower() + msg[1:] if msg[:2] != msg[:2].upper() else msg


@dataclass(frozen=True)
class _Located:
    """One pydantic error with where its `loc` meets the data: which components are keys of the data and which
    are not (union branch labels, discriminator tags, a missing key)."""

    err: ErrorDetails
    loc: tuple[str | int, ...]
    found: FieldPath
    skipped: tuple[int, ...]
    message: str | None = None

    @property
    def kind(self) -> str:
        return self.err["type"]

    def depth_before(self, index: int) -> int:
        """How many data levels the error's loc went down before loc[index]."""
        return index - sum(1 for k in self.skipped if k < index)


def _locate(data: Any, err: ErrorDetails) -> _Located:
    loc = tuple(err["loc"])
    path, skipped = _walk(data, loc)
    return _Located(err, loc, path, skipped)


def _branch_points(item: _Located) -> tuple[int, ...]:
    """Indices of loc that may label a union branch: the skipped ones, except a missing key at the end and the
    "[key]" that marks an error in a mapping's key."""
    skipped = item.skipped
    if item.kind == "missing" and skipped and skipped[-1] == len(item.loc) - 1:
        skipped = skipped[:-1]
    return tuple(k for k in skipped if item.loc[k] != "[key]")


def _unmatched_extras(items: list[_Located], root: type[BaseModel]) -> int:
    """Unknown keys that are not a likely typo of a key the branch allows: a sign the branch is the wrong one."""
    count = 0
    for it in items:
        if it.kind != "extra_forbidden":
            continue
        owner = model_at(root, it.loc[:-1])
        if owner is None or closest(str(it.loc[-1]), owner.model_fields) is None:
            count += 1
    return count


def _choose_branches(
    at: int, branches: dict[str | int, list[_Located]], root: type[BaseModel]
) -> tuple[set[str | int], _Located | None]:
    """Which branches of a failed union to report, and (when every branch only rejected the value's type) one
    merged error that replaces them all."""

    def type_rejected(items: list[_Located]) -> bool:
        return all(it.kind in _TYPE_ERRORS and len(it.found) == it.depth_before(at) for it in items)

    candidates = {b: items for b, items in branches.items() if not type_rejected(items)}
    if not candidates:
        first = next(iter(branches.values()))[0]
        wanted = list(dict.fromkeys(_TYPE_ERRORS[it.kind] for items in branches.values() for it in items))
        merged = _Located(
            first.err,
            first.loc,
            first.found,
            first.skipped,
            message=f"expected {' or '.join(wanted)}, got {_type_name(first.err.get('input'))}",
        )
        return set(), merged
    # The branch that got furthest into the data is the one the user meant; among equals, the one whose unknown
    # keys look like typos of its own keys.
    deepest = max(max(len(it.found) for it in items) for items in candidates.values())
    best = {b: items for b, items in candidates.items() if max(len(it.found) for it in items) == deepest}
    fewest = min(_unmatched_extras(items, root) for items in best.values())
    return {b for b, items in best.items() if _unmatched_extras(items, root) == fewest}, None


def _prune_union_branches(items: list[_Located], root: type[BaseModel]) -> list[_Located]:
    """Drop the errors of union branches the user clearly did not mean.

    For `world: {objects: ...}` pydantic reports one error per member of `str | MoveItScene | World`; only the
    World branch's errors help. Outer unions are resolved before the unions nested in their branches.
    """
    resolved: set[tuple[str | int, ...]] = set()
    while True:
        points: dict[tuple[str | int, ...], set[str | int]] = {}
        for it in items:
            for k in _branch_points(it):
                points.setdefault(it.loc[:k], set()).add(it.loc[k])
        for prefix in sorted(points, key=len):
            if len(points[prefix]) < 2 or prefix in resolved:
                continue
            resolved.add(prefix)
            at = len(prefix)
            members = [it for it in items if it.loc[:at] == prefix and at in _branch_points(it)]
            branches: dict[str | int, list[_Located]] = {}
            for it in members:
                branches.setdefault(it.loc[at], []).append(it)
            keep, merged = _choose_branches(at, branches, root)
            dropped = {id(it) for b, group in branches.items() if b not in keep for it in group}
            rest = [it for it in items if id(it) not in dropped]
            if merged is not None:
                rest.append(merged)
            items = rest
            break
        else:
            return items


def diagnostics_from(
    exc: ValidationError, loaded: LoadedYaml, root: type[BaseModel], prefix: FieldPath = ()
) -> list[Diagnostic]:
    out: list[Diagnostic] = []
    seen: set[tuple[int, int, str]] = set()
    data = loaded.data
    for part in prefix:
        data = data[part]
    items = _prune_union_branches([_locate(data, err) for err in exc.errors(include_url=False)], root)
    marks = {id(it): loaded.mark((*prefix, *it.found)) for it in items}
    for item in sorted(items, key=lambda it: (marks[id(it)].line, marks[id(it)].column)):
        err, loc, kind = item.err, list(item.loc), item.kind
        skipped = [loc[k] for k in item.skipped]
        if item.message is not None:
            diag = loaded.diagnostic((*prefix, *item.found), item.message)
        elif kind == "missing":
            parent, _ = data_path(data, loc[:-1])
            path = (*prefix, *parent)
            semantic = [*parent, loc[-1]]
            diag = loaded.source.diagnostic(loaded.mark(path), [*prefix, *semantic], _message(err, root, loc))
        elif kind == "union_tag_not_found":
            # like a missing key: named by its full path, shown at the mapping that lacks it
            tag_key = str((err.get("ctx") or {}).get("discriminator", "")).strip("'")
            path = (*prefix, *item.found)
            diag = loaded.source.diagnostic(loaded.mark(path), [*path, tag_key], _message(err, root, loc))
        elif kind == "extra_forbidden":
            # the full loc names union branches (`World`) and tags (`box`), which model_at resolves
            owner_loc = loc if model_at(root, loc[:-1]) is not None else [p for p in loc if p not in skipped]
            node: Any = loaded.data
            for part in (*prefix, *item.found[:-1]):
                if isinstance(node, dict):
                    node = node.get(part)
                elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
                    node = node[part]
                else:
                    node = None
            entry = node if isinstance(node, dict) else None
            diag = loaded.diagnostic((*prefix, *item.found), _message(err, root, owner_loc, entry), prefer_key=True)
        else:
            found = item.found
            clean_loc = [p for p in loc if p not in skipped]
            if kind == "union_tag_invalid":
                tag_key = str((err.get("ctx") or {}).get("discriminator", "")).strip("'")
                node = loaded.data
                for part in (*prefix, *found):
                    node = node[part]
                if isinstance(node, dict) and tag_key in node:
                    found = (*found, tag_key)
            # a bad mapping key (`dict[Name, ...]`, loc ending in "[key]") is shown at the key, not its value
            diag = loaded.diagnostic((*prefix, *found), _message(err, root, clean_loc), prefer_key=loc[-1] == "[key]")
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
