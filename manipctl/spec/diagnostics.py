"""Diagnostics that point at a file, line and column, and how they are printed."""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

PathPart = str | int
FieldPath = tuple[PathPart, ...]

OutputFormat = Literal["text", "json", "github"]


@dataclass(frozen=True, slots=True)
class Mark:
    """A position in a source file: 1-based line and column."""

    line: int
    column: int


@dataclass(frozen=True, slots=True)
class Diagnostic:
    """One error about one value of one file."""

    file: str
    line: int
    column: int
    path: str
    message: str
    source_line: str = ""
    severity: Literal["error", "warning"] = "error"

    def as_dict(self) -> dict[str, object]:
        out: dict[str, object] = {
            "file": self.file,
            "line": self.line,
            "column": self.column,
            "path": self.path,
            "message": self.message,
        }
        if self.severity != "error":
            out["severity"] = self.severity  # an entry without one is an error
        return out

    def format_text(self) -> str:
        where = f"{self.file}:{self.line}:{self.column}"
        message = f"warning: {self.message}" if self.severity == "warning" else self.message
        head = f"{where}: {self.path}: {message}" if self.path else f"{where}: {message}"
        if not self.source_line:
            return head
        shown, col = _window(self.source_line, self.column)
        gutter = f"{self.line:>5} | "
        # keep tabs in the padding so that the caret lines up however the terminal expands them
        pad = "".join(c if c == "\t" else " " for c in shown[: max(col - 1, 0)])
        return f"{head}\n{gutter}{shown}\n{' ' * len(gutter)}{pad}^"

    def format_github(self) -> str:
        """A GitHub Actions workflow command; its escaping rules: % CR LF everywhere, plus : and , in properties."""
        message = f"{self.path}: {self.message}" if self.path else self.message
        message = message.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")
        file = self.file.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")
        file = file.replace(":", "%3A").replace(",", "%2C")
        return f"::{self.severity} file={file},line={self.line},col={self.column}::{message}"


MAX_SHOWN = 160
"""Longest stretch of a source line quoted under a diagnostic [characters]."""


def _window(line: str, column: int) -> tuple[str, int]:
    """The part of a long line around `column`, and the column within it."""
    if len(line) <= MAX_SHOWN:
        return line, column
    start = max(0, min(column - 1 - MAX_SHOWN // 2, len(line) - MAX_SHOWN))
    head = "..." if start > 0 else ""
    tail = "..." if start + MAX_SHOWN < len(line) else ""
    return head + line[start : start + MAX_SHOWN] + tail, column - start + len(head)


def format_path(path: Sequence[PathPart]) -> str:
    """`('steps', 3, 'move', 'pose')` -> `steps[3].move.pose`."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else part
    return out


class DiagnosticError(Exception):
    """Invalid user input: one or more diagnostics. Exit code 2 at the CLI boundary."""

    def __init__(self, diagnostics: Sequence[Diagnostic]) -> None:
        if not diagnostics:
            raise ValueError("DiagnosticError needs at least one diagnostic")
        self.diagnostics = tuple(diagnostics)
        super().__init__("\n".join(d.format_text() for d in self.diagnostics))


@dataclass(frozen=True, slots=True)
class SourceText:
    """The text of a file, for quoting the offending line."""

    name: str
    lines: tuple[str, ...]

    @classmethod
    def from_text(cls, name: str, text: str) -> SourceText:
        return cls(name, tuple(text.splitlines()))

    def line(self, number: int) -> str:
        if 1 <= number <= len(self.lines):
            return self.lines[number - 1].rstrip("\n")
        return ""

    def diagnostic(self, mark: Mark, path: Sequence[PathPart], message: str) -> Diagnostic:
        return Diagnostic(
            file=self.name,
            line=mark.line,
            column=mark.column,
            path=format_path(path),
            message=message,
            source_line=self.line(mark.line),
        )


def display_name(path: Path) -> str:
    """A path as the user sees it: relative to the working directory when it is below it."""
    try:
        shown = str(path.resolve().relative_to(Path.cwd().resolve()))
    except (ValueError, OSError, RuntimeError):  # not below the cwd, a NUL, a name too long, a symlink loop
        shown = str(path)
    return printable(shown)


def printable(text: str) -> str:
    """`text` with what cannot be written as UTF-8 (undecodable file-name bytes, lone surrogates) escaped."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return text.encode("utf-8", "surrogateescape" if _only_escapes(text) else "backslashreplace").decode(
            "utf-8", "backslashreplace"
        )
    return text.replace("\x00", "\\x00")


def _only_escapes(text: str) -> bool:
    """Whether every surrogate in `text` is a surrogateescape'd byte (U+DC80..U+DCFF)."""
    return all(not 0xD800 <= ord(c) <= 0xDFFF or 0xDC80 <= ord(c) <= 0xDCFF for c in text)


def render(diagnostics: Iterable[Diagnostic], fmt: OutputFormat) -> str:
    items = list(diagnostics)
    if fmt == "json":
        return json.dumps([d.as_dict() for d in items], indent=2)
    if fmt == "github":
        return "\n".join(d.format_github() for d in items)
    return "\n".join(d.format_text() for d in items)
