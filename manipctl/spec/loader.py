"""A strict YAML loader that never silently misreads and remembers where every value came from.

PyYAML's `safe_load` keeps the last of two duplicate keys, reads `yes`/`no`/`on` as booleans, reads `1e-3` as
a string and lets aliases expand without bound. This loader walks PyYAML's event stream itself and builds
plain Python data under the YAML 1.2 core schema, rejecting duplicate keys, anchors, aliases, merge keys,
explicit tags, several documents, non-string keys, and files that are too large or too deeply nested.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from manipctl.spec.diagnostics import Diagnostic, DiagnosticError, FieldPath, Mark, SourceText, display_name
from manipctl.spec.files import UnreadableFile, read_regular

MAX_BYTES = 1 << 20
MAX_DEPTH = 64

_INT = re.compile(r"[-+]?[0-9]+\Z")
_OCT = re.compile(r"0o[0-7]+\Z")
_HEX = re.compile(r"0x[0-9a-fA-F]+\Z")
_FLOAT = re.compile(r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?\Z")
_INF = re.compile(r"[-+]?\.(inf|Inf|INF)\Z")
_NAN = re.compile(r"\.(nan|NaN|NAN)\Z")
_NULL = {"null", "Null", "NULL", "~", ""}
_TRUE = {"true", "True", "TRUE"}
_FALSE = {"false", "False", "FALSE"}


@dataclass(frozen=True, slots=True)
class NodePosition:
    """Where a value stands: its own mark, and the mark of the key that holds it (if any)."""

    value: Mark
    key: Mark | None = None


@dataclass(frozen=True)
class LoadedYaml:
    """Plain data from one YAML document, plus the position of every value in it."""

    data: Any
    source: SourceText
    positions: dict[FieldPath, NodePosition] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.source.name

    def mark(self, path: FieldPath, *, prefer_key: bool = False) -> Mark:
        """The mark of `path`, or of its closest existing ancestor."""
        probe = tuple(path)
        while probe not in self.positions and probe:
            probe = probe[:-1]
        pos = self.positions.get(probe)
        if pos is None:
            return Mark(1, 1)
        if prefer_key and pos.key is not None:
            return pos.key
        return pos.value

    def diagnostic(self, path: FieldPath, message: str, *, prefer_key: bool = False) -> Diagnostic:
        return self.source.diagnostic(self.mark(path, prefer_key=prefer_key), path, message)


def resolve_plain_scalar(text: str) -> Any:
    """YAML 1.2 core schema resolution of a plain (unquoted) scalar."""
    if text in _NULL:
        return None
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    if _INT.match(text):
        return int(text, 10)
    if _OCT.match(text):
        return int(text[2:], 8)
    if _HEX.match(text):
        return int(text[2:], 16)
    if _FLOAT.match(text):
        return float(text)
    if _INF.match(text):
        return -math.inf if text.startswith("-") else math.inf
    if _NAN.match(text):
        return math.nan
    return text


def _mark(m: Any) -> Mark:
    if m is None:
        return Mark(1, 1)
    return Mark(m.line + 1, m.column + 1)


class _Builder:
    def __init__(self, events: Iterator[yaml.Event], source: SourceText) -> None:
        self._events = events
        self._source = source
        self.positions: dict[FieldPath, NodePosition] = {}

    def _error(self, mark: Mark, path: FieldPath, message: str) -> DiagnosticError:
        return DiagnosticError([self._source.diagnostic(mark, path, message)])

    def _next(self) -> yaml.Event:
        return next(self._events)

    def _check_node_event(self, event: yaml.Event, path: FieldPath) -> None:
        mark = _mark(event.start_mark)
        if isinstance(event, yaml.AliasEvent):
            raise self._error(
                mark, path, f"YAML aliases are not supported (*{event.anchor}): write the value out in full"
            )
        anchor = getattr(event, "anchor", None)
        if anchor is not None:
            raise self._error(mark, path, f"YAML anchors are not supported (&{anchor}): write the value out in full")
        tag = getattr(event, "tag", None)
        if isinstance(event, yaml.ScalarEvent):
            explicit = tag is not None and tag != "!" and not event.implicit[0] and not event.implicit[1]
        else:
            explicit = tag is not None and tag != "!" and not getattr(event, "implicit", True)
        if explicit:
            raise self._error(mark, path, f"YAML tags are not supported ({tag}): remove the tag")

    def _check_text(self, text: str, mark: Mark, path: FieldPath) -> None:
        """A `\\ud800` escape gives a lone surrogate, which no file, terminal or log can hold: reject it here."""
        if any(0xD800 <= ord(c) <= 0xDFFF for c in text):
            at = next(i for i, c in enumerate(text) if 0xD800 <= ord(c) <= 0xDFFF)
            raise self._error(
                mark,
                path,
                f"string has a lone surrogate (U+{ord(text[at]):04X}, a \\u escape of half a character pair):"
                " write the character itself or its \\U escape",
            )

    def node(self, event: yaml.Event, path: FieldPath, depth: int, key_mark: Mark | None) -> Any:
        self._check_node_event(event, path)
        mark = _mark(event.start_mark)
        if depth > MAX_DEPTH:
            raise self._error(mark, path, f"nesting is deeper than {MAX_DEPTH} levels")
        if isinstance(event, yaml.ScalarEvent) and event.style is None and event.value == "" and key_mark is not None:
            # `key:` with nothing after it: the empty value has no text of its own, so point at its key
            mark = key_mark
        self.positions[path] = NodePosition(mark, key_mark)
        if isinstance(event, yaml.ScalarEvent):
            self._check_text(event.value, mark, path)
            if event.style is None:
                return resolve_plain_scalar(event.value)
            return event.value
        if isinstance(event, yaml.SequenceStartEvent):
            items: list[Any] = []
            while True:
                ev = self._next()
                if isinstance(ev, yaml.SequenceEndEvent):
                    return items
                items.append(self.node(ev, (*path, len(items)), depth + 1, None))
        if isinstance(event, yaml.MappingStartEvent):
            mapping: dict[str, Any] = {}
            seen: dict[str, Mark] = {}
            while True:
                ev = self._next()
                if isinstance(ev, yaml.MappingEndEvent):
                    return mapping
                self._check_node_event(ev, path)
                kmark = _mark(ev.start_mark)
                if not isinstance(ev, yaml.ScalarEvent):
                    raise self._error(kmark, path, "mapping keys must be plain strings")
                key = ev.value
                self._check_text(key, kmark, path)
                if key == "<<" and ev.style is None:
                    raise self._error(kmark, path, "YAML merge keys (<<) are not supported: write the keys out")
                if key in seen:
                    first = seen[key]
                    raise self._error(
                        kmark,
                        (*path, key),
                        f"duplicate key '{key}' (first defined at line {first.line}, column {first.column}); "
                        "remove one of them",
                    )
                seen[key] = kmark
                mapping[key] = self.node(self._next(), (*path, key), depth + 1, kmark)
        raise self._error(mark, path, f"unexpected YAML event {type(event).__name__}")


def _byte_diagnostic(raw: bytes, offset: int, name: str, message: str) -> Diagnostic:
    """A diagnostic at byte `offset` of undecodable input, quoting its line (undecodable bytes shown as U+FFFD)."""
    start = raw.rfind(b"\n", 0, offset) + 1
    end = raw.find(b"\n", offset)
    line = raw[start : len(raw) if end < 0 else end]
    column = len(raw[start:offset].decode("utf-8", errors="replace")) + 1
    shown = line.decode("utf-8", errors="replace").replace("\x00", "\ufffd").rstrip("\r")
    return Diagnostic(name, raw.count(b"\n", 0, offset) + 1, column, "", message, source_line=shown)


def _decode(raw: bytes, name: str) -> str:
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise DiagnosticError([Diagnostic(name, 1, 1, "", "file is UTF-16 encoded: save it as UTF-8")])
    if b"\x00" in raw:
        offset = raw.index(b"\x00")
        raise DiagnosticError([_byte_diagnostic(raw, offset, name, "file contains a NUL byte: it is not a text file")])
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        message = f"invalid UTF-8 (byte 0x{raw[exc.start]:02x}): save the file as UTF-8"
        raise DiagnosticError([_byte_diagnostic(raw, exc.start, name, message)]) from None
    return text.removeprefix("\ufeff")


def _check_tabs(source: SourceText) -> None:
    for number, line in enumerate(source.lines, start=1):
        stripped = line.lstrip(" ")
        if stripped.startswith("\t"):
            col = len(line) - len(stripped) + 1
            raise DiagnosticError(
                [
                    source.diagnostic(
                        Mark(number, col), (), "tab character in indentation: YAML indents with spaces only"
                    )
                ]
            )


def _end_mark(source: SourceText) -> Mark:
    if not source.lines:
        return Mark(1, 1)
    return Mark(len(source.lines), len(source.lines[-1]) + 1)


def _offset_mark(text: str, offset: int) -> Mark:
    """The line and column of character `offset` of `text`, counting line breaks as SourceText does."""
    lines = text[:offset].splitlines(keepends=True)
    if not lines:
        return Mark(1, 1)
    last = lines[-1]
    if last.rstrip("\r\n\x85\u2028\u2029") != last:
        return Mark(len(lines) + 1, 1)
    return Mark(len(lines), len(last) + 1)


_FAST_LOADER: type[yaml.CSafeLoader] | None = getattr(yaml, "CSafeLoader", None)
"""libyaml's parser (when PyYAML was built with it): ~10x faster, same events and marks on valid input
(tests/test_deep_validate.py compares both on every YAML file of the project)."""


def _events(text: str, loader: type[yaml.SafeLoader] | type[yaml.CSafeLoader]) -> Iterator[yaml.Event]:
    """The event stream; libyaml marks plain scalars with style '' where PyYAML has None."""
    if loader is yaml.SafeLoader:
        yield from yaml.parse(text, Loader=loader)
        return
    for event in yaml.parse(text, Loader=loader):
        if isinstance(event, yaml.ScalarEvent) and event.style == "":
            event.style = None
        yield event


def _parse(text: str, source: SourceText, loader: type[yaml.SafeLoader] | type[yaml.CSafeLoader]) -> LoadedYaml:
    name = source.name
    builder = _Builder(_events(text, loader), source)
    try:
        ev = builder._next()
        assert isinstance(ev, yaml.StreamStartEvent)
        ev = builder._next()
        if isinstance(ev, yaml.StreamEndEvent):
            raise DiagnosticError([Diagnostic(name, 1, 1, "", "file is empty: expected a YAML mapping")])
        assert isinstance(ev, yaml.DocumentStartEvent)
        root_event = builder._next()
        if isinstance(root_event, yaml.ScalarEvent) and root_event.style is None and root_event.value == "":
            # `---` and nothing else: an empty document, not a null value someone wrote
            raise DiagnosticError([Diagnostic(name, 1, 1, "", "file is empty: expected a YAML mapping")])
        data = builder.node(root_event, (), 0, None)
        ev = builder._next()
        assert isinstance(ev, yaml.DocumentEndEvent)
        ev = builder._next()
        if not isinstance(ev, yaml.StreamEndEvent):
            raise builder._error(_mark(ev.start_mark), (), "several YAML documents in one file: keep one")
    except yaml.MarkedYAMLError as exc:
        mark = _mark(exc.problem_mark or exc.context_mark)
        if mark.line > len(source.lines):
            # "unexpected end of stream": where the unclosed construct began says more than the end of the file
            mark = _mark(exc.context_mark) if exc.context_mark is not None else _end_mark(source)
        problem = exc.problem or str(exc)
        if exc.context:
            problem = f"{problem} ({exc.context})"
        if "expected <block end>" in problem:
            problem += ": check the indentation of this line"
        raise DiagnosticError([source.diagnostic(mark, (), f"YAML syntax error: {problem}")]) from None
    except yaml.reader.ReaderError as exc:
        mark = _offset_mark(text, exc.position)
        what = f"U+{exc.character:04X}" if isinstance(exc.character, int) else repr(exc.character)
        message = f"character {what} is not allowed in YAML (control or non-character): remove it"
        raise DiagnosticError([source.diagnostic(mark, (), message)]) from None
    except yaml.YAMLError as exc:
        raise DiagnosticError([Diagnostic(name, 1, 1, "", f"YAML error: {exc}")]) from None
    if not isinstance(data, dict):
        kind = "a list" if isinstance(data, list) else "a single value"
        raise DiagnosticError(
            [source.diagnostic(builder.positions[()].value, (), f"top level is {kind}: expected a mapping of keys")]
        )
    return LoadedYaml(data, source, builder.positions)


def loads(text: str, name: str = "<string>") -> LoadedYaml:
    """Parse one YAML document of `text` strictly. Raises DiagnosticError on any problem."""
    source = SourceText.from_text(name, text)
    if len(text.encode("utf-8")) > MAX_BYTES:
        raise DiagnosticError([Diagnostic(name, 1, 1, "", f"file is larger than {MAX_BYTES // 1024} KiB")])
    if not text.strip() or all(not ln.strip() or ln.lstrip().startswith("#") for ln in source.lines):
        raise DiagnosticError([Diagnostic(name, 1, 1, "", "file is empty: expected a YAML mapping")])
    _check_tabs(source)
    if _FAST_LOADER is not None:
        try:
            return _parse(text, source, _FAST_LOADER)
        except DiagnosticError:
            pass  # report exactly what the pure-Python parser says: its messages and marks are the documented ones
    return _parse(text, source, yaml.SafeLoader)


def load_file(path: Path) -> LoadedYaml:
    """Read and parse `path` strictly. Raises DiagnosticError (naming the file) on any problem.

    Only regular files are read, and at most MAX_BYTES + 1 bytes of them (see `manipctl.spec.files`).
    """
    name = display_name(path)
    try:
        raw = read_regular(path, MAX_BYTES)
    except UnreadableFile as exc:
        reason = exc.reason.replace("expected a file", "expected a YAML file")
        raise DiagnosticError([Diagnostic(name, 1, 1, "", reason)]) from None
    return loads(_decode(raw, name), name)
