"""Error types and the exit codes they map to at the CLI boundary."""

from __future__ import annotations

from enum import IntEnum


class ExitCode(IntEnum):
    OK = 0
    TASK_FAILED = 1
    INVALID_INPUT = 2
    DAMAGED_LOG = 3
    INTERNAL_ERROR = 70
    INTERRUPTED = 130
    TERMINATED = 143


class UserError(Exception):
    """Bad input that has no file position (a missing file, a bad option value): exit code 2."""


__all__ = ["ExitCode", "UserError"]
